"""Gripper-body collision checks (gripdb.body, gripdb.collision) against python-fcl.

The reference: an fcl BVH of the part against one ``fcl.Box`` per volume and grasp, plus
(because a mesh-vs-box test misses a box buried in a closed part) a winding-number test of
the box centre.  Grazing sandwich (``tol`` the check's tolerance; module docstring of
gripdb.collision): a volume that the reference finds colliding with every side pulled in by
``2 tol`` must collide in ours, and a volume ours finds colliding must collide in the
reference with every side pulled in by ``tol / 4``.  Penetration up to about ``tol`` is free.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES, SHARED_MESHES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gripdb.body import FINGER_A, FINGER_B, PALM, BodyMesh, GripperBody, effective_clearance
from gripdb.collision import PartSolid, collision_free, collision_mask, finger_b_depth
from gripdb.contours import Frame
from gripdb.errors import SettingsError
from gripdb.frames import grasp_frames

fcl = pytest.importorskip("fcl")

TOL = 1e-3
JAW = np.array([[-10, -15], [10, -15], [10, 15], [-10, 15]], float)
BITS = (FINGER_A, FINGER_B, PALM)


# -- the reference ---------------------------------------------------------------------


def winding_inside(vertices, faces, points, chunk=200_000):
    """Generalized winding number > 0.5 (closed mesh): ``(p,)`` bool."""
    tri = vertices[faces]
    out = np.zeros(len(points), dtype=bool)
    step = max(1, chunk // max(len(tri), 1))
    for k in range(0, len(points), step):
        p = points[k:k + step, None, None, :]
        a, b, c = (tri[None, :, i, :] - p[:, :, 0, :] for i in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("pti,pti->pt", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pti,pti->pt", a, b) * lc
               + np.einsum("pti,pti->pt", b, c) * la + np.einsum("pti,pti->pt", c, a) * lb)
        w = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
        out[k:k + step] = w > 0.5
    return out


class Reference:
    """fcl: the part's BVH built once; a box per volume per grasp."""

    def __init__(self, vertices, faces, closed):
        self.v, self.f, self.closed = vertices, faces, closed
        m = fcl.BVHModel()
        m.beginModel(len(vertices), len(faces))
        m.addSubModel(vertices.astype(np.float64), faces.astype(np.int32))
        m.endModel()
        self.obj = fcl.CollisionObject(m, fcl.Transform())

    def masks(self, frame_a, normal_b, offset_b, placements, jaw_a, jaw_b, body, opening_max,
              shrinks):
        """One mask per shrink (each box pulled in by it on every side)."""
        fr = grasp_frames(frame_a, normal_b, offset_b, placements)
        w = fr["width"]
        zb = finger_b_depth(frame_a, normal_b, offset_b, placements, jaw_b)
        c = effective_clearance(body, zb, opening_max)
        vols = body.volumes(jaw_a, jaw_b)
        out = np.zeros((len(shrinks), len(placements)), dtype=np.uint8)
        centres = []
        for k in range(len(placements)):
            rot = fr["pose"][k, :3, :3]
            for vol in vols:
                pts = vol.corners(0.5 * w[k], zb[k] - 0.5 * w[k], c[k])
                centre = fr["origin"][k] + rot @ (0.5 * (pts.min(axis=0) + pts.max(axis=0)))
                touched = False
                for i, shrink in enumerate(shrinks):
                    lo, hi = pts.min(axis=0) + shrink, pts.max(axis=0) - shrink
                    if np.any(hi <= lo):
                        continue
                    box = fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform(rot, centre))
                    if fcl.collide(self.obj, box, fcl.CollisionRequest(), fcl.CollisionResult()):
                        out[i, k] |= vol.bit
                    else:
                        touched = True
                if touched and self.closed:
                    centres.append((k, vol.bit, centre))
        if centres:
            # a box meeting no triangle is wholly inside or wholly outside: its centre says
            inside = winding_inside(self.v, self.f, np.array([c for _, _, c in centres]))
            for (k, bit, _), hit in zip(centres, inside, strict=True):
                if hit:
                    out[:, k] |= bit
        return out


