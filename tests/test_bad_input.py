"""Bad input gets a clear error and loses nothing (issue 7).

Every error is one line on stderr naming the file and the problem, the README's exit code,
no traceback (``--debug`` shows one), and a database whose bytes are what they were.  The
corpus is ``tests/data/bad/``, written by ``tests/data/bad/make_corpus.py``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import sqlite3
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import SHARED_MESHES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb.cli import cli
from gripdb.errors import GripdbError, InputError, SettingsError
from gripdb.limits import Limits
from gripdb.mesh import TrimeshLoader, load_part

BAD = Path(__file__).resolve().parent / "data" / "bad"
GRIP = ["-g", "jaw-20x30"]
def fuzz(n: int) -> settings:
    """Deterministic and bounded: the same examples on every run, no example database."""
    return settings(derandomize=True, deadline=None, database=None, max_examples=n,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.function_scoped_fixture])


def bad(name: str) -> str:
    return str(BAD / name)


def _corpus_module():
    spec = importlib.util.spec_from_file_location("make_corpus", BAD / "make_corpus.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_corpus_is_what_the_script_writes():
    files = _corpus_module().corpus()
    assert len(files) > 20
    for name, data in files.items():
        assert (BAD / name).read_bytes() == data, f"re-run tests/data/bad/make_corpus.py ({name})"
        assert len(data) < 4096


# ---------------------------------------------------------------------------- helpers


def invoke(args, env=None):
    return CliRunner().invoke(cli, args, catch_exceptions=False, env=env)


def stderr_lines(res) -> list[str]:
    return [x for x in res.stderr.splitlines() if x.strip()]


def snapshot(db: Path) -> dict[str, bytes]:
    """The database file's bytes, and its -wal file's if it holds any (a read-only reader
    of a WAL database leaves SQLite's empty -wal beside it: no data)."""
    return {sfx: Path(f"{db}{sfx}").read_bytes() for sfx in ("", "-wal")
            if Path(f"{db}{sfx}").exists() and Path(f"{db}{sfx}").stat().st_size}


@pytest.fixture(scope="module")
def _seeded(tmp_path_factory):
    db = tmp_path_factory.mktemp("seed") / "seed.sqlite"
    res = invoke(["--db", str(db), "ingest", bad("good.stl"), *GRIP])
    assert res.exit_code == 0, res.output
    assert not Path(f"{db}-wal").exists() or Path(f"{db}-wal").stat().st_size == 0
    return db


@pytest.fixture
def seeded_db(_seeded, tmp_path) -> Path:
    """A database that already holds good.stl's grasps (a fresh copy per test)."""
    db = tmp_path / "grasps.sqlite"
    for sfx in ("", "-wal"):
        if Path(f"{_seeded}{sfx}").exists():
            shutil.copyfile(f"{_seeded}{sfx}", f"{db}{sfx}")
    return db


def stored_parts(db: Path) -> list[str]:
    res = invoke(["--db", str(db), "parts", "--format", "json"])
    assert res.exit_code == 0, res.output
    return sorted(p["name"] for p in json.loads(res.stdout)["parts"])


# ------------------------------------------------------------ meshes that cannot be used

BAD_MESHES = [
    ("empty.stl", "file is empty"),
    ("zero_triangles.stl", "mesh has no triangles"),
    ("truncated.stl", "truncated or not an STL: the binary header says 12 triangles"),
    ("count_more.stl", "the binary header says 20 triangles (1,084 bytes) but the file has 684 bytes"),
    ("count_huge.stl", "the binary header says 4,294,967,295 triangles"),
    ("ascii_garbage.stl", "ASCII STL line 23: not an STL keyword: 'this line is not STL at all'"),
    ("nan.stl", "mesh has NaN or infinite coordinates (1 of 12 triangles, the first is triangle 4)"),
    ("inf.stl", "mesh has NaN or infinite coordinates"),
    ("ascii_nan.stl", "mesh has NaN or infinite coordinates"),
    ("random_bytes.stl", "truncated or not an STL"),
    ("png_header.stl", "not a mesh: this is a PNG image"),
    ("text.stl", "not an STL: a text file that does not begin with 'solid'"),
    ("only_degenerate.stl", "mesh has only degenerate triangles"),
    ("single_point.stl", "mesh is a single point"),
    ("not_a_database.db", "no loader for .db"),
]


@pytest.mark.parametrize("name, words", BAD_MESHES)
def test_a_bad_mesh_is_one_line_exit_3_and_the_database_is_unchanged(seeded_db, name, words):
    before = snapshot(seeded_db)
    res = invoke(["--db", str(seeded_db), "ingest", bad(name), *GRIP])
    assert res.exit_code == 3, res.output
    lines = stderr_lines(res)
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"error: {bad(name)}: ") and words in lines[0], lines[0]
    assert "Traceback" not in res.output
    assert snapshot(seeded_db) == before


