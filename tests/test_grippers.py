"""Grippers (issue 5): user grippers in the database (rect, polygon, TOML, jaw mesh),
resolution after the registry, show/list/remove, the catalogue plugin, and asymmetric
jaws: every contact polygon is its own finger's polygon placed by the pose (DESIGN.md,
"Grasp frame"), and overlap_b is finger B's, checked on the raw mesh with shapely."""

import importlib.metadata
import json

import numpy as np
import pytest
import shapely
import sqlalchemy as sa
import trimesh
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, write_mesh
from test_pipeline import independent_overlap

from gripdb import api
from gripdb.cli import cli
from gripdb.errors import InputError, NotFoundError, SettingsError
from gripdb.grippers import Gripper, jaw_from_mesh, rectangle, user_gripper
from gripdb.settings import RunSettings
from gripdb.store.models import GraspRow, GripperRow, RunRow

#: an L-shaped pad: a bar u in [-10, -2] the whole length, a foot v in [-15, -7] the whole
#: width; its notch (u in [-2, 10], v in [-7, 15]) is empty.  Area 8·30 + 12·8 = 336.
L_JAW = np.array([[-10, -15], [10, -15], [10, -7], [-2, -7], [-2, 15], [-10, 15]], dtype=float)
L_TEXT = " ".join(f"{u:g},{v:g}" for u, v in L_JAW)
PLUGIN = "gripdb-grippers-catalog"


def run(args, code=0):
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == code, res.output
    return res


def same_polygon(a, b) -> bool:
    pa, pb = shapely.Polygon(a), shapely.Polygon(b)
    return pa.symmetric_difference(pb).area < 1e-6 and pa.area == pytest.approx(pb.area)


# --- the model ---------------------------------------------------------------------------


def test_non_convex_jaws_are_allowed_and_crossing_ones_refused():
    g = Gripper(name="l", jaw_a=L_JAW)
    assert g.jaw_a.tolist() == L_JAW.tolist()  # counter-clockwise already: kept as given
    with pytest.raises(SettingsError, match="crosses itself"):
        Gripper(name="bow", jaw_a=[[0, 0], [10, 10], [10, 0], [0, 5]])
    closed = np.vstack([L_JAW, L_JAW[:1]])  # first vertex repeated at the end
    assert Gripper(name="l", jaw_a=closed).jaw_a.tolist() == L_JAW.tolist()


def test_finger_mesh_is_in_the_hash_only_when_given():
    from gripdb.grippers import builtin_grippers

    plain = Gripper(name="a", jaw_a=rectangle(20, 30))
    builtin_hash = builtin_grippers()[0].definition_hash
    assert plain.definition_hash == builtin_hash  # no finger mesh: the old hash
    with_mesh = Gripper(name="a", jaw_a=rectangle(20, 30), finger_mesh="finger.stl")
    assert with_mesh.definition_hash != builtin_hash
    assert "finger_mesh" not in plain.definition()


# --- jaws from meshes ----------------------------------------------------------------------


def test_jaw_from_the_sample_pad_is_the_20x30_rectangle():
    jm = jaw_from_mesh(str(SAMPLES / "jaw_20x30.stl"), normal=(0, 0, -1))
    assert jm.normal == pytest.approx([0, 0, -1])
    assert jm.area == pytest.approx(600)
    assert same_polygon(jm.polygon, rectangle(20, 30))  # u = x, v = y (samples/README.md)
    assert len(jm.polygon) == 4


def test_gripper_add_from_mesh_cli(db_url):
    out = run(["--db", db_url, "gripper", "add", "pad", "--from-mesh", str(SAMPLES / "jaw_20x30.stl"),
               "--normal", "0,0,-1", "--opening", "0..150", "--format", "json"]).stdout
    d = json.loads(out)
    assert d["status"] == "added" and d["source"] == "user" and d["jaw_a_area"] == pytest.approx(600)
    assert same_polygon(d["jaw_a"], rectangle(20, 30))
    # 0..200 would be the built-in jaw-20x30 itself: refused, the name to use is given
    res = run(["--db", db_url, "gripper", "add", "pad2", "--from-mesh", str(SAMPLES / "jaw_20x30.stl"),
               "--normal", "0,0,-1"], code=2)
    assert "same definition as 'jaw-20x30'" in res.stderr