def check_sandwich(ref, ours, args, body, opening_max=200.0):
    deep, shallow = ref.masks(*args, body, opening_max, shrinks=(2 * TOL, 0.25 * TOL))
    for bit in BITS:
        missed = np.flatnonzero((deep & bit) & ~(ours & bit))
        extra = np.flatnonzero((ours & bit) & ~(shallow & bit))
        assert len(missed) == 0, f"volume {bit}: reference collides deeper than 2 tol at {missed[:10]}"
        assert len(extra) == 0, f"volume {bit}: ours collides where the reference is free at {extra[:10]}"


# -- pairs and placements from gripdb's own pipeline -----------------------------------


def pipeline_jobs(path, units="mm"):
    from gripdb.mesh import load_part
    from gripdb.pipeline import analyse_part
    from gripdb.placement import potential_jobs
    from gripdb.plugins import get_registry
    from gripdb.settings import RunSettings

    reg = get_registry()
    part = load_part(str(path), units=units)
    geom = analyse_part(part, reg)
    grip = reg.get("gripper", "jaw-20x30")
    return part, grip, potential_jobs(geom, grip, RunSettings())


@pytest.fixture(scope="module")
def samples():
    return {name: pipeline_jobs(SAMPLES / f"{name}.stl") for name in ("object_1", "object_2", "object_3")}


@pytest.mark.parametrize("clearance", [0.0, 5.0])
@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_samples_agree_with_fcl(samples, name, clearance):
    part, grip, jobs = samples[name]
    body = GripperBody(finger_thickness=10, finger_length=40, palm_depth=30, clearance=clearance)
    solid = PartSolid.from_part(part)
    assert solid.closed
    ref = Reference(part.vertices, part.faces, solid.closed)
    n_hit = 0
    for job in jobs:
        args = (*job, grip.jaw_a, grip.finger_b)
        ours = collision_mask(solid, *args, body, grip.opening_max, TOL)
        check_sandwich(ref, ours, args, body, grip.opening_max)
        n_hit += int((ours != 0).sum())
    assert n_hit > 0  # the samples do have colliding grasps


SHARED = sorted(p.name for p in SHARED_MESHES.glob("*")) if SHARED_MESHES.exists() else []
UNITS = {"trimesh_ADIS16480.STL": "m", "trimesh_featuretype.STL": "in", "trimesh_featuretype.ply": "in"}


@pytest.mark.parametrize("name", [n for n in SHARED if n.lower().endswith((".stl", ".obj", ".ply"))]
                         or ["(absent)"])
def test_shared_meshes_agree_with_fcl(name):
    if name == "(absent)":
        pytest.skip("../shared/meshes is not present")
    from gripdb.errors import GripdbError

    try:
        part, grip, jobs = pipeline_jobs(SHARED_MESHES / name, units=UNITS.get(name, "mm"))
    except GripdbError as exc:
        pytest.skip(f"{name} does not load: {exc.message}")
    if not jobs:
        pytest.skip(f"{name} has no pairs in the gripper's range")
    body = GripperBody(10, 40, 30, clearance=2.0)
    solid = PartSolid.from_part(part)
    ref = Reference(part.vertices, part.faces, solid.closed)
    budget = 300 if len(part.faces) < 20_000 else 40
    rng = np.random.default_rng(0)
    sizes = np.array([len(j[3]) for j in jobs])
    take = np.minimum(sizes, np.maximum(1, (budget * sizes / sizes.sum()).astype(int)))
    for job, n in zip(jobs, take, strict=True):
        idx = np.sort(rng.choice(len(job[3]), n, replace=False))
        job = (*job[:3], job[3][idx])
        args = (*job, grip.jaw_a, grip.finger_b)
        # never widen the bins, so the sandwich holds on tilted pairs too
        ours = collision_mask(solid, *args, body, grip.opening_max, TOL, max_bins=None)
        check_sandwich(ref, ours, args, body, grip.opening_max)


# -- hand-made parts ---------------------------------------------------------------------


def mesh_of(man):
    m = man.to_mesh()
    return np.asarray(m.vert_properties, dtype=np.float64)[:, :3], np.asarray(m.tri_verts, dtype=np.int64)


def cube(lo, hi):
    import manifold3d as m3d

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m3d.Manifold.cube(list(hi - lo)).translate(list(lo))