def test_a_missing_file_and_a_folder(seeded_db, tmp_path):
    before = snapshot(seeded_db)
    for path, words in ((tmp_path / "nope.stl", "no such file"), (tmp_path, "no part files in the folder")):
        res = CliRunner().invoke(cli, ["--db", str(seeded_db), "ingest", str(path), *GRIP])
        # a folder is an input (its mesh files): one with none is refused like a missing file
        assert res.exit_code == 3 and len(res.output.strip().splitlines()) == 1, res.output
        assert words in res.output and str(path) in res.output
    assert snapshot(seeded_db) == before
    with pytest.raises(InputError, match="is a folder"):
        load_part(str(tmp_path))


@pytest.mark.parametrize("name", ["empty.stl", "truncated.stl", "nan.stl", "png_header.stl",
                                  "ascii_garbage.stl"])
def test_as_a_process_stderr_is_exactly_one_line(seeded_db, name):
    before = snapshot(seeded_db)
    proc = subprocess.run([sys.executable, "-m", "gripdb", "--db", str(seeded_db), "ingest",
                           bad(name), *GRIP], capture_output=True, text=True)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(f"error: {bad(name)}: "), proc.stderr
    assert snapshot(seeded_db) == before


def test_debug_shows_the_traceback(seeded_db):
    proc = subprocess.run([sys.executable, "-m", "gripdb", "--debug", "--db", str(seeded_db),
                           "ingest", bad("nan.stl"), *GRIP], capture_output=True, text=True)
    assert proc.returncode != 0
    assert "Traceback" in proc.stderr and "InputError" in proc.stderr


# ------------------------------------------------------------------------------ batches


def test_one_bad_file_does_not_stop_a_batch(seeded_db):
    res = invoke(["--db", str(seeded_db), "ingest", bad("good.stl"), bad("truncated.stl"),
                  bad("good2.stl"), bad("png_header.stl"), *GRIP, "--format", "json"])
    assert res.exit_code == 3, res.output
    doc = json.loads(res.stdout)
    assert [p["part"] for p in doc["parts"]] == ["good", "good2"]
    assert [p["status"] for p in doc["parts"]] == ["already stored", "computed"]
    assert doc["failed"] == [bad("truncated.stl"), bad("png_header.stl")]
    assert stored_parts(seeded_db) == ["good", "good2"]
    lines = sorted(stderr_lines(res), key=lambda x: "PNG" in x)  # printed as each part ends
    assert len(lines) == 2 and "truncated" in lines[0] and "PNG" in lines[1]


def test_a_batch_summary_names_the_failed_files(seeded_db):
    res = invoke(["--db", str(seeded_db), "ingest", bad("good.stl"), bad("nan.stl"),
                  bad("good2.stl"), *GRIP])
    assert res.exit_code == 3
    lines = stderr_lines(res)
    assert lines[-1] == f"1 of 3 parts failed: {bad('nan.stl')}"
    assert len(lines) == 2 and "NaN" in lines[0]
    assert "good2" in res.stdout and stored_parts(seeded_db) == ["good", "good2"]


# ------------------------------------------------------- usable meshes, with a warning

