"""Tests of the from-scratch Weiler–Atherton clipper against hand-computed areas and shapely.

shapely is the oracle here only; the module under test uses numpy and the standard library.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LinearRing, MultiPolygon, Polygon, box
from shapely.geometry.polygon import orient

from gripdb.clipping.base import ClippingBackend
from gripdb.clipping.weiler_atherton import (
    WeilerAthertonBackend,
    _orient_signs,
    intersection,
    intersection_area,
)
from gripdb.geometry import Region, place_many, signed_area

PROPERTY = settings(
    max_examples=500,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow],
)

# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def rect(x0, y0, x1, y1, ccw=True):
    r = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    return r if ccw else r[::-1].copy()


def ring(*pts, ccw=True):
    r = np.array(pts, dtype=np.float64)
    if (signed_area(r) > 0) != ccw:
        r = r[::-1].copy()
    return r


def nonzero_geom(rings):
    """shapely geometry of non-crossing rings read with the non-zero rule.

    Union of the outer rings minus the holes, applied from the largest ring to the smallest
    so that an island inside a hole is added back after its hole is cut.
    """
    g = Polygon()
    for r in sorted(rings, key=lambda r: -abs(signed_area(r))):
        g = g.union(Polygon(r)) if signed_area(r) > 0 else g.difference(Polygon(r))
    return g


def rings_of(geom):
    """Rings (outer CCW, holes CW) of a shapely (multi)polygon."""
    polys = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    out = []
    for p in polys:
        if p.is_empty:
            continue
        p = orient(p, 1.0)
        out.append(np.asarray(p.exterior.coords)[:-1].copy())
        out.extend(np.asarray(i.coords)[:-1].copy() for i in p.interiors)
    return out


def oracle_area(subject, clip):
    return nonzero_geom(subject).intersection(nonzero_geom(clip)).area


def check_rings(rings, subject, clip, tol):
    """The returned rings are simple, non-crossing, and equal the oracle's intersection."""
    for r in rings:
        assert r.ndim == 2 and r.shape[1] == 2 and len(r) >= 3
        assert LinearRing(r).is_simple, r
        assert Polygon(r).is_valid, r
    got = nonzero_geom(rings)
    want = nonzero_geom(subject).intersection(nonzero_geom(clip))
    assert got.is_valid
    assert got.area == pytest.approx(want.area, abs=tol)
    # a 0/1 winding number: the signed areas of the rings add up to the area
    assert sum(signed_area(r) for r in rings) == pytest.approx(want.area, abs=tol)
    assert got.symmetric_difference(want).area <= tol


# --------------------------------------------------------------------------------------
# hand-made cases with exact areas
# --------------------------------------------------------------------------------------

FACE = rect(0, 0, 100, 100)
JAW = rect(0, 0, 20, 30)  # the paper's 20 x 30 mm jaw
U_SHAPE = ring((0, 0), (60, 0), (60, 40), (40, 40), (40, 10), (20, 10), (20, 40), (0, 40))
L_SHAPE = ring((0, 0), (40, 0), (40, 10), (10, 10), (10, 40), (0, 40))
COMB = ring((0, 0), (70, 0), (70, 40), (60, 40), (60, 10), (50, 10), (50, 40), (40, 40),
            (40, 10), (30, 10), (30, 40), (20, 40), (20, 10), (10, 10), (10, 40), (0, 40))