def top_bottom(z_top, z_bottom=0.0):
    """Face A: the plane z = z_top (normal +z); face B: z = z_bottom (normal -z)."""
    return Frame.from_plane(np.array([0, 0, 1.0]), z_top), np.array([0, 0, -1.0]), -z_bottom


def run_both(man, frame, nb, ob, placements, body, jaw=JAW):
    v, f = mesh_of(man)
    solid = PartSolid(v, f)
    pl = np.asarray(placements, float).reshape(-1, 3)
    ours = collision_mask(solid, frame, nb, ob, pl, jaw, jaw, body, 200.0, TOL)
    check_sandwich(Reference(v, f, solid.closed), ours, (frame, nb, ob, pl, jaw, jaw), body)
    return ours


BODY = GripperBody(finger_thickness=10, finger_length=40, palm_depth=30)


def test_plate_near_edge_is_free_and_deep_inside_hits_the_palm():
    plate = cube([-100, -100, 0], [100, 100, 10])
    # angle 0: v along +Y, the palm at -Y; the pad's palm-side edge 1 mm beyond the edge
    got = run_both(plate, *top_bottom(10.0), [[0, -86, 0], [0, 0, 0]], BODY)
    assert got.tolist() == [0, PALM]


def test_pocket_floor_fingers_hit_the_walls():
    block = cube([-50, -50, 0], [50, 50, 40]) - cube([-20, -20, 20], [20, 20, 50])
    got = run_both(block, *top_bottom(20.0), [[0, 0, 0], [0, 0, np.pi / 2]], BODY)
    assert np.all(got & FINGER_A) and not np.any(got & FINGER_B)


def test_l_part_finger_behind_the_pad_hits_the_other_leg():
    ell = cube([0, -10, 0], [100, 10, 10]) + cube([0, -10, 0], [10, 10, 60])
    # angle -90°: v along +X, so the finger reaches back toward the upright leg
    got = run_both(ell, *top_bottom(10.0), [[30, 0, -np.pi / 2], [60, 0, np.pi / 2]], BODY)
    assert got.tolist() == [FINGER_A, 0]


def test_volume_wholly_inside_the_material():
    plate = cube([-100, -100, 0], [100, 100, 10])
    thin_palm = GripperBody(10, 40, 30, palm_thickness=4.0)  # y in [-2, 2]: inside the plate
    got = run_both(plate, *top_bottom(10.0), [[0, 0, 0], [0, -86, 0]], thin_palm)
    assert got.tolist() == [PALM, 0]


def test_open_mesh_sees_only_the_surface():
    plate = cube([-100, -100, 0], [100, 100, 10])
    v, f = mesh_of(plate)
    # drop the triangles of the top face: no longer closed
    keep = ~np.all(np.isclose(v[f][:, :, 2], 10.0), axis=1)
    solid = PartSolid(v, f[keep])
    assert not solid.closed
    thin_palm = GripperBody(10, 40, 30, palm_thickness=4.0)
    fr, nb, ob = top_bottom(10.0)
    pl = np.array([[0, 0, 0.0]])
    assert collision_mask(solid, fr, nb, ob, pl, JAW, JAW, thin_palm, 200.0)[0] == 0
    assert collision_mask(solid, fr, nb, ob, pl, JAW, JAW, BODY, 200.0)[0] == PALM


def test_clearance_is_capped_by_the_opening():
    # a bar 13..30 mm above face A, over the plate's edge region: finger A (t = 10) clears it
    # at contact, its pre-grasp sweep (c = 5: up to 15 mm) hits it, unless the gripper
    # cannot open that far (opening_max = w + 2: c_eff = 1)
    part = cube([-100, -100, 0], [100, 100, 10]) + cube([-100, -95, 23], [100, -80, 40])
    fr, nb, ob = top_bottom(10.0)
    v, f = mesh_of(part)
    solid = PartSolid(v, f)
    pl = np.array([[0, -86, 0.0]])  # the palm beyond the plate's edge
    body = GripperBody(10, 40, 30, clearance=5.0)
    assert collision_mask(solid, fr, nb, ob, pl, JAW, JAW, GripperBody(10, 40, 30), 200.0)[0] == 0
    assert collision_mask(solid, fr, nb, ob, pl, JAW, JAW, body, 200.0)[0] == FINGER_A
    assert collision_mask(solid, fr, nb, ob, pl, JAW, JAW, body, 12.0)[0] == 0
    run_both(part, fr, nb, ob, pl, body)


