"""The grasp database under real use: both SQLite and PostgreSQL (when
``GRIPDB_TEST_POSTGRES`` names a server, as .ci/run arranges), concurrent writers, a writer
killed mid-run, migrations with data, files it must refuse."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import time

import pytest
import sqlalchemy as sa
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, migrated_to, write_mesh

from gripdb.cli import cli
from gripdb.errors import StoreError
from gripdb.store import open_store
from gripdb.store.models import Base, GraspRow, RunRow


def cli_ok(args):
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.output


def count(url, model) -> int:
    e = sa.create_engine(url)
    with e.connect() as c:
        n = c.execute(sa.select(sa.func.count()).select_from(model)).scalar()
    e.dispose()
    return int(n)


def test_schema_is_the_models_on_both(any_db):
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    store = open_store(any_db)
    with store.engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), Base.metadata) == []
    store.dispose()


def test_ingest_query_reuse_and_listings_on_both(any_db, tmp_path):
    box = write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl")
    first = json.loads(cli_ok(["--db", any_db, "ingest", box, "-g", "jaw-20x30", "--format", "json"]))
    assert first["parts"][0]["reused"] == "-"
    # another gripper for the same part reuses the stored faces and pairs
    from gripdb.grippers import Gripper, rectangle
    from gripdb.plugins import Entry, get_registry

    reg = get_registry()
    reg.entries["gripper"]["pad-10"] = Entry("gripper", "pad-10", Gripper("pad-10", rectangle(10, 10)), "test")
    second = json.loads(cli_ok(["--db", any_db, "ingest", box, "-g", "pad-10", "--format", "json"]))
    assert second["parts"][0]["reused"].startswith("faces, pairs (saved ")
    again = json.loads(cli_ok(["--db", any_db, "ingest", box, "-g", "pad-10", "--format", "json"]))
    assert again["parts"][0]["status"] == "already stored"
    q = json.loads(cli_ok(["--db", any_db, "query", "--part", "box", "--gripper", "pad-10",
                           "--min-overlap", "90", "--format", "json"]))
    assert q["count"] > 0 and {g["gripper"] for g in q["grasps"]} == {"pad-10"}
    parts = json.loads(cli_ok(["--db", any_db, "parts", "--format", "json"]))["parts"]
    assert len(parts) == 1
    assert sorted(r["gripper"] for r in parts[0]["runs"]) == ["jaw-20x30", "pad-10"]
    st = json.loads(cli_ok(["--db", any_db, "stats", "--format", "json"]))
    assert st["totals"]["runs"] == 2 and st["storage_bytes"] > 0
    assert sum(r["grasps"] for r in st["by_part_gripper"]) == st["totals"]["grasps"]
    for ext in ("json", "csv"):
        out = tmp_path / f"export.{ext}"
        cli_ok(["--db", any_db, "export", "--part", "box", "--gripper", "pad-10", "--min-overlap", "90", "-o", str(out)])
        if ext == "json":
            assert json.loads(out.read_text()) == q
        else:
            assert len(out.read_text().splitlines()) == q["count"] + 1


def _ingest_proc(url, part, *extra):
    env = {**os.environ, "GRIPDB_LOAD_PLUGINS": ""}
    return subprocess.Popen([sys.executable, "-m", "gripdb", "--quiet", "--db", url, "ingest", part,
                             "-g", "jaw-20x30", "--format", "json", *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_writers_at_once_both_succeed(any_db):
    open_store(any_db).dispose()  # migrate first, so both start on a ready schema
    a = _ingest_proc(any_db, str(SAMPLES / "object_1.stl"))
    b = _ingest_proc(any_db, str(SAMPLES / "object_3.stl"))
    outs = [p.communicate(timeout=300) for p in (a, b)]
    assert a.returncode == 0 and b.returncode == 0, outs
    stored = sum(json.loads(o)["parts"][0]["stored"] for o, _ in outs)
    assert count(any_db, GraspRow) == stored and count(any_db, RunRow) == 2


def test_a_writer_killed_mid_run_leaves_no_partial_grasp_set(tmp_path):
    """SIGKILL at several moments of a long ingest: each time the database holds either
    the whole run or nothing of it, and SQLite's integrity check passes."""
    db = tmp_path / "kill.sqlite"
    url = f"sqlite:///{db}"
    open_store(url).dispose()
    part = str(SAMPLES / "object_1.stl")
    for delay in (0.5, 1.5, 2.5, 3.5):
        p = _ingest_proc(url, part, "--distance", "1", "--store-min-overlap", "0", "--force")
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        # its worker processes die with it: nothing keeps the output pipe open
        p.communicate(timeout=60)
        with sqlite3.connect(db) as c:
            assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            runs = c.execute("SELECT id, candidate_count FROM runs").fetchall()
            for rid, n in runs:
                assert c.execute("SELECT count(*) FROM grasps WHERE run_id = ?", (rid,)).fetchone()[0] == n
            orphans = c.execute("SELECT count(*) FROM grasps WHERE run_id NOT IN (SELECT id FROM runs)").fetchone()[0]
            assert orphans == 0


