"""``gripdb bench``: Table 2's columns, side by side, in JSON and as a table."""

import json

from click.testing import CliRunner
from conftest import SAMPLES

from gripdb.cli import cli


def test_bench_json_rows(tmp_path):
    res = CliRunner().invoke(
        cli,
        ["--db", str(tmp_path / "b.sqlite"), "bench", str(SAMPLES / "object_2.stl"),
         "--backend", "vatti", "--backend", "manifold", "--backend", "triangles",
         "--repeat", "1", "--subset", "20", "--format", "json"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    rows = doc["rows"]
    assert 0 < doc["peak_rss_mb"] < 24 * 1024
    assert [r["backend"] for r in rows] == ["vatti", "manifold", "triangles"]
    for r in rows:
        assert {"object", "backend", "potential", "suitable", "us_per_position", "stability"} <= set(r)
        assert r["object"] == "object_2" and r["stability"] == 100.0
        assert r["us_per_position"] > 0
    vatti, manifold, tri = rows
    assert vatti["potential"] == manifold["potential"] == tri["potential"] > 0
    assert vatti["suitable"] == manifold["suitable"]
    assert tri["suitable"] is None and tri["measured"] < vatti["measured"]  # a subset
    assert vatti["vatti_ratio"] == 1.0 and manifold["manifold_ratio"] == 1.0
    assert manifold["vatti_ratio"] == round(vatti["us_per_position"] / manifold["us_per_position"], 2)


def test_bench_table_names_the_reference(tmp_path):
    res = CliRunner().invoke(cli, ["bench", str(SAMPLES / "object_1.stl"), "--backend", "vatti",
                                   "--repeat", "1"], catch_exceptions=False)
    assert res.exit_code == 0
    assert res.output.splitlines()[0].split()[:3] == ["object", "backend", "potential"]
    assert "reference for stability: shapely" in res.output
    assert "peak resident memory:" in res.output


def test_bench_unknown_backend():
    res = CliRunner().invoke(cli, ["bench", str(SAMPLES / "object_1.stl"), "--backend", "nope"])
    assert res.exit_code == 4 and "unknown backend 'nope'" in res.output



def test_a_childs_peak_is_its_own_not_the_parents_at_the_fork():
    """The bench process holds 400 MB when it starts a child that peaks near 100 MB: the
    child's peak reads as the child's (wait4's ru_maxrss would have said 400 MB on Linux)."""
    import subprocess
    import sys

    import numpy as np
    import pytest

    from gripdb.bench import _wait_with_peak

    if not sys.platform.startswith("linux"):
        pytest.skip("VmHWM is Linux's")
    held = np.ones(50_000_000)  # 400 MB, every page touched
    code = "import time, numpy; a = numpy.ones(12_500_000); time.sleep(0.3)"  # 100 MB
    proc = subprocess.Popen([sys.executable, "-c", code])
    status, peak = _wait_with_peak(proc.pid)
    proc.returncode = 0  # (reaped above)
    assert status == 0 and 100 < peak < 300, peak
    assert held[-1] == 1.0

def test_bench_ingest_reports_each_whole_ingest_in_its_own_process(tmp_path):
    """``--ingest``: a child process per part × grid step, its own peak memory (VmHWM),
    the same counts as an ingest here."""
    from gripdb import api
    from gripdb.settings import RunSettings
    from gripdb.store import open_store

    part = str(SAMPLES / "object_3.stl")
    res = CliRunner().invoke(cli, ["bench", part, "--backend", "fast", "--repeat", "1",
                                   "--ingest", part, "--ingest-distance", "5",
                                   "--ingest-distance", "10", "--format", "json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    whole = json.loads(res.output)["ingest"]
    assert [(w["part"], w["distance mm"]) for w in whole] == [("object_3", 5.0), ("object_3", 10.0)]
    store = open_store(f"sqlite:///{tmp_path / 'here.sqlite'}")
    for w in whole:
        here = api.ingest(store, part, "jaw-20x30", run=RunSettings(distance=w["distance mm"]))
        assert (w["potential"], w["stored"]) == (here.potential, here.stored)
        assert 20 < w["peak RSS MB"] < 4096 and w["seconds"] > 0
    store.dispose()


def test_the_large_part_bench_against_another_checkout(tmp_path):
    """bench/large_part.py --against: both checkouts' runs, alternated, and the ratio of
    their medians (here this checkout against itself, on a small plate)."""
    import subprocess
    import sys

    from conftest import ROOT

    mesh = tmp_path / "plate.stl"
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "large_part.py"), "--triangles", "3000",
                          "--keep", str(mesh), "--against", str(ROOT), "--rounds", "1"],
                         check=True, capture_output=True, text=True, timeout=600).stdout
    lines = out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == ["other", "this", "median:"], out
    stored = {ln.split("stored ")[1] for ln in lines[:2]}
    assert len(stored) == 1 and stored != {"0"}  # the same ingest, both times
    assert "this/other: wall" in lines[2] and "x, CPU" in lines[2]


def _probes_module():
    import importlib.util
    import sys

    from conftest import ROOT

    spec = importlib.util.spec_from_file_location("gripdb_bench_probes", ROOT / "bench" / "probes.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # (its dataclasses look their module up there)
    spec.loader.exec_module(mod)
    return mod


def test_the_probes_script_runs_a_group_and_reports_it(tmp_path):
    """bench/probes.py re-runs issue 19's probes as processes: one small group here."""
    import subprocess
    import sys

    from conftest import ROOT

    out = subprocess.run([sys.executable, str(ROOT / "bench" / "probes.py"), "--only", "names",
                          "--format", "json"], capture_output=True, text=True, timeout=600)
    doc = json.loads(out.stdout)
    assert out.returncode == 0, out.stdout
    assert doc["groups"] == {"names": [3, 3]} and all(r["ok"] for r in doc["rows"])


def test_the_probes_judge_fails_what_the_issue_calls_unclean(tmp_path):
    """The judge is not a check that cannot fail: a traceback, a second line, the wrong
    exit code, a changed database and a failed own check are each reported."""
    import sqlite3
    import subprocess

    probes = _probes_module()
    db = tmp_path / "x.sqlite"
    with sqlite3.connect(db) as c:
        c.execute("CREATE TABLE t (x)")
    c.close()
    before = probes.snapshot(db)
    case = probes.Case("bad", "x", [], 3, "broken")

    def proc(code, err):
        return subprocess.CompletedProcess([], code, b"", err.encode())

    assert probes.judge(case, proc(3, "error: a.stl: broken file\n"), before, db) == ""
    assert "exit 1" in probes.judge(case, proc(1, "error: a.stl: broken file\n"), before, db)
    assert "traceback" in probes.judge(case, proc(3, "Traceback (most recent call last):\nerror: broken\n"),
                                       before, db)
    assert "2 stderr lines" in probes.judge(case, proc(3, "error: broken\nerror: broken again\n"), before, db)
    assert "no 'broken'" in probes.judge(case, proc(3, "error: something else\n"), before, db)
    with sqlite3.connect(db) as c:
        c.execute("INSERT INTO t VALUES (1)")
    c.close()
    assert "the database changed" in probes.judge(case, proc(3, "error: broken\n"), before, db)
    own = probes.Case("writes", "y", [], 0, check=lambda: "the symlink's target was overwritten")
    assert "overwritten" in probes.judge(own, proc(0, ""), None, db)


def test_bench_ingest_takes_a_path_relative_to_the_working_folder(monkeypatch):
    """The child ingest runs in a temporary folder of its own: a relative part path is
    made absolute for it (the README's example names ``samples/object_1.stl``)."""
    monkeypatch.chdir(SAMPLES.parent)
    res = CliRunner().invoke(cli, ["bench", "samples/object_3.stl", "--backend", "fast", "--repeat", "1",
                                   "--ingest", "samples/object_3.stl", "--ingest-distance", "10",
                                   "--format", "json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert [w["part"] for w in json.loads(res.output)["ingest"]] == ["object_3"]
    res = CliRunner().invoke(cli, ["bench", "samples/object_3.stl", "--backend", "fast", "--repeat", "1",
                                   "--ingest", "samples/no-such.stl"])
    assert res.exit_code == 2 and "does not exist" in res.output, res.output


def test_the_probes_say_which_cases_they_could_not_run(tmp_path):
    """Without mounts the disk-full and read-only cases are said skipped, never counted clean."""
    probes = _probes_module()
    p = probes.Probes(tmp_path, mounts=False)
    assert p.mount_tmpfs("full", "64k") is None
    assert p.skipped == [("full", "needs root and mount on Linux")]
