"""Grasp security (issue 15): mass properties, contact patches, slip and twist against the
part's weight, ``--order security`` and ``--min-security``.  The expected values are
computed here from first principles (the box's mass from its size, a rectangle's and a
regular polygon's mean radius in closed form, trimesh's centre of mass), not read back
from gripdb's own formulas."""

import json
import math

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from conftest import SAMPLES, box_mesh, plate_with_hole, write_mesh

from gripdb import api
from gripdb.cli import cli
from gripdb.grippers import user_gripper
from gripdb.security import G0, MIN_LEVER_ARM, SECURITY_CAP
from gripdb.settings import RunSettings
from gripdb.store.grippers import add_user_gripper

STEEL = 7.85  # g/cm³, the default material
F, MU = 100.0, 0.3  # the default grip force and friction


def run(args, code=0):
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    assert res.exit_code == code, (res.stdout, res.stderr)
    return res


def rect_mean_radius(w: float, h: float) -> float:
    """Mean distance from the centre of a w × h rectangle (closed form)."""
    a, b = w / 2, h / 2
    d = math.hypot(a, b)
    return (d + a * a / (2 * b) * math.log((b + d) / a) + b * b / (2 * a) * math.log((a + d) / b)) / 3


def ngon_mean_radius(r: float, n: int) -> float:
    """Mean distance from the centre of a regular n-gon of circumradius r: each edge's
    triangle integrated in polar form, over the polygon's area."""
    h, s = r * math.cos(math.pi / n), r * math.sin(math.pi / n)
    return (s * r + h * h * math.asinh(s / h)) / (3 * s)


def ngon(r: float, n: int) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def axis_distance(g, com) -> float:
    """Distance from ``com`` to a record's closing axis (its pose's y through its origin)."""
    pose = np.array(g["pose"])
    r = com - pose[:3, 3]
    return float(np.linalg.norm(r - (r @ pose[:3, 1]) * pose[:3, 1]))


def weight(volume_mm3: float, density=STEEL, accel=2.0) -> float:
    return volume_mm3 * density * 1e-6 * accel * G0


@pytest.fixture
def box(tmp_path, store):
    path = write_mesh(box_mesh((40.0, 60.0, 80.0)), tmp_path / "box.stl")
    api.ingest(store, path, "jaw-20x30")
    return store


def test_a_box_gripped_through_its_centre_of_mass_is_limited_by_slip(box):
    ans = api.query(box, part="box", gripper="jaw-20x30", order="security")
    first = ans[0]
    w = weight(40 * 60 * 80)
    assert first["com_distance"] == pytest.approx(0.0, abs=1e-9)
    assert first["security"] == pytest.approx(2 * MU * F / w, rel=1e-9)
    assert first["security_slip"] == pytest.approx(2 * MU * F / w, rel=1e-9)
    # no torque: the twist load is that of the lever-arm floor, 1 µm
    assert MIN_LEVER_ARM == 1e-3
    assert first["security_twist"] == pytest.approx(MU * F * 2 * rect_mean_radius(20, 30) / (w * 1e-3), rel=1e-9)
    info = ans.runs[0].security
    assert info["mass_kg"] == pytest.approx(40 * 60 * 80 * STEEL * 1e-6, rel=1e-9)
    assert info["material"] == "steel (default)"
    assert (info["grip_force"], info["friction"], info["accel"]) == (F, MU, 2.0)


def test_a_box_gripped_at_an_offset_twists_with_the_weight_times_the_offset(box):
    ans = api.query(box, part="box", gripper="jaw-20x30", order="security")
    w, r = weight(40 * 60 * 80), rect_mean_radius(20.0, 30.0)
    checked = 0
    for g in ans:
        d = g["com_distance"]
        if d < 1.0:
            continue
        assert g["patch_a"]["mean_radius"] == pytest.approx(r, rel=1e-9)
        assert g["patch_a"]["area"] == pytest.approx(600.0)
        assert g["patch_a"]["polar_moment"] == pytest.approx(600.0 * (20 ** 2 + 30 ** 2) / 12, rel=1e-9)
        assert g["patch_a"]["centroid"] == pytest.approx([0.0, 0.0], abs=1e-9)
        twist = MU * F * 2 * r / (w * d)
        assert g["security_twist"] == pytest.approx(twist, rel=1e-9)
        assert g["security"] == pytest.approx(min(2 * MU * F / w, twist), rel=1e-9)
        # the distance is the centre of mass's from the closing axis (the pose's y)
        pose = np.array(g["pose"])
        rvec = -pose[:3, 3]
        assert d == pytest.approx(np.linalg.norm(rvec - (rvec @ pose[:3, 1]) * pose[:3, 1]), abs=1e-9)
        checked += 1
    assert checked > 20


