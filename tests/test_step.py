"""STEP parts with exact B-rep planes (issue 18).

The parts are built here with OpenCascade (the ``step`` extra), written as STEP and as STL
(OpenCascade's own STL writer, from the same triangulation), and the two are analysed side
by side: the same surface pairs, the same overlaps, and the STEP part's planes exact.
Skipped without the extra, but for the one test that the missing extra is one line.
"""

from __future__ import annotations

import json
import math
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from click.testing import CliRunner
from conftest import need_shared
from geometries import shapely_of
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb.cli import cli
from gripdb.errors import InputError
from gripdb.geometry import Region
from gripdb.grippers import Gripper
from gripdb.mesh import load_part
from gripdb.pipeline import analyse_part, compute_grasps
from gripdb.settings import RunSettings
from gripdb.step import StepLoader, _quiet, unavailable_reason

HAS_OCP = unavailable_reason() is None
needs_ocp = pytest.mark.skipif(not HAS_OCP, reason="the step extra (cadquery-ocp) is not installed")

GRIP = ["-g", "jaw-20x30"]
JAW = Gripper(name="step-test", jaw_a=np.array([[-5, -4], [5, -4], [5, 4], [-5, 4]], float),
              opening_min=0.0, opening_max=200.0)


# ------------------------------------------------------------------- parts, built with OCP


def _box(x, y, z, dx, dy, dz):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt

    return BRepPrimAPI_MakeBox(gp_Pnt(x, y, z), dx, dy, dz).Shape()


def _cut_holes(shape, holes, height):
    """Through holes along z: ``holes`` of ``(x, y, r)``."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    for x, y, r in holes:
        cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1.0), gp_Dir(0, 0, 1)), r, height + 2).Shape()
        shape = BRepAlgoAPI_Cut(shape, cyl).Shape()
    return shape


def block_with_holes(size=(60.0, 40.0, 12.0), holes=((15.0, 20.0, 5.0), (42.0, 18.0, 3.0))):
    return _cut_holes(_box(0, 0, 0, *size), holes, size[2])


def l_bracket():
    """Two boxes fused: the fuse leaves the L's bottom as two coplanar B-rep faces."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse

    return BRepAlgoAPI_Fuse(_box(0, 0, 0, 50, 30, 8), _box(0, 0, 8, 8, 30, 40)).Shape()


def tilted(shape, axis=(1.0, 2.0, 3.0), degrees=27.0):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Ax1, gp_Dir, gp_Pnt, gp_Trsf

    t = gp_Trsf()
    t.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(*axis)), math.radians(degrees))
    return BRepBuilderAPI_Transform(shape, t, True).Shape()


def rotation(axis=(1.0, 2.0, 3.0), degrees=27.0) -> np.ndarray:
    """The rotation matrix of :func:`tilted` (Rodrigues)."""
    k = np.asarray(axis) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = math.radians(degrees)
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def compound(*shapes):
    from OCP.BRep import BRep_Builder
    from OCP.TopoDS import TopoDS_Compound

    c = TopoDS_Compound()
    b = BRep_Builder()
    b.MakeCompound(c)
    for s in shapes:
        b.Add(c, s)
    return c


def write_step(shape, path: Path, unit: str = "MM") -> str:
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    Interface_Static.SetCVal_s("write.step.unit", unit)
    try:
        with _quiet():  # the writer's statistics, on the process's stdout
            w = STEPControl_Writer()
            w.Transfer(shape, STEPControl_AsIs)
            assert int(w.Write(str(path))) == 1  # IFSelect_RetDone
    finally:
        Interface_Static.SetCVal_s("write.step.unit", "MM")
    return str(path)


def write_stl(shape, path: Path, chord_tol: float = 0.01) -> str:
    """The STL export of the part: OpenCascade's mesher at the same chord tolerance."""
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.StlAPI import StlAPI_Writer

    from gripdb.step import ANGULAR_DEFLECTION

    BRepMesh_IncrementalMesh(shape, chord_tol, False, ANGULAR_DEFLECTION, True)
    w = StlAPI_Writer()
    w.ASCIIMode = False
    assert w.Write(shape, str(path))
    return str(path)


# ------------------------------------------------------------------------------ helpers


def surface_key(geom, i):
    s = geom.surfaces[i]
    return tuple(np.round(s.normal, 6)) + (round(float(s.offset), 4),)


