"""Validation at the edge and limits before work (issue 19): numbers that come in are
finite and in range, gripper sizes and jaw vertex counts are bounded (and a bad gripper
row already stored does not break the listings), limit variables are parsed strictly
even for an ingest that stores nothing new, and the file size, an STL's triangle count
and a run's placements are refused before the work they would cost."""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from click.testing import CliRunner
from conftest import SAMPLES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb import api, mesh, pipeline
from gripdb.cli import cli
from gripdb.contours import simplify_ring
from gripdb.errors import EXIT_INPUT, EXIT_USAGE, InputError, SettingsError
from gripdb.geometry import signed_area, unique_ids
from gripdb.grippers import MAX_GRIPPER_MM, MAX_JAW_VERTICES, Gripper
from gripdb.limits import Limits
from gripdb.mesh import TrimeshLoader, check_path

GRIP = ["-g", "jaw-20x30"]
OBJECT_1 = str(SAMPLES / "object_1.stl")


def fuzz(n: int) -> settings:
    return settings(derandomize=True, deadline=None, database=None, max_examples=n,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def invoke(args, env=None):
    return CliRunner().invoke(cli, args, env=env)


def one_error(res) -> str:
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.output and "Usage:" not in res.output
    return lines[0]


@pytest.fixture(scope="module")
def _seeded(tmp_path_factory):
    db = tmp_path_factory.mktemp("seed") / "seed.sqlite"
    res = invoke(["--db", str(db), "-q", "ingest", OBJECT_1, *GRIP])
    assert res.exit_code == 0, res.output
    return db


@pytest.fixture
def seeded_db(_seeded, tmp_path) -> Path:
    db = tmp_path / "grasps.sqlite"
    for sfx in ("", "-wal"):
        if Path(f"{_seeded}{sfx}").exists():
            shutil.copyfile(f"{_seeded}{sfx}", f"{db}{sfx}")
    return db


# --- numbers that come in ---------------------------------------------------------------

BAD_NUMBERS = [
    (["ingest", OBJECT_1, *GRIP, "--distance", "-3"], "--distance: the grid step must be > 0"),
    (["ingest", OBJECT_1, *GRIP, "--distance", "nan"], "--distance: the grid step must be > 0, got nan"),
    (["ingest", OBJECT_1, *GRIP, "--distance", "inf"], "--distance: the grid step must be > 0, got inf"),
    (["ingest", OBJECT_1, *GRIP, "--rotations", "0"], "--rotations: the rotations per grid point must be >= 1"),
    (["ingest", OBJECT_1, *GRIP, "--store-min-overlap", "nan"], "--store-min-overlap: the storage floor must be within 0..100 %, got nan"),
    (["ingest", OBJECT_1, *GRIP, "-j", "0"], "--jobs: the number of processes must be >= 1"),
    (["query", *GRIP, "--limit", "-1"], "--limit: must be a whole number >= 1, got -1"),
    (["query", *GRIP, "--limit", "0"], "--limit: must be a whole number >= 1, got 0"),
    (["query", *GRIP, "--spacing", "-3"], "--spacing: must be a finite number > 0, got -3.0"),
    (["query", *GRIP, "--spacing", "nan"], "--spacing: must be a finite number > 0, got nan"),
    (["query", *GRIP, "--spacing", "inf"], "--spacing: must be a finite number > 0, got inf"),
    (["query", *GRIP, "--rotations-per-point", "0"], "--rotations-per-point: must be a whole number >= 1"),
    (["query", *GRIP, "--max-points", "-2"], "--max-points: must be a whole number >= 1"),
    (["query", *GRIP, "--min-overlap", "nan"], "--min-overlap: the overlap threshold must be within 0..100 %, got nan"),
    (["query", *GRIP, "--resting-pose", "0", "--approach-cone", "nan"], "--approach-cone: the approach cone must be within 0..180 degrees, got nan"),
    (["gripper", "add", "huge", "--rect", "1e290x1e290"], "jaw coordinates are at most 10000 mm"),
    (["gripper", "add", "nan", "--rect", "nanx30"], "--rect: 'nan' is not a finite number"),
    (["gripper", "add", "wide", "--rect", "20x30", "--opening", "0..1e12"], "the opening is at most 10000 mm"),
    (["gripper", "add", "far", "--polygon", "0,0 20000,0 0,10"], "jaw coordinates are at most 10000 mm"),
]


@pytest.mark.parametrize(("args", "words"), BAD_NUMBERS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in BAD_NUMBERS])
def test_bad_numbers_are_one_line_and_change_nothing(seeded_db, args, words):
    before = seeded_db.read_bytes()
    res = invoke(["--db", str(seeded_db), *args])
    assert res.exit_code == EXIT_USAGE, res.output
    line = one_error(res)
    assert line.startswith("error: ") and words in line, line
    assert seeded_db.read_bytes() == before