def test_order_security_is_sorted_with_twist_then_overlap_breaking_ties(box):
    ans = api.query(box, part="box", gripper="jaw-20x30", order="security", min_overlap=50)
    keys = [(g["security"], g["security_twist"], min(g["overlap_a"], g["overlap_b"])) for g in ans]
    assert keys == sorted(keys, reverse=True)
    # the same grasps as the best-first answer, in another order
    best = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50)
    assert sorted(g["grasp_id"] for g in ans) == sorted(g["grasp_id"] for g in best)


def test_min_security_keeps_exactly_the_grasps_at_least_that_secure(box):
    every = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50)
    s = float(np.median([g["security"] for g in every]))
    kept = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, min_security=s)
    assert {g["grasp_id"] for g in kept} == {g["grasp_id"] for g in every if g["security"] >= s}
    assert 0 < len(kept) < len(every)
    # a limit over SQL's order matches the head of the whole answer
    head = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, order="security", limit=7)
    whole = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, order="security")
    assert [g["grasp_id"] for g in head] == [g["grasp_id"] for g in whole[:7]]
    # a filter numpy runs (spacing) orders the same way
    spaced = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, order="security",
                       filters={"spacing": 1.0})
    keys = [(g["security"], g["security_twist"]) for g in spaced]
    assert keys == sorted(keys, reverse=True)


def test_accel_density_and_grip_force_scale_the_security_without_recomputing(tmp_path, store):
    path = write_mesh(box_mesh((40.0, 60.0, 80.0)), tmp_path / "box.stl")
    api.ingest(store, path, "jaw-20x30")
    base = api.query(store, part="box", gripper="jaw-20x30", order="security", limit=3)
    slow = api.query(store, part="box", gripper="jaw-20x30", order="security", limit=3, accel=1.0)
    assert slow[0]["security"] == pytest.approx(2 * base[0]["security"], rel=1e-12)
    rep = api.ingest(store, path, "jaw-20x30", material="aluminium")
    assert rep.status == "already stored"  # a new density recomputes nothing
    alu = api.query(store, part="box", gripper="jaw-20x30", order="security", limit=3)
    assert alu[0]["security"] == pytest.approx(base[0]["security"] * STEEL / 2.70, rel=1e-12)
    assert alu.runs[0].security["material"] == "aluminium"
    assert [g["grasp_id"] for g in alu] == [g["grasp_id"] for g in base]


def test_a_catalogue_grippers_datasheet_force_is_used(tmp_path, store, monkeypatch):
    pytest.importorskip("gripdb_grippers_catalog")
    from gripdb import plugins

    monkeypatch.setenv("GRIPDB_LOAD_PLUGINS", "gripdb-grippers-catalog")
    plugins.reset_registry()
    path = write_mesh(box_mesh((40.0, 60.0, 80.0)), tmp_path / "box.stl")
    api.ingest(store, path, "robotiq-2f-85")
    ans = api.query(store, part="box", gripper="robotiq-2f-85", order="security", limit=1)
    assert ans.runs[0].security["grip_force"] == 235.0
    assert ans[0]["security_slip"] == pytest.approx(2 * MU * 235.0 / weight(40 * 60 * 80), rel=1e-9)