def pair_keys(geom, among=None):
    """The pairs as sorted (surface key, surface key); with ``among`` (a set of surface
    keys) only the pairs of those surfaces."""
    keys = [tuple(sorted([surface_key(geom, p.a), surface_key(geom, p.b)])) for p in geom.pairs]
    return sorted(k for k in keys if among is None or set(k) <= among)


def surface_keys(geom):
    return {surface_key(geom, s.index) for s in geom.surfaces}


def both(tmp_path, shape, name, registry, chord_tol=0.01, unit="MM"):
    step = write_step(shape, tmp_path / f"{name}.step", unit)
    stl = write_stl(shape, tmp_path / f"{name}.stl", chord_tol)
    p_step = load_part(step, loader=StepLoader(), units=None, chord_tol=chord_tol)
    p_stl = load_part(stl, units="mm")
    return p_step, p_stl


SHAPES = {
    "block": block_with_holes,
    "l-bracket": l_bracket,
    "tilted": lambda: tilted(block_with_holes()),
}


@needs_ocp
@pytest.mark.parametrize("name", list(SHAPES))
def test_step_and_its_stl_give_the_same_pairs_and_overlaps(tmp_path, registry, name):
    shape = SHAPES[name]()
    p_step, p_stl = both(tmp_path, shape, name, registry)
    g_step, g_stl = analyse_part(p_step, registry), analyse_part(p_stl, registry)
    # the STL's clustering also makes surfaces of the holes' facets (and pairs a facet of
    # a hole with an outer face); the B-rep has no planes there: those are left out
    assert surface_keys(g_step) <= surface_keys(g_stl)
    assert g_step.pairs and pair_keys(g_step) == pair_keys(g_stl, surface_keys(g_step))
    # overlaps at the STEP run's placements, on the STEP surface and on the STL's same
    # surface brought into the STEP surface's frame (frames of nearly equal normals differ)
    run = RunSettings(distance=4.0, rotations=4, store_min_overlap=10.0)
    backend = registry.get("backend", "fast")
    res = compute_grasps(g_step, JAW, backend, run)
    assert len(res.candidates["x"]) > 0
    stl_of = {surface_key(g_stl, s.index): s.index for s in g_stl.surfaces}
    # the bound of the chord tolerance: the jaw's outline moved by it, in percent of the jaw
    bound = 100.0 * 36.0 * 0.01 / 80.0
    worst = 0.0
    for p in g_step.pairs:
        rows = np.flatnonzero((res.candidates["pair"] == p.index) & ~res.candidates["reversed"].astype(bool))
        if not len(rows):
            continue
        pl = np.column_stack([res.candidates[k][rows] for k in ("x", "y", "angle")])
        fa, fs = g_step.frames[p.a], g_stl.frames[stl_of[surface_key(g_step, p.a)]]
        moved = [fa.to_2d(fs.to_3d(r)) for r in g_stl.regions[stl_of[surface_key(g_step, p.a)]].rings]
        ours = backend.overlap_areas(g_step.regions[p.a], JAW.jaw_a, pl)
        theirs = backend.overlap_areas(Region(rings=moved, triangles=np.zeros((0, 3, 2))), JAW.jaw_a, pl)
        worst = max(worst, float(np.abs(ours - theirs).max()) / 80.0 * 100.0)
        np.testing.assert_allclose(100.0 * ours / 80.0, res.candidates["overlap_a"][rows], atol=1e-6)
    assert worst <= bound


@needs_ocp
def test_planes_are_exact_and_surfaces_keep_their_brep_faces(tmp_path, registry):
    rot = rotation()
    p_step, p_stl = both(tmp_path, tilted(block_with_holes()), "tilted", registry)
    g = analyse_part(p_step, registry)
    axes = np.vstack([np.eye(3), -np.eye(3)]) @ rot.T
    for s in g.surfaces:
        # each surface's normal is one of the rotated axes to rounding, and its frame too
        assert np.abs(axes - s.normal).max(axis=1).min() < 1e-12
        assert np.abs(g.frames[s.index].normal - s.normal).max() < 1e-15
        assert s.brep_faces and all(isinstance(k, int) and k >= 1 for k in s.brep_faces)
    assert len(g.surfaces) == 6  # the holes' cylinders are not planar: no surface at all
    # the block's top and bottom keep their holes: two inner wires each
    top = max(g.surfaces, key=lambda s: s.area)
    assert len(g.regions[top.index].rings) == 3
    # the clustered STL's planes are close but not exact
    g_stl = analyse_part(p_stl, registry)
    big = sorted(g_stl.surfaces, key=lambda s: -s.area)[:6]
    assert max(np.abs(axes - s.normal).max(axis=1).min() for s in big) < 1e-6


