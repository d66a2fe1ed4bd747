"""Resting poses (gripdb.poses): the toppling model, the table transform, top-down grasps."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import ROOT, SAMPLES
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from gripdb.contours import Frame
from gripdb.errors import InputError, SettingsError
from gripdb.frames import grasp_frames
from gripdb.mesh import load_part
from gripdb.poses import (
    PoseWarning,
    RestingPose,
    above_table,
    approach_angle_deg,
    down_in_part,
    pose_in_table,
    stable_poses,
    topdown_angles,
)

SAMPLE_FILES = ["object_1.stl", "object_2.stl", "object_3.stl"]


def _prism(profile, height) -> trimesh.Trimesh:
    """A prism: the 2-D ``profile`` (counter-clockwise) extruded along +z by manifold3d."""
    import manifold3d

    man = manifold3d.Manifold.extrude(manifold3d.CrossSection([np.asarray(profile, float)]), height)
    mesh = man.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts))


def _rect_solid_angle(a, b, d):
    """Solid angle of a 2a × 2b rectangle seen from distance d on its axis."""
    return 4 * np.arcsin(a * b / np.sqrt((a * a + d * d) * (b * b + d * d)))


def _check_pose_basics(poses):
    assert poses, "no pose"
    probs = np.array([p.probability for p in poses])
    assert probs.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(probs) <= 0)
    assert [p.index for p in poses] == list(range(len(poses)))
    for p in poses:
        t = p.transform
        assert t.shape == (4, 4)
        np.testing.assert_allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_array_equal(t[3], [0, 0, 0, 1])
        np.testing.assert_allclose(t[:3, :3] @ p.normal, [0, 0, -1], atol=1e-12)
        np.testing.assert_allclose(down_in_part(p), p.normal, atol=1e-12)


def _lowest_z(mesh_vertices, pose):
    return (mesh_vertices @ pose.transform[:3, :3].T + pose.transform[:3, 3])[:, 2].min()


def _support_check(vertices, pose, com, rel_tol=1e-5):
    """Independent stability check in the table frame: the COM's (x, y) is inside the convex
    hull of the points touching the table, which span an area (not an edge)."""
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    world = vertices @ pose.transform[:3, :3].T + pose.transform[:3, 3]
    assert world[:, 2].min() == pytest.approx(0.0, abs=1e-9 * diag)
    touching = world[world[:, 2] < rel_tol * diag, :2]
    assert len(touching) >= 3
    support = ConvexHull(touching)  # raises on collinear points: resting on an edge
    assert support.volume > 1e-6 * diag**2  # 2-D: volume is the area
    com_t = pose.transform[:3, :3] @ com + pose.transform[:3, 3]
    assert com_t[2] > 0
    inside = support.equations[:, :2] @ com_t[:2] + support.equations[:, 2]
    assert np.all(inside <= 1e-9 * diag)


# ------------------------------------------------------------------------------ the box


def test_box_six_poses_with_the_analytic_probabilities():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    poses = stable_poses(box.vertices, box.faces)
    _check_pose_basics(poses)
    assert len(poses) == 6
    normals = np.array([p.normal for p in poses])
    probs = np.array([p.probability for p in poses])
    # the two 40 × 30 faces first, then 40 × 20, then 30 × 20; opposite faces equal
    np.testing.assert_allclose(np.abs(normals[:2]), [[0, 0, 1]] * 2, atol=1e-12)
    np.testing.assert_allclose(np.abs(normals[2:4]), [[0, 1, 0]] * 2, atol=1e-12)
    np.testing.assert_allclose(np.abs(normals[4:]), [[1, 0, 0]] * 2, atol=1e-12)
    for i in (0, 2, 4):
        assert probs[i] == pytest.approx(probs[i + 1], abs=1e-12)
        np.testing.assert_allclose(normals[i], -normals[i + 1], atol=1e-12)
    # no facet topples on a box: each face keeps the solid angle it subtends from the centre
    expected = np.array([_rect_solid_angle(20, 15, 10), _rect_solid_angle(20, 10, 15),
                         _rect_solid_angle(15, 10, 20)]) / (4 * np.pi)
    np.testing.assert_allclose(probs[::2], expected, rtol=1e-12)
    for p in poses:
        assert p.com_source == "mesh"
        np.testing.assert_allclose(p.center_mass, 0.0, atol=1e-12)
        assert _lowest_z(box.vertices, p) == pytest.approx(0.0, abs=1e-12)
        # the COM straight above the table origin
        np.testing.assert_allclose(p.transform[:2, 3], 0.0, atol=1e-12)
    # resting on its bottom face needs no turn at all
    bottom = next(p for p in poses if p.normal[2] < -0.5)
    np.testing.assert_allclose(bottom.transform[:3, :3], np.eye(3), atol=0)
    assert bottom.transform[2, 3] == pytest.approx(10.0)


def test_box_off_the_origin_and_turned():
    rot = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])
    rot[:3, 3] = (100.0, -50.0, 7.0)
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0), transform=rot)
    poses = stable_poses(box.vertices, box.faces)
    _check_pose_basics(poses)
    assert len(poses) == 6
    ref = stable_poses(*(lambda b: (b.vertices, b.faces))(trimesh.creation.box((40.0, 30.0, 20.0))))
    np.testing.assert_allclose([p.probability for p in poses], [p.probability for p in ref],
                               rtol=1e-9)
    for p in poses:
        np.testing.assert_allclose(p.center_mass, rot[:3, 3], atol=1e-9)
        assert _lowest_z(box.vertices, p) == pytest.approx(0.0, abs=1e-9)
        _support_check(box.vertices, p, p.center_mass)


def test_tall_thin_box_lies_down():
    rod = trimesh.creation.box(extents=(10.0, 10.0, 100.0))
    poses = stable_poses(rod.vertices, rod.faces)
    _check_pose_basics(poses)
    lying = sum(p.probability for p in poses if abs(p.normal[2]) < 0.5)
    standing = sum(p.probability for p in poses if abs(p.normal[2]) > 0.5)
    assert lying > 50 * standing
    assert poses[0].normal[2] == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------------- wedges


def test_right_wedge_biggest_face_most_probable():
    # legs 40 (on y = 0) and 20 (on x = 0), hypotenuse 44.7; 30 deep: every face is stable
    wedge = _prism([(0, 0), (40, 0), (0, 20)], 30.0)
    poses = stable_poses(wedge.vertices, wedge.faces)
    _check_pose_basics(poses)
    assert len(poses) == 5
    hyp = np.array([1.0, 2.0, 0.0]) / np.sqrt(5.0)
    np.testing.assert_allclose(poses[0].normal, hyp, atol=1e-9)
    for p in poses:
        _support_check(wedge.vertices, p, p.center_mass)


def test_obtuse_wedge_topples_off_its_short_face():
    # the face from (40, 0) to (50, 10) leans out past the centroid (30, 3.33): resting on it
    # the part rolls over, so 4 poses remain and they carry its probability too
    wedge = _prism([(0, 0), (40, 0), (50, 10)], 30.0)
    poses = stable_poses(wedge.vertices, wedge.faces, threshold=0)
    _check_pose_basics(poses)
    assert len(poses) == 4
    short = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    assert all(p.normal @ short < 0.99 for p in poses)
    for p in poses:
        _support_check(wedge.vertices, p, p.center_mass)


def test_same_as_trimesh_where_networkx_is_installed():
    pytest.importorskip("networkx")
    for mesh in (_prism([(0, 0), (40, 0), (50, 10)], 30.0),
                 trimesh.creation.cylinder(radius=10.0, height=50.0, sections=16)):
        ours = stable_poses(mesh.vertices, mesh.faces, threshold=0)
        tf, probs = trimesh.poses.compute_stable_poses(mesh, center_mass=ours[0].center_mass)
        assert len(ours) == len(probs)
        theirs = -tf[:, 2, :3]  # their resting normals
        for p in ours:
            j = int(np.argmax(theirs @ p.normal))
            assert theirs[j] @ p.normal > 1 - 1e-9
            assert probs[j] == pytest.approx(p.probability, abs=1e-9)


# ------------------------------------------------------------- open and degenerate meshes


@pytest.mark.parametrize("name", ["object_1", "object_2", "object_3"])
def test_a_known_solid_centroid_gives_the_same_poses(name):
    """The centre of mass of the part's mass properties, handed in, is what the poses
    would integrate (to rounding); a point outside the hull is still refused for it."""
    from gripdb.security import mass_properties

    part = load_part(str(SAMPLES / f"{name}.stl"))
    own = stable_poses(part.vertices, part.faces, closed=True)
    com = mass_properties(part.vertices, part.faces, True).center_mass
    given = stable_poses(part.vertices, part.faces, closed=True, solid_centroid=com)
    assert [p.com_source for p in given] == ["mesh"] * len(own)
    assert [p.index for p in given] == [p.index for p in own]
    np.testing.assert_allclose([p.probability for p in given], [p.probability for p in own], atol=1e-9)
    np.testing.assert_allclose(given[0].center_mass, own[0].center_mass, atol=1e-9)
    far = np.asarray(com) + 1e4
    notes: list[str] = []
    hull = stable_poses(part.vertices, part.faces, closed=True, solid_centroid=far, notes=notes)
    assert {p.com_source for p in hull} == {"hull"} and "outside its convex hull" in notes[0]


def test_notes_take_the_warning_of_an_open_mesh(recwarn):
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    notes: list[str] = []
    poses = stable_poses(box.vertices, box.faces[:-2], notes=notes)
    assert {p.com_source for p in poses} == {"hull"}
    assert len(notes) == 1 and "not watertight" in notes[0]
    assert not [w for w in recwarn if issubclass(w.category, PoseWarning)]


def test_open_box_uses_the_hull_centroid_with_a_warning():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    closed = stable_poses(box.vertices, box.faces)
    faces = box.faces[:-2]  # one side missing
    with pytest.warns(PoseWarning, match="not watertight.*convex hull"):
        poses = stable_poses(box.vertices, faces)
    _check_pose_basics(poses)
    assert {p.com_source for p in poses} == {"hull"}
    np.testing.assert_allclose(poses[0].center_mass, 0.0, atol=1e-12)
    np.testing.assert_allclose([p.probability for p in poses],
                               [p.probability for p in closed], atol=1e-12)


def test_given_center_mass_moves_the_odds():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    low = stable_poses(box.vertices, box.faces, center_mass=[0.0, 0.0, -8.0])
    _check_pose_basics(low)
    assert low[0].com_source == "given"
    np.testing.assert_allclose(low[0].normal, [0, 0, -1], atol=1e-12)  # bottom-heavy
    top = next(p for p in low if p.normal[2] > 0.5)
    # every face is still stable: bottom and top keep the solid angles they subtend
    assert low[0].probability == pytest.approx(_rect_solid_angle(20, 15, 2) / (4 * np.pi))
    assert top.probability == pytest.approx(_rect_solid_angle(20, 15, 18) / (4 * np.pi))
    with pytest.raises(InputError, match="outside the part's convex hull"):
        stable_poses(box.vertices, box.faces, center_mass=[0.0, 0.0, 30.0])


@pytest.mark.parametrize("vertices, faces, match", [
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], "flat"),
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], [[0, 1, 2], [1, 2, 3]], "flat"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros((0, 3), int), "no triangles"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 5]], "outside"),
    ([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]], "non-finite"),
])
def test_degenerate_meshes_raise_input_error(vertices, faces, match):
    with pytest.raises(InputError, match=match):
        stable_poses(np.asarray(vertices, float), np.asarray(faces))


def test_thin_sheet_with_a_sliver_of_volume_is_flat():
    sheet = trimesh.creation.box(extents=(100.0, 100.0, 1e-7))
    with pytest.raises(InputError, match="flat"):
        stable_poses(sheet.vertices, sheet.faces)


@pytest.mark.parametrize("kwargs", [{"sigma": -1.0}, {"n_samples": 0}, {"threshold": 1.0},
                                    {"sigma": float("nan")}])
def test_bad_settings(kwargs):
    box = trimesh.creation.box(extents=(4.0, 3.0, 2.0))
    with pytest.raises(SettingsError):
        stable_poses(box.vertices, box.faces, **kwargs)


# ------------------------------------------------------------------ counting and sampling


def test_threshold_drops_rare_poses_and_renormalizes():
    cyl = trimesh.creation.cylinder(radius=10.0, height=50.0, sections=32)
    every = stable_poses(cyl.vertices, cyl.faces, threshold=0)
    assert len(every) == 34  # 32 sides and 2 ends
    few = stable_poses(cyl.vertices, cyl.faces, threshold=0.03)
    _check_pose_basics(few)
    assert len(few) == 2
    assert all(abs(p.normal[2]) == pytest.approx(1.0) for p in few)
    assert few[0].probability == pytest.approx(0.5, abs=1e-9)


def test_uncertain_center_of_mass_is_deterministic():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    a = stable_poses(box.vertices, box.faces, sigma=2.0, n_samples=16)
    b = stable_poses(box.vertices, box.faces, sigma=2.0, n_samples=16)
    _check_pose_basics(a)
    assert [p.probability for p in a] == [p.probability for p in b]
    nominal = stable_poses(box.vertices, box.faces)
    assert a[0].probability == pytest.approx(nominal[0].probability, abs=0.05)


def test_same_result_bit_for_bit():
    part = load_part(str(SAMPLES / "object_3.stl"))
    a = stable_poses(part.vertices, part.faces)
    b = stable_poses(part.vertices.copy(), part.faces.copy())
    assert len(a) == len(b)
    for p, q in zip(a, b, strict=True):
        assert p.probability == q.probability
        assert p.transform.tobytes() == q.transform.tobytes()
        assert p.normal.tobytes() == q.normal.tobytes()
    # and in another process
    code = (
        "import hashlib; from gripdb.mesh import load_part; from gripdb.poses import stable_poses\n"
        f"part = load_part({str(SAMPLES / 'object_3.stl')!r})\n"
        "h = hashlib.sha256()\n"
        "for p in stable_poses(part.vertices, part.faces):\n"
        "    h.update(p.transform.tobytes()); h.update(repr(p.probability).encode())\n"
        "print(h.hexdigest())\n"
    )
    import hashlib

    h = hashlib.sha256()
    for p in a:
        h.update(p.transform.tobytes())
        h.update(repr(p.probability).encode())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT)
    assert out.stdout.strip() == h.hexdigest()


def test_resting_pose_is_frozen():
    box = trimesh.creation.box(extents=(4.0, 3.0, 2.0))
    pose = stable_poses(box.vertices, box.faces)[0]
    assert isinstance(pose, RestingPose)
    with pytest.raises(dataclasses.FrozenInstanceError):
        pose.probability = 1.0
    with pytest.raises(ValueError):
        pose.transform[0, 0] = 2.0


# ----------------------------------------------------------------------------- samples


@pytest.mark.parametrize("name", SAMPLE_FILES)
def test_samples_rest_on_their_support_polygon(name):
    part = load_part(str(SAMPLES / name))
    poses = stable_poses(part.vertices, part.faces)
    _check_pose_basics(poses)
    # the centre of mass from trimesh, not from gripdb.poses
    com = trimesh.Trimesh(part.vertices, part.faces, process=False).center_mass
    for p in poses:
        assert p.com_source == "mesh"
        np.testing.assert_allclose(p.center_mass, com, atol=1e-6 * part.diagonal)
        _support_check(part.vertices, p, com)


# ------------------------------------------------------------------------- top-down grasps


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


vectors = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(
    lambda v: np.linalg.norm(v) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(normal=vectors, down=vectors, spin=st.floats(0, 2 * np.pi), tol=st.floats(0.01, 5.0))
def test_topdown_angle_points_as_straight_down_as_possible(normal, down, spin, tol):
    base = Frame.from_plane(_unit(normal), 0.0)
    c, s = np.cos(spin), np.sin(spin)  # any in-plane basis, not only the canonical one
    frame = Frame(origin=base.origin, e1=c * base.e1 + s * base.e2,
                  e2=-s * base.e1 + c * base.e2, normal=base.normal)
    d = _unit(down)
    theta = topdown_angles(frame, d, tol_deg=tol)
    dn = float(d @ frame.normal)
    assert (theta is None) == (abs(dn) > np.cos(np.radians(tol)))
    if theta is None:
        return
    assert 0.0 <= theta < 2 * np.pi
    z = grasp_frames(frame, -frame.normal, 10.0, np.array([[0.0, 0.0, theta]]))["z"][0]
    np.testing.assert_allclose(z, -np.sin(theta) * frame.e1 + np.cos(theta) * frame.e2)
    proj = _unit(d - dn * frame.normal)
    np.testing.assert_allclose(z, proj, atol=1e-9)
    # the angle to straight down is the elevation of `down` out of the plane …
    angle = approach_angle_deg(z[None], d)[0]
    assert angle == pytest.approx(np.degrees(np.arcsin(min(abs(dn), 1.0))), abs=1e-6)
    # … and no other placement angle does better
    sweep = np.linspace(0, 2 * np.pi, 3601)
    zs = -np.sin(sweep)[:, None] * frame.e1 + np.cos(sweep)[:, None] * frame.e2
    assert angle <= approach_angle_deg(zs, d).min() + 1e-9


def test_topdown_on_a_box_resting_on_its_side():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    poses = stable_poses(box.vertices, box.faces)
    side = next(p for p in poses if p.normal @ [0, -1, 0] > 0.5)  # resting on y = -15
    down = down_in_part(side)
    np.testing.assert_allclose(down, [0, -1, 0], atol=1e-12)
    # face A: x = +20, grasped across x; its plane is vertical in this pose
    frame = Frame.from_plane(np.array([1.0, 0.0, 0.0]), 20.0)
    theta = topdown_angles(frame, down)
    grasp = grasp_frames(frame, np.array([-1.0, 0.0, 0.0]), 20.0, np.array([[0.0, 0.0, theta]]))
    in_table = pose_in_table(grasp["pose"], side)
    np.testing.assert_allclose(in_table[0, :3, 2], [0, 0, -1], atol=1e-12)  # straight down
    np.testing.assert_allclose(in_table[0], side.transform @ grasp["pose"][0], atol=1e-12)
    assert approach_angle_deg(grasp["z"], down)[0] == pytest.approx(0.0, abs=1e-6)
    # the top face (y = +15) lies flat in this pose: no in-plane approach points down
    top = Frame.from_plane(np.array([0.0, 1.0, 0.0]), 15.0)
    assert topdown_angles(top, down) is None


def test_approach_angles_by_hand():
    down = np.array([0.0, 0.0, -2.0])
    z = np.array([[0, 0, -1], [1, 0, 0], [0, 0, 3], [0, 1, -1]], float)
    np.testing.assert_allclose(approach_angle_deg(z, down), [0, 90, 180, 45], atol=1e-12)
    assert approach_angle_deg(np.zeros((0, 3)), down).shape == (0,)


# ---------------------------------------------------------------------------- the table


def test_above_table_by_hand():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    bottom = next(p for p in stable_poses(box.vertices, box.faces) if p.normal[2] < -0.5)
    # the box's bottom (part z = -10) is the table (z = 0)
    pts = np.array([
        [[0, 0, 5], [10, 10, -10]],            # on the table: True
        [[0, 0, 5], [10, 10, -10 - 1e-7]],     # below, within tol: True
        [[0, 0, 5], [10, 10, -10 - 1e-3]],     # one point below: False
        [[0, 0, -50], [0, 0, -60]],            # all below: False
        [[0, 0, 100], [500, -500, 0]],         # well above, far out: True
    ], float)
    np.testing.assert_array_equal(above_table(pts, bottom), [True, True, False, False, True])
    np.testing.assert_array_equal(above_table(pts, bottom, tol=1e-2)[2], True)
    assert above_table(np.zeros((0, 8, 3)), bottom).shape == (0,)
    with pytest.raises(InputError, match=r"\(k, p, 3\)"):
        above_table(np.zeros((8, 3)), bottom)
    # upside down: the part's top (z = +10) is on the table
    top = next(p for p in stable_poses(box.vertices, box.faces) if p.normal[2] > 0.5)
    np.testing.assert_array_equal(
        above_table(np.array([[[0, 0, 10]], [[0, 0, 10.01]], [[0, 0, -10]]]), top),
        [True, False, True])


def test_pose_in_table_is_the_transform_applied():
    box = trimesh.creation.box(extents=(40.0, 30.0, 20.0))
    pose = stable_poses(box.vertices, box.faces)[3]
    rng = np.random.default_rng(1)
    grasps = np.tile(np.eye(4), (5, 1, 1))
    grasps[:, :3, 3] = rng.normal(size=(5, 3))
    out = pose_in_table(grasps, pose)
    assert out.shape == (5, 4, 4)
    for g, o in zip(grasps, out, strict=True):
        np.testing.assert_allclose(o, pose.transform @ g, atol=1e-12)
    # points: above_table agrees with pose_in_table's z
    pts = grasps[:, None, :3, 3]
    np.testing.assert_array_equal(above_table(pts, pose, tol=0), out[:, 2, 3] >= 0)


def _closed_cases(tmp_path):
    """Closed and open meshes, written as files and loaded as an ingest loads them."""
    box = trimesh.creation.box((40.0, 60.0, 80.0))
    holed = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)  # one triangle missing
    flipped = box.copy()
    flipped.faces[0] = flipped.faces[0][::-1]  # one triangle wound the other way: repaired
    two = trimesh.util.concatenate([box, trimesh.creation.box((10.0, 10.0, 10.0)).apply_translation((100, 0, 0))])
    sliver = trimesh.Trimesh(np.vstack([box.vertices, [[20.0, 30.0, 40.0]]]),
                             np.vstack([box.faces, [[0, 0, 8]]]), process=False)  # a degenerate triangle
    out = {}
    for name, mesh in (("box", box), ("holed", holed), ("flipped", flipped), ("two", two), ("sliver", sliver)):
        path = tmp_path / f"{name}.stl"
        mesh.export(path)
        out[name] = str(path)
    for name in ("object_1.stl", "object_2.stl", "object_3.stl"):
        out[name] = str(SAMPLES / name)
    return out


def test_a_parts_closed_flag_is_what_the_pose_check_finds(tmp_path):
    """``Part.closed`` (from the cleaning's edge counts) equals the poses' own check on the
    cleaned mesh, so the ingest may skip that check; and the poses are the same either way."""
    import warnings

    from gripdb.poses import PoseWarning, _closed

    seen = set()
    for name, path in _closed_cases(tmp_path).items():
        part = load_part(path)
        want = _closed(part.vertices, part.faces)
        assert part.closed is want, name
        if name == "flipped":  # the loader rewinds it: a closed solid again
            assert part.closed
        seen.add(want)
        with warnings.catch_warnings():  # an open mesh's poses warn: the hull's centroid
            warnings.simplefilter("ignore", PoseWarning)
            given = stable_poses(part.vertices, part.faces, closed=part.closed)
            found = stable_poses(part.vertices, part.faces)
        assert [(p.probability, p.com_source) for p in given] == [(p.probability, p.com_source) for p in found]
    assert seen == {True, False}