def test_a_circular_patch_resists_two_thirds_mu_f_r_each(tmp_path, store):
    r, n = 8.0, 256
    add_user_gripper(store, user_gripper("disc", ngon(r, n), opening_min=0, opening_max=200,
                                         grip_force=50.0, friction=0.5))
    path = write_mesh(box_mesh((60.0, 60.0, 40.0)), tmp_path / "cube.stl")
    api.ingest(store, path, "disc", run=RunSettings(rotations=1))
    ans = api.query(store, part="cube", gripper="disc")
    w = weight(60 * 60 * 40)
    mean = ngon_mean_radius(r, n)
    assert mean == pytest.approx(2 * r / 3, rel=2e-4)
    offset = [g for g in ans if g["com_distance"] > 1.0]
    assert offset
    for g in offset:
        assert g["patch_a"]["mean_radius"] == pytest.approx(mean, rel=1e-9)
        assert g["patch_b"]["mean_radius"] == pytest.approx(mean, rel=1e-9)
        # torsional capacity 2 × μ F r̄ (≈ ⅔ μ F R per patch) against W d
        assert g["security_twist"] == pytest.approx(2 * 0.5 * 50.0 * mean / (w * g["com_distance"]), rel=1e-9)


def test_a_patch_with_a_hole(tmp_path, store):
    r_jaw, r_hole, n = 20.0, 5.0, 256
    add_user_gripper(store, user_gripper("disc20", ngon(r_jaw, n), opening_min=0, opening_max=200))
    path = write_mesh(plate_with_hole(hole_radius=r_hole, segments=n), tmp_path / "holed.stl")
    api.ingest(store, path, "disc20", run=RunSettings(rotations=1))
    ans = api.query(store, part="holed", gripper="disc20", min_overlap=50)
    a_jaw = 0.5 * n * r_jaw ** 2 * math.sin(2 * math.pi / n)
    a_hole = 0.5 * n * r_hole ** 2 * math.sin(2 * math.pi / n)
    # the jaw wholly on the plate's face with the hole wholly under it: the patch is the
    # jaw minus the hole, whose centre (on the centre of mass's axis) is com_distance away
    over = [g for g in ans if abs(g["width"] - 10.0) < 1e-9 and r_hole + 0.5 < g["com_distance"] < r_jaw - r_hole - 0.5
            and g["overlap_a"] == pytest.approx(100 * (a_jaw - a_hole) / a_jaw, rel=1e-9)]
    assert len(over) >= 4
    # ∫ r over the hole (a circle, offset δ from the jaw centre) by Gauss-Legendre in polar
    # coordinates about its own centre: smooth there, the jaw centre lies outside it
    x, wx = np.polynomial.legendre.leggauss(48)
    rho, w_rho = (x + 1) * r_hole / 2, wx * r_hole / 2
    theta, w_theta = (x + 1) * np.pi, wx * np.pi
    for g in over:
        delta = g["com_distance"]
        px = delta + rho[:, None] * np.cos(theta)[None, :]
        py = rho[:, None] * np.sin(theta)[None, :]
        hole_r = float(np.sum(np.hypot(px, py) * rho[:, None] * w_rho[:, None] * w_theta[None, :]))
        mean = (ngon_mean_radius(r_jaw, n) * a_jaw - hole_r) / (a_jaw - a_hole)
        assert g["patch_a"]["area"] == pytest.approx(a_jaw - a_hole, rel=1e-9)
        assert g["patch_a"]["mean_radius"] == pytest.approx(mean, rel=1e-5)
        # the centroid moves away from the hole: −δ A_hole / (A_jaw − A_hole) from the axis
        # (to the float32 rounding of the STL file's coordinates)
        assert np.hypot(*g["patch_a"]["centroid"]) == pytest.approx(delta * a_hole / (a_jaw - a_hole), rel=1e-6)


def test_object_1_most_secure_grasps_pass_near_the_centre_of_mass(tmp_path, store):
    path = str(SAMPLES / "object_1.stl")
    api.ingest(store, path, "jaw-20x30")
    ans = api.query(store, part="object_1", gripper="jaw-20x30", order="security", min_overlap=100)
    com = trimesh.load(path).center_mass

    dist = [axis_distance(g, com) for g in ans]
    assert dist[0] < np.median(dist)
    assert dist[0] == pytest.approx(ans[0]["com_distance"], abs=1e-6)
    assert dist[0] == pytest.approx(min(dist), abs=1e-6)


