"""A small query's quick path (gripdb.quick): the same records as gripdb.answers, over
every option it takes; what it imports; when it hands the query on; its errors."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner
from conftest import SAMPLES, modules_of_a_query
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb import quick
from gripdb.answers import query
from gripdb.cli import cli
from gripdb.store import open_store
from gripdb.store.probe import sqlite_path

BODY = ["--finger", "10x40", "--palm", "30", "--clearance", "0", "--opening", "0..200"]


def run(args, code=0):
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == code, (res.output, res.stderr)
    return res


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    """The three samples with the paper's jaw and with a gripper with a body (collision
    codes), object_2 once more at another grid step and in aluminium: seven runs."""
    db = str(tmp_path_factory.mktemp("quick") / "q.sqlite")
    run(["-q", "--db", db, "gripper", "add", "bodied", "--rect", "20x30", *BODY])
    samples = [str(SAMPLES / f"object_{k}.stl") for k in (1, 2, 3)]
    run(["-q", "--db", db, "ingest", *samples, "-g", "jaw-20x30", "-j", "1"])
    run(["-q", "--db", db, "ingest", *samples, "-g", "bodied", "-j", "1"])
    run(["-q", "--db", db, "ingest", samples[1], "-g", "jaw-20x30", "--distance", "2",
         "--material", "aluminium"])
    return db


def same(a, b, path="") -> None:
    """Records equal: every value the same, numbers within 1e-12 relative (the two paths
    compute the same sums; a platform's libm may differ in a last bit of cos and sin)."""
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), (path, a, b)
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), (path, a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (path, a, b)
        for k in a:
            same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), (path, len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{path}[{i}]")
    else:
        assert a == b, (path, a, b)


def full(db, **options):
    with open_store(db, readonly=True) as store:
        got = query(store, **options)
        return [g.to_dict() for g in got], [r.to_dict() for r in got.runs]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(part=st.sampled_from([None, "object_1", "object_2", "object_3"]),
       gripper=st.sampled_from([None, "jaw-20x30", "bodied"]),
       order=st.sampled_from(["best", "pair", "width", "security"]),
       limit=st.one_of(st.none(), st.integers(0, 40), st.just(quick.QUICK_MAX)),
       min_overlap=st.sampled_from([50.0, 75.5, 90.0, 100.0]),
       units=st.sampled_from(["mm", "m"]), include_colliding=st.booleans(),
       min_security=st.one_of(st.none(), st.sampled_from([0.0, 0.5, 2.0, 30.0])),
       accel=st.sampled_from([2.0, 0.5, 7.0]),
       grip=st.sampled_from([(None, None), (235.0, None), (None, 0.8)]))
def test_the_quick_records_are_the_full_paths(catalogue, part, gripper, order, limit, min_overlap,
                                              units, include_colliding, min_security, accel, grip):
    options = dict(part=part, gripper=gripper, order=order, limit=limit, min_overlap=min_overlap,
                   units=units, include_colliding=include_colliding, min_security=min_security,
                   accel=accel, grip_force=grip[0], friction=grip[1])
    got = quick.answer(catalogue, **options)
    records, runs = full(catalogue, **options)
    if got is None:  # handed on: only an answer larger than the quick path takes
        assert limit is None and len(records) > quick.QUICK_MAX
        return
    assert [r.to_dict() for r in got.runs] == runs
    same(list(got), records)
    assert len(got) == (len(records) if limit is None else min(limit, len(records)))


def object_2_run(db) -> str:
    """The id of object_2's first run (with the paper's jaw)."""
    runs = json.loads(run(["--db", db, "runs", "--format", "json"]).stdout)["runs"]
    return str(next(r["run"] for r in runs if r["part"] == "object_2"))


@pytest.mark.parametrize("extra", [["--run", None], ["--distance", "2"], ["--rotations", "6", "-g", "bodied"]])
def test_runs_chosen_by_id_or_settings_answer_alike(catalogue, extra):
    extra = [object_2_run(catalogue) if v is None else v for v in extra]
    quick_out = run(["--db", catalogue, "query", "-p", "object_2", "--limit", "9", "--format", "json",
                     "--min-overlap", "60", *extra]).stdout
    doc = json.loads(quick_out)
    select = {"--run": "run", "--distance": "distance", "--rotations": "rotations"}
    opts = {select[k]: (float(v) if k == "--distance" else int(v))
            for k, v in zip(extra[::2], extra[1::2], strict=True) if k in select}
    records, runs = full(catalogue, part="object_2", limit=9, min_overlap=60.0,
                         gripper="bodied" if "bodied" in extra else None, **opts)
    assert doc["runs"] == runs and doc["count"] == len(records)
    same(doc["grasps"], records)


def test_every_format_is_the_full_paths(catalogue):
    args = ["--db", catalogue, "query", "-p", "object_3", "--limit", "25", "--min-overlap", "80"]
    records, _ = full(catalogue, part="object_3", limit=25, min_overlap=80.0)
    lines = run([*args, "--format", "jsonl"]).stdout.splitlines()
    same([json.loads(x) for x in lines], records)
    csv_text = run([*args, "--format", "csv"]).stdout
    from gripdb.records import grasps_csv

    assert csv_text == grasps_csv(records)
    table = run(args).stdout
    assert [int(r.split()[0]) for r in table.splitlines()[2:]] == [r["grasp_id"] for r in records]


@pytest.mark.parametrize("fmt", ["json", "jsonl", "csv", "table"])
@pytest.mark.parametrize("args", [
    ["-p", "object_3", "--limit", "12"],
    ["--limit", "40", "--order", "security", "--units", "m"],
    ["-g", "bodied", "--include-colliding", "--limit", "30", "--order", "width", "--min-overlap", "70"],
    ["-p", "object_2", "--order", "pair", "--min-security", "0.5", "--grip-force", "235"],
    ["-p", "object_3", "--limit", "3", "--min-security", "1e6"],  # no grasp at all
    ["-p", "object_1", "--limit", "1", "--min-overlap", "50"],
])
def test_the_command_lines_bytes_are_the_full_paths(catalogue, monkeypatch, args, fmt):
    """stdout, stderr and the exit code of `gripdb query`, quick and forced onto the full path."""
    cmd = ["--db", catalogue, "query", "--format", fmt, *args]
    fast = CliRunner().invoke(cli, cmd)
    monkeypatch.setattr(quick, "answer", lambda *a, **k: None)
    slow = CliRunner().invoke(cli, cmd)
    assert (fast.exit_code, fast.stdout_bytes, fast.stderr) == (slow.exit_code, slow.stdout_bytes, slow.stderr)
    assert fast.exit_code == 0


def test_a_quick_query_imports_neither_sqlalchemy_nor_numpy(catalogue):
    args = ["--min-overlap", "90", "--limit", "5", "--format", "jsonl", "--order", "security"]
    loaded = modules_of_a_query(catalogue, args, 5, {"numpy", "sqlalchemy", "alembic", "orjson"})
    assert loaded == ["orjson"]


@pytest.mark.parametrize("options", [dict(filters={"spacing": 5.0}), dict(resting_pose=0),
                                     dict(limit=quick.QUICK_MAX + 1), dict(limit=None)])
def test_what_the_quick_path_hands_on(catalogue, options):
    """A filter, a resting pose or a large answer go to gripdb.answers (object_1 has more
    than QUICK_MAX grasps at 50 %)."""
    assert quick.answer(catalogue, part="object_1", min_overlap=50.0, **options) is None
    # and the command line still answers them, through the full path
    args = {"filters": ["--spacing", "5"], "resting_pose": ["--resting-pose", "0"],
            "limit": ["--limit", str(options.get("limit"))] if options.get("limit") else []}
    extra = next(v for k, v in args.items() if k in options)
    doc = json.loads(run(["--db", catalogue, "query", "-p", "object_1", "--min-overlap", "50",
                          "--format", "json", *extra]).stdout)
    assert doc["count"] > 0


def test_other_databases_and_urls_are_handed_on(tmp_path, monkeypatch):
    assert quick.answer("postgresql://nobody@localhost/none") is None
    assert quick.answer(f"sqlite:///{tmp_path / 'x.sqlite'}?mode=ro") is None
    assert quick.answer(str(tmp_path / "missing.sqlite")) is None  # read as empty by the full path


def test_sqlite_paths_are_read_as_sqlalchemy_reads_them(monkeypatch):
    from sqlalchemy.engine import make_url

    for url in ["sqlite:////tmp/x.db", "sqlite:///rel/x.db", "sqlite+pysqlite:///x.db", "sqlite:///a b.db"]:
        assert sqlite_path(url) == make_url(url).database
    # SQLAlchemy 2.0 keeps a %-escape in the file name, 2.1 decodes it: the full path decides
    assert sqlite_path("sqlite:///a%20b.db") is None
    assert sqlite_path("weird?x=1.sqlite") == "weird?x=1.sqlite"  # a plain path, taken literally
    assert sqlite_path("sqlite://") is None and sqlite_path("sqlite:///:memory:") is None
    monkeypatch.setenv("GRIPDB_DATABASE", "/tmp/env.sqlite")
    assert sqlite_path(None) == "/tmp/env.sqlite"


@pytest.mark.parametrize("args, code, text", [
    (["-p", "nothing"], 4, "no part named 'nothing' is stored"),
    (["-p", "object_1", "--min-overlap", "20"], 2, "below the storage floor"),
    (["-p", "object_1", "--run", "99"], 4, "no run 99 is stored"),
    (["-p", "object_1", "--distance", "3"], 4, "with distance 3"),
    (["-p", "object_1", "--min-security", "-1"], 2, "--min-security"),
    (["-p", "object_1", "--accel", "0"], 2, "--accel"),
])
def test_errors_are_the_full_paths(catalogue, args, code, text):
    res = CliRunner().invoke(cli, ["--db", catalogue, "query", "--limit", "3", *args])
    assert res.exit_code == code, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and text in lines[0], res.stderr


def test_a_bad_file_is_named_before_a_bad_option(tmp_path, monkeypatch):
    bad = tmp_path / "notes.sqlite"
    bad.write_bytes(b"not a database at all, just text" * 10)
    cmd = ["--db", str(bad), "query", "--limit", "5", "--min-overlap", "101"]
    fast = CliRunner().invoke(cli, cmd)
    monkeypatch.setattr(quick, "answer", lambda *a, **k: None)
    slow = CliRunner().invoke(cli, cmd)
    assert (fast.exit_code, fast.stderr) == (slow.exit_code, slow.stderr)
    assert fast.exit_code == 5 and "not a SQLite database" in fast.stderr


def test_a_threshold_over_thousands_of_allowances_stays_one_expression():
    """One CASE per finger, not one OR per run: SQLite's expression depth is 1000."""
    import sqlite3

    from gripdb import grasp_sql

    clause = grasp_sql.threshold(90.0, {i: (0.001 * i, 0.002 * i) for i in range(1, 3001)}, 1e-6)
    con = sqlite3.connect(":memory:")
    con.execute("CREATE TABLE grasps (run_id, min_overlap, overlap_a, overlap_b)")
    rows = [(7, 89.99, 89.993, 89.99), (7, 89.99, 89.99, 89.99), (5000, 90.0, 90.0, 90.0),
            (5000, 89.99, 89.99, 95.0)]
    con.executemany("INSERT INTO grasps VALUES (?, ?, ?, ?)", rows)
    got = con.execute(f"SELECT rowid FROM grasps WHERE {clause} ORDER BY rowid").fetchall()
    # run 7 allows 0.007 on finger A and 0.014 on B; run 5000 is not listed (1e-6)
    assert got == [(1,), (3,)]


def test_a_foreign_or_old_database_is_refused_in_one_line(tmp_path):
    import sqlite3

    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE notes (x)")
    res = CliRunner().invoke(cli, ["--db", str(other), "query", "--limit", "3"])
    assert res.exit_code != 0 and "no gripdb schema" in res.stderr
    old = tmp_path / "old.sqlite"
    with sqlite3.connect(old) as con:
        con.execute("CREATE TABLE alembic_version (version_num VARCHAR(32))")
        con.execute("INSERT INTO alembic_version VALUES ('0008')")
    res = CliRunner().invoke(cli, ["--db", str(old), "query", "--limit", "3"])
    assert res.exit_code != 0 and "older than this gripdb" in res.stderr


@pytest.mark.parametrize("min_overlap", [50.0, 90.0, 100.0])
def test_one_runs_security_order_walks_its_index_in_the_products_order(catalogue, min_overlap, tmp_path):
    """By security over one run, SQLite reads (run_id, twist_lever) backwards, no sort of
    the run's rows; the ids come in the order of k·min(2, L), then k·L, then best first,
    computed here in Python from the stored levers (ties of the products aside: the lever
    itself breaks them), rows without a lever (NULL: every tenth here) last."""
    import shutil
    import sqlite3

    from gripdb import grasp_sql

    db = tmp_path / "copy.sqlite"
    shutil.copy(catalogue, db)
    con = sqlite3.connect(db)
    rid, k = 1, 0.37
    con.execute(f"UPDATE grasps SET twist_lever = NULL WHERE run_id = {rid} AND id % 10 = 3")
    con.commit()
    where = grasp_sql.threshold(min_overlap, {}, 1e-6, indexed=False)
    sql = (f"SELECT id FROM grasps WHERE run_id = {rid} AND {where} "
           f"ORDER BY {grasp_sql.order_by('security', {rid: k}, [rid])} LIMIT 5")
    plan = " ".join(row[3] for row in con.execute("EXPLAIN QUERY PLAN " + sql))
    assert grasp_sql.LEVER_INDEX in plan and "RIGHT PART" in plan, plan
    rows = con.execute(f"SELECT id, twist_lever, min_overlap, pair_idx FROM grasps WHERE run_id = {rid} "
                       f"AND min_overlap >= {min_overlap - 1e-6}").fetchall()
    assert rows and any(r[1] is None for r in rows) and any(r[1] is not None for r in rows)
    inf = float("inf")  # (a NULL lever: no security, after every known one)
    want = sorted(rows, key=lambda r: (inf, inf, inf, -r[2], r[3], r[0]) if r[1] is None
                  else (-k * min(2.0, r[1]), -k * r[1], -r[1], -r[2], r[3], r[0]))
    got = [i for (i,) in con.execute(sql.replace(" LIMIT 5", ""))]
    assert got == [r[0] for r in want]
    assert [i for (i,) in con.execute(sql)] == got[:5]
    # a run without a factor (no security): best first
    assert grasp_sql.order_by("security", {}, [rid]) == grasp_sql.BEST
    con.close()


def test_the_lever_index_is_walked_only_for_a_small_limit_of_one_secure_run():
    """Walking reads rows until the limit passes the threshold: not for a whole answer, a
    large limit, several runs or a run without security (the best-first range is)."""
    from gripdb import grasp_sql

    walks = grasp_sql.walks_lever
    assert walks("security", [4], {4: 0.5}, 5) and walks("security", [4], {4: 0.5}, grasp_sql.LEVER_WALK_MAX)
    assert not walks("security", [4], {4: 0.5}, None)
    assert not walks("security", [4], {4: 0.5}, grasp_sql.LEVER_WALK_MAX + 1)
    assert not walks("security", [4, 5], {4: 0.5, 5: 0.5}, 5)
    assert not walks("security", [4], {}, 5) and not walks("best", [4], {4: 0.5}, 5)
    assert "+min_overlap" in grasp_sql.threshold(90.0, {4: (0.1, 0.2)}, 1e-6, indexed=False)
    assert "+min_overlap" not in grasp_sql.threshold(90.0, {4: (0.1, 0.2)}, 1e-6)


def test_the_full_path_walks_the_lever_index_for_its_select_not_its_count(catalogue):
    from gripdb.answers import iter_query

    with open_store(catalogue, readonly=True) as store:
        for limit, walks in ((5, True), (None, False), (5000, False)):
            with iter_query(store, part="object_2", gripper="jaw-20x30", distance=2.0, order="security",
                            min_overlap=90.0, limit=limit) as stream:
                text = [str(c) for c in stream._select_where]
                assert any("+min_overlap" in t for t in text) == walks
                assert not any("+min_overlap" in str(c) for c in stream._where)  # (the COUNT's)
                n = stream.count
                records = [g for block in stream.chunks() for g in block]
            assert len(records) == n
        same([g.to_dict() for g in records][:5], full(catalogue, part="object_2", gripper="jaw-20x30",
                                                      distance=2.0, order="security", min_overlap=90.0,
                                                      limit=5)[0])


def test_a_walk_keeps_the_threshold_the_filter_got_and_a_whole_answer_does_not_walk(catalogue, monkeypatch):
    """A caller's own ``min-overlap`` filter value replaces the threshold: the walked
    select uses that value, as the COUNT does; the quick path walks only for a limit."""
    from gripdb import grasp_sql
    from gripdb.answers import iter_query

    kw = dict(part="object_2", gripper="jaw-20x30", distance=2.0, order="security")
    with open_store(catalogue, readonly=True) as store:
        with iter_query(store, min_overlap=100.0, limit=40, filters={"min-overlap": 60.0}, **kw) as stream:
            n = stream.count
            ids = [g.grasp_id for block in stream.chunks() for g in block]
        with iter_query(store, min_overlap=60.0, limit=40, **kw) as stream:
            assert ids == [g.grasp_id for block in stream.chunks() for g in block]
        assert len(ids) == n == 40
    seen = []
    real = grasp_sql.threshold
    monkeypatch.setattr(grasp_sql, "threshold", lambda *a, **k: seen.append(k.get("indexed", True)) or real(*a, **k))
    for limit in (None, 5):
        seen.clear()
        quick.answer(catalogue, min_overlap=90.0, limit=limit, **kw)
        assert seen == [limit is None]
