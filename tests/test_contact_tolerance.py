"""The contact tolerance (issue 20): "100 %" means full contact to the precision of the
input file.  Binary STL keeps float32 coordinates, so a jaw that fits a face exactly loses
a sliver of area to rounding; a placement within ``tol × perimeter`` of the jaw's area counts
as full, one that really misses a sliver does not.  The oracle is shapely on the very
coordinates the file holds."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb import api
from gripdb.grippers import rectangle, user_gripper
from gripdb.mesh import Part, stores_float32
from gripdb.pipeline import analyse_part, compute_grasps
from gripdb.settings import IngestPlan, RunSettings
from gripdb.store import open_store
from gripdb.store.grippers import add_user_gripper
from gripdb.tolerances import CONTACT_TOL_FLOOR_MM, default_contact_tol, jaw_allowance

#: fractions added to the offsets so that no coordinate is a float32 number already
FRAC = 0.1234567


def notched_block(size, notch, offset=0.0, notch_shift=0.0) -> trimesh.Trimesh:
    """A box ``size`` (3,) from ``offset`` with the corner box ``notch`` (3,) removed at
    its far corner (a cube with one octant removed when ``notch = size / 2``);
    ``notch_shift`` moves the notch's x face that much further into the block."""
    import manifold3d as m3d

    size, notch = np.asarray(size, float), np.asarray(notch, float)
    block = m3d.Manifold.cube(size.tolist())
    cut_size = notch + [notch_shift, 0.0, 0.0] + 1.0  # through the far faces
    cut = m3d.Manifold.cube(cut_size.tolist()).translate((size - notch - [notch_shift, 0, 0]).tolist())
    m = (block - cut).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(m.vert_properties, dtype=np.float64)[:, :3] + offset,
                           np.asarray(m.tri_verts))
    return mesh


def exact_part(mesh: trimesh.Trimesh, name="exact") -> Part:
    """The part built exactly: float64 coordinates straight from the CSG, no file."""
    m = mesh.copy()
    m.merge_vertices()
    return Part(name=name, path=name + ".npz", content_hash=name, units="mm",
                vertices=np.asarray(m.vertices, dtype=np.float64), faces=np.asarray(m.faces, dtype=np.int64))


def write_stl(mesh: trimesh.Trimesh, path) -> str:
    mesh.export(str(path))  # trimesh writes binary STL: float32 corners
    assert stores_float32(str(path))
    return str(path)


def square_gripper(side: float, name: str):
    return user_gripper(name, rectangle(side, side), opening_min=0.0, opening_max=500.0)


def ingest_stl(tmp_path, path: str, grip, distance: float, rotations: int = 4, **run):
    store = open_store(f"sqlite:///{tmp_path / 'g.sqlite'}")
    try:
        add_user_gripper(store, grip)
        rep = api.ingest(store, path, plan=IngestPlan(
            gripper=grip.name, jobs=1,
            run=RunSettings(distance=distance, rotations=rotations, **run)))
        return store, rep
    except BaseException:
        store.dispose()
        raise


# --- flush fits on float32 parts --------------------------------------------------------