def test_open_mesh_warns_and_has_no_security(tmp_path, store):
    mesh = box_mesh()
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)  # one triangle gone: open
    path = write_mesh(mesh, tmp_path / "open.stl")
    rep = api.ingest(store, path, "jaw-20x30")
    assert any("not closed" in w for w in rep.warnings)
    ans = api.query(store, part="open", gripper="jaw-20x30", min_overlap=50, order="security")
    assert len(ans)
    assert all(g["security"] is None and g["com_distance"] is None for g in ans)
    assert all(g["patch_a"] is not None for g in ans)  # the patches are geometry: known
    assert "not closed" in ans.runs[0].security["reason"]
    assert not len(api.query(store, part="open", gripper="jaw-20x30", min_overlap=50, min_security=0))


def test_resting_pose_security_uses_that_gravity(box):
    poses = api.poses(box, "box")
    ans = api.query(box, part="box", gripper="jaw-20x30", resting_pose=0, order="security", min_overlap=50)
    down = np.linalg.inv(np.array(poses[0]["transform"]))[:3, :3] @ np.array([0.0, 0.0, -1.0])
    w = weight(40 * 60 * 80)
    for g in ans[:50]:
        pose = np.array(g["pose"])
        n, o = pose[:3, 1], pose[:3, 3]
        tangential = np.linalg.norm(down - (down @ n) * n)
        torque = abs(n @ np.cross(-o, down))
        slip = SECURITY_CAP if tangential < 1e-12 else min(SECURITY_CAP, 2 * MU * F / (w * tangential))
        radii = g["patch_a"]["mean_radius"] + g["patch_b"]["mean_radius"]
        twist = SECURITY_CAP if torque <= MIN_LEVER_ARM else min(SECURITY_CAP, MU * F * radii / (w * torque))
        assert g["security_slip"] == pytest.approx(slip, rel=1e-9)
        assert g["security_twist"] == pytest.approx(twist, rel=1e-9)
    keys = [(g["security"], g["security_twist"]) for g in ans]
    assert keys == sorted(keys, reverse=True)


def test_cli_security_options_and_errors(tmp_path, in_tmp):
    path = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["ingest", path, "-g", "jaw-20x30", "--material", "abs"])
    res = run(["query", "-p", "box", "-g", "jaw-20x30", "--order", "security", "--limit", "3",
               "--format", "json", "--accel", "1"])
    doc = json.loads(res.stdout)
    assert doc["runs"][0]["security"]["density"] == 1.05
    secs = [g["security"] for g in doc["grasps"]]
    assert secs == sorted(secs, reverse=True) and len(secs) == 3
    res = run(["query", "-p", "box", "-g", "jaw-20x30", "--format", "csv", "--limit", "2"])
    header = res.stdout.splitlines()[0].split(",")
    assert {"security", "security_slip", "security_twist", "com_distance"} <= set(header)
    bad = run(["ingest", path, "-g", "jaw-20x30", "--material", "unobtainium"], code=2)
    assert bad.stderr.count("\n") == 1 and "unknown material" in bad.stderr
    bad = run(["ingest", path, "-g", "jaw-20x30", "--density", "nan"], code=2)
    assert "density" in bad.stderr and "Traceback" not in bad.stderr
    bad = run(["query", "-p", "box", "-g", "jaw-20x30", "--min-security", "-1"], code=2)
    assert "minimum security" in bad.stderr
    bad = run(["query", "-p", "box", "-g", "jaw-20x30", "--accel", "0"], code=2)
    assert "acceleration" in bad.stderr
    res = run(["materials", "--format", "json"])
    assert {"material": "steel", "density": 7.85, "what": "carbon and low-alloy steel (default)"} in \
        json.loads(res.stdout)["materials"]