def test_the_library_filters_check_their_values_too(seeded_db):
    from gripdb.store import open_store

    store = open_store(f"sqlite:///{seeded_db}")
    try:
        for name, value in (("spacing", -3.0), ("spacing", float("nan")), ("max-points", 0),
                            ("rotations-per-point", 1.5)):
            with pytest.raises(SettingsError, match="must be"):
                api.query(store, part="object_1", gripper="jaw-20x30", min_overlap=50,
                          filters={name: value})
    finally:
        store.dispose()


def test_a_jaw_past_the_vertex_limit_is_refused_before_any_work(seeded_db):
    t = np.linspace(0, 2 * np.pi, 20_000, endpoint=False)
    ring = " ".join(f"{10 * np.cos(a):.6f},{10 * np.sin(a):.6f}" for a in t)
    res = invoke(["--db", str(seeded_db), "gripper", "add", "round", "--polygon", ring])
    assert res.exit_code == EXIT_USAGE
    assert f"a jaw polygon has at most {MAX_JAW_VERTICES} vertices, got 20,000" in one_error(res)
    fine = np.column_stack([10 * np.cos(t[::20]), 10 * np.sin(t[::20])])  # 1000 vertices
    assert len(Gripper("round", fine).jaw_a) == MAX_JAW_VERTICES


def test_a_bad_gripper_row_already_stored_does_not_break_the_listings(seeded_db):
    """A row written before sizes were checked (here: an infinite jaw, as --rect 1e290x1e290
    stored it) is listed as unusable; the other grippers list and show as before."""
    ok = invoke(["--db", str(seeded_db), "gripper", "add", "small", "--rect", "10x10"])
    assert ok.exit_code == 0, ok.output
    with sqlite3.connect(seeded_db) as con:
        con.execute("update grippers set jaw_a = ? where name = 'small'",
                    (json.dumps([[-5e289, -5e289], [5e289, -5e289], [5e289, 5e289], [-5e289, 5e289]]),))
    for args in (["grippers"], ["gripper", "list"], ["grippers", "--format", "json"]):
        res = invoke(["--db", str(seeded_db), *args])
        assert res.exit_code == 0, res.output
        assert "jaw-20x30" in res.stdout and "unusable" in res.stdout
    res = invoke(["--db", str(seeded_db), "gripper", "show", "jaw-20x30"])
    assert res.exit_code == 0, res.output
    res = invoke(["--db", str(seeded_db), "gripper", "show", "small"])
    assert res.exit_code == EXIT_USAGE
    line = one_error(res)
    assert "stored gripper 'small' is unusable" in line and "gripdb gripper remove small" in line
    assert invoke(["--db", str(seeded_db), "gripper", "remove", "small"]).exit_code == 0