CASES = {
    "jaw fully inside": ([FACE], [rect(40, 35, 60, 65)], 600.0),
    "half off the edge": ([FACE], [rect(90, 35, 110, 65)], 300.0),
    "half over a hole": ([FACE, rect(40, 30, 70, 70, ccw=False)], [rect(30, 35, 50, 65)], 300.0),
    "equal to the outline": ([rect(0, 0, 20, 30)], [rect(0, 0, 20, 30)], 600.0),
    "equal to the outline, other start vertex": (
        [rect(0, 0, 20, 30)], [np.roll(rect(0, 0, 20, 30), 2, axis=0)], 600.0),
    "equal to the outline with a hole": (
        [rect(0, 0, 20, 30), rect(5, 5, 10, 10, ccw=False)], [rect(0, 0, 20, 30)], 575.0),
    "equal to a hole": ([FACE, rect(10, 10, 30, 40, ccw=False)], [rect(10, 10, 30, 40)], 0.0),
    "hole inside the jaw": ([FACE, rect(45, 45, 55, 55, ccw=False)], [rect(40, 35, 60, 65)],
                            500.0),
    "jaw inside a hole": ([FACE, rect(20, 20, 80, 80, ccw=False)], [rect(30, 30, 50, 60)], 0.0),
    "jaw inside a hole, sharing an edge": (
        [FACE, rect(20, 20, 80, 80, ccw=False)], [rect(20, 30, 40, 60)], 0.0),
    "no overlap": ([FACE], [rect(200, 200, 220, 230)], 0.0),
    "face inside the jaw": ([rect(5, 5, 15, 25)], [rect(0, 0, 20, 30)], 200.0),
    "collinear shared edge inside": ([FACE], [rect(0, 10, 20, 40)], 600.0),
    "collinear shared edge outside": ([FACE], [rect(-20, 10, 0, 40)], 0.0),
    "collinear partial bottom edge": ([FACE], [rect(90, 0, 110, 30)], 300.0),
    "jaw in the corner": ([FACE], [rect(0, 0, 20, 30)], 600.0),
    "jaw straddling the corner": ([FACE], [rect(-10, -15, 10, 15)], 150.0),
    "jaw longer than a side, two shared edges": ([rect(0, 0, 20, 10)], [rect(0, -5, 20, 25)],
                                                  200.0),
    "vertex touching an edge from outside": (
        [FACE], [ring((100, 50), (120, 40), (130, 50), (120, 60))], 0.0),
    "vertex touching an edge from inside": (
        [FACE], [ring((100, 50), (80, 60), (70, 50), (80, 40))], 300.0),
    "face vertex on a jaw edge": (
        [ring((0, 0), (20, 0), (10, 30))], [rect(0, 30, 20, 60)], 0.0),
    "face vertex on a jaw edge, inside": (
        [ring((10, 10), (30, 30), (10, 50), (-10, 30))], [rect(10, 0, 40, 60)], 400.0),
    "vertex on vertex, diagonal": ([rect(0, 0, 10, 10)], [rect(10, 10, 30, 30)], 0.0),
    "jaw edges through face vertices": (
        [ring((0, 20), (20, 0), (40, 20), (20, 40))], [rect(0, 0, 40, 20)], 400.0),
    "rotated jaw through face vertices": (
        [rect(0, 0, 20, 20)], [ring((10, -10), (30, 10), (10, 30), (-10, 10))], 400.0),
    "jaw spanning a notch of a U": ([U_SHAPE], [rect(10, 5, 50, 25)], 500.0),
    "U with a hole": ([U_SHAPE, rect(5, 2, 15, 8, ccw=False)], [rect(10, 5, 50, 25)], 485.0),
    "U jaw equal to the notch": ([U_SHAPE], [rect(20, 10, 40, 40)], 0.0),
    "L face, L jaw equal": ([L_SHAPE], [L_SHAPE.copy()], 700.0),
    "L face, L jaw rotated 180 degrees": (
        [L_SHAPE], [ring((40, 40), (0, 40), (0, 30), (30, 30), (30, 0), (40, 0))], 200.0),
    "L with a hole": ([L_SHAPE, rect(2, 15, 8, 35, ccw=False)], [rect(-5, 5, 15, 25)], 165.0),
    "L with a hole, L jaw on it": (
        [L_SHAPE, rect(2, 15, 8, 35, ccw=False)], [L_SHAPE.copy()], 580.0),
    "comb": ([COMB], [rect(5, 5, 65, 25)], 750.0),
    "comb with a hole": ([COMB, rect(32, 3, 38, 7, ccw=False)], [rect(5, 5, 65, 25)], 738.0),
    "comb, jaw along the teeth tops": ([COMB], [rect(0, 40, 70, 50)], 0.0),
    "comb, jaw covering tooth gaps exactly": ([COMB], [rect(10, 10, 60, 40)], 600.0),
    "two outer rings": ([rect(0, 0, 10, 10), rect(20, 0, 30, 10)], [rect(5, 0, 25, 30)], 100.0),
    "two outer rings touching at a vertex": (
        [rect(0, 0, 10, 10), rect(10, 10, 20, 20)], [rect(5, 5, 15, 15)], 50.0),
    "hole touching the outline at a vertex": (
        [rect(0, 0, 20, 20), ring((10, 0), (15, 5), (10, 10), (5, 5), ccw=False)],
        [rect(0, 0, 20, 10)], 150.0),
    "two rings sharing an edge (non-zero union)": (
        [rect(0, 0, 10, 10), rect(10, 0, 20, 10)], [rect(5, 2, 15, 8)], 60.0),
    "two rings sharing part of an edge": (
        [rect(0, 0, 10, 10), rect(10, 2, 20, 6)], [rect(5, 0, 15, 8)], 60.0),
    "hole sharing an edge with the outline": (
        [rect(0, 0, 20, 20), rect(0, 5, 5, 10, ccw=False)], [rect(-5, 0, 10, 20)], 175.0),
    "island in a hole": (
        [FACE, rect(20, 20, 80, 80, ccw=False), rect(40, 40, 60, 60)], [rect(30, 30, 50, 60)],
        200.0),
    "jaw crossing a hole": ([FACE, rect(40, 40, 60, 60, ccw=False)], [rect(30, 45, 70, 55)],
                            200.0),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hand_made_area(name):
    subject, clip, want = CASES[name]
    assert oracle_area(subject, clip) == pytest.approx(want, abs=1e-9)  # the hand sums
    assert intersection_area(subject, clip) == pytest.approx(want, abs=1e-9)
    assert intersection_area(clip, subject) == pytest.approx(want, abs=1e-9)


@pytest.mark.parametrize("name", list(CASES))
def test_hand_made_rings(name):
    subject, clip, want = CASES[name]
    rings = intersection(subject, clip)
    check_rings(rings, subject, clip, 1e-9)
    if want == 0:
        assert rings == []


def test_shared_edge_intersection_has_no_slivers():
    rings = intersection([FACE], [rect(90, 0, 110, 30)])
    assert len(rings) == 1
    assert signed_area(rings[0]) == pytest.approx(300.0)


def test_touching_pieces_are_split_into_simple_rings():
    rings = intersection([rect(0, 0, 10, 10), rect(10, 10, 20, 20)], [rect(0, 0, 20, 20)])
    assert sorted(signed_area(r) for r in rings) == [100.0, 100.0]


def test_closed_rings_and_duplicate_vertices_accepted():
    face = np.vstack([FACE, FACE[:1]])  # explicitly closed
    jaw = np.array([[40, 35], [60, 35], [60, 35], [60, 65], [40, 65]], float)
    assert intersection_area([face], [jaw]) == pytest.approx(600.0)


def test_empty_inputs():
    assert intersection_area([], [JAW]) == 0.0
    assert intersection([FACE], []) == []


# --------------------------------------------------------------------------------------
# exact predicate
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [1.0, 1e-300, 1e-160, 1e120])
def test_orient_signs_exact_on_near_degenerate_points(scale):
    """Points rounded onto a line (orientation ~0 and hard), exact zeros, and scales where
    the products underflow, against rational arithmetic."""
    rng = np.random.default_rng(1)
    a = rng.uniform(-100, 100, (2000, 2)) * scale
    b = rng.uniform(-100, 100, (2000, 2)) * scale
    t = rng.uniform(-1, 2, 2000)
    c = a + t[:, None] * (b - a)
    c[::3] = a[::3] + 0.5 * (b[::3] - a[::3])
    c[1::5, 0] = 0.0
    got = _orient_signs(a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1])
    F = Fraction
    for i in range(len(a)):
        det = (F(b[i, 0]) - F(a[i, 0])) * (F(c[i, 1]) - F(a[i, 1])) - (
            F(b[i, 1]) - F(a[i, 1])) * (F(c[i, 0]) - F(a[i, 0]))
        assert got[i] == (det > 0) - (det < 0)