def test_plot_colours_by_security(tmp_path, in_tmp):
    path = write_mesh(box_mesh(), tmp_path / "box.stl")
    run(["ingest", path, "-g", "jaw-20x30"])
    out = tmp_path / "sec.png"
    res = run(["plot", "box", "-g", "jaw-20x30", "--all-pairs", "--security", "-o", str(out)])
    assert out.stat().st_size > 10_000 and "wrote" in res.stderr
    from gripdb import viz
    from gripdb.store import open_store

    with open_store(f"sqlite:///{in_tmp / 'gripdb.sqlite'}") as store:
        data = viz.load_plot_data(store, "box", "jaw-20x30", security=True)
    p = data.panels[0]
    centres, best = p.centre_security()
    assert len(centres) == len(p.centres) and np.all(best > 0)
    # the best security at the centre nearest the centre of mass is the panel's best
    near = int(np.argmin(np.linalg.norm(centres - p.com, axis=1)))
    assert best[near] == pytest.approx(best.max())
    mesh = box_mesh()
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    run(["ingest", write_mesh(mesh, tmp_path / "open.stl"), "-g", "jaw-20x30"])
    bad = run(["plot", "open", "-g", "jaw-20x30", "--min-overlap", "50", "--security", "-o", str(out)], code=4)
    assert "no grasp security" in bad.stderr and bad.stderr.count("\n") == 1


@pytest.mark.parametrize("sample", ["object_1", "object_2", "object_3"])
def test_each_sample_answers_most_secure_first_near_its_centre_of_mass(sample, tmp_path, in_tmp):
    """The issue's 'done when': ``query --order security --format json`` on each sample
    returns records with security, sorted, whose first grasp's closing axis passes closer to
    the centre of mass (trimesh's) than the median one's."""
    path = str(SAMPLES / f"{sample}.stl")
    run(["ingest", path, "-g", "jaw-20x30"])
    doc = json.loads(run(["query", "-p", sample, "-g", "jaw-20x30", "--order", "security",
                          "--format", "json"]).stdout)
    grasps = doc["grasps"]
    assert len(grasps) >= 3 and all(g["security"] is not None for g in grasps)
    secs = [g["security"] for g in grasps]
    assert secs == sorted(secs, reverse=True)
    com = trimesh.load(path).center_mass

    dist = [axis_distance(g, com) for g in grasps]
    assert dist[0] < np.median(dist)


def test_a_manifest_gives_each_part_its_material(tmp_path, in_tmp):
    from gripdb.errors import InputError

    for name, ext in (("a", (40.0, 60.0, 80.0)), ("b", (30.0, 50.0, 70.0))):
        write_mesh(box_mesh(ext), tmp_path / f"{name}.stl")
    (tmp_path / "cat.csv").write_text("path,name,material\na.stl,alu,aluminium\nb.stl,dense,8.0\n")
    items = api.read_manifest(str(tmp_path / "cat.csv"))
    assert [(i.material, i.density) for i in items] == [("aluminium", None), (None, 8.0)]
    run(["ingest", "--manifest", str(tmp_path / "cat.csv"), "-g", "jaw-20x30", "-j", "1"])
    for part, density in (("alu", 2.70), ("dense", 8.0)):
        doc = json.loads(run(["query", "-p", part, "-g", "jaw-20x30", "--limit", "1", "--format", "json"]).stdout)
        assert doc["runs"][0]["security"]["density"] == density
    (tmp_path / "bad.csv").write_text("path,material\na.stl,aluminium\nb.stl,cheese\n")
    with pytest.raises(InputError, match="line 3: unknown material"):
        api.read_manifest(str(tmp_path / "bad.csv"))


def test_order_security_without_any_basis_on_both_databases(any_db, tmp_path):
    """An open part's runs have no security: ``--order security`` still answers (no bare
    ``ORDER BY NULL``, which PostgreSQL refuses), in the best-first order."""
    mesh = box_mesh()
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    run(["--db", any_db, "ingest", write_mesh(mesh, tmp_path / "open.stl"), "-g", "jaw-20x30"])
    doc = json.loads(run(["--db", any_db, "query", "-p", "open", "-g", "jaw-20x30", "--min-overlap", "50",
                          "--order", "security", "--limit", "5", "--format", "json"]).stdout)
    best = json.loads(run(["--db", any_db, "query", "-p", "open", "-g", "jaw-20x30", "--min-overlap", "50",
                           "--limit", "5", "--format", "json"]).stdout)
    assert [g["grasp_id"] for g in doc["grasps"]] == [g["grasp_id"] for g in best["grasps"]]