@needs_ocp
def test_coplanar_brep_faces_are_united(tmp_path, registry):
    p_step, _ = both(tmp_path, l_bracket(), "l", registry)
    g = analyse_part(p_step, registry)
    # the L's back (x = 0) is the foot's and the upright's face: one surface of two
    back = [s for s in g.surfaces if np.allclose(s.normal, [-1, 0, 0])]
    assert len(back) == 1 and len(back[0].brep_faces) == 2
    assert back[0].area == pytest.approx(30 * 48, rel=1e-12)
    assert any(p.a == back[0].index or p.b == back[0].index for p in g.pairs)
    assert shapely_of(g.regions[back[0].index]).area == pytest.approx(30 * 48, rel=1e-9)


def _fuzz(n):
    return settings(derandomize=True, deadline=None, database=None, max_examples=n,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@needs_ocp
@_fuzz(12)
@given(w=st.floats(30, 80), h=st.floats(30, 80), t=st.floats(3, 20),
       rx=st.floats(0.2, 0.8), ry=st.floats(0.2, 0.8), r=st.floats(1.0, 6.0),
       chord=st.sampled_from([0.002, 0.01, 0.05, 0.2]))
def test_face_regions_match_the_exact_outline_within_the_chord_tolerance(tmp_path_factory, registry,
                                                                         w, h, t, rx, ry, r, chord):
    """The oracle: shapely's area of the top face's rings against the exact face (the
    rectangle less the circle), within the chord tolerance's bound, and against the
    face's own triangles (the rings are their outline)."""
    # what a STEP file keeps of a float is its decimal text: round the figures
    w, h, t, r = round(w, 3), round(h, 3), round(t, 3), round(r, 3)
    x, y = round(w * rx, 3), round(h * ry, 3)
    r = round(min(r, 0.9 * min(x, w - x, y, h - y)), 3)
    path = write_step(_cut_holes(_box(0, 0, 0, w, h, t), [(x, y, r)], t),
                      tmp_path_factory.mktemp("fz") / "p.step")
    part = load_part(path, loader=StepLoader(), chord_tol=chord)
    g = analyse_part(part, registry)
    top = next(s for s in g.surfaces if np.allclose(s.normal, [0, 0, 1]))
    assert top.offset == pytest.approx(t, abs=1e-12) and np.array_equal(top.normal, [0.0, 0.0, 1.0])
    region = g.regions[top.index]
    poly = shapely_of(region)
    exact = w * h - math.pi * r * r
    # an inscribed polygon of the circle: at most (circumference x chord) less hole
    assert exact - 1e-9 <= poly.area <= exact + 2 * math.pi * r * chord + 1e-9
    tri_area = shapely.area(shapely.polygons(region.triangles)).sum()
    assert poly.area == pytest.approx(tri_area, rel=1e-9)


@needs_ocp
def test_an_inch_part_reads_in_its_units_and_units_override_warns(tmp_path, registry):
    shape = block_with_holes()
    mm = write_step(shape, tmp_path / "mm.step")
    inch = write_step(shape, tmp_path / "inch.step", unit="INCH")
    p_mm = load_part(mm, loader=StepLoader(), units=None)
    p_in = load_part(inch, loader=StepLoader(), units=None)
    assert (p_mm.units, p_in.units) == ("mm", "in")
    np.testing.assert_allclose(p_in.vertices.max(axis=0), [60, 40, 12], atol=1e-9)
    assert pair_keys(analyse_part(p_in, registry)) == pair_keys(analyse_part(p_mm, registry))
    forced = load_part(inch, loader=StepLoader(), units="mm")
    assert forced.units == "mm" and "the file declares in, read as mm (--units)" in forced.warnings
    np.testing.assert_allclose(forced.vertices.max(axis=0), np.array([60, 40, 12]) / 25.4, atol=1e-9)
    assert not load_part(inch, loader=StepLoader(), units="in").warnings


def _ingest(db, *args):
    return CliRunner().invoke(cli, ["--db", db, "--quiet", "ingest", *args, *GRIP, "--format", "json"],
                              catch_exceptions=False)


@needs_ocp
def test_an_assembly_is_one_part_per_solid_or_one_merged(tmp_path):
    path = write_step(compound(block_with_holes(), _box(100, 0, 0, 20, 30, 25)), tmp_path / "asm.step")
    db = str(tmp_path / "db.sqlite")
    res = _ingest(db, path)
    assert res.exit_code == 0, res.output
    parts = json.loads(res.stdout)["parts"]
    assert [p["part"] for p in parts] == ["asm/solid-1", "asm/solid-2"]
    assert all(p["chord_tol"] == 0.01 and p["pairs"] > 0 for p in parts)
    merged = json.loads(_ingest(db, path, "--merge").stdout)["parts"]
    assert [p["part"] for p in merged] == ["asm"]
    # one part: the planar faces of both, the two bodies' coplanar bottoms and fronts united
    assert merged[0]["faces"] == parts[0]["faces"] + parts[1]["faces"]
    assert merged[0]["surfaces"] == parts[0]["surfaces"] + parts[1]["surfaces"] - 2
    again = json.loads(_ingest(db, path).stdout)["parts"]
    assert [p["status"] for p in again] == ["already stored"] * 2
    # query records name the B-rep faces; other run settings reuse the stored analysis
    q = CliRunner().invoke(cli, ["--db", db, "query", "--part", "asm/solid-2", "--min-overlap", "50",
                                 "--limit", "3", "--format", "json"], catch_exceptions=False)
    grasps = json.loads(q.stdout)["grasps"]
    assert grasps and all(g["brep_faces_a"] and g["brep_faces_b"] for g in grasps)
    other = _ingest(db, path, "--distance", "3")
    assert all(p["reused"] != "-" for p in json.loads(other.stdout)["parts"])


def write_named_assembly(path: Path, parts) -> str:
    """An assembly written through XCAF, each part a product with a name: ``parts`` of
    ``(name, shape)``."""
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("test"))
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    top = tool.NewShape()
    TDataStd_Name.Set_s(top, TCollection_ExtendedString("rig"))
    for name, shape in parts:
        label = tool.AddShape(shape, False)
        TDataStd_Name.Set_s(label, TCollection_ExtendedString(name))
        tool.AddComponent(top, label, TopLoc_Location())
    tool.UpdateAssemblies()
    w = STEPCAFControl_Writer()
    w.SetNameMode(True)
    with _quiet():
        assert w.Transfer(doc, STEPControl_AsIs)
        assert int(w.Write(str(path))) == 1
    return str(path)