# --------------------------------------------------------------------------------------
# generated polygons (grid-snapped so that coincidences are common)
# --------------------------------------------------------------------------------------


@st.composite
def grid_region(draw):
    """Union of random grid triangles (quarter cells): concave, holes, 0/45/90 degree edges,
    several outer rings and rings touching at vertices all occur; coordinates are k/2."""
    n = draw(st.integers(3, 6))
    cell = draw(st.sampled_from([10.0, 20.0]))
    tris = []
    for i in range(n):
        for j in range(n):
            x0, y0, c = i * cell, j * cell, cell
            m = (x0 + c / 2, y0 + c / 2)
            quads = [((x0, y0), (x0 + c, y0)), ((x0 + c, y0), (x0 + c, y0 + c)),
                     ((x0 + c, y0 + c), (x0, y0 + c)), ((x0, y0 + c), (x0, y0))]
            mode = draw(st.sampled_from(["full", "full", "empty", "tri"]))
            if mode == "full":
                tris.append(box(x0, y0, x0 + c, y0 + c))
            elif mode == "tri":
                for q, keep in zip(quads, draw(st.lists(st.booleans(), min_size=4, max_size=4)),
                                   strict=True):
                    if keep:
                        tris.append(Polygon([q[0], q[1], m]))
    assume(tris)
    g = shapely.unary_union(tris)
    g = shapely.set_precision(g, 0.5)  # exact k/2 grid, drops rounding noise
    g = shapely.from_wkb(shapely.to_wkb(g))  # ... but without a precision model attached
    assume(not g.is_empty and g.is_valid and g.area > 0)
    return rings_of(g), g