@pytest.mark.parametrize("scale", [1.0, 0.37])
def test_flush_fits_count_as_full_contact_at_every_offset(tmp_path, registry, scale):
    """A 40 mm cube with one octant removed (and the same scaled), a 20 mm square jaw that
    fits its faces exactly: the float32 STL at offsets 0, 1e3, 1e5 mm gives the suitable
    count of the part built exactly in float64, where float32 allows it."""
    side, jaw, step = 40.0 * scale, 20.0 * scale, 5.0 * scale
    grip = square_gripper(jaw, f"sq{str(scale).replace('.', '')}")
    be = registry.get("backend", "fast")
    counts, short = {}, {}
    for offset in (0.0, 1e3 + FRAC, 1e5 + FRAC):
        mesh = notched_block([side] * 3, [side / 2] * 3, offset)
        want = compute_grasps(analyse_part(exact_part(mesh), registry), grip, be,
                              RunSettings(distance=step, rotations=4)).suitable
        sub = tmp_path / f"o{int(offset)}"
        sub.mkdir()
        path = write_stl(mesh, sub / "octant.stl")
        store, rep = ingest_stl(sub, path, grip, step)
        try:
            vmax = float(np.abs(trimesh.load(path).vertices).max())
            assert rep.contact_tol == pytest.approx(max(CONTACT_TOL_FLOOR_MM, vmax * 2.0**-23))
            assert rep.suitable == want > 0, offset
            got = api.query(store, part="octant", gripper=grip.name, min_overlap=100)
            assert len(got) == rep.suitable
            counts[offset] = rep.suitable
            short[offset] = int(sum(min(g["overlap_a"], g["overlap_b"]) < 100.0 - 1e-6 for g in got))
            assert api.list_parts(store)[0]["runs"][0]["contact_tol"] == rep.contact_tol
        finally:
            store.dispose()
    assert len(set(counts.values())) == 1, counts
    # the records keep the exact overlap: float32 rounding shows (below the old fixed
    # allowance of 1e-6 percentage points), yet those placements count as full
    assert short[1e3 + FRAC] > 0, short


def test_a_real_sliver_is_still_rejected(tmp_path):
    """A hole's edge 0.01 mm inside the jaw along 15 mm of its edge: 0.15 mm² lost, more
    than tol × perimeter (0.001 × 80); the same hole flush with the jaw passes."""
    jaw = square_gripper(20.0, "sq20")
    found = {}
    for inside in (0.0, 0.01):
        import manifold3d as m3d

        plate = m3d.Manifold.cube([40.0, 40.0, 20.0])
        hole = m3d.Manifold.cube([10.0 + inside, 30.0, 40.0]).translate([20.0 - inside, 5.0, -10.0])
        m = (plate - hole).to_mesh()
        mesh = trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3] + 1e3 + FRAC, np.asarray(m.tri_verts))
        sub = tmp_path / f"in{inside}"
        sub.mkdir()
        store, rep = ingest_stl(sub, write_stl(mesh, sub / "holed.stl"), jaw, 5.0)
        try:
            assert rep.contact_tol == CONTACT_TOL_FLOOR_MM
            # the placements covering x, y in [0, 20] of the plate's z faces
            def at_corner(recs):
                out = []
                for g in recs:
                    c = np.asarray(g["contact_a"]) - (1e3 + FRAC)
                    if (abs(c[:, 0].min()) < 1e-3 and abs(c[:, 0].max() - 20) < 1e-3
                            and abs(c[:, 1].min()) < 1e-3 and abs(c[:, 1].max() - 20) < 1e-3):
                        out.append(g)
                return out
            stored = at_corner(api.query(store, part="holed", gripper="sq20", min_overlap=50))
            assert stored, "the placement is stored at the floor"
            full = at_corner(api.query(store, part="holed", gripper="sq20", min_overlap=100))
            found[inside] = (len(stored), len(full), min(min(g["overlap_a"], g["overlap_b"]) for g in stored))
        finally:
            store.dispose()
    n_stored, n_full, _ = found[0.0]
    assert n_full == n_stored  # flush: full contact
    n_stored, n_full, ov = found[0.01]
    assert n_full == 0 and n_stored > 0
    assert ov == pytest.approx(100 * (1 - 0.15 / 400), abs=1e-3)  # the exact overlap kept