# -- hypothesis: touching, grazing, penetrating --------------------------------------


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    side=st.sampled_from(["u-", "u+", "v-", "z"]),
    depth=st.sampled_from([0.0, 0.4 * TOL, 2.5 * TOL, 0.5]),
    angle=st.sampled_from([0.0, np.pi / 2, np.pi, 3 * np.pi / 2, 0.3]),
    x=st.integers(-20, 20), y=st.integers(-20, 20),
    t=st.sampled_from([3.0, 10.0]),
)
def test_obstacle_touching_grazing_penetrating_finger_a(side, depth, angle, x, y, t):
    """An obstacle box placed against finger A's box from one side, entering it by
    ``depth``: free up to 0.4 tol, colliding from 2.5 tol (and the fcl sandwich)."""
    body = GripperBody(finger_thickness=t, finger_length=40, palm_depth=30)
    fr, nb, ob = top_bottom(10.0)
    vol = body.volumes(JAW, JAW)[0]
    u0, v0 = vol.footprint.min(axis=0)
    u1, v1 = vol.footprint.max(axis=0)
    # obstacle in grasp (u, Z, v) coordinates: Z = height above face A (finger at [0, t])
    if side == "u-":
        lo, hi = (u0 - 5 + depth, 2, v0 + 5), (u0 + depth, t - 2, v1 - 5)
    elif side == "u+":
        lo, hi = (u1 - depth, 2, v0 + 5), (u1 + 5 - depth, t - 2, v1 - 5)
    elif side == "v-":
        lo, hi = (u0 + 2, 2, v0 - 5 + depth), (u1 - 2, t - 2, v0 + depth)
    else:  # from above: over the finger's outer face
        lo, hi = (u0 + 2, t - depth, v0 + 5), (u1 - 2, t + 5 - depth, v1 - 5)
    c, s = np.cos(angle), np.sin(angle)

    def to_part(uzv):
        u, z, v = uzv
        return np.array([x + c * u - s * v, y + s * u + c * v, 10.0 + z])

    corners = np.array([to_part((a, b, d)) for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                        for d in (lo[2], hi[2])])
    import manifold3d as m3d

    obstacle = m3d.Manifold.hull_points(corners.tolist())
    plate = cube([-150, -150, 0], [150, 150, 10])
    part = plate + (obstacle + cube([-1, -1, -1], [1, 1, 1]).translate([0, 0, -500]))
    got = run_both(part, fr, nb, ob, [[x, y, angle]], body)
    if depth <= 0.4 * TOL:
        assert not got[0] & FINGER_A
    else:
        assert got[0] & FINGER_A


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(boxes=st.lists(st.tuples(st.integers(-8, 8), st.integers(-8, 8), st.integers(-4, 6),
                                st.integers(1, 6), st.integers(1, 6), st.integers(1, 6)),
                      min_size=1, max_size=4),
       pl=st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6), st.integers(0, 3)),
                   min_size=1, max_size=6),
       t=st.sampled_from([5.0, 10.0]), clearance=st.sampled_from([0.0, 3.0]))
def test_random_boxes_agree_with_fcl(boxes, pl, t, clearance):
    """A plate plus random boxes on a 5 mm grid (faces often coincide with the volumes'
    faces: touching and grazing are common) against the fcl sandwich."""
    part = cube([-60, -60, 0], [60, 60, 10])
    for bx, by, bz, sx, sy, sz in boxes:
        part = part + cube([5 * bx, 5 * by, 5 * bz], [5 * (bx + sx), 5 * (by + sy), 5 * (bz + sz)])
    placements = [[5 * a, 5 * b, k * np.pi / 2] for a, b, k in pl]
    body = GripperBody(finger_thickness=t, finger_length=20, palm_depth=10, clearance=clearance)
    run_both(part, *top_bottom(10.0), placements, body)