WARNED = [
    ("degenerate_duplicate.stl", "dropped 2 degenerate and 2 duplicate triangles", 3),
    ("open_box.stl", "mesh is not watertight; outward normals are a best guess", 2),
    ("box_metres.stl", "part is only 0.108 mm across: looks like metres; pass --units m", 0),
    ("count_fewer.stl", "binary STL header says 6 triangles but the file holds 12; read all 12", 3),
]


@pytest.mark.parametrize("name, words, pairs", WARNED)
def test_a_repairable_mesh_is_stored_with_a_warning(seeded_db, name, words, pairs):
    res = invoke(["--db", str(seeded_db), "ingest", bad(name), *GRIP, "--format", "json"])
    assert res.exit_code == 0, res.output
    assert f"warning: {bad(name)}: {words}" in stderr_lines(res)
    rep = json.loads(res.stdout)["parts"][0]
    assert rep["pairs"] == pairs
    assert "error" not in res.stderr


def test_a_binary_stl_whose_header_begins_with_solid_loads():
    part = load_part(bad("solid_header.stl"))
    assert len(part.faces) == 12 and part.warnings == []
    assert (BAD / "solid_header.stl").read_bytes()[:5] == b"solid"


def test_a_part_in_metres_loads_right_with_units_m():
    part = load_part(bad("box_metres.stl"), units="m")
    assert part.warnings == []
    assert np.allclose(np.ptp(part.vertices, axis=0), [40, 60, 80], atol=1e-4)


MM_SHARED = ["trimesh_1002_tray_bottom.STL", "trimesh_box.STL", "trimesh_counter.unitsmm.STL",
             "trimesh_featuretype.STL", "trimesh_large_block.STL", "trimesh_teapot.stl",
             "trimesh_unit_sphere.STL", "trimesh_fixed_top.ply", "trimesh_featuretype.ply",
             "trimesh_cycloidal.ply", "assimp_sphereWithHole.stl"]


def test_the_metres_warning_does_not_fire_on_real_parts_in_mm():
    """The shared trimesh_* meshes taken as mm (SOURCES.md; inch files read as mm are the
    smallest, a few mm across) never look like metres; the one in metres does."""
    if not SHARED_MESHES.is_dir():
        pytest.skip("../shared/meshes is not present")
    seen = 0
    for name in MM_SHARED:
        path = SHARED_MESHES / name
        if not path.exists() or path.stat().st_size > 1_500_000:
            continue  # the 4 MB counter plate takes a second: the small ones suffice
        seen += 1
        assert not [w for w in load_part(str(path)).warnings if "metres" in w], name
    assert seen >= 5
    imu = SHARED_MESHES / "trimesh_ADIS16480.STL"
    if imu.exists():
        assert any("looks like metres" in w for w in load_part(str(imu)).warnings)
        assert not any("metres" in w for w in load_part(str(imu), units="m").warnings)


@pytest.mark.parametrize("name", ["tetrahedron.stl", "huge_box.stl"])
def test_no_pair_in_reach_is_an_empty_result_not_an_error(seeded_db, name):
    res = invoke(["--db", str(seeded_db), "ingest", bad(name), *GRIP, "--format", "json"])
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)["parts"][0]
    assert rep["pairs"] == 0 and rep["potential"] == 0 and rep["stored"] == 0


@pytest.mark.parametrize("name, words", [("tetrahedron.stl", "no parallel face pairs"),
                                         ("huge_box.stl", "no face pair within the opening")])
def test_no_pair_in_reach_says_so(seeded_db, name, words):
    res = invoke(["--db", str(seeded_db), "ingest", bad(name), *GRIP])
    assert res.exit_code == 0
    assert any(line.startswith(f"warning: {bad(name)}: ") and words in line
               for line in stderr_lines(res)), res.stderr


# ------------------------------------------------------ settings, names and databases