@needs_ocp
def test_an_assembly_names_its_parts_by_their_products(tmp_path):
    path = write_named_assembly(tmp_path / "rig.step", [("base plate", block_with_holes()),
                                                         ("clamp", _box(100, 0, 0, 20, 30, 25))])
    assert StepLoader().bodies(path) == ["base plate", "clamp"]
    parts = json.loads(_ingest(str(tmp_path / "db.sqlite"), path).stdout)["parts"]
    assert [p["part"] for p in parts] == ["rig/base plate", "rig/clamp"]
    clamp = load_part(path, loader=StepLoader(), body=1)
    np.testing.assert_allclose(clamp.bounds, [[100, 0, 0], [120, 30, 25]], atol=1e-9)  # placed


def test_stl_records_have_null_brep_faces(tmp_path):
    import trimesh

    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(20, 30, 40)).export(path)
    db = str(tmp_path / "db.sqlite")
    assert _ingest(db, str(path)).exit_code == 0
    q = CliRunner().invoke(cli, ["--db", db, "query", "--part", "box", "--limit", "1", "--format", "json"],
                           catch_exceptions=False)
    g = json.loads(q.stdout)["grasps"][0]
    assert g["brep_faces_a"] is None and g["brep_faces_b"] is None


@needs_ocp
def test_the_shared_screw_loads_with_its_units_and_faces(registry):
    path = need_shared("build123d_M6-1x12-countersunk-screw.step")
    part = load_part(path, loader=StepLoader(), units=None)
    assert part.units == "mm" and part.name == "build123d_M6-1x12-countersunk-screw"
    assert len(part.brep) == 8
    for f in part.brep:  # every planar face's triangles lie on its exact plane
        corners = part.vertices[part.faces[f.triangles]].reshape(-1, 3)
        assert np.abs(corners @ f.normal - f.offset).max() < 1e-9
        assert abs(np.linalg.norm(f.normal) - 1) < 1e-12
    g = analyse_part(part, registry)
    assert {k for s in g.surfaces for k in s.brep_faces} == {f.index for f in part.brep}
    # 12 mm long screw, countersunk head of about 12 mm
    np.testing.assert_allclose(np.ptp(part.vertices, axis=0)[2], 12.0, atol=0.05)