def _drop_patches(url: str) -> None:
    """Make the stored grasps look stored before migration 0009 (no contact patches)."""
    import sqlalchemy as sa

    from gripdb.records import PATCH_FIELDS

    eng = sa.create_engine(url)
    with eng.begin() as c:
        c.exec_driver_sql("UPDATE grasps SET " + ", ".join(f"{k} = NULL" for k in PATCH_FIELDS))
    eng.dispose()


def test_runs_stored_before_patches_say_so_and_force_brings_them_back(tmp_path, db_url, store):
    from gripdb.body import GripperBody

    path = write_mesh(box_mesh(), tmp_path / "box.stl")
    for name in ("bodied-a", "bodied-b"):
        add_user_gripper(store, user_gripper(name, np.array([[-10.0, -15], [10, -15], [10, 15], [-10, 15]]),
                                             opening_max=200 - (name == "bodied-b"),
                                             body=GripperBody(10, 40, 30 + (name == "bodied-b"), 0)))
    api.ingest(store, path, "bodied-a")
    _drop_patches(db_url)
    old = api.query(store, part="box", gripper="bodied-a", min_overlap=50)
    assert "before gripdb kept contact patches" in old.runs[0].security["reason"]
    assert all(g["security"] is None and g["security_slip"] is None for g in old)
    # a gripper with the same pads does not share a run without patches; --force recomputes
    api.ingest(store, path, "bodied-b")
    assert api.query(store, part="box", gripper="bodied-b", min_overlap=50)[0]["security"] is not None
    api.ingest(store, path, "bodied-a", force=True)
    assert api.query(store, part="box", gripper="bodied-a", min_overlap=50)[0]["security"] is not None


def test_filters_keep_the_most_secure_when_ordered_by_security(box):
    every = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, order="security")
    one = api.query(box, part="box", gripper="jaw-20x30", min_overlap=50, order="security",
                    filters={"max-points": 1})
    best_per_pair = {}
    for g in every:
        best_per_pair.setdefault(g["pair"], g["grasp_id"])
    assert sorted(g["grasp_id"] for g in one) == sorted(best_per_pair.values())


def test_grip_overrides_density_rules_and_replace_keeps_the_material(tmp_path, store):
    (tmp_path / "v1").mkdir()
    path = write_mesh(box_mesh(), tmp_path / "v1" / "box.stl")
    api.ingest(store, path, "jaw-20x30", material="aluminium")
    base = api.query(store, part="box", gripper="jaw-20x30", order="security", limit=1)
    more = api.query(store, part="box", gripper="jaw-20x30", order="security", limit=1, grip_force=300.0,
                     friction=0.6)
    assert more[0]["security"] == pytest.approx(base[0]["security"] * 6, rel=1e-12)
    assert (more.runs[0].security["grip_force"], more.runs[0].security["friction"]) == (300.0, 0.6)
    from gripdb.errors import SettingsError

    with pytest.raises(SettingsError, match="not both"):
        api.ingest(store, path, "jaw-20x30", material="steel", density=2.7)
    with pytest.raises(SettingsError, match="minimum security"):
        api.query(store, part="box", min_security=1e7)
    with pytest.raises(SettingsError, match="acceleration"):
        api.plot(store, "box", "jaw-20x30", str(tmp_path / "x.png"), security=True, accel=0)
    (tmp_path / "v2").mkdir()
    v2 = write_mesh(box_mesh((40.0, 60.0, 90.0)), tmp_path / "v2" / "box.stl")
    rep = api.ingest(store, v2, "jaw-20x30", replace=True)
    assert any("kept from version" in w for w in rep.warnings)
    assert api.query(store, part="box", limit=1).runs[0].security["material"] == "aluminium"


@pytest.mark.parametrize("sample", ["object_1", "object_3", "sphere", "sphere-subdivided"])
def test_mass_properties_are_trimeshs(sample):
    """Integrated in one compiled pass about the box centre: trimesh's whole-mesh values,
    also far from the origin (on a mesh of thousands of triangles: more than one partial
    sum)."""
    from gripdb.security import mass_properties

    if sample.startswith("sphere"):
        mesh = trimesh.creation.icosphere(subdivisions=4 if "sub" in sample else 2, radius=7.0)
        mesh.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(3).random(3)))
        mesh.apply_scale([1.0, 2.0, 0.5])
    else:
        mesh = trimesh.load(SAMPLES / f"{sample}.stl")
    ref = mesh.mass_properties
    for shift in (0.0, 1e5):
        got = mass_properties(mesh.vertices + shift, mesh.faces, True)
        assert got.volume == pytest.approx(ref["volume"], rel=1e-12)
        np.testing.assert_allclose(np.array(got.center_mass) - shift, ref["center_mass"], atol=1e-9)
        np.testing.assert_allclose(got.inertia, ref["inertia"], rtol=1e-9, atol=1e-9 * np.abs(ref["inertia"]).max())
    assert mass_properties(mesh.vertices, mesh.faces, False) is None


