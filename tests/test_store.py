"""The database: migrations, atomic runs, refusing what it cannot use."""

import sqlite3

import numpy as np
import pytest
import sqlalchemy as sa
from conftest import box_mesh, migrated_to, write_mesh

from gripdb import api
from gripdb.errors import StoreError
from gripdb.store import open_store
from gripdb.store.db import head_revision
from gripdb.store.models import Base, GraspRow, RunRow


def _sqlite_schema(path) -> dict:
    """Each table's columns (by name: a migration appends its columns), foreign keys and
    indexes (with their columns), as SQLite reports them."""
    con = sqlite3.connect(path)
    out = {}
    for (t,) in con.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name"):
        cols = sorted(r[1:] for r in con.execute(f"PRAGMA table_xinfo('{t}')"))
        fks = sorted(r[2:] for r in con.execute(f"PRAGMA foreign_key_list('{t}')"))
        idx = sorted((r[1], r[2], r[3], tuple(x[2:] for x in con.execute(f"PRAGMA index_xinfo('{r[1]}')")))
                     for r in con.execute(f"PRAGMA index_list('{t}')"))
        out[t] = (cols, fks, idx)
    con.close()
    return out


def test_migrating_an_empty_database_gives_the_models_schema(tmp_path):
    """A new SQLite file is made from the models and stamped (no alembic loaded); the
    migrations run from nothing give the same tables, columns, keys and indexes, and
    both are the models' (alembic's comparison)."""
    import subprocess
    import sys

    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    made = tmp_path / "made.sqlite"
    code = ("import sys; from gripdb.store import open_store; open_store(sys.argv[1]).dispose(); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'alembic'))")
    out = subprocess.run([sys.executable, "-c", code, f"sqlite:///{made}"], check=True,
                         capture_output=True, text=True).stdout
    assert out.strip() == "[]"
    migrated = tmp_path / "migrated.sqlite"
    migrated_to(migrated)
    assert _sqlite_schema(made) == _sqlite_schema(migrated)
    for path in (made, migrated):
        store = open_store(f"sqlite:///{path}")
        with store.engine.connect() as conn:
            ctx = MigrationContext.configure(conn, opts={"render_as_batch": True})
            assert compare_metadata(ctx, Base.metadata) == []
            assert ctx.get_current_revision() == head_revision()
        store.dispose()


def test_a_database_newer_than_the_code_is_refused(tmp_path):
    path = tmp_path / "new.sqlite"
    open_store(f"sqlite:///{path}").dispose()
    with sqlite3.connect(path) as c:
        c.execute("UPDATE alembic_version SET version_num = 'ffffffffffff'")
    before = path.read_bytes()
    with pytest.raises(StoreError, match="newer than this gripdb"):
        open_store(f"sqlite:///{path}")
    assert path.read_bytes() == before


def test_a_file_that_is_not_a_database_is_refused_and_untouched(tmp_path):
    path = tmp_path / "notes.sqlite"
    path.write_text("these are my notes, not a database\n")
    with pytest.raises(StoreError, match="not a SQLite database"):
        open_store(f"sqlite:///{path}")
    assert path.read_text() == "these are my notes, not a database\n"


def test_a_failing_run_leaves_nothing_behind(tmp_path, store, registry, monkeypatch):
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    from gripdb.store import repo

    real = repo.add_run

    def exploding(*a, **k):
        real(*a, **k)
        raise RuntimeError("disk full, say")

    monkeypatch.setattr(repo, "add_run", exploding)
    with pytest.raises(RuntimeError):
        api.ingest(store, part, "jaw-20x30", registry=registry)
    with store.read() as s:
        assert s.scalar(sa.select(sa.func.count()).select_from(RunRow)) == 0
        assert s.scalar(sa.select(sa.func.count()).select_from(GraspRow)) == 0
    monkeypatch.setattr(repo, "add_run", real)
    rep = api.ingest(store, part, "jaw-20x30", registry=registry)
    assert rep.status == "computed" and rep.stored > 0