SETTINGS = [
    (["ingest", "{good}", *GRIP, "--distance", "0"], 2, "--distance: the grid step must be > 0, got 0.0"),
    (["ingest", "{good}", *GRIP, "--distance", "-2"], 2, "--distance: the grid step must be > 0"),
    (["ingest", "{good}", *GRIP, "--distance", "nan"], 2, "--distance: the grid step must be > 0"),
    (["ingest", "{good}", *GRIP, "--rotations", "0"], 2, "--rotations: the rotations per grid point must be >= 1, got 0"),
    (["ingest", "{good}", *GRIP, "--rotations", "-3"], 2, "--rotations: the rotations per grid point must be >= 1"),
    (["ingest", "{good}", *GRIP, "--store-min-overlap", "-1"], 2, "--store-min-overlap: the storage floor must be within 0..100"),
    (["ingest", "{good}", *GRIP, "--store-min-overlap", "100.5"], 2, "--store-min-overlap: the storage floor must be within 0..100"),
    (["query", "--min-overlap", "101"], 2, "--min-overlap: the overlap threshold must be within 0..100"),
    (["query", "--min-overlap", "-5"], 2, "--min-overlap: the overlap threshold must be within 0..100"),
    (["ingest", "{good}", "-g", "no-such-gripper"], 4, "unknown gripper 'no-such-gripper'"),
    (["ingest", "{good}", *GRIP, "--backend", "nope"], 4, "unknown backend 'nope'"),
    (["query", "--part", "nothing"], 4, "no part named 'nothing'"),
]


@pytest.mark.parametrize("args, code, words", SETTINGS)
def test_bad_settings_and_names(seeded_db, args, code, words):
    before = snapshot(seeded_db)
    res = invoke(["--db", str(seeded_db), *[a.format(good=bad("good2.stl")) for a in args]])
    assert res.exit_code == code, res.output
    lines = stderr_lines(res)
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], res.stderr
    assert snapshot(seeded_db) == before


def test_unknown_units_are_a_usage_error():
    with pytest.raises(SettingsError, match="unknown units 'parsec'"):
        load_part(bad("good.stl"), units="parsec")


def test_a_file_that_is_not_a_database(tmp_path):
    db = tmp_path / "not.sqlite"
    shutil.copyfile(bad("not_a_database.db"), db)
    before = snapshot(db)
    for args in (["parts"], ["query"]):
        res = invoke(["--db", str(db), *args])
        assert res.exit_code == 5, res.output
        lines = stderr_lines(res)
        assert len(lines) == 1 and lines[0] == (
            f"error: {db}: not a SQLite database (use another database file, or move this one away)")
    res = invoke(["--db", str(db), "ingest", bad("good.stl"), *GRIP])
    assert res.exit_code == 5 and "not a SQLite database" in res.stderr
    assert snapshot(db) == before


def test_a_database_error_in_ingest_is_one_line(tmp_path):
    db = tmp_path / "not.sqlite"
    shutil.copyfile(bad("not_a_database.db"), db)
    res = invoke(["--db", str(db), "ingest", bad("good.stl"), *GRIP])
    assert len(stderr_lines(res)) == 1, res.stderr


def test_a_database_newer_than_the_code(seeded_db):
    con = sqlite3.connect(seeded_db)
    with con:
        con.execute("UPDATE alembic_version SET version_num = 'ffffffffffff'")
    con.close()
    before = snapshot(seeded_db)
    res = invoke(["--db", str(seeded_db), "parts"])
    assert res.exit_code == 5
    lines = stderr_lines(res)
    assert len(lines) == 1 and "database schema ffffffffffff is newer than this gripdb" in lines[0]
    assert lines[0].endswith("(upgrade gripdb)")
    res = invoke(["--db", str(seeded_db), "ingest", bad("good2.stl"), *GRIP])
    assert res.exit_code == 5 and "is newer than this gripdb" in res.stderr
    assert snapshot(seeded_db) == before


# ------------------------------------------------------------------------------ limits