# --- limit variables --------------------------------------------------------------------


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "0", "1e999", "0x10", "many", "2 GB"])
def test_a_bad_limit_is_refused_even_when_the_ingest_is_a_no_op(seeded_db, value):
    """object_1 is stored already: the ingest would store nothing, and still says no."""
    before = seeded_db.read_bytes()
    res = invoke(["--db", str(seeded_db), "ingest", OBJECT_1, *GRIP], env={"GRIPDB_MAX_FILE_MB": value})
    assert res.exit_code == EXIT_USAGE, res.output
    assert one_error(res).startswith("error: GRIPDB_MAX_FILE_MB")
    assert seeded_db.read_bytes() == before


def test_limit_variables_are_parsed_strictly():
    assert Limits.from_env({"GRIPDB_MAX_FILE_MB": "1.5e3", "GRIPDB_MAX_TRIANGLES": "2_000"}) == \
        Limits(max_file_mb=1500.0, max_triangles=2000)
    for var, raw in (("GRIPDB_MAX_TRIANGLES", "1e6"), ("GRIPDB_MAX_TRIANGLES", "1.0"),
                     ("GRIPDB_MAX_PLACEMENTS", "inf"), ("GRIPDB_MAX_FILE_MB", "nan")):
        with pytest.raises(SettingsError, match=var):
            Limits.from_env({var: raw})


# --- limits before work -----------------------------------------------------------------


@pytest.fixture
def no_reading(monkeypatch):
    """Make hashing or parsing a file fail the test: a refusal must come before them."""

    def forbidden(*a, **k):
        raise AssertionError("the file was read")

    for mod in (api, mesh):
        monkeypatch.setattr(mod, "file_hash", forbidden)
    monkeypatch.setattr(mesh, "read_stl", forbidden)


def test_a_3gb_file_is_refused_before_it_is_read(tmp_path, seeded_db, no_reading):
    big = tmp_path / "huge.stl"
    with open(big, "wb") as fh:  # sparse: costs nothing on disk
        fh.truncate(3 * 2**30)
    res = invoke(["--db", str(seeded_db), "ingest", str(big), *GRIP])
    assert res.exit_code == EXIT_INPUT, res.output
    assert one_error(res) == (f"error: {big}: file is 3,072 MB, above the limit of 2,048 MB "
                              "(raise GRIPDB_MAX_FILE_MB if the machine has the memory)")


def test_an_stl_header_past_the_triangle_limit_is_refused_before_parsing(tmp_path, seeded_db, no_reading):
    n = 5000
    path = tmp_path / "many.stl"
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + n.to_bytes(4, "little"))
        fh.truncate(84 + 50 * n)
    res = invoke(["--db", str(seeded_db), "ingest", str(path), *GRIP], env={"GRIPDB_MAX_TRIANGLES": "4999"})
    assert res.exit_code == EXIT_INPUT, res.output
    assert "mesh has 5,000 triangles, above the limit of 4,999" in one_error(res)


def test_placements_are_refused_before_the_contours(tmp_path, monkeypatch):
    def no_contours(*a, **k):
        raise AssertionError("contours were extracted")

    monkeypatch.setattr(pipeline, "regions_for", no_contours)
    res = invoke(["--db", str(tmp_path / "g.sqlite"), "ingest", OBJECT_1, *GRIP],
                 env={"GRIPDB_MAX_PLACEMENTS": "1000"})
    assert res.exit_code == EXIT_INPUT, res.output
    line = one_error(res)
    assert "jaw placements (grid x rotations) exceed the limit of 1,000" in line, line
    assert "estimated from the faces' bounding boxes before the contours" in line, line


@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_the_placement_estimate_bounds_the_exact_count(name, registry):
    from gripdb.placement import count_placements, estimate_placements
    from gripdb.plugins import get_registry
    from gripdb.settings import RunSettings

    grip = get_registry().get("gripper", "jaw-20x30")
    part = mesh.load_part(str(SAMPLES / f"{name}.stl"))
    seen = {}
    geom = pipeline.analyse_part(part, registry, before_contours=lambda p, b, f: seen.update(p=p, b=b, f=f))
    for distance, rotations in ((5.0, 6), (2.0, 1), (11.0, 4)):
        run = RunSettings(distance=distance, rotations=rotations)
        exact = count_placements(geom, grip, run)
        est = estimate_placements(seen["p"], seen["b"], seen["f"], grip, run)
        assert exact <= est <= 3 * exact, (distance, rotations, exact, est)