def l_prism(tmp_path, height=8.0) -> str:
    """The L pad as a prism: contact face z = 0 (outward normal -z), mesh x, y = u, v,
    shifted so the face's area centroid is not at the origin."""
    poly = shapely.Polygon(L_JAW + [100, 50])
    mesh = trimesh.creation.extrude_polygon(poly, height)
    return write_mesh(mesh, tmp_path / "l_pad.stl")


def test_jaw_from_an_l_shaped_pad_keeps_its_handedness(tmp_path):
    path = l_prism(tmp_path)
    jm = jaw_from_mesh(path, normal=(0, 0, -1))
    centroid = np.array(shapely.Polygon(L_JAW).centroid.coords[0])
    # contact face normal -z: u = x, v = y, centred on the face's area centroid
    assert same_polygon(jm.polygon, L_JAW - centroid)
    assert jm.centroid[:2] == pytest.approx(centroid + [100, 50])
    # the back face (+z) seen the same way (looking along its own outward normal) is the
    # mirror image: u = x, v = -y
    back = jaw_from_mesh(path, normal=(0, 0, 1))
    assert same_polygon(back.polygon, (L_JAW - centroid) * [1, -1])
    # no --normal: the largest planar face (the L faces, 336 mm², beat the 8 mm walls)
    assert abs(jaw_from_mesh(path).area - 336) < 1e-9


def test_jaw_mesh_without_a_planar_face(tmp_path, db_url):
    path = write_mesh(trimesh.creation.icosphere(subdivisions=3, radius=10), tmp_path / "ball.stl")
    with pytest.raises(InputError, match="no planar face on the jaw mesh"):
        jaw_from_mesh(path)
    res = run(["--db", db_url, "gripper", "add", "ball", "--from-mesh", path], code=3)
    assert "no planar face on the jaw mesh" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_normal_far_from_every_face(tmp_path):
    path = l_prism(tmp_path)
    with pytest.raises(InputError, match="within 10 degrees"):
        jaw_from_mesh(path, normal=(1, 1, 1))


# --- adding, resolving, showing, removing --------------------------------------------------


def test_add_rules(db_url):
    base = ["--db", db_url, "gripper", "add"]
    res = run(base + ["jaw-20x30", "--rect", "10x10"], code=2)
    assert "already defined by gripdb.builtin" in res.stderr
    assert "added" in run(base + ["L", "--polygon", L_TEXT, "--opening", "5..100"]).stdout
    # the same definition again (written from another vertex): a no-op
    rolled = " ".join(L_TEXT.split()[2:] + L_TEXT.split()[:2])
    assert "unchanged" in run(base + ["L", "--polygon", rolled, "--opening", "5..100"]).stdout
    res = run(base + ["L", "--polygon", L_TEXT, "--opening", "5..90"], code=2)
    assert "--replace" in res.stderr
    assert "replaced" in run(base + ["L", "--polygon", L_TEXT, "--opening", "5..90", "--replace"]).stdout
    d = json.loads(run(["--db", db_url, "gripper", "show", "L", "--format", "json"]).stdout)
    assert d["opening_max"] == 90 and d["source"] == "user" and d["plugin"] == "database"
    assert same_polygon(d["jaw_a"], L_JAW) and d["jaw_b"] is None and len(d["definition_hash"]) == 64
    for bad, code in ((["x", "--rect", "20"], 2), (["x", "--polygon", "0,0 1,1"], 2),
                      (["x", "--rect", "2x3", "--opening", "9..1"], 2),
                      (["x", "--rect", "2x3", "--polygon", "0,0 1,0 0,1"], 2),
                      (["x", "--from", "/no/such.toml"], 3)):
        res = run(base + bad, code=code)
        assert res.stderr.startswith("error: ") and len(res.stderr.strip().splitlines()) == 1
    names = [g["name"] for g in json.loads(run(["--db", db_url, "gripper", "list", "--format", "json"]).stdout)["grippers"]]
    assert names == ["L", "jaw-20x30"]


