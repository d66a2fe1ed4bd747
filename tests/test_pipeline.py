"""End-to-end geometry: every grasp on every sample checked against the raw mesh.

The independent computation uses only the STL's triangles and shapely: the triangles lying
in a contact polygon's plane with the right outward normal are projected and unioned, and
the jaw footprint is intersected with them.  None of gripdb's clustering, contour or
clipping code is involved.
"""

import numpy as np
import pytest
import shapely
import trimesh
from conftest import SAMPLES, box_mesh, plate_with_hole, write_mesh

from gripdb import api
from gripdb.settings import RunSettings

SAMPLE_FILES = sorted(SAMPLES.glob("object_*.stl"))


def _plane_basis(normal):
    a = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(normal, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def independent_overlap(mesh: trimesh.Trimesh, contact: np.ndarray, outward: np.ndarray) -> float:
    """Percent of the contact polygon covered by mesh triangles in its plane facing ``outward``."""
    point = contact.mean(axis=0)
    tol = 1e-4 * mesh.scale
    tri = mesh.triangles
    n = mesh.face_normals
    in_plane = (np.abs((tri - point) @ outward).max(axis=1) <= tol) & (n @ outward > 0.999)
    e1, e2 = _plane_basis(outward)
    t2 = np.stack([(tri[in_plane] - point) @ e1, (tri[in_plane] - point) @ e2], axis=-1)
    face = shapely.union_all([shapely.Polygon(t) for t in t2])
    c2 = np.stack([(contact - point) @ e1, (contact - point) @ e2], axis=-1)
    jaw = shapely.Polygon(c2)
    return 100 * face.intersection(jaw).area / jaw.area


@pytest.fixture(scope="module")
def sample_grasps(tmp_path_factory):
    from gripdb.plugins import get_registry
    from gripdb.store import open_store

    db = tmp_path_factory.mktemp("db") / "samples.sqlite"
    store = open_store(f"sqlite:///{db}")
    out = {}
    for f in SAMPLE_FILES:
        api.ingest(store, str(f), "jaw-20x30", registry=get_registry())
        out[f.stem] = api.query(store, part=f.stem, min_overlap=50)
    store.dispose()
    return out


def test_samples_are_present():
    assert [f.stem for f in SAMPLE_FILES] == ["object_1", "object_2", "object_3"]


@pytest.mark.parametrize("path", SAMPLE_FILES, ids=lambda p: p.stem)
def test_grasps_lie_on_the_faces_with_proper_poses(path, sample_grasps):
    mesh = trimesh.load(path)
    grasps = sample_grasps[path.stem]
    assert grasps, "every sample has grasps at 50 %"
    lo, hi = mesh.bounds[0] - 1e-6, mesh.bounds[1] + 1e-6
    for g in grasps:
        pose = np.array(g["pose"])
        r, t = pose[:3, :3], pose[:3, 3]
        assert r.T @ r == pytest.approx(np.eye(3), abs=1e-9)
        assert np.linalg.det(r) == pytest.approx(1.0)
        assert pose[3] == pytest.approx([0, 0, 0, 1])
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        assert np.cross(y, z) == pytest.approx(x, abs=1e-9)  # x = y × z
        assert t == pytest.approx(g["position"])
        ca, cb = np.array(g["contact_a"]), np.array(g["contact_b"])
        # contact A on the plane behind the origin, B on the plane in front, along y
        assert (ca - t) @ y == pytest.approx(np.full(len(ca), -g["width"] / 2), abs=1e-6)
        assert (cb - t) @ y == pytest.approx(np.full(len(cb), g["width"] / 2), abs=1e-6)
        # the jaw's own layout: contact = origin ∓ (w/2)·y + u·x + v·z
        uv = np.column_stack([(ca - t) @ x, (ca - t) @ z])
        assert shapely.Polygon(uv).area == pytest.approx(600)
        q = g["orientation"]
        from scipy.spatial.transform import Rotation

        assert Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix() == pytest.approx(r, abs=1e-8)
        if g["overlap_a"] == 100:
            assert (ca >= lo).all() and (ca <= hi).all()
        if g["overlap_b"] == 100:
            assert (cb >= lo).all() and (cb <= hi).all()


@pytest.mark.parametrize("path", SAMPLE_FILES, ids=lambda p: p.stem)
def test_overlaps_match_an_independent_computation(path, sample_grasps):
    mesh = trimesh.load(path)
    grasps = sample_grasps[path.stem]
    rng = np.random.default_rng(0)
    pick = rng.choice(len(grasps), size=min(150, len(grasps)), replace=False)
    full = [i for i, g in enumerate(grasps) if g["overlap_a"] == 100 and g["overlap_b"] == 100]
    for i in sorted(set(pick.tolist()) | set(full[:50])):
        g = grasps[i]
        y = np.array(g["pose"])[:3, 1]
        got_a = independent_overlap(mesh, np.array(g["contact_a"]), -y)
        got_b = independent_overlap(mesh, np.array(g["contact_b"]), y)
        assert g["overlap_a"] == pytest.approx(got_a, abs=1e-4), g
        assert g["overlap_b"] == pytest.approx(got_b, abs=1e-4), g


def test_tilted_pair_has_grasps(sample_grasps):
    """object_3 has a pair of parallel faces that is not axis-aligned, with full grasps."""
    tilted = [g for g in sample_grasps["object_3"]
              if g["overlap_a"] == 100 and g["overlap_b"] == 100
              and np.abs(np.array(g["pose"])[:3, 1]).max() < 0.999]
    assert tilted


def test_box_grasps_count_exactly(tmp_path, store, registry):
    """A 40 x 60 x 80 box: on the 60 x 80 faces (40 apart) the 5 mm grid has 13 x 17
    centres, all inside; a 20 x 30 jaw fits at 0°/180° where |x| <= 20, |y| <= 25 (9 x 11
    centres) and at ±60°/±120° where its footprint (≈ 35.98 x 23.66) fits."""
    path = write_mesh(box_mesh((40, 60, 80)), tmp_path / "box.stl")
    rep = api.ingest(store, path, "jaw-20x30", registry=registry)
    grasps = api.query(store, part="box", min_overlap=100)
    on_x = [g for g in grasps if g["width"] == pytest.approx(40)]
    # footprint of a 20 x 30 jaw turned by 60°: half-extents (10cos60+15sin60, 10sin60+15cos60)
    hx, hy = 10 * 0.5 + 15 * np.sqrt(3) / 2, 10 * np.sqrt(3) / 2 + 15 * 0.5
    # the 60 x 80 face: its frame axes follow y (60) and z (80); centres on a 5 mm grid
    def fits(half_u, half_v):
        us = np.arange(-30, 30.001, 5)
        vs = np.arange(-40, 40.001, 5)
        return int((np.abs(us) <= 30 - half_u + 1e-9).sum() * (np.abs(vs) <= 40 - half_v + 1e-9).sum())
    # the face's frame maps (u, v) to (±y, ±z) or (±z, ±y); count both and take the one
    # the face's frame uses (it is axis-aligned either way)
    options = {
        2 * fits(10, 15) + 4 * fits(hx, hy),
        2 * fits(15, 10) + 4 * fits(hy, hx),
    }
    assert len(on_x) in options
    assert rep.suitable == len(grasps)
    assert rep.potential == sum(
        13 * 17 * 6 if sep == 40 else (9 * 17 if sep == 60 else 9 * 13) * 6 for sep in (40, 60, 80)
    )


def test_plate_with_a_hole_percentages(tmp_path, store, registry):
    """Overlaps near a hole equal the exact shapely areas of the jaw over the holed plate."""
    path = write_mesh(plate_with_hole(size=(100, 60), thickness=10, hole_radius=8, segments=48,
                                      hole_at=(10, 0)), tmp_path / "plate.stl")
    api.ingest(store, path, "jaw-20x30", run=RunSettings(store_min_overlap=0), registry=registry)
    grasps = api.query(store, part="plate", min_overlap=0)
    assert any(0 < g["overlap_a"] < 100 for g in grasps)
    mesh = trimesh.load(path)
    for g in grasps[:: max(1, len(grasps) // 200)]:
        y = np.array(g["pose"])[:3, 1]
        assert g["overlap_a"] == pytest.approx(independent_overlap(mesh, np.array(g["contact_a"]), -y), abs=1e-4)


@pytest.mark.parametrize("backend", ["fast", "vatti"])
def test_jobs_give_the_same_result_as_one(backend, registry):
    """Face pairs spread over two forked processes give exactly the one-process result."""
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part, compute_grasps

    geom = analyse_part(load_part(str(SAMPLES / "object_3.stl")), registry)
    grip, be = registry.get("gripper", "jaw-20x30"), registry.get("backend", backend)
    # with the contact patches and twist levers (about some centre of mass) too
    com = np.array([1.0, 2.0, 3.0])
    one = compute_grasps(geom, grip, be, jobs=1, moments=be, center_mass=com)
    two = compute_grasps(geom, grip, be, jobs=2, parallel_min=0, moments=be, center_mass=com)
    assert np.isfinite(one.candidates["twist_lever"]).all()
    assert (one.potential, one.suitable, one.clipped) == (two.potential, two.suitable, two.clipped)
    assert one.per_pair == two.per_pair
    for k in one.candidates:
        assert np.array_equal(one.candidates[k], two.candidates[k]), k
