"""A batch goes on (issue 19): a bad path is one line naming the file and the other parts
are stored, with one process and with ``-j 2``; a worker killed while computing a part has
that part retried once, then reported; the exit code (3) says some parts failed.

Workers are killed by a monkeypatched computation in the forked children this test's
process starts (no hook in gripdb's code)."""

from __future__ import annotations

import os
import signal
import sqlite3
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import box_mesh, write_mesh

from gripdb import api
from gripdb.cli import cli
from gripdb.errors import EXIT_INPUT, GripdbError, WorkerLost
from gripdb.mesh import shown_path
from gripdb.pool import fork_map

GRIP = ["-g", "jaw-20x30"]
pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="FIFOs, fork and undecodable names: Linux")


def _stored_parts(db: Path) -> set[str]:
    with sqlite3.connect(db) as con:
        return {r[0] for r in con.execute("select name from parts")}


@pytest.fixture
def batch(tmp_path):
    """Two good parts and every kind of bad path, in the order given on the command line."""
    good_a = write_mesh(box_mesh((40.0, 60.0, 80.0)), tmp_path / "good_a.stl")
    good_b = write_mesh(box_mesh((30.0, 50.0, 20.0)), tmp_path / "good_b.stl")
    undecodable = os.path.join(os.fsencode(tmp_path), b"bad\xff\xfename.stl")
    with open(undecodable, "wb") as fh:
        fh.write(Path(good_a).read_bytes())
    fifo = tmp_path / "pipe.stl"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.stl"
    folder.mkdir()
    loop_a, loop_b = tmp_path / "loop_a.stl", tmp_path / "loop_b.stl"
    os.symlink(loop_b, loop_a)
    os.symlink(loop_a, loop_b)
    dangling = tmp_path / "dangling.stl"
    os.symlink(tmp_path / "gone.stl", dangling)
    bad = {
        os.fsdecode(undecodable): "the file name is not valid UTF-8",
        str(fifo): "not a regular file: a FIFO (named pipe)",
        str(folder): "no part files in the folder",  # a folder stands for its part files: none here
        str(tmp_path / "missing.stl"): "no such file",
        str(loop_a): "too many levels of symbolic links (a symlink loop)",
        str(dangling): "a dangling symlink",
        "/dev/zero": "not a regular file: a character device",
    }
    paths = [good_a, *list(bad)[:4], good_b, *list(bad)[4:]]
    return paths, bad, {"good_a", "good_b"}


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_bad_paths_are_one_line_each_and_the_batch_goes_on(batch, tmp_path, jobs):
    paths, bad, good = batch
    db = tmp_path / "grasps.sqlite"
    res = CliRunner().invoke(cli, ["--db", str(db), "ingest", *paths, *GRIP, "-j", jobs])
    assert res.exit_code == EXIT_INPUT, res.output
    assert "Traceback" not in res.output and "Usage:" not in res.output
    errors = [x for x in res.stderr.splitlines() if x.startswith("error: ")]
    assert len(errors) == len(bad), res.stderr
    for path, reason in bad.items():
        line = f"error: {shown_path(path)}: {reason}"
        assert any(e.startswith(line) for e in errors), (line, res.stderr)
    # the undecodable name is printed escaped, never raw bytes
    assert "bad\\xff\\xfename.stl" in res.stderr
    assert f"{len(bad)} of {len(paths)} parts failed" in res.stderr
    assert _stored_parts(db) == good
    assert "good_a" in res.stdout and "good_b" in res.stdout


def test_the_json_report_names_the_failed_parts(batch, tmp_path):
    import json

    paths, bad, good = batch
    db = tmp_path / "grasps.sqlite"
    res = CliRunner().invoke(cli, ["--db", str(db), "ingest", *paths, *GRIP, "-j", "2", "--format", "json"])
    assert res.exit_code == EXIT_INPUT, res.output
    doc = json.loads(res.stdout)
    assert {r["part"] for r in doc["parts"]} == good
    assert doc["failed"] == [shown_path(p) for p in paths if p in bad]