@st.composite
def star_region(draw):
    """Star-shaped polygon on an integer grid with rectangular and triangular holes."""
    k = draw(st.integers(5, 14))
    cx, cy = 50, 50
    pts = set()
    for _ in range(k):
        ang = draw(st.floats(0, 2 * math.pi, allow_nan=False))
        rad = draw(st.integers(15, 50))
        pts.add((round(cx + rad * math.cos(ang)), round(cy + rad * math.sin(ang))))
    pts = sorted(pts, key=lambda p: math.atan2(p[1] - cy, p[0] - cx))
    assume(len(pts) >= 3)
    outer = Polygon(pts)
    assume(outer.is_valid and outer.area > 50)
    holes = []
    for _ in range(draw(st.integers(0, 3))):
        hx, hy = draw(st.integers(20, 80)), draw(st.integers(20, 80))
        w, h = draw(st.integers(2, 12)), draw(st.integers(2, 12))
        hole = box(hx, hy, hx + w, hy + h) if draw(st.booleans()) else Polygon(
            [(hx, hy), (hx + w, hy), (hx, hy + h)])
        if outer.buffer(-1).contains(hole) and all(hole.distance(o) > 0 for o in holes):
            holes.append(hole)
    g = Polygon(outer.exterior.coords, [h.exterior.coords for h in holes])
    assert g.is_valid
    return rings_of(g), g


@st.composite
def soup_region(draw, t_junctions=True):
    """The grid pieces of ``grid_region`` left as separate CCW rings -- squares, 2-cell
    rectangles (T-junctions with their neighbours) and quarter triangles -- which share
    whole or partial edges, like the triangles of a mesh face.  Non-zero rule: their union.
    """
    n = draw(st.integers(2, 5))
    c = 10.0
    pieces = []
    merged = set()
    for i in range(n):
        for j in range(n):
            if (i, j) in merged:
                continue
            x0, y0 = i * c, j * c
            modes = ["full", "wide", "empty", "tri"] if t_junctions else ["full", "empty", "tri"]
            mode = draw(st.sampled_from(modes))
            if mode == "wide" and i + 1 < n:
                merged.add((i + 1, j))
                pieces.append(rect(x0, y0, x0 + 2 * c, y0 + c))
            elif mode in ("full", "wide"):
                pieces.append(rect(x0, y0, x0 + c, y0 + c))
            elif mode == "tri":
                m = (x0 + c / 2, y0 + c / 2)
                corners = [(x0, y0), (x0 + c, y0), (x0 + c, y0 + c), (x0, y0 + c)]
                for k in range(4):
                    if draw(st.booleans()):
                        pieces.append(ring(corners[k], corners[(k + 1) % 4], m))
    assume(pieces)
    g = shapely.unary_union([Polygon(r) for r in pieces])
    return pieces, g


regions = st.one_of(grid_region(), star_region(), soup_region())
# a turned T-junction is no longer exact: the vertex lands 1e-15 off its neighbour's edge,
# the rings then overlap in slivers (winding number 2), outside the Region contract
turnable_regions = st.one_of(grid_region(), star_region(), soup_region(t_junctions=False))

JAWS = {
    "rect20x30": rect(-10, -15, 10, 15),
    "rect10x20": rect(0, 0, 10, 20),
    "L": ring((-10, -15), (10, -15), (10, -5), (0, -5), (0, 15), (-10, 15)),
}
jaws = st.sampled_from(list(JAWS))

QUARTER = [0.0, math.pi / 2, math.pi, 3 * math.pi / 2]