def test_a_read_only_database_is_refused_and_untouched(tmp_path):
    db = tmp_path / "ro.sqlite"
    open_store(f"sqlite:///{db}").dispose()
    before = db.read_bytes()
    if os.geteuid() == 0:
        # root ignores file modes; the immutable attribute binds root too
        if subprocess.run(["chattr", "+i", str(db)], capture_output=True).returncode != 0:
            pytest.skip("running as root without chattr: cannot make a read-only file")
        undo = ["chattr", "-i", str(db)]
    else:
        db.chmod(stat.S_IRUSR)
        undo = None
    try:
        res = CliRunner().invoke(cli, ["--db", str(db), "ingest", str(SAMPLES / "object_2.stl"), "-g", "jaw-20x30"])
    finally:
        if undo:
            subprocess.run(undo, check=True)
    assert res.exit_code == 5, res.output
    assert "read-only" in res.output
    assert db.read_bytes() == before


def test_a_locked_database_gives_a_clear_error(tmp_path, monkeypatch):
    db = tmp_path / "locked.sqlite"
    url = f"sqlite:///{db}"
    open_store(url).dispose()
    box = write_mesh(box_mesh(), tmp_path / "box.stl")
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    monkeypatch.setenv("GRIPDB_BUSY_TIMEOUT", "300")
    try:
        proc = subprocess.run([sys.executable, "-m", "gripdb", "--db", url, "ingest", box, "-g", "jaw-20x30"],
                              capture_output=True, text=True, env={**os.environ, "GRIPDB_LOAD_PLUGINS": ""})
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert proc.returncode == 5, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "database is locked" in lines[0]
    assert count(url, RunRow) == 0


def _database_at(tmp_path, revision: str):
    """A SQLite file migrated to ``revision`` only: (its path, its URL)."""
    db = tmp_path / "old.sqlite"
    return db, migrated_to(db, revision)


def test_the_first_migration_with_data_upgrades_and_keeps_it(tmp_path):
    from gripdb.store.db import head_revision

    db, url = _database_at(tmp_path, "0001")
    with sqlite3.connect(db) as c:
        c.execute("INSERT INTO grippers (name, definition_hash, jaw_a, jaw_b, opening_min, opening_max, source, created_at)"
                  " VALUES ('old', 'h1', '[[0,0],[1,0],[0,1]]', NULL, 0, 10, 'user', '2026-01-01')")
    store = open_store(url)
    with store.engine.connect() as conn:
        rev = conn.exec_driver_sql("SELECT version_num FROM alembic_version").scalar()
        names = [r[0] for r in conn.exec_driver_sql("SELECT name FROM grippers")]
        idx = {r[1] for r in conn.exec_driver_sql("PRAGMA index_list('runs')")}
    store.dispose()
    assert rev == head_revision() and names == ["old"] and "ix_runs_gripper_analysis" in idx


def test_opening_a_non_database_file_loses_nothing(tmp_path):
    db = tmp_path / "photo.sqlite"
    db.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 100)
    before = db.read_bytes()
    with pytest.raises(StoreError, match="not a SQLite database"):
        open_store(f"sqlite:///{db}")
    assert db.read_bytes() == before


def test_migration_0005_points_each_name_at_its_newest_version(tmp_path):
    """A database of 0004 with two versions under one name: after the upgrade the name
    points at the newest (whose runs answered before), and both versions are kept."""
    db, url = _database_at(tmp_path, "0004")
    with sqlite3.connect(db) as c:
        for pid, h, name in ((1, "a" * 64, "bracket"), (2, "b" * 64, "bracket"), (3, "c" * 64, "plate")):
            c.execute("INSERT INTO parts (id, content_hash, units, name, source_path, triangle_count, bounds,"
                      " mesh, created_at) VALUES (?, ?, 'mm', ?, '-', 0, '[]', x'', '2026-01-01')", (pid, h, name))
    with open_store(url) as store, store.engine.connect() as conn:
        got = sorted(conn.exec_driver_sql("SELECT name, part_id FROM part_names").fetchall())
        n = conn.exec_driver_sql("SELECT COUNT(*) FROM parts").scalar()
    assert got == [("bracket", 2), ("plate", 3)] and n == 3
