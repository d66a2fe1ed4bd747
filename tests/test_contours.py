"""Contour extraction: rings, orientation, holes."""

import numpy as np
import pytest
from conftest import plate_with_hole, regular_polygon_area, write_mesh

from gripdb.contours import Frame, boundary_edges, string_rings
from gripdb.geometry import signed_area
from gripdb.mesh import load_part
from gripdb.pipeline import analyse_part
from gripdb.placement import project_region


def test_plate_hole_ring_on_both_faces(tmp_path, registry):
    r, n = 10.0, 32
    part = load_part(write_mesh(plate_with_hole(hole_radius=r, segments=n), tmp_path / "p.stl"))
    geom = analyse_part(part, registry)
    zs = [s for s in geom.surfaces if abs(s.normal[2]) > 0.99]
    assert len(zs) == 2
    hole = regular_polygon_area(r, n)
    for s in zs:
        rings = geom.regions[s.index].rings
        areas = sorted(signed_area(x) for x in rings)
        assert len(rings) == 2
        # binary STL keeps float32 coordinates: the circle is exact to ~1e-7
        assert areas[0] == pytest.approx(-hole, rel=1e-6)  # the hole runs clockwise
        assert areas[1] == pytest.approx(100 * 60, rel=1e-12)  # the outline counter-clockwise
        assert geom.regions[s.index].area == pytest.approx(6000 - hole, rel=1e-9)
    # face B projected into face A's frame keeps the orientation convention and the area
    p = geom.pairs[[q.separation for q in geom.pairs].index(pytest.approx(10))]
    proj = project_region(geom.regions[p.b], geom.frames[p.b], geom.frames[p.a])
    assert proj.area == pytest.approx(6000 - hole, rel=1e-8)
    assert sorted(signed_area(x) > 0 for x in proj.rings) == [False, True]


def test_frame_is_right_handed_and_axis_aligned():
    for n in np.eye(3).tolist() + (-np.eye(3)).tolist() + [[1, 2, 3]]:
        f = Frame.from_plane(np.array(n, float), 5.0)
        assert np.cross(f.e1, f.e2) == pytest.approx(f.normal)
        assert f.to_2d(f.to_3d(np.array([[1.5, -2.0]]))) == pytest.approx(np.array([[1.5, -2.0]]))
    up = Frame.from_plane(np.array([0, 0, 1.0]), 0)
    assert up.e1 == pytest.approx([1, 0, 0]) and up.e2 == pytest.approx([0, 1, 0])


def test_rings_touching_at_a_vertex_stay_apart():
    # two squares sharing the corner (1, 1): a pinch vertex with two edges out
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 1], [2, 2], [1, 2]], float)
    tris = np.array([[0, 1, 2], [0, 2, 3], [2, 4, 5], [2, 5, 6]])
    rings = string_rings(boundary_edges(tris), pts)
    assert sorted(len(r) for r in rings) == [4, 4]
    assert all(signed_area(pts[r]) == pytest.approx(1.0) for r in rings)


def test_hole_touching_the_outline_at_a_vertex_is_a_hole():
    # a 2 x 2 square with a triangular hole whose corner touches the outline at (2, 0)
    pts = np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 0.5], [1.5, 1.0]], float)
    import shapely

    outer = shapely.Polygon(pts[:4])
    hole = shapely.Polygon(pts[[1, 4, 5]])
    region = outer.difference(hole)
    tris = shapely.constrained_delaunay_triangles(region)
    # rebuild vertex ids from the triangulation, wound counter-clockwise
    ids, faces = {}, []
    for t in tris.geoms:
        c = np.asarray(t.exterior.coords)[:3]
        if signed_area(c) < 0:
            c = c[::-1]
        faces.append([ids.setdefault(tuple(p), len(ids)) for p in c])
    coords = np.array(list(ids))
    rings = string_rings(boundary_edges(np.array(faces)), coords)
    areas = sorted(signed_area(coords[r]) for r in rings)
    assert len(rings) == 2
    assert areas[0] == pytest.approx(-hole.area)
    assert areas[1] == pytest.approx(4.0)


def _simplify_one_ring(r, eps):
    """The per-ring loop :func:`gripdb.contours.simplify_rings` batches (its reference)."""
    while len(r) > 3:
        prev, nxt = np.concatenate((r[-1:], r[:-1])), np.concatenate((r[1:], r[:1]))
        seg = nxt - prev
        length = np.linalg.norm(seg, axis=1)
        cross = np.abs(seg[:, 0] * (r[:, 1] - prev[:, 1]) - seg[:, 1] * (r[:, 0] - prev[:, 0]))
        dev = cross / np.where(length > 0, length, 1.0)
        t = np.einsum("ij,ij->i", r - prev, seg) / np.where(length > 0, length**2, 1.0)
        drop = (dev <= eps) & (t > 0) & (t < 1)
        if not drop.any():
            break
        idx = np.flatnonzero(drop)
        starts = np.ones(len(idx), dtype=bool)
        starts[1:] = np.diff(idx) > 1
        keep_drop = (idx - idx[starts][np.cumsum(starts) - 1]) % 2 == 0
        if len(idx) > 1 and idx[0] == 0 and idx[-1] == len(r) - 1:
            keep_drop[-1] = False
        mask = np.ones(len(r), dtype=bool)
        mask[idx[keep_drop]] = False
        r = r[mask]
    return r


@pytest.mark.parametrize("eps", [1e-9, 1e-3])
def test_simplify_rings_is_each_ring_simplified_alone(eps):
    from gripdb.contours import simplify_rings

    rng = np.random.default_rng(7)
    rings = [np.zeros((0, 2)), np.array([[0.0, 0], [1, 0], [1, 1]])]
    for _ in range(300):
        k = int(rng.integers(3, 7))
        corners = np.c_[np.cos(np.sort(rng.uniform(0, 2 * np.pi, k))), np.sin(np.sort(rng.uniform(0, 2 * np.pi, k)))]
        pts = [a + s * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True)
               for s in np.linspace(0, 1, int(rng.integers(1, 12)), endpoint=False)]
        r = np.roll(np.array(pts) * rng.uniform(0.1, 100), int(rng.integers(0, len(pts))), axis=0)
        rings.append(r + rng.normal(0, 1e-7, r.shape) if rng.random() < 0.2 else r)
    got = simplify_rings(rings, eps)
    for r, g in zip(rings, got, strict=True):
        want = _simplify_one_ring(r, eps)
        assert np.array_equal(g, want) and g.dtype == want.dtype
        assert (g is r) == (want is r)  # a ring that loses nothing is the one given