def test_add_from_toml(tmp_path, db_url):
    f = tmp_path / "jaws.toml"
    f.write_text(
        'description = "L finger against a flat one"\n'
        "opening = [8, 12]\n"
        "jaw_a = {rect = [20, 30]}\n"
        f"jaw_b = {json.dumps(L_JAW.tolist())}\n"
        'finger_mesh = "finger.stl"\n'
    )
    d = json.loads(run(["--db", db_url, "gripper", "add", "lf", "--from", str(f), "--format", "json"]).stdout)
    assert d["opening_min"] == 8 and d["opening_max"] == 12 and not d["symmetric"]
    assert same_polygon(d["jaw_a"], rectangle(20, 30)) and same_polygon(d["jaw_b"], L_JAW)
    assert d["finger_mesh"] == str(tmp_path / "finger.stl")
    shown = json.loads(run(["--db", db_url, "gripper", "show", "lf", "--format", "json"]).stdout)
    assert shown["definition_hash"] == d["definition_hash"]
    assert shown["description"] == "L finger against a flat one"
    assert shown["finger_mesh"] == d["finger_mesh"]
    bad = tmp_path / "bad.toml"
    bad.write_text("jaw_a = [[0, 0], [1, 0]\n")
    assert "not a valid TOML file" in run(["--db", db_url, "gripper", "add", "b", "--from", str(bad)], code=3).stderr
    bad.write_text("jaw_a = {rect = [1, 2]}\nstroke = 5\n")
    assert "unknown key stroke" in run(["--db", db_url, "gripper", "add", "b", "--from", str(bad)], code=3).stderr


def test_user_gripper_resolves_after_the_registry(tmp_path, store, registry):
    from gripdb.store.grippers import add_user_gripper

    with pytest.raises(NotFoundError, match="unknown gripper 'L'"):
        api.resolve_gripper(store, "L", registry)
    add_user_gripper(store, user_gripper("L", L_JAW, opening_max=100), registry=registry)
    g = api.resolve_gripper(store, "L", registry)
    assert g.source == "user" and same_polygon(g.jaw_a, L_JAW)
    assert api.resolve_gripper(store, "jaw-20x30", registry) is registry.get("gripper", "jaw-20x30")
    path = write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl")
    rep = api.ingest(store, path, "L", registry=registry)
    assert rep.suitable > 0
    assert api.ingest(store, path, "L", registry=registry).status == "already stored"
    with store.read() as s:  # the run uses the user's row, not a second one
        assert s.scalar(sa.select(sa.func.count()).select_from(GripperRow).where(GripperRow.name == "L")) == 1


def test_remove_refuses_while_runs_use_it_unless_cascade(tmp_path, db_url, store, registry):
    from gripdb.store.grippers import add_user_gripper

    add_user_gripper(store, user_gripper("L", L_JAW, opening_max=100), registry=registry)
    path = write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl")
    api.ingest(store, path, "L", registry=registry)
    api.ingest(store, path, "jaw-20x30", registry=registry)
    res = run(["--db", db_url, "gripper", "remove", "L"], code=2)
    assert "used by 1 stored run" in res.stderr and "--cascade" in res.stderr
    assert "comes from gripdb.builtin" in run(["--db", db_url, "gripper", "remove", "jaw-20x30"], code=2).stderr
    assert run(["--db", db_url, "gripper", "remove", "nope"], code=4).stderr.startswith("error: no user gripper")
    with store.read() as s:
        before = s.scalar(sa.select(sa.func.count()).select_from(GraspRow))
        l_grasps = s.scalar(sa.select(sa.func.count()).select_from(GraspRow).join(RunRow).join(GripperRow)
                            .where(GripperRow.name == "L"))
    assert l_grasps > 0
    run(["--db", db_url, "gripper", "remove", "L", "--cascade"])
    with store.read() as s:
        assert s.scalar(sa.select(sa.func.count()).select_from(GraspRow)) == before - l_grasps
        assert s.scalar(sa.select(sa.func.count()).select_from(RunRow)) == 1  # jaw-20x30's stays
        assert not s.scalars(sa.select(GripperRow).where(GripperRow.name == "L")).all()
    assert api.query(store, gripper="jaw-20x30")
    with pytest.raises(NotFoundError):
        api.query(store, gripper="L")