def test_an_undecodable_name_from_a_real_command_line(tmp_path):
    """The shell hands over bytes: the CLI, started as a process, names the file escaped."""
    import subprocess

    good = write_mesh(box_mesh(), tmp_path / "good.stl")
    name = os.path.join(os.fsencode(tmp_path), b"caf\xe9.stl")
    with open(name, "wb") as fh:
        fh.write(Path(good).read_bytes())
    db = tmp_path / "g.sqlite"
    res = subprocess.run([sys.executable, "-m", "gripdb", "--db", str(db), "ingest", name,
                          os.fsencode(good), *[a.encode() for a in GRIP]],
                         capture_output=True, env={**os.environ, "GRIPDB_LOAD_PLUGINS": ""})
    assert res.returncode == EXIT_INPUT, res.stderr
    lines = [x for x in res.stderr.decode("utf-8").splitlines() if x.startswith("error: ")]
    assert lines == [f"error: {os.fsdecode(tmp_path)}/caf\\xe9.stl: the file name is not valid UTF-8 "
                     "(rename the file: part names are text)"]
    assert _stored_parts(db) == {"good"}


# --- killed workers ----------------------------------------------------------------------


def _killing_compute(victims: dict[str, int], marks: Path):
    """``api._compute`` that SIGKILLs its own (forked) process while computing a victim,
    for that victim's first ``victims[name]`` attempts (counted in files under ``marks``)."""
    real = api._compute

    def compute(store, prep, path, progress, jobs, t0, *rest):
        name = Path(path).stem
        if name in victims:
            tries = len(list(marks.glob(f"{name}.*")))
            if tries < victims[name]:
                (marks / f"{name}.{tries}").touch()
                os.kill(os.getpid(), signal.SIGKILL)
        return real(store, prep, path, progress, jobs, t0, *rest)

    return compute


@pytest.fixture
def three_parts(tmp_path):
    return [write_mesh(box_mesh((20.0 + 10 * k, 40.0, 60.0)), tmp_path / f"part_{k}.stl") for k in range(3)]


def test_a_worker_killed_once_is_retried_and_its_part_stored(three_parts, tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setattr(api, "_compute", _killing_compute({"part_1": 1}, marks))
    db = tmp_path / "grasps.sqlite"
    res = CliRunner().invoke(cli, ["--db", str(db), "ingest", *three_parts, *GRIP, "-j", "2"])
    assert res.exit_code == 0, res.output
    assert len(list(marks.iterdir())) == 1  # it was killed, then computed by a fresh worker
    assert _stored_parts(db) == {"part_0", "part_1", "part_2"}


def test_a_worker_killed_twice_loses_only_its_part(three_parts, tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setattr(api, "_compute", _killing_compute({"part_0": 5}, marks))
    db = tmp_path / "grasps.sqlite"
    res = CliRunner().invoke(cli, ["--db", str(db), "ingest", *three_parts, *GRIP, "-j", "2"])
    assert res.exit_code == EXIT_INPUT, res.output
    errors = [x for x in res.stderr.splitlines() if x.startswith("error: ")]
    assert errors == [f"error: {three_parts[0]}: the worker computing it was killed by SIGKILL, 2 times "
                      "(out of memory? see the system log)"]
    assert len(list(marks.iterdir())) == 2  # tried, retried once, then given up
    assert "1 of 3 parts failed" in res.stderr
    assert _stored_parts(db) == {"part_1", "part_2"}


def _die_on(state, item):
    if item in state:
        os.kill(os.getpid(), signal.SIGKILL)
    return item * item


def _raise_on(state, item):
    if item == state:
        raise ValueError(f"item {item}")
    return item


def test_fork_map_names_the_item_whose_worker_died():
    got = dict(fork_map(_die_on, range(8), 3, state={2, 5}))
    assert set(got) == set(range(8))
    assert all(got[k] == k * k for k in range(8) if k not in (2, 5))
    for k in (2, 5):
        assert isinstance(got[k], WorkerLost) and isinstance(got[k], GripdbError)
        assert got[k].exit_code == EXIT_INPUT
        assert "killed by SIGKILL, 2 times" in got[k].message
    assert dict(fork_map(_die_on, range(4), 2, state={1}, retries=0))[1].message.endswith("1 times")


def test_fork_map_raises_what_the_function_raises_and_stops():
    with pytest.raises(ValueError, match="item 3"):
        for _ in fork_map(_raise_on, range(6), 2, state=3):
            pass
    assert list(fork_map(_raise_on, [], 2, state=3)) == []