def test_the_tolerance_is_a_setting(tmp_path):
    """``contact_tol`` given is another run; the derived default keeps the old hash."""
    assert "contact_tol" not in RunSettings().as_dict()
    assert RunSettings().hash == RunSettings(contact_tol=None).hash
    assert RunSettings(contact_tol=0.01).hash != RunSettings().hash
    assert default_contact_tol(1e5, True) == pytest.approx(1e5 * 2.0**-23)
    assert default_contact_tol(1e5, False) == CONTACT_TOL_FLOOR_MM
    assert default_contact_tol(10.0, True) == CONTACT_TOL_FLOOR_MM
    # a 20 x 30 jaw at 1 µm: 100 × 0.001 × 100 / 600 percentage points
    assert jaw_allowance(1e-3, rectangle(20, 30)) == pytest.approx(1 / 60)
    # a tolerance of 0.02 mm lets the 0.01 mm sliver through: the user's choice
    import manifold3d as m3d

    plate = m3d.Manifold.cube([40.0, 40.0, 20.0])
    hole = m3d.Manifold.cube([10.01, 30.0, 40.0]).translate([19.99, 5.0, -10.0])
    m = (plate - hole).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts))
    path = write_stl(mesh, tmp_path / "holed.stl")
    grip = square_gripper(20.0, "sq20")
    store, strict = ingest_stl(tmp_path, path, grip, 5.0)
    try:
        loose = api.ingest(store, path, plan=IngestPlan(
            gripper="sq20", jobs=1, run=RunSettings(distance=5.0, rotations=4, contact_tol=0.02)))
        assert loose.status == "computed" and loose.contact_tol == 0.02
        assert loose.suitable > strict.suitable
        again = api.ingest(store, path, plan=IngestPlan(
            gripper="sq20", jobs=1, run=RunSettings(distance=5.0, rotations=4)))
        assert again.status == "already stored" and again.contact_tol == CONTACT_TOL_FLOOR_MM
    finally:
        store.dispose()


# --- the rule, against shapely ----------------------------------------------------------


def _face_regions(vertices: np.ndarray, faces: np.ndarray):
    """Planar axis-aligned faces of a mesh as shapely regions, keyed by (axis, sign,
    plane coordinate): the union of the triangles on that plane, projected."""
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    out: dict = {}
    for k in range(len(tri)):
        n = normals[k]
        ax = int(np.argmax(np.abs(n)))
        if np.abs(n).sum() - abs(n[ax]) > 1e-9 * abs(n[ax]):
            continue
        key = (ax, int(np.sign(n[ax])), float(tri[k, 0, ax]))
        others = [i for i in range(3) if i != ax]
        out.setdefault(key, []).append(shapely.Polygon(tri[k][:, others]))
    return {key: shapely.union_all(polys) for key, polys in out.items()}


def _losses(regions, contacts: np.ndarray, normals: np.ndarray, area: float) -> np.ndarray:
    """Area of each jaw polygon ``contacts`` (g, m, 3) not on the face of outward normal
    ``normals`` (g, 3) it lies on."""
    out = np.empty(len(contacts))
    for k, (c, n) in enumerate(zip(contacts, normals, strict=True)):
        ax = int(np.argmax(np.abs(n)))
        coord = float(c[:, ax].mean())
        key = min((kk for kk in regions if kk[0] == ax and kk[1] == int(np.sign(n[ax]))),
                  key=lambda kk: abs(kk[2] - coord))
        assert abs(key[2] - coord) < 1e-3
        jaw = shapely.Polygon(c[:, [i for i in range(3) if i != ax]])
        out[k] = area - shapely.area(shapely.intersection(jaw, regions[key]))
    return out


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(step=st.sampled_from([2.5, 5.0, 3.7]),
       dims=st.tuples(st.integers(4, 10), st.integers(4, 10), st.integers(4, 10)),
       notch=st.tuples(st.integers(1, 3), st.integers(1, 3), st.integers(1, 3)),
       jaw_cells=st.tuples(st.integers(1, 3), st.integers(1, 3)),
       offset=st.sampled_from([0.0, FRAC, 1e3 + FRAC, 1e5 + FRAC]),
       shift=st.sampled_from([0.0, 0.0, 1e-4, 0.002, 0.005, 0.01]))