# --- asymmetric jaws: contact polygons and overlaps ---------------------------------------

#: the pocket on the top face sits in the L's notch at the grasp (0, 0, 0°) of face A = the
#: bottom: (u, v) in [3, 9] x [8, 14]; either mirror image of the L covers it there
POCKET_UV = ((3.0, 8.0), (9.0, 14.0))


def pocket_plate(tmp_path) -> tuple[str, trimesh.Trimesh]:
    """A 100 x 60 x 10 plate (z from 0 to 10) with a 6 x 6 x 5 blind pocket in its top
    face, placed (through the bottom face's frame, which the grid starts from) where the
    L's notch is at the bottom grasp (0, 0, 0°)."""
    import manifold3d as m3d

    from gripdb.contours import Frame

    fa = Frame.from_plane(np.array([0.0, 0, -1]), 0.0)  # the bottom face's frame
    corners = fa.to_3d(np.array(POCKET_UV))
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    plate = m3d.Manifold.cube([100, 60, 10]).translate([-50, -30, 0])
    pocket = m3d.Manifold.cube([hi[0] - lo[0], hi[1] - lo[1], 6]).translate([lo[0], lo[1], 5])
    m = (plate - pocket).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts))
    return write_mesh(mesh, tmp_path / "pocket.stl"), mesh


def placed(g, jaw, side):
    pose = np.array(g["pose"])
    x, y, z, t = pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3]
    jaw = np.asarray(jaw, dtype=float)
    return t + side * g["width"] / 2 * y + jaw[:, :1] * x + jaw[:, 1:] * z


def check_grasps(grasps, mesh, jaw_a, jaw_b):
    """Each contact is its finger's polygon placed by the pose, lies in its face's plane,
    and the stored overlaps are the raw mesh's (shapely)."""
    assert grasps
    for g in grasps:
        y = np.array(g["pose"])[:3, 1]
        ca, cb = np.array(g["contact_a"]), np.array(g["contact_b"])
        assert ca == pytest.approx(placed(g, jaw_a, -1), abs=1e-7)
        assert cb == pytest.approx(placed(g, jaw_b, +1), abs=1e-7)
        for c, n in ((ca, -y), (cb, y)):  # in one plane, normal ±y, which the mesh has
            d = c @ n
            assert np.ptp(d) < 1e-7
            assert np.any(np.abs(mesh.triangles.reshape(-1, 3) @ n - d[0]) < 1e-6)
        assert g["overlap_a"] == pytest.approx(independent_overlap(mesh, ca, -y), abs=1e-4), g
        assert g["overlap_b"] == pytest.approx(independent_overlap(mesh, cb, y), abs=1e-4), g