@st.composite
def placements(draw):
    """(x, y, angle): snapped grid positions and right angles half of the time."""
    if draw(st.booleans()):
        x = draw(st.integers(-2, 26)) * 5.0
        y = draw(st.integers(-2, 26)) * 5.0
        a = draw(st.sampled_from(QUARTER + [math.pi / 4]))
    else:
        x = draw(st.floats(-10, 130, allow_nan=False))
        y = draw(st.floats(-10, 130, allow_nan=False))
        a = draw(st.floats(0, 2 * math.pi, allow_nan=False))
    return (x, y, a)


def place_exact(jaw, x, y, quarter):
    """Jaw turned by quarter * 90 degrees without rounding (integer grid stays exact)."""
    u, v = jaw[:, 0], jaw[:, 1]
    uv = [(u, v), (-v, u), (-u, -v), (v, -u)][quarter % 4]
    return np.stack([uv[0] + x, uv[1] + y], axis=1)


@st.composite
def exact_jaws(draw):
    jaw = JAWS[draw(jaws)]
    x = draw(st.integers(-4, 52)) * 2.5
    y = draw(st.integers(-4, 52)) * 2.5
    return place_exact(jaw, x, y, draw(st.integers(0, 3)))


@PROPERTY
@given(regions, exact_jaws())
def test_area_matches_shapely_exact_degenerate(region, jaw):
    rings, g = region
    want = g.intersection(Polygon(jaw)).area
    tol = 1e-6 * abs(signed_area(jaw))
    assert intersection_area(rings, [jaw]) == pytest.approx(want, abs=tol)
    assert intersection_area([jaw], rings) == pytest.approx(want, abs=tol)


@PROPERTY
@given(regions, jaws, placements())
def test_area_matches_shapely_placed(region, jaw_name, pl):
    rings, g = region
    jaw = place_many(JAWS[jaw_name], np.array([pl]))[0]
    want = g.intersection(Polygon(jaw)).area
    tol = 1e-6 * abs(signed_area(jaw))
    assert intersection_area(rings, [jaw]) == pytest.approx(want, abs=tol)


@PROPERTY
@given(regions, st.one_of(exact_jaws(), st.builds(
    lambda name, pl: place_many(JAWS[name], np.array([pl]))[0], jaws, placements())))
def test_intersection_rings_are_valid(region, jaw):
    rings, g = region
    tol = 1e-6 * abs(signed_area(jaw))
    out = intersection(rings, [jaw])
    check_rings(out, rings, [jaw], tol)
    out = intersection([jaw], rings)
    check_rings(out, [jaw], rings, tol)


@PROPERTY
@given(turnable_regions, jaws, placements(), st.floats(0, 2 * math.pi), st.booleans())
def test_near_degenerate_rotated_frame(region, jaw_name, pl, theta, rings_too):
    """The same scenes turned by an arbitrary angle: coincidences become *near*-coincidences
    (edges crossing at ~1e-16 rad, vertices 1e-15 off an edge), which must not upset the
    topology."""
    rings, _ = region
    frame = np.array([[3.25, -7.5, theta]])
    rrings = [place_many(r, frame)[0] for r in rings]
    x, y, a = pl
    c, s = math.cos(theta), math.sin(theta)
    p = np.array([[3.25 + c * x - s * y, -7.5 + s * x + c * y, a + theta]])
    jaw = place_many(JAWS[jaw_name], p)[0]
    want = nonzero_geom(rrings).intersection(Polygon(jaw)).area
    tol = 1e-6 * abs(signed_area(jaw))
    assert intersection_area(rrings, [jaw]) == pytest.approx(want, abs=tol)
    got = WeilerAthertonBackend().overlap_areas(Region(rings=rrings), JAWS[jaw_name], p)
    assert got[0] == pytest.approx(want, abs=tol)
    if rings_too:
        check_rings(intersection(rrings, [jaw]), rrings, [jaw], tol)


@settings(PROPERTY, max_examples=120)
@given(regions, regions)
def test_region_against_region(r1, r2):
    """Two concave polygons with holes (both many-ringed), as in the 'extended' algorithm."""
    (rings1, g1), (rings2, g2) = r1, r2
    shift = np.array([7.5, 2.5])
    rings2 = [r + shift for r in rings2]
    g2 = shapely.affinity.translate(g2, *shift)
    want = g1.intersection(g2).area
    tol = 1e-9 * max(g1.area, g2.area)
    assert intersection_area(rings1, rings2) == pytest.approx(want, abs=tol)
    check_rings(intersection(rings1, rings2), rings1, rings2, tol)