def test_accepted_at_100_is_loss_within_tol_times_perimeter(tmp_path_factory, step, dims, notch,
                                                            jaw_cells, offset, shift):
    """Random notched blocks (edges on the grid, so many placements are flush; the notch
    moved by a random sliver), random rectangular jaws, float32 STL: a stored candidate
    is accepted at 100 % exactly when each finger's lost area (shapely, on the file's
    coordinates) is at most tol × the jaw's perimeter."""
    tmp = tmp_path_factory.mktemp("h")
    size = np.array(dims, float) * step
    mesh = notched_block(size, np.array(notch, float) * step, offset, notch_shift=shift)
    path = write_stl(mesh, tmp / "part.stl")
    w, h = 2 * step * jaw_cells[0], 2 * step * jaw_cells[1]
    grip = user_gripper("r", rectangle(w, h), opening_min=0.0, opening_max=500.0)
    store, rep = ingest_stl(tmp, path, grip, step)
    try:
        stored = api.query(store, part="part", gripper="r", min_overlap=50)
        full = {(g["pair"], g["x"], g["y"], g["angle_deg"], g["face_a"])
                for g in api.query(store, part="part", gripper="r", min_overlap=100)}
    finally:
        store.dispose()
    assert len(full) == rep.suitable
    if not stored:
        return
    file_mesh = trimesh.load(path, process=False)
    v, f = np.asarray(file_mesh.vertices, dtype=np.float64), np.asarray(file_mesh.faces)
    tol = max(CONTACT_TOL_FLOOR_MM, float(np.abs(v).max()) * 2.0**-23)
    assert rep.contact_tol == pytest.approx(tol)
    regions = _face_regions(v, f)
    poses = np.array([g["pose"] for g in stored])
    y = poses[:, :3, 1]
    loss_a = _losses(regions, np.array([g["contact_a"] for g in stored]), -y, w * h)
    loss_b = _losses(regions, np.array([g["contact_b"] for g in stored]), y, w * h)
    budget = tol * 2 * (w + h)
    accepted = np.array([(g["pair"], g["x"], g["y"], g["angle_deg"], g["face_a"]) in full for g in stored])
    # away from the budget's edge by the records' nanometre rounding and float noise
    clear = (np.abs(loss_a - budget) > 1e-6) & (np.abs(loss_b - budget) > 1e-6)
    oracle = (loss_a <= budget) & (loss_b <= budget)
    assert clear.mean() > 0.9
    np.testing.assert_array_equal(accepted[clear], oracle[clear])


# --- the command line -------------------------------------------------------------------


def test_ingest_reports_the_tolerance_and_refuses_a_bad_one(tmp_path):
    import json

    from click.testing import CliRunner

    from gripdb.cli import cli

    mesh = notched_block([40.0] * 3, [20.0] * 3, 1e5 + FRAC)
    path = write_stl(mesh, tmp_path / "far.stl")
    db = str(tmp_path / "c.sqlite")
    for bad in ("0", "-1", "nan", "inf"):
        res = CliRunner().invoke(cli, ["--db", db, "ingest", path, "-g", "jaw-20x30", "--contact-tol", bad])
        assert res.exit_code == 2, (bad, res.output)
        assert res.output.count("\n") == 1 and "--contact-tol" in res.output and "Traceback" not in res.output
    res = CliRunner().invoke(cli, ["--db", db, "ingest", path, "-g", "jaw-20x30", "-j", "1", "--format", "json"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)["parts"][0]["contact_tol"]
    assert got == pytest.approx((1e5 + 40.2) * 2.0**-23, rel=1e-3)
    res = CliRunner().invoke(cli, ["--db", db, "ingest", path, "-g", "jaw-20x30", "-j", "1"], catch_exceptions=False)
    assert "already stored" in res.stdout and f"{got:.3g} mm" in res.stdout
    res = CliRunner().invoke(cli, ["--db", db, "runs"], catch_exceptions=False)
    assert f"{got:.3g} mm" in res.stdout
