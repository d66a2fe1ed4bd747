"""The read path (gripdb.answers): what a query imports, the stream against the list, the
database's order and limit against numpy's, the streamed formats, bounded memory."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import sqlalchemy as sa
from click.testing import CliRunner
from conftest import SAMPLES, modules_of_a_query
from hypothesis import given, settings
from hypothesis import strategies as st

from gripdb import answers, api, pool
from gripdb.answers import ORDERS, iter_query, query
from gripdb.cli import cli
from gripdb.frames import quaternions
from gripdb.records import grasps_csv
from gripdb.store import open_store

HEAVY = ("trimesh", "scipy", "matplotlib", "alembic", "manifold3d", "shapely")


@pytest.fixture(scope="module")
def two_parts(tmp_path_factory):
    """object_2 and object_3 with the paper's jaw: two runs, a few thousand grasps."""
    url = f"sqlite:///{tmp_path_factory.mktemp('answers') / 'two.sqlite'}"
    with open_store(url) as store:
        for _ in api.ingest_many(store, [str(SAMPLES / "object_2.stl"), str(SAMPLES / "object_3.stl")],
                                 "jaw-20x30", jobs=1):
            pass
    return url


def _ids(grasps) -> list[int]:
    return [g.grasp_id for g in grasps]


def test_a_query_imports_no_mesh_clipping_or_migration_code(two_parts):
    # the quick path, and the full one (a limit past the quick path's: object_2 has 30)
    for limit in ("5", "600"):
        args = ["--part", "object_2", "--limit", limit, "--format", "jsonl", "--min-overlap", "100"]
        assert modules_of_a_query(two_parts, args, 30 if limit == "600" else 5, HEAVY) == []


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4), min_size=1, max_size=30),
       st.sampled_from([0.0, 90.0, 180.0]))
def test_quaternions_are_scipys(qs, turn):
    from scipy.spatial.transform import Rotation

    q = np.array(qs)
    q = q[np.linalg.norm(q, axis=1) > 1e-3]
    if not len(q):
        return
    # rotations from random quaternions, and the axis-aligned ones grasp frames often are
    mats = np.concatenate([Rotation.from_quat(q).as_matrix(),
                           Rotation.from_euler("xyz", [[turn, 0, 0], [0, turn, 90], [turn, 90, turn]],
                                               degrees=True).as_matrix()])
    ref = Rotation.from_matrix(mats).as_quat()
    ref[ref[:, 3] < 0] *= -1
    np.testing.assert_allclose(quaternions(mats), ref, atol=1e-15)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("part", ["object_3", None])
def test_sql_order_and_limit_are_numpys(two_parts, order, part):
    """The database's ORDER BY ... LIMIT (no filter needs every row) gives exactly the
    records of numpy's order over all rows (a filter that keeps all forces that path)."""
    with open_store(two_parts) as store:
        everything = query(store, part=part, min_overlap=60, order=order,
                           filters={"max-points": 10 ** 9})
        assert len(everything) > 1000
        for limit in (None, 0, 1, 7, 1000):
            got = query(store, part=part, min_overlap=60, order=order, limit=limit)
            want = everything if limit is None else everything[:limit]
            assert [g.to_dict() for g in got] == [g.to_dict() for g in want]
            assert got.runs == everything.runs


@pytest.mark.parametrize("chunk", [1, 7, 10_000])
def test_the_stream_is_the_list_in_chunks(two_parts, chunk):
    with open_store(two_parts) as store:
        for kw in ({}, {"filters": {"spacing": 3.0}}, {"resting_pose": 0, "limit": 50},
                   {"order": "width", "limit": 30, "units": "m"}):
            whole = query(store, part="object_2", min_overlap=70, **kw)
            with iter_query(store, part="object_2", min_overlap=70, chunk=chunk, **kw) as stream:
                assert stream.runs == whole.runs and stream.count == len(whole)
                blocks = list(stream.chunks())
            assert all(0 < len(b) <= chunk for b in blocks)
            assert [g for b in blocks for g in b] == list(whole)
            with iter_query(store, part="object_2", min_overlap=70, chunk=chunk, **kw) as stream:
                dicts = [d for b in stream.dict_chunks() for d in b]
            assert dicts == [g.to_dict() for g in whole]


def test_a_stream_is_read_once_and_closes(two_parts):
    with open_store(two_parts) as store:
        stream = iter_query(store, part="object_3", limit=3)
        assert len(list(stream)) == 3
        with pytest.raises(RuntimeError):
            list(stream)