# --------------------------------------------------------------------------------------
# the backend
# --------------------------------------------------------------------------------------


def test_backend_attributes():
    b = WeilerAthertonBackend()
    assert isinstance(b, ClippingBackend)
    assert b.name == "weiler-atherton"
    assert b.exact is True
    assert b.description and "\n" not in b.description
    assert b.unavailable_reason() is None


def test_backend_hand_made():
    region = Region(rings=[FACE, rect(40, 30, 70, 70, ccw=False)])
    p = np.array([
        [35, 50, 0.0],             # x 25..45 over the hole edge x = 40: 5 x 30 off
        [10, 15, 0.0],             # inside, at the corner
        [100, 50, 0.0],            # half off the right edge
        [55, 50, 0.0],             # inside the hole (x 45..65, y 35..65)
        [500, 500, 0.3],           # far away
        [50, 50, math.pi / 2],     # 30 x 20 across the hole edge x = 40
        [10, 10, math.pi / 4],
    ])
    got = WeilerAthertonBackend().overlap_areas(region, JAWS["rect20x30"], p)
    assert got.dtype == np.float64 and got.shape == (len(p),)
    jaws_placed = place_many(JAWS["rect20x30"], p)
    g = nonzero_geom(region.rings)
    want = [g.intersection(Polygon(j)).area for j in jaws_placed]
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(got[:5], [450.0, 600.0, 300.0, 0.0, 0.0], atol=1e-9)


def test_backend_empty_and_clockwise_jaw():
    region = Region(rings=[FACE])
    b = WeilerAthertonBackend()
    assert b.overlap_areas(region, JAW, np.zeros((0, 3))).shape == (0,)
    got = b.overlap_areas(region, JAW[::-1], np.array([[40, 40, 0.0], [95, 40, 0.0]]))
    np.testing.assert_allclose(got, [600.0, 150.0])


@settings(PROPERTY, max_examples=150)
@given(regions, jaws, st.lists(placements(), min_size=1, max_size=25))
def test_backend_batch_matches_shapely(region, jaw_name, pls):
    rings, g = region
    jaw = JAWS[jaw_name]
    p = np.array(pls, dtype=np.float64)
    got = WeilerAthertonBackend().overlap_areas(Region(rings=rings), jaw, p)
    placed = place_many(jaw, p)
    want = shapely.area(shapely.intersection(g, shapely.polygons(placed)))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * abs(signed_area(jaw)))


def wavy_face():
    """A ~200-vertex curved face with four elliptical holes (the benchmark face)."""
    t = np.linspace(0, 2 * np.pi, 160, endpoint=False)
    r = 100 + 12 * np.sin(7 * t) + 5 * np.cos(13 * t)
    rings = [np.stack([r * np.cos(t), r * np.sin(t)], axis=1)]
    s = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    for cx, cy in [(40, 0), (-40, 0), (0, 45), (0, -45)]:
        rings.append(np.stack([cx + 12 * np.cos(s), cy + 8 * np.sin(s)], axis=1)[::-1].copy())
    return rings


def test_backend_paper_grid_on_curved_face():
    """The paper's sweep (5 mm grid, 6 rotations every 60 degrees) with the 20 x 30 jaw."""
    rings = wavy_face()
    xs = np.arange(-115, 116, 10.0)
    p = np.array([(x, y, a) for x in xs for y in xs for a in np.deg2rad([0, 60, 120, 180, 240, 300])])
    jaw = JAWS["rect20x30"]
    got = WeilerAthertonBackend().overlap_areas(Region(rings=rings), jaw, p)
    want = shapely.area(shapely.intersection(nonzero_geom(rings), shapely.polygons(place_many(jaw, p))))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * 600)
    full, empty = np.isclose(got, 600), np.isclose(got, 0)
    assert full.any() and empty.any() and (~full & ~empty).any()


def test_backend_cache_reused():
    region = Region(rings=[FACE])
    b = WeilerAthertonBackend()
    b.overlap_areas(region, JAW, np.array([[50, 50, 0.0]]))
    prep = region.cache["weiler-atherton"]
    b.overlap_areas(region, JAW, np.array([[60, 50, 0.0]]))
    assert region.cache["weiler-atherton"] is prep
