"""The command line, through click's CliRunner (catch_exceptions=False) and as a process."""

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, write_mesh

from gripdb.cli import cli


def run(args, code=0):
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == code, res.output
    return res


def test_ingest_then_query_json(tmp_path, db_url):
    part = str(SAMPLES / "object_1.stl")
    out = run(["--db", db_url, "ingest", part, "--gripper", "jaw-20x30", "--format", "json"]).output
    rep = json.loads(out)["parts"][0]
    assert rep["part"] == "object_1" and rep["status"] == "computed"
    assert rep["suitable"] > 0 and rep["potential"] >= rep["suitable"]
    doc = json.loads(run(["--db", db_url, "query", "--part", "object_1", "--gripper", "jaw-20x30",
                          "--min-overlap", "90", "--format", "json"]).output)
    assert doc["count"] == len(doc["grasps"]) > 0
    keys = {"part", "gripper", "pair", "face_a", "face_b", "brep_faces_a", "brep_faces_b", "x", "y", "angle_deg", "overlap_a",
            "overlap_b", "width", "pose", "position", "orientation", "contact_a", "contact_b",
            "collision_free", "grasp_id", "run_id", "part_hash", "units", "security", "security_slip",
            "security_twist", "com_distance", "patch_a", "patch_b"}
    assert set(doc) == {"count", "units", "runs", "grasps"} and doc["units"] == "mm"
    (answered,) = doc["runs"]
    assert answered["part"] == "object_1" and answered["gripper"] == "jaw-20x30"
    for g in doc["grasps"]:
        assert set(g) == keys
        assert (g["run_id"], g["part_hash"], g["units"]) == (answered["run_id"], answered["part_hash"], "mm")
        assert min(g["overlap_a"], g["overlap_b"]) >= 90
        assert len(g["pose"]) == 4 and set(g["orientation"]) == {"x", "y", "z", "w"}
    # best first
    mins = [min(g["overlap_a"], g["overlap_b"]) for g in doc["grasps"]]
    assert mins == sorted(mins, reverse=True)
    # at 100 % the count equals ingest's "suitable"
    full = json.loads(run(["--db", db_url, "query", "--part", "object_1", "--format", "json"]).output)
    assert full["count"] == rep["suitable"]


def test_reingest_is_a_noop_and_force_replaces(tmp_path, db_url):
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    first = json.loads(run(["--db", db_url, "ingest", part, "-g", "jaw-20x30", "--format", "json"]).output)
    again = json.loads(run(["--db", db_url, "ingest", part, "-g", "jaw-20x30", "--format", "json"]).output)
    assert again["parts"][0]["status"] == "already stored"
    assert again["parts"][0]["stored"] == first["parts"][0]["stored"]
    forced = json.loads(run(["--db", db_url, "ingest", part, "-g", "jaw-20x30", "--force", "--format", "json"]).output)
    assert forced["parts"][0]["status"] == "replaced"
    n = json.loads(run(["--db", db_url, "query", "--part", "box", "--min-overlap", "50", "--format", "json"]).output)["count"]
    assert n == first["parts"][0]["stored"]


def test_query_csv_and_filters(tmp_path, db_url):
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", part, "-g", "jaw-20x30"])
    csv_out = run(["--db", db_url, "query", "--format", "csv", "--limit", "5"]).stdout.splitlines()
    assert csv_out[0].split(",")[-14:] == ["qx", "qy", "qz", "qw", "collision_free", "security", "security_slip",
                                           "security_twist", "com_distance", "patch_area_a",
                                           "patch_mean_radius_a", "patch_area_b", "patch_mean_radius_b", "units"]
    assert csv_out[0].split(",")[:4] == ["grasp_id", "run_id", "part", "part_hash"]
    assert len(csv_out) == 6
    allg = json.loads(run(["--db", db_url, "query", "--format", "json"]).output)["grasps"]
    one = json.loads(run(["--db", db_url, "query", "--rotations-per-point", "1", "--format", "json"]).output)["grasps"]
    centres = {(g["pair"], g["x"], g["y"]) for g in allg}
    assert len(one) == len(centres)
    capped = json.loads(run(["--db", db_url, "query", "--max-points", "4", "--format", "json"]).output)["grasps"]
    assert len(capped) == 4 * len({g["pair"] for g in allg})
    spaced = json.loads(run(["--db", db_url, "query", "--spacing", "12", "--rotations-per-point", "1", "--format", "json"]).output)["grasps"]
    import itertools
    import math

    for g, h in itertools.combinations(spaced, 2):
        if g["pair"] == h["pair"]:
            assert math.dist((g["x"], g["y"]), (h["x"], h["y"])) >= 12 - 1e-9