# --- right reasons, honest formats ------------------------------------------------------


@pytest.mark.skipif(sys.platform != "linux", reason="FIFOs and /dev/zero")
def test_the_reasons_are_the_right_ones(tmp_path):
    fifo = tmp_path / "p.stl"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.stl"
    os.symlink(loop, loop)
    for path, reason in ((fifo, "not a regular file: a FIFO (named pipe)"),
                         ("/dev/zero", "not a regular file: a character device"),
                         (loop, "too many levels of symbolic links (a symlink loop)"),
                         (tmp_path / "none.stl", "no such file"),
                         (tmp_path, "is a folder, not a mesh file")):
        with pytest.raises(InputError) as got:
            check_path(str(path))
        assert got.value.message == reason
        with pytest.raises(InputError, match=reason.split(" (")[0]):
            mesh.load_part(str(path))
    (tmp_path / "empty.stl").touch()
    with pytest.raises(InputError, match="file is empty"):
        check_path(str(tmp_path / "empty.stl"))


def test_3mf_is_not_advertised(tmp_path, registry):
    """trimesh reads 3MF only with networkx and lxml, which gripdb does not depend on."""
    assert ".3mf" not in TrimeshLoader.extensions and "3MF" not in TrimeshLoader.description
    part = tmp_path / "part.3mf"
    part.write_bytes(b"PK\x03\x04")
    with pytest.raises(InputError, match="no loader for .3mf"):
        api._loader_for(registry, str(part))


# --- the large-part helpers against their references ------------------------------------


@fuzz(60)
@given(st.lists(st.integers(0, 50), max_size=200))
def test_unique_ids_is_np_unique(ids):
    a = np.array(ids, dtype=np.int64)
    assert np.array_equal(unique_ids(a), np.unique(a))
    assert np.array_equal(unique_ids(a.reshape(-1, 1)), np.unique(a))


@fuzz(80)
@given(st.integers(3, 12), st.lists(st.integers(0, 12), min_size=12, max_size=12),
       st.floats(0.5, 20.0), st.integers(0, 2**31 - 1))
def test_simplify_ring_keeps_the_polygon_and_drops_every_collinear_vertex(n, splits, radius, seed):
    """A convex polygon with up to 12 extra vertices on each edge: the simplified ring is
    the same polygon (shapely: same area, no difference) with its n corners only."""
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    if np.diff(np.concatenate([angles, angles[:1] + 2 * np.pi])).min() < 0.05:
        angles = 2 * np.pi * np.arange(n) / n
    corners = radius * np.column_stack([np.cos(angles), np.sin(angles)])
    ring = []
    for k in range(n):
        a, b = corners[k], corners[(k + 1) % n]
        ts = np.sort(rng.uniform(0.05, 0.95, splits[k]))
        ring.extend([a, *(a + t * (b - a) for t in ts)])
    ring = np.array(ring)
    out = simplify_ring(ring, 1e-9 * radius)
    assert len(out) == n
    got, want = shapely.Polygon(out), shapely.Polygon(corners)
    assert abs(got.area - want.area) <= 1e-9 * want.area
    assert got.symmetric_difference(want).area <= 1e-9 * want.area
    assert signed_area(out) > 0


def test_gripper_sizes_are_bounded_in_the_model():
    with pytest.raises(SettingsError, match="jaw coordinates"):
        Gripper("g", np.array([[0, 0], [2 * MAX_GRIPPER_MM, 0], [0, 1.0]]))
    with pytest.raises(SettingsError, match="the opening is at most"):
        Gripper("g", np.array([[0, 0], [1.0, 0], [0, 1.0]]), opening_max=2 * MAX_GRIPPER_MM)