def test_l_shaped_jaw_alike_fingers(tmp_path, store, registry):
    path, mesh = pocket_plate(tmp_path)
    from gripdb.store.grippers import add_user_gripper

    add_user_gripper(store, user_gripper("L", L_JAW, opening_min=8, opening_max=12), registry=registry)
    api.ingest(store, path, "L", run=RunSettings(store_min_overlap=0), registry=registry)
    grasps = api.query(store, part="pocket", min_overlap=0)
    assert {g["width"] for g in grasps} == {10.0}
    assert any(g["overlap_b"] < 100 for g in grasps) and any(g["overlap_b"] == 100 for g in grasps)
    jaw = api.resolve_gripper(store, "L", registry).jaw_a
    check_grasps(grasps[:: max(1, len(grasps) // 300)], mesh, jaw, jaw)


def test_different_fingers_use_finger_b_where_the_mirror_image_would_differ(tmp_path, store, registry):
    """Finger A flat 20 x 30, finger B the L.  At the grasp (0, 0, 0°) with finger A on the
    bottom, the top face's pocket lies in the L's notch: overlap_b is 100 %.  Either mirror
    image of the L (u -> -u, or v -> -v: B's pad seen from its own side) would cover the
    pocket, 300 of 336 mm², 89.3 %."""
    path, mesh = pocket_plate(tmp_path)
    g = Gripper(name="flat-and-l", jaw_a=rectangle(20, 30), jaw_b=L_JAW, opening_min=8, opening_max=12)
    from gripdb.plugins import build_registry, make_plugin_manager, reset_registry

    class Plug:
        @staticmethod
        def register_grippers(register):
            register(g)

    from gripdb import hookimpl

    Plug.register_grippers = hookimpl(Plug.register_grippers)
    pm = make_plugin_manager(load_entrypoints=False)
    pm.register(Plug, name="test-asym")
    reg = build_registry(pm)
    reset_registry(reg)
    rep = api.ingest(store, path, "flat-and-l", run=RunSettings(store_min_overlap=0), registry=reg)
    assert rep.pairs == 1
    grasps = api.query(store, part="pocket", min_overlap=0, registry=reg)
    with store.read() as s:  # both ways round were evaluated
        assert set(s.scalars(sa.select(GraspRow.reversed).distinct())) == {False, True}
    check_grasps(grasps[:: max(1, len(grasps) // 300)], mesh, g.jaw_a, g.jaw_b)
    # the telling grasp: finger A on the bottom (y = +z), centre (0, 0), angle 0
    (hit,) = [x for x in grasps if np.array(x["pose"])[:3, 1] == pytest.approx([0, 0, 1])
              and x["x"] == 0 and x["y"] == 0 and x["angle_deg"] == 0]
    check_grasps([hit], mesh, g.jaw_a, g.jaw_b)
    y = np.array(hit["pose"])[:3, 1]
    assert hit["overlap_a"] == 100 and hit["overlap_b"] == 100
    for mirror in ([-1, 1], [1, -1]):
        wrong = independent_overlap(mesh, placed(hit, L_JAW * mirror, +1), y)
        assert wrong == pytest.approx(100 * 300 / 336, abs=1e-6)
    # and at the same centre with finger A on the pocketed top face, B on the full bottom:
    # B's L is whole there, A's rectangle loses the pocket's 36 mm² (6 %)
    top = [x for x in grasps if np.array(x["pose"])[:3, 1] == pytest.approx([0, 0, -1])]
    assert any(x["overlap_a"] < 100 for x in top)


# --- the catalogue plugin -----------------------------------------------------------------


def _need_plugin(monkeypatch):
    try:
        importlib.metadata.distribution(PLUGIN)
    except importlib.metadata.PackageNotFoundError:
        pytest.skip(f"{PLUGIN} is not installed (pip install ./plugins/{PLUGIN})")
    from gripdb.plugins import reset_registry

    monkeypatch.setenv("GRIPDB_LOAD_PLUGINS", PLUGIN)
    reset_registry()


def test_catalogue_plugin_end_to_end(monkeypatch, db_url):
    _need_plugin(monkeypatch)
    rows = json.loads(run(["grippers", "--format", "json"]).stdout)["grippers"]
    mine = {r["name"]: r for r in rows if r["plugin"] == PLUGIN}
    assert 3 <= len(mine) <= 5
    assert mine["robotiq-2f-85"]["opening_max"] == 85
    for r in mine.values():
        assert "datasheet" in r["source"].lower() or "manual" in r["source"].lower()
        assert "check" in r["source"]
    # definitions differ (runs are found by definition)
    assert len({r["definition_hash"] for r in rows}) == len(rows)
    rep = json.loads(run(["--db", db_url, "ingest", str(SAMPLES / "object_1.stl"), "-g", "robotiq-2f-85",
                          "--format", "json"]).stdout)["parts"][0]
    assert rep["pairs"] == 1 and rep["suitable"] > 0  # the 80 mm pair, within the 85 mm stroke
    doc = json.loads(run(["--db", db_url, "query", "-g", "robotiq-2f-85", "--limit", "3", "--format", "json"]).stdout)
    assert doc["count"] == 3 and all(g["width"] == 80 for g in doc["grasps"])
    assert shapely.Polygon(np.array(doc["grasps"][0]["contact_a"])[:, :2]).area == pytest.approx(22 * 38)
    res = run(["--db", db_url, "gripper", "add", "robotiq-2f-85", "--rect", "5x5"], code=2)
    assert f"already defined by {PLUGIN}" in res.stderr