def test_listings(tmp_path, db_url):
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", part, "-g", "jaw-20x30"])
    parts = json.loads(run(["--db", db_url, "parts", "--format", "json"]).output)["parts"]
    assert [p["name"] for p in parts] == ["box"] and len(parts[0]["content_hash"]) == 64
    assert parts[0]["triangles"] == 12
    grippers = json.loads(run(["grippers", "--format", "json"]).output)["grippers"]
    g = {x["name"]: x for x in grippers}["jaw-20x30"]
    assert g["jaw_a_area"] == 600 and g["opening_max"] == 200
    stages = json.loads(run(["plugins", "--format", "json"]).output)["stages"]
    kinds = {s["kind"] for s in stages}
    assert {"loader", "clusterer", "contours", "backend", "filter", "gripper"} <= kinds
    assert "vatti" in {s["name"] for s in stages if s["kind"] == "backend"}
    table = run(["--db", db_url, "parts"]).output.splitlines()
    assert table[0].split()[:4] == ["name", "version", "content_hash", "units"]
    assert table[2].split()[:2] == ["box", "current"]


@pytest.mark.parametrize(
    "args, code, words",
    [
        (["ingest", "{box}", "-g", "no-such-gripper"], 4, "unknown gripper 'no-such-gripper'"),
        (["ingest", "{box}", "-g", "jaw-20x30", "--backend", "nope"], 4, "unknown backend 'nope'"),
        (["ingest", "{box}", "-g", "jaw-20x30", "--distance", "0"], 2, "--distance: the grid step must be > 0"),
        (["ingest", "{box}", "-g", "jaw-20x30", "--rotations", "0"], 2, "--rotations: the rotations per grid point must be >= 1"),
        (["ingest", "{missing}", "-g", "jaw-20x30"], 3, "no such file"),
        (["ingest", "{empty}", "-g", "jaw-20x30"], 3, "file is empty"),
        (["query", "--part", "nothing"], 4, "no part named 'nothing'"),
    ],
)
def test_errors_are_one_line_with_an_exit_code(tmp_path, args, code, words):
    box = write_mesh(box_mesh(), tmp_path / "box.stl")
    (tmp_path / "empty.stl").write_bytes(b"")
    subs = {"box": box, "missing": str(tmp_path / "missing.stl"), "empty": str(tmp_path / "empty.stl")}
    args = [a.format(**subs) for a in args]
    proc = subprocess.run([sys.executable, "-m", "gripdb", "--db", str(tmp_path / "e.sqlite"), *args],
                          capture_output=True, text=True)
    assert proc.returncode == code, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and words in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_query_below_the_storage_floor_is_refused(tmp_path, db_url):
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", part, "-g", "jaw-20x30"])
    res = CliRunner().invoke(cli, ["--db", db_url, "query", "--min-overlap", "20"])
    assert res.exit_code == 2 and "below the storage floor 50" in res.output


def test_progress_goes_to_a_terminal_stderr_only(tmp_path, monkeypatch, capsys):
    """The bar is drawn on stderr when it is a terminal, cleared after each part, and
    never written to stdout; with a pipe (CliRunner) there is none at all."""
    from gripdb.cli import Progress

    bar = Progress(enabled=True)
    show = bar.for_part("/x/object_1.stl", 0, 2)
    show(1, 3)
    show(3, 3)
    bar.done()
    out, err = capsys.readouterr()
    assert out == ""
    assert "[1/2] object_1.stl" in err and "3/3 pairs" in err and err.endswith("\r\033[K")
    assert Progress(enabled=False).for_part("a", 0, 1) is None

    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    res = CliRunner().invoke(cli, ["--db", str(tmp_path / "p.sqlite"), "ingest", part, "-g", "jaw-20x30"],
                             catch_exceptions=False)
    assert "\r" not in res.output and "pairs]" not in res.output


def test_query_order(tmp_path, db_url):
    part = write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl")
    run(["--db", db_url, "ingest", part, "-g", "jaw-20x30"])
    by_width = json.loads(run(["--db", db_url, "query", "--order", "width", "--format", "json"]).output)["grasps"]
    widths = [g["width"] for g in by_width]
    assert widths == sorted(widths) and widths[0] == 40 and widths[-1] == 80
    by_pair = json.loads(run(["--db", db_url, "query", "--order", "pair", "--format", "json"]).output)["grasps"]
    keys = [(g["pair"], g["x"], g["y"], g["angle_deg"]) for g in by_pair]
    assert keys == sorted(keys)
    assert sorted(map(json.dumps, by_pair)) == sorted(map(json.dumps, by_width))