def test_tilted_face_b_uses_the_first_contact():
    # a wedge: top z = 10, bottom tilted by 0.5°; finger B sits where it first touches
    import manifold3d as m3d

    plate = cube([-100, -100, 0], [100, 100, 10])
    ang = np.radians(0.5)
    cutter = cube([-300, -300, -600], [300, 300, 0]).rotate([np.degrees(ang), 0, 0])
    wedge = plate - cutter.translate([0, 0, 0.5])
    assert isinstance(wedge, m3d.Manifold)
    v, f = mesh_of(wedge)
    solid = PartSolid(v, f)
    fr = Frame.from_plane(np.array([0, 0, 1.0]), 10.0)
    nb = np.array([0, np.sin(ang), -np.cos(ang)])
    ob = float(nb @ np.array([0, 0, 0.5]))
    pl = np.array([[x, y, a] for x in (-40, 0, 40) for y in (-40, 0, 40) for a in (0, np.pi / 2)])
    ours = collision_mask(solid, fr, nb, ob, pl, JAW, JAW, BODY, 200.0, TOL, max_bins=None)
    # deep in the plate the palm collides; finger B sits on its first contact with face B, so
    # across the slope (angle 90°) it is free, while at angle 0 its back (40 mm behind the
    # pad, where face B lies 0.35 mm further out) really does meet the material
    assert np.all(ours & PALM) and not np.any(ours & FINGER_A)
    assert np.all(ours[1::2] == PALM) and np.all(ours[0::2] & FINGER_B)
    check_sandwich(Reference(v, f, True), ours, (fr, nb, ob, pl, JAW, JAW), BODY)


# -- mesh bodies ---------------------------------------------------------------------------


def box_mesh(lo, hi):
    v, f = mesh_of(cube(lo, hi))
    return v, f


def test_mesh_body_equal_to_box_body():
    opening = 20.0
    t, length, depth = 10.0, 40.0, 30.0
    box_body = GripperBody(t, length, depth, palm_thickness=50.0)
    # meshes: finger A at y in [-m/2 - t, -m/2], x over the pad, z from -15 - L to 15
    fa = BodyMesh.from_arrays(*box_mesh([-10, -opening / 2 - t, -15 - length], [10, -opening / 2, 15]))
    palm = BodyMesh.from_arrays(*box_mesh([-10, -25, -15 - length - depth], [10, 25, -15 - length]))
    mesh_body = GripperBody(t, length, depth, finger_a_mesh=fa, palm_mesh=palm, mesh_opening=opening)
    for va, vb in zip(box_body.volumes(JAW), mesh_body.volumes(JAW), strict=True):
        assert np.allclose(np.sort(va.corners(7, 7, 2), axis=0), np.sort(vb.corners(7, 7, 2), axis=0))
    part = cube([-100, -100, 0], [100, 100, 10]) + cube([-30, 20, 0], [30, 40, 25])
    v, f = mesh_of(part)
    solid = PartSolid(v, f)
    fr, nb, ob = top_bottom(10.0)
    rng = np.random.default_rng(3)
    pl = np.column_stack([rng.uniform(-95, 95, (400, 2)), rng.uniform(0, 2 * np.pi, 400)])
    a = collision_mask(solid, fr, nb, ob, pl, JAW, JAW, box_body, 200.0)
    b = collision_mask(solid, fr, nb, ob, pl, JAW, JAW, mesh_body, 200.0)
    assert np.array_equal(a, b) and a.any() and (a == 0).any()
    # a smaller (and non-box: a hull with a chamfer) finger mesh is free wherever the box is
    small = BodyMesh.from_arrays(np.array(
        [[x, y, z] for x in (-9, 9) for y in (-opening / 2 - 8, -opening / 2) for z in (-50, 14)]
        + [[0, -opening / 2 - 4, -54.0]]))
    small_body = GripperBody(t, length, depth, palm_thickness=50.0, finger_a_mesh=small,
                             mesh_opening=opening)
    c = collision_mask(solid, fr, nb, ob, pl, JAW, JAW, small_body, 200.0)
    assert not np.any(c & ~a)
    assert collision_free(solid, fr, nb, ob, pl, JAW, JAW, small_body, 200.0).sum() >= (a == 0).sum()