def test_pragmas(store):
    with store.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1


def test_stored_analysis_is_reused_for_another_gripper(tmp_path, store, registry):
    """A second gripper reuses the part's faces and pairs and gives the same grasps as a
    fresh analysis would."""
    from gripdb.grippers import Gripper, rectangle
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part, compute_grasps
    from gripdb.plugins import Entry

    small = Gripper(name="jaw-10x10", jaw_a=rectangle(10, 10), opening_max=100)
    registry.entries["gripper"]["jaw-10x10"] = Entry("gripper", "jaw-10x10", small, "test")
    part = write_mesh(box_mesh((40, 60, 120)), tmp_path / "box.stl")
    api.ingest(store, part, "jaw-20x30", registry=registry)
    rep = api.ingest(store, part, "jaw-10x10", registry=registry)
    assert rep.reused_analysis
    # the 120 mm pair is beyond this gripper's opening
    assert rep.pairs == 2
    fresh = compute_grasps(analyse_part(load_part(part), registry), small, registry.get("backend", "vatti"))
    assert rep.stored == len(fresh.candidates["x"])
    got = api.query(store, part="box", gripper="jaw-10x10", min_overlap=50)
    assert sorted(g["width"] for g in got) == sorted(np.round(fresh.candidates["width"], 9).tolist())


def test_min_overlap_filter_says_the_same_in_sql_and_numpy(tmp_path, store, registry):
    """The query pushes the threshold down into SQL; the filter's numpy form must agree."""
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    api.ingest(store, part, "jaw-20x30", registry=registry)
    f = registry.get("filter", "min-overlap")
    with store.read() as s:
        all_rows = s.execute(sa.select(GraspRow.id, GraspRow.min_overlap)).all()
        for t in (50, 75.5, 99.9999999, 100):
            by_sql = set(s.scalars(sa.select(GraspRow.id).where(f.sql(GraspRow, t))))
            mask = f.apply({"min_overlap": np.array([r[1] for r in all_rows])}, t)
            assert by_sql == {r[0] for r, m in zip(all_rows, mask, strict=True) if m}
            assert len(api.query(store, part="box", min_overlap=t)) == len(by_sql)


def test_only_surfaces_in_a_pair_are_contoured_and_they_come_back_from_the_database(store, registry):
    """Object 1 has 102 surfaces, most in no antiparallel pair: those are never contoured
    (``None``, NULL in the database); the paired ones are, and read back unchanged."""
    from conftest import SAMPLES
    from sqlalchemy.orm import Session

    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.store import repo
    from gripdb.store.models import AnalysisRow, PartRow, SurfaceRow

    path = str(SAMPLES / "object_1.stl")
    geom = analyse_part(load_part(path), registry)
    paired = {p.a for p in geom.pairs} | {p.b for p in geom.pairs}
    contoured = {i for i, r in enumerate(geom.regions) if r is not None}
    assert paired <= contoured and len(contoured) < len(geom.surfaces)
    api.ingest(store, path, "jaw-20x30", registry=registry)
    with Session(store.engine) as s:
        arow = s.scalar(sa.select(AnalysisRow))
        nulls = s.scalar(sa.select(sa.func.count()).select_from(SurfaceRow).where(SurfaceRow.rings.is_(None)))
        back = repo.load_geometry(s, arow, s.get(PartRow, arow.part_id))
    assert nulls == len(geom.surfaces) - len(contoured)
    assert [r is None for r in back.regions] == [r is None for r in geom.regions]
    for i in contoured:
        assert len(back.regions[i].rings) == len(geom.regions[i].rings)
        for a, b in zip(back.regions[i].rings, geom.regions[i].rings, strict=True):
            assert np.array_equal(a, b)
    assert [(p.a, p.b) for p in back.pairs] == [(p.a, p.b) for p in geom.pairs]