def test_an_unavailable_backend_fails_clearly(tmp_path, monkeypatch):
    from gripdb.clipping.obbtree import ObbTreeBackend

    monkeypatch.setattr(ObbTreeBackend, "unavailable_reason", lambda self: "needs VTK: pip install -e '.[reference]'")
    part = write_mesh(box_mesh(), tmp_path / "box.stl")
    res = CliRunner().invoke(cli, ["--db", str(tmp_path / "u.sqlite"), "ingest", part, "-g", "jaw-20x30",
                                   "--backend", "obbtree"])
    assert res.exit_code == 2
    assert "backend 'obbtree' is unavailable: needs VTK" in res.output
    stages = json.loads(run(["plugins", "--format", "json"]).output)["stages"]
    obb = [s for s in stages if s["name"] == "obbtree"][0]
    assert obb["available"] is False and "VTK" in obb["reason"]


def _grasp_rows(url):
    import sqlalchemy as sa

    e = sa.create_engine(url)
    with e.connect() as c:
        rows = c.exec_driver_sql(
            "SELECT p.name, g.pair_idx, g.reversed, g.x, g.y, g.angle_deg, g.overlap_a, g.overlap_b,"
            " g.width FROM grasps g JOIN runs r ON g.run_id = r.id JOIN analyses a ON r.analysis_id = a.id"
            " JOIN parts p ON a.part_id = p.id").all()
    e.dispose()
    return sorted(tuple(r) for r in rows)


def test_parts_side_by_side_store_what_one_by_one_does(tmp_path):
    """``ingest -j 2`` with several parts computes them in two processes and writes them
    here: the same grasps as ``-j 1``, the table in the order given, and a bad file among
    them is reported on one line while the others are stored (exit 3)."""
    parts = [str(SAMPLES / f"object_{k}.stl") for k in (3, 1, 2)]
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    urls = {j: f"sqlite:///{tmp_path / f'j{j}.sqlite'}" for j in (1, 2)}
    docs = {}
    for j, url in urls.items():
        res = CliRunner().invoke(cli, ["--db", url, "ingest", *parts[:2], str(empty), parts[2],
                                       "-g", "jaw-20x30", "-j", str(j), "--format", "json"],
                                 catch_exceptions=False)
        assert res.exit_code == 3, res.output
        errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
        assert errors == [f"error: {empty}: file is empty"]
        docs[j] = json.loads(res.stdout)
    for j in (1, 2):
        assert [p["part"] for p in docs[j]["parts"]] == ["object_3", "object_1", "object_2"]
        assert docs[j]["failed"] == [str(empty)]
    # run ids follow the order the parts ended in: not a result
    strip = [{k: v for k, v in p.items() if k not in ("seconds", "run")} for p in docs[1]["parts"]]
    assert strip == [{k: v for k, v in p.items() if k not in ("seconds", "run")} for p in docs[2]["parts"]]
    one, two = _grasp_rows(urls[1]), _grasp_rows(urls[2])
    assert len(one) == sum(p["stored"] for p in docs[1]["parts"]) > 0
    assert one == two
    # again side by side: every part is already stored, nothing is recomputed
    again = json.loads(run(["--db", urls[2], "ingest", *parts, "-g", "jaw-20x30", "-j", "2",
                            "--format", "json"]).output)
    assert {p["status"] for p in again["parts"]} == {"already stored"}


def test_a_database_error_stops_a_side_by_side_batch(tmp_path, monkeypatch):
    """A write that fails for the database (not for the part) ends the batch with its
    one-line error and exit 5, as it does one by one; the workers are stopped."""
    from gripdb import api
    from gripdb.errors import StoreError

    def fail(store, c, force):
        raise StoreError("database is locked")

    monkeypatch.setattr(api, "_write", fail)
    parts = [str(SAMPLES / f"object_{k}.stl") for k in (1, 2, 3)]
    res = CliRunner().invoke(cli, ["--db", f"sqlite:///{tmp_path / 'x.sqlite'}", "ingest", *parts,
                                   "-g", "jaw-20x30", "-j", "2"])
    assert res.exit_code == 5, res.output
    assert res.stderr.strip().splitlines()[-1].endswith("database is locked")
    assert res.exception is None or isinstance(res.exception, SystemExit)
    import multiprocessing

    assert not multiprocessing.active_children()