def test_streamed_formats_are_the_documents(two_parts):
    with open_store(two_parts) as store:
        want = query(store, min_overlap=80)
        want_pose = query(store, part="object_3", min_overlap=80, resting_pose=0)
    r = CliRunner()

    def out(*args):
        res = r.invoke(cli, ["--db", two_parts, "-q", "query", "--min-overlap", "80", *args],
                       catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return res.stdout

    assert json.loads(out("--format", "json")) == json.loads(json.dumps(want.to_dict()))
    lines = out("--format", "jsonl").splitlines()
    assert [json.loads(x) for x in lines] == json.loads(json.dumps([g.to_dict() for g in want]))
    assert out("--format", "csv") == grasps_csv(want)
    doc = json.loads(out("--part", "object_3", "--resting-pose", "0", "--format", "json"))
    assert doc == json.loads(json.dumps(want_pose.to_dict()))
    assert all("pose_table" in g for g in doc["grasps"])
    # an empty answer (the CLI's --limit is >= 1; the library's may be 0): the same writers
    from gripdb.answers import iter_query
    from gripdb.cli.output import write_grasps

    def written(fmt: str, **options) -> str:
        parts: list[str] = []
        with open_store(two_parts) as store, iter_query(store, min_overlap=80, limit=0, **options) as stream:
            write_grasps(fmt, stream, parts.append)
        return "".join(parts)

    empty = json.loads(written("json", part="object_3"))
    assert empty["count"] == 0 and empty["grasps"] == [] and empty["runs"]
    assert written("jsonl", part="object_3") == ""
    assert list(csv.reader(io.StringIO(written("csv")))) == [next(csv.reader(io.StringIO(grasps_csv([]))))]


def test_jsonl_of_a_large_answer_runs_in_bounded_memory(two_parts, tmp_path):
    """60k synthetic grasps (object_3's rows copied) as JSONL: the child's peak memory
    stays near that of a one-grasp answer (the list and one JSON document took ~1 GB)."""
    url = f"sqlite:///{tmp_path / 'big.sqlite'}"
    src = two_parts.removeprefix("sqlite:///")
    dst = str(tmp_path / "big.sqlite")
    with open(src, "rb") as a, open(dst, "wb") as b:
        b.write(a.read())
    engine = sa.create_engine(url)
    cols = "run_id, pair_idx, reversed, x, y, angle_deg, overlap_a, overlap_b, min_overlap, width, collision"
    with engine.begin() as conn:
        run = conn.exec_driver_sql("SELECT run_id FROM grasps GROUP BY run_id ORDER BY count(*) DESC").first()[0]
        while conn.exec_driver_sql(f"SELECT count(*) FROM grasps WHERE run_id = {run}").scalar() < 60_000:
            conn.exec_driver_sql(f"INSERT INTO grasps ({cols}) SELECT {cols} FROM grasps WHERE run_id = {run}")
    engine.dispose()
    with open_store(url) as store:
        part = query(store, limit=1, run=run, min_overlap=50)[0].part

    def peak_kb(limit: str) -> tuple[int, int]:
        code = (
            "import resource, subprocess, sys\n"
            f"p = subprocess.run([sys.executable, '-m', 'gripdb', '--db', {url!r}, '-q', 'query',"
            f" '--part', {part!r}, '--min-overlap', '50', '--format', 'jsonl', *{limit!r}.split()],"
            " stdout=subprocess.PIPE, check=True)\n"
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, p.stdout.count(b'\\n'))\n"
        )
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        kb, n = res.stdout.split()
        return int(kb), int(n)

    small, n1 = peak_kb("--limit 1")
    big, n = peak_kb("")
    assert n1 == 1 and n >= 60_000
    assert big < small + 150_000, (small, big)  # kB: the chunks, not the answer

    # one process and two (with more than one CPU, the 12 blocks from the third on are
    # shared with a helper process): the same bytes, as JSONL and as the JSON document
    def written(fmt: str, jobs: str) -> bytes:
        return subprocess.run([sys.executable, "-m", "gripdb", "--db", url, "-q", "query", "--part", part,
                               "--min-overlap", "50", "--format", fmt, "-j", jobs],
                              capture_output=True, check=True).stdout

    lines = written("jsonl", "1")
    assert written("jsonl", "2") == lines and lines.count(b"\n") == n
    doc = written("json", "1")
    assert written("json", "2") == doc
    got = json.loads(doc)
    assert got["count"] == n == len(got["grasps"]) and got["grasps"][-1] == json.loads(lines.splitlines()[-1])


@pytest.fixture(scope="module")
def odd_rows(two_parts, tmp_path_factory):
    """two_parts copied, with a name holding JSON's and the line template's specials
    (``%``, a quote, a backslash, non-ASCII) and a third of the rows' patches not stored
    (NULL, as for grasps stored before gripdb kept them)."""
    dst = tmp_path_factory.mktemp("odd") / "odd.sqlite"
    shutil.copyfile(two_parts.removeprefix("sqlite:///"), dst)
    url = f"sqlite:///{dst}"
    engine = sa.create_engine(url)
    with engine.begin() as conn:
        conn.exec_driver_sql("UPDATE part_names SET name = '50%s \"plate\" \\ é' WHERE name = 'object_3'")
        conn.exec_driver_sql("UPDATE grasps SET patch_j_a = NULL, patch_cu_b = NULL WHERE id % 3 = 0")
        conn.exec_driver_sql("UPDATE grasps SET patch_j_b = NULL WHERE id % 5 = 0")
    engine.dispose()
    return url