# -- the body's own settings ------------------------------------------------------------


def test_definition_round_trip_and_stable_keys():
    fa = BodyMesh.from_arrays(*box_mesh([-10, -20, -55], [10, -10, 15]))
    body = GripperBody(8, 35, 25, clearance=3, finger_width=22, tcp=np.eye(4).tolist(),
                       finger_a_mesh=fa, mesh_opening=20)
    d = body.definition()
    import json

    again = GripperBody.from_definition(json.loads(json.dumps(d)))
    assert again.definition() == d
    assert list(d) == list(GripperBody().definition())
    assert np.allclose(BODY.tcp_matrix(JAW)[:3, 3], [0, 0, 15 + 40 + 30])


@pytest.mark.parametrize("kw", [
    {"finger_thickness": -1}, {"finger_thickness": float("nan")}, {"finger_length": 0},
    {"palm_depth": float("inf")}, {"clearance": -0.5}, {"finger_width": 0},
    {"palm_thickness": 2e4}, {"tcp": np.ones((4, 4)).tolist()}, {"tcp": [[1, 0], [0, 1]]},
    {"finger_thickness": "thick"},
])
def test_bad_body_settings_raise(kw):
    with pytest.raises(SettingsError):
        GripperBody(**kw)


def test_finger_mesh_needs_its_opening():
    fa = BodyMesh.from_arrays(*box_mesh([-10, -20, -55], [10, -10, 15]))
    with pytest.raises(SettingsError, match="opening"):
        GripperBody(finger_a_mesh=fa)
    with pytest.raises(SettingsError):
        BodyMesh.from_arrays(np.zeros((4, 3)))  # flat
    with pytest.raises(SettingsError):
        GripperBody.from_definition({"finger_thickness": 5, "bogus": 1})


@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_part_setup_rings_are_the_group_boundaries(name):
    """The compiled set-up: twins reverse their edges; each group's rings chain its edges
    whose twin lies in another group (or its triangles, for a small group), each once."""
    from gripdb.collision import _CHAIN_MIN
    from gripdb.mesh import load_part

    part = load_part(str(SAMPLES / f"{name}.stl"))
    solid = PartSolid.from_part(part)
    f = solid.faces
    ends = np.roll(f, -1, axis=1).reshape(-1)
    tw = solid._twin
    assert np.array_equal(tw[tw], np.arange(3 * len(f)))
    assert np.array_equal(f.reshape(-1)[tw], ends)
    g = solid._groups
    eg = np.repeat(g.tri_group, 3)
    rstart = np.cumsum(g.ring_sizes) - g.ring_sizes
    for r, (s, n) in enumerate(zip(rstart, g.ring_sizes, strict=True)):
        e = g.ring_eids[s:s + n]
        assert np.array_equal(g.ring_vids[s:s + n], f.reshape(-1)[e])
        assert np.array_equal(ends[e], np.roll(g.ring_vids[s:s + n], -1))  # a closed chain
        assert np.all(eg[e] == g.ring_group[r])
    for k in range(len(g.g_nt)):
        tris = g.tri_order[g.g_tstart[k]:g.g_tstart[k] + g.g_nt[k]]
        assert np.all(g.tri_group[tris] == k)
        edges = (3 * tris[:, None] + np.arange(3)).reshape(-1)
        if g.g_nt[k] > _CHAIN_MIN:
            edges = edges[eg[tw[edges]] != k]
        got = g.ring_eids[g.g_vstart[k]:g.g_vstart[k] + g.g_nv[k]]
        assert np.array_equal(np.sort(got), np.sort(edges))


def test_closedness_of_broken_meshes():
    v, f = mesh_of(cube([0, 0, 0], [10, 10, 10]))
    assert PartSolid(v, f).closed
    assert not PartSolid(v, f[:, ::-1]).closed  # wound inward
    assert not PartSolid(v, f[1:]).closed  # a hole
    assert not PartSolid(v, np.concatenate([f, f[:1]])).closed  # an edge used twice one way
    flip = f.copy()
    flip[0] = flip[0, ::-1]
    assert not PartSolid(v, flip).closed  # inconsistently wound