@pytest.mark.parametrize("opened", [False, True])
def test_mass_and_poses_beside_the_analysis_are_the_serial_ones(tmp_path, opened, monkeypatch):
    """A large part's mass, resting poses and compressed mesh are made on a thread beside
    its analysis: the same stored mass, poses, mesh and warnings as made after it, for a closed part and for
    an open one (whose poses note the hull's centroid, without the warnings module)."""
    import sqlalchemy as sa

    from gripdb.store import models, open_store

    mesh = plate_with_hole().subdivide()
    if opened:
        mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    path = write_mesh(mesh, tmp_path / "part.stl")
    got, started = {}, []
    real = api.threading.Thread.start
    monkeypatch.setattr(api.threading.Thread, "start", lambda t: (started.append(t.name), real(t)))
    for threaded in (True, False):
        monkeypatch.setattr(api._MassAndPoses, "THREAD_MIN", 0 if threaded else 10**12)
        monkeypatch.setattr(api, "cpus", lambda: 2)  # (also on a runner of one CPU)
        started.clear()
        store = open_store(f"sqlite:///{tmp_path / f'{threaded}.sqlite'}")
        rep = api.ingest(store, path, "jaw-20x30")
        assert ("gripdb-mass" in started) == threaded
        with store.read() as s:
            masses = [m for (m,) in s.execute(sa.select(models.PartRow.mass))]
            blobs = [b for (b,) in s.execute(sa.select(models.PartRow.mesh))]
        got[threaded] = (rep.warnings, api.poses(store, "part"), masses, blobs)
        store.dispose()
    assert got[True] == got[False]
    warnings, poses, masses, blobs = got[True]
    assert len(blobs) == 1 and len(blobs[0]) > 1000
    assert poses and all(p["probability"] > 0 for p in poses)
    if opened:
        assert any("convex hull" in w for w in warnings) and masses == [{"closed": False}]
    else:
        assert not any("convex hull" in w for w in warnings) and masses[0]["closed"]


def test_the_mass_thread_is_done_before_the_grasps_fork(tmp_path, monkeypatch):
    """The thread goes on beside the grasps (the compressed mesh is for the write), but a
    part whose pairs are spread over forked processes waits for it first: no thread is
    running while the process is copied."""
    import functools
    import threading
    import time

    from gripdb import pipeline
    from gripdb.store import open_store

    path = write_mesh(plate_with_hole().subdivide(), tmp_path / "part.stl")
    monkeypatch.setattr(api._MassAndPoses, "THREAD_MIN", 0)
    monkeypatch.setattr(api, "cpus", lambda: 2)
    monkeypatch.setattr(api, "compute_grasps", functools.partial(pipeline.compute_grasps, parallel_min=0))
    threads_at_fork = []
    real = pipeline.fork_map

    def spy(*a, **k):
        threads_at_fork.append(sorted(t.name for t in threading.enumerate()))
        return real(*a, **k)

    monkeypatch.setattr(pipeline, "fork_map", spy)
    blob = api.repo.mesh_blob
    # (a slow compressed mesh: the thread is still at work when the grasps begin)
    monkeypatch.setattr(api.repo, "mesh_blob", lambda part: (time.sleep(1.0), blob(part))[1])
    store = open_store(f"sqlite:///{tmp_path / 'db.sqlite'}")
    try:
        rep = api.ingest(store, path, "jaw-20x30", jobs=2)
    finally:
        store.dispose()
    assert threads_at_fork and all("gripdb-mass" not in names for names in threads_at_fork)
    assert rep.stored > 0