@settings(max_examples=25, deadline=None)
@given(order=st.sampled_from(ORDERS), units=st.sampled_from(["mm", "m"]),
       limit=st.sampled_from([None, 1, 40]), pose=st.sampled_from([None, 0]),
       part=st.sampled_from([None, '50%s "plate" \\ é', "object_2"]), chunk=st.sampled_from([7, 10_000]),
       threshold=st.sampled_from([60.0, 95.0]))
def test_json_lines_are_orjsons_of_the_records(odd_rows, order, units, limit, pose, part, chunk, threshold):
    """The JSON writers' lines (made from whole arrays, no dicts) are byte for byte what
    orjson makes of the records' dicts, whatever the order, units, limit, resting pose,
    unstored patches and the characters of a name."""
    import orjson

    if pose is not None and part is None:
        part = "object_2"  # a resting pose is a part's
    kw = dict(part=part, min_overlap=threshold, order=order, units=units, limit=limit,
              resting_pose=pose, chunk=chunk)
    with open_store(odd_rows) as store:
        with iter_query(store, **kw) as stream:
            dicts = [d for b in stream.dict_chunks() for d in b]
        with iter_query(store, **kw) as stream:
            blocks = list(stream.json_chunks())
        with pytest.MonkeyPatch.context() as mp, iter_query(store, **kw) as stream:
            # (a helper on a runner of one CPU too, and beside the idle thread a Dask test
            # leaves in this process)
            mp.setattr(pool, "_may_fork", lambda: True)
            joined = list(stream.json_blocks(beside=True))
    assert all(0 < len(b) <= chunk for b in blocks)
    lines = [line for b in blocks for line in b]
    assert lines == [orjson.dumps(d, option=orjson.OPT_APPEND_NEWLINE) for d in dicts]
    # the blocks laid out partly by the helper process: the same lines, in the same order
    assert [k for _, k in joined] == [len(b) for b in blocks]
    assert [b for b, _ in joined] == [b"".join(b) for b in blocks]
    assert dicts or limit is not None or threshold > 90 or pose is not None


def test_a_large_answer_is_made_partly_beside(odd_rows, tmp_path, monkeypatch):
    """json_blocks(beside=True) gives blocks to a helper process: two processes made the
    blocks of a many-block answer, and they are the blocks made here alone."""
    made, log = answers._made, tmp_path / "pids"

    def logged(state, cols):
        got = made(state, cols)
        with open(log, "a") as fh:  # (the helper's own memory is not seen here)
            fh.write(f"{os.getpid()}\n")
        return got

    monkeypatch.setattr(answers, "_made", logged)
    monkeypatch.setattr(pool, "_may_fork", lambda: True)  # (see above)
    with open_store(odd_rows) as store:
        with iter_query(store, min_overlap=50, chunk=5) as stream:
            alone = [(b"".join(b), len(b)) for b in stream.json_chunks()]
        with iter_query(store, min_overlap=50, chunk=5) as stream:
            beside = list(stream.json_blocks(beside=True))
    pids = log.read_text().split()
    assert beside == alone and len(alone) > 10
    assert len(pids) == len(alone) and len(set(pids)) == 2 and str(os.getpid()) in pids
    # (the answer's runs all read before the fork: the helper makes a real share, no block
    # is sent back to be made here)
    assert sum(p != str(os.getpid()) for p in pids) >= len(alone) // 4


def test_a_helper_of_many_runs_makes_only_the_blocks_of_those_it_read(odd_rows, monkeypatch):
    """Past HELPER_RUNS answering runs, the helper reads only its first block's runs: the
    blocks of others are made here, and the answer is the same."""
    monkeypatch.setattr(pool, "_may_fork", lambda: True)  # (see above)
    monkeypatch.setattr(answers.GraspStream, "HELPER_RUNS", 1)
    with open_store(odd_rows) as store:
        with iter_query(store, min_overlap=50, chunk=5, order="pair") as stream:
            alone = [(b"".join(b), len(b)) for b in stream.json_chunks()]
        with iter_query(store, min_overlap=50, chunk=5, order="pair") as stream:
            assert len(stream.runs) > 1
            beside = list(stream.json_blocks(beside=True))
            assert len(stream._helper_runs) == 1
    assert beside == alone


def test_the_query_command_writes_the_same_bytes_to_a_pipe(odd_rows):
    """``gripdb query`` in a process (bytes straight to its stdout): the JSONL is the
    records' JSON, and the JSON document reads as the library's answer."""
    import orjson

    with open_store(odd_rows) as store:
        want = query(store, min_overlap=80, units="m")
    base = [sys.executable, "-m", "gripdb", "-q", "--db", odd_rows, "query", "--min-overlap", "80",
            "--units", "m", "--format"]
    got = subprocess.run([*base, "jsonl"], capture_output=True, check=True).stdout
    assert got == b"".join(orjson.dumps(g.to_dict(), option=orjson.OPT_APPEND_NEWLINE) for g in want)
    doc = json.loads(subprocess.run([*base, "json"], capture_output=True, check=True).stdout)
    assert doc == json.loads(json.dumps(want.to_dict())) and doc["count"] == len(want) > 100