def test_limits_defaults_and_environment():
    d = Limits()
    assert (d.max_file_mb, d.max_triangles, d.max_placements) == (2048, 20_000_000, 200_000_000)
    env = {"GRIPDB_MAX_FILE_MB": "0.5", "GRIPDB_MAX_TRIANGLES": "1_000", "GRIPDB_MAX_PLACEMENTS": ""}
    lim = Limits.from_env(env)
    assert (lim.max_file_bytes, lim.max_triangles, lim.max_placements) == (2**19, 1000, 200_000_000)
    with pytest.raises(SettingsError, match="GRIPDB_MAX_TRIANGLES='many' is not a whole number"):
        Limits.from_env({"GRIPDB_MAX_TRIANGLES": "many"})
    with pytest.raises(SettingsError, match="GRIPDB_MAX_FILE_MB must be > 0"):
        Limits.from_env({"GRIPDB_MAX_FILE_MB": "-1"})
    with pytest.raises(Exception, match="frozen|assign"):
        d.max_triangles = 5


def test_the_triangle_limit_is_checked_before_reading(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("the triangles were read")

    monkeypatch.setattr(np, "fromfile", boom)
    with pytest.raises(InputError, match="mesh has 12 triangles, above the limit of 10$"):
        load_part(bad("good.stl"), limits=Limits(max_triangles=10))
    with pytest.raises(InputError, match="mesh has 12 triangles, above the limit of 11"):
        load_part(bad("ascii_garbage.stl"), limits=Limits(max_triangles=11))
    with pytest.raises(InputError, match=r"file is 0.0006523 MB, above the limit of 0.0001 MB"):
        load_part(bad("good.stl"), limits=Limits(max_file_mb=0.0001))


def test_limits_from_the_environment_through_the_cli(seeded_db):
    before = snapshot(seeded_db)
    res = invoke(["--db", str(seeded_db), "ingest", bad("good2.stl"), *GRIP],
                 env={"GRIPDB_MAX_TRIANGLES": "10"})
    assert res.exit_code == 3
    assert stderr_lines(res) == [f"error: {bad('good2.stl')}: mesh has 12 triangles, above the "
                                 "limit of 10 (simplify the mesh, or raise GRIPDB_MAX_TRIANGLES)"]
    res = invoke(["--db", str(seeded_db), "ingest", bad("good2.stl"), *GRIP],
                 env={"GRIPDB_MAX_FILE_MB": "0.0001"})
    assert res.exit_code == 3 and "above the limit of 0.0001 MB" in res.stderr
    assert snapshot(seeded_db) == before


def test_the_placements_limit_stops_a_run_and_keeps_the_batch_going(seeded_db):
    before = snapshot(seeded_db)
    res = invoke(["--db", str(seeded_db), "ingest", bad("good2.stl"), *GRIP],
                 env={"GRIPDB_MAX_PLACEMENTS": "1000"})
    assert res.exit_code == 3, res.output
    lines = stderr_lines(res)
    assert len(lines) == 1 and lines[0].startswith(f"error: {bad('good2.stl')}: "), res.stderr
    assert "jaw placements (grid x rotations) exceed the limit of 1,000" in lines[0]
    assert snapshot(seeded_db) == before
    res = invoke(["--db", str(seeded_db), "ingest", bad("good2.stl"), *GRIP],
                 env={"GRIPDB_MAX_PLACEMENTS": "100000"})
    assert res.exit_code == 0


# ----------------------------------------------------------------------------- fuzzing


def _load_bytes(data: bytes, ext: str):
    fd, path = tempfile.mkstemp(suffix=ext)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        return load_part(path)
    finally:
        os.unlink(path)


@fuzz(60)
@given(data=st.binary(max_size=600), ext=st.sampled_from([".stl", ".obj", ".ply", ".off"]))
def test_fuzz_random_bytes_as_a_mesh_file(data, ext):
    try:
        _load_bytes(data, ext)
    except GripdbError:
        pass


_COORD = st.one_of(
    st.sampled_from([0.0, 1.0, -1.0, 10.0, 40.0, 1e-9, -0.0, 1e30, 3.4e38]),
    st.floats(min_value=-100, max_value=100, allow_nan=False, width=32),
    st.floats(width=32),  # NaN, infinities, huge
)


@fuzz(40)
@given(tris=st.lists(st.tuples(*[st.tuples(_COORD, _COORD, _COORD)] * 3), min_size=0, max_size=12),
       count_delta=st.sampled_from([0, 0, 0, -1, 1, 2**31]))
def test_fuzz_binary_stl_triangle_soups(tris, count_delta):
    stl = _corpus_module().binary_stl(tris)
    n = max(0, len(tris) + count_delta) % 2**32
    stl = stl[:80] + struct.pack("<I", n) + stl[84:]
    try:
        _load_bytes(stl, ".stl")
    except GripdbError:
        pass


class _ArrayLoader(TrimeshLoader):
    def __init__(self, vertices, faces):
        super().__init__()
        self.v, self.f = vertices, faces

    def load(self, path, limits=None):
        return self.v, self.f


_POOL = [(0, 0, 0), (10, 0, 0), (0, 10, 0), (0, 0, 10), (10, 10, 0), (10, 0, 10), (0, 10, 10),
         (10, 10, 10), (5, 5, 0), (5, 5, 10), (20, 0, 0), (1e-9, 0, 0)]


@fuzz(40)
@given(
    idx=st.lists(st.tuples(*[st.integers(0, len(_POOL) - 1)] * 3), min_size=1, max_size=16),
    extra=st.lists(st.tuples(_COORD, _COORD, _COORD), max_size=3),
    box=st.booleans(),
)
def test_fuzz_triangle_soups_through_load_and_analyse(registry, idx, extra, box):
    from gripdb.pipeline import analyse_part

    verts = [tuple(map(float, p)) for p in _POOL] + [tuple(p) for p in extra]
    faces = list(idx)
    if box:  # a closed cube among the soup, so some soups have real pairs
        from conftest import box_mesh

        b = box_mesh((10.0, 10.0, 10.0))
        off = len(verts)
        verts += [tuple(p) for p in b.vertices + 30.0]
        faces += [tuple(int(i) + off for i in f) for f in b.faces]
    if extra:
        faces.append((len(_POOL), len(_POOL) + len(extra) - 1, 0))
    good = str(BAD / "good.stl")  # any existing file: the loader ignores it
    try:
        part = load_part(good, loader=_ArrayLoader(np.array(verts), np.array(faces)))
    except GripdbError:
        return
    assert np.isfinite(part.vertices).all() and len(part.faces) > 0
    try:
        analyse_part(part, registry)
    except GripdbError:
        pass


@fuzz(60)
@given(
    edges=st.lists(st.tuples(st.integers(0, 7), st.integers(0, 7)), max_size=14),
    pts=st.lists(st.tuples(st.floats(-10, 10, allow_nan=False), st.floats(-10, 10, allow_nan=False)),
                 min_size=8, max_size=8),
)
def test_fuzz_string_rings(edges, pts):
    from gripdb.contours import string_rings

    try:
        rings = string_rings(np.array(edges, dtype=np.int64).reshape(-1, 2), np.array(pts))
    except GripdbError:
        return
    for r in rings:
        assert len(r) >= 3


@fuzz(60)
@given(
    faces=st.lists(st.tuples(*[st.integers(0, 8)] * 3), min_size=1, max_size=12),
    pts=st.lists(st.tuples(st.floats(-10, 10, allow_nan=False), st.floats(-10, 10, allow_nan=False)),
                 min_size=9, max_size=9),
)
def test_fuzz_contour_extractor_on_random_polygons(faces, pts):
    from gripdb.contours import BoundaryContours, Frame

    verts = np.column_stack([np.array(pts), np.zeros(len(pts))])
    fr = Frame.from_plane(np.array([0.0, 0.0, 1.0]), 0.0)
    try:
        rings = BoundaryContours().rings(verts, np.array(faces, dtype=np.int64), fr, 1e-9)
    except GripdbError:
        return
    for r in rings:
        assert r.shape[1] == 2 and len(r) >= 3