def _surface_model(path: Path) -> str:
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    from OCP.gp import gp_Pln

    return write_step(BRepBuilderAPI_MakeFace(gp_Pln(), -10, 10, -10, 10).Face(), path)


@needs_ocp
@pytest.mark.parametrize("kind, words", [
    ("truncated", "cannot read STEP (RetFail): truncated or damaged"),
    ("not-step", "not a STEP file"),
    ("surface", "STEP file holds no solid (a surface or wireframe model?)"),
    ("empty-data", "STEP file holds no shape"),
])
def test_bad_step_files_get_one_line(tmp_path, kind, words):
    good = Path(write_step(block_with_holes(), tmp_path / "good.step"))
    db = str(tmp_path / "db.sqlite")
    assert _ingest(db, str(good)).exit_code == 0
    before = sqlite3.connect(db).execute("select count(*) from grasps").fetchone()
    text = good.read_bytes()
    bad = tmp_path / f"{kind}.step"
    if kind == "truncated":
        bad.write_bytes(text[: len(text) // 2])
    elif kind == "not-step":
        bad.write_bytes(b"solid box\nendsolid box\n")
    elif kind == "surface":
        _surface_model(bad)
    else:
        head = text.split(b"DATA;")[0]
        bad.write_bytes(head + b"DATA;\nENDSEC;\nEND-ISO-10303-21;\n")
    res = CliRunner().invoke(cli, ["--db", db, "ingest", str(bad), *GRIP], catch_exceptions=False)
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert res.exit_code == 3 and len(lines) == 1 and words in lines[0] and str(bad) in lines[0]
    assert "Traceback" not in res.output
    assert sqlite3.connect(db).execute("select count(*) from grasps").fetchone() == before


def test_without_the_extra_a_step_file_is_one_line_naming_it(tmp_path, monkeypatch):
    path = tmp_path / "part.step"
    path.write_bytes(b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n")
    monkeypatch.setitem(sys.modules, "OCP", None)
    monkeypatch.setitem(sys.modules, "OCP.STEPControl", None)
    res = CliRunner().invoke(cli, ["--db", str(tmp_path / "db.sqlite"), "ingest", str(path), *GRIP],
                             catch_exceptions=False)
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert res.exit_code == 3 and len(lines) == 1
    assert "pip install 'gripdb[step]'" in lines[0] and "Traceback" not in res.output
    with pytest.raises(InputError, match="step extra"):
        load_part(str(path), loader=StepLoader())


@needs_ocp
def test_the_api_asks_which_solid_of_an_assembly(tmp_path, store):
    import gripdb
    from gripdb.errors import SettingsError

    path = write_step(compound(block_with_holes(), _box(100, 0, 0, 20, 30, 25)), tmp_path / "asm.step")
    with pytest.raises(SettingsError, match="the file holds 2 solids"):
        gripdb.ingest(store, path, "jaw-20x30")
    rep = gripdb.ingest(store, path, "jaw-20x30", body=1)
    assert rep.name == "asm/solid-2" and rep.chord_tol == 0.01
    assert gripdb.ingest(store, path, "jaw-20x30", merge=True).name == "asm"


@pytest.mark.parametrize("value", ["0", "-1", "nan", "11"])
def test_a_chord_tolerance_out_of_range_is_a_usage_error(tmp_path, value):
    res = CliRunner().invoke(cli, ["--db", str(tmp_path / "db.sqlite"), "ingest", str(tmp_path / "x.step"),
                                   *GRIP, "--chord-tol", value], catch_exceptions=False)
    assert res.exit_code == 2 and res.stderr.strip().startswith("error: --chord-tol: the chord tolerance")
