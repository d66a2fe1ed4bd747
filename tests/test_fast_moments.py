"""Contact-patch moments of the ``fast`` backend (``FastBackend.patch_moments``) against an
oracle computed independently of the kernel.

The oracle: shapely's intersection of the placed jaw and the region, brought into the
jaw's frame, then

* the polynomial moments (1, u, v, u², v², uv) from shapely's constrained Delaunay
  triangulation of it, by the exact per-triangle formulas, and
* ∫∫ r dA by quadrature: each triangle is split at the origin into the signed triangles
  (0, p, q) of its edges, and on (0, p, q) the Duffy substitution x = s (p + t (q - p))
  makes the integral exactly cross(p, q) / 3 · ∫_0^1 |p + t (q - p)| dt, a smooth 1-D
  integral taken by scipy's adaptive ``quad`` (split at the point closest to the origin)
  to ~1e-12.  The interior edges of the triangulation cancel, so the sum runs over the
  patch's boundary edges only (the same number, fewer quadratures).
"""

import warnings

import numpy as np
import pytest
import shapely
from geometries import L_JAW, RECT_JAW, placements, region_from_shapely, regions, shapely_of
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import IntegrationWarning, quad

from gripdb.clipping.fast import (
    FastBackend,
    edge_integrals,
    edge_moments,
    jaw_moments,
    jaw_trapezoids,
)
from gripdb.geometry import Region, place

pytestmark = pytest.mark.skipif(FastBackend().missing() is not None, reason="kernel not built")

PROPERTY = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def _ngon(n, r, phase=0.0):
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


TRI_JAW = np.array([[-8.0, -6.0], [12.0, -4.0], [-2.0, 11.0]])
JAWS = {"rect": RECT_JAW, "L": L_JAW, "triangle": TRI_JAW, "32-gon": _ngon(32, 9.0, 0.1)}
#: grid cells and small-ring limits of ``test_fast``: none may change a moment
VARIANTS = [FastBackend(), FastBackend(cell=0.25), FastBackend(cell=3.0), FastBackend(ring=0.0),
            FastBackend(cell=0.5, ring=100.0)]
#: polynomial degree of each moment (1, u, v, u², v², uv, r): the scale of its tolerance
DEGREE = np.array([0, 1, 1, 2, 2, 2, 1])


# --- the oracle ---------------------------------------------------------------------------


def _triangle_moments(tri: np.ndarray) -> np.ndarray:
    """Exact polynomial moments (1, u, v, u², v², uv) of a triangle, |area|-weighted."""
    (xa, ya), (xb, yb), (xc, yc) = tri
    area = abs((xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)) / 2
    return area * np.array([
        1.0,
        (xa + xb + xc) / 3,
        (ya + yb + yc) / 3,
        (xa * xa + xb * xb + xc * xc + xa * xb + xa * xc + xb * xc) / 6,
        (ya * ya + yb * yb + yc * yc + ya * yb + ya * yc + yb * yc) / 6,
        (2 * (xa * ya + xb * yb + xc * yc) + xa * yb + xb * ya + xa * yc + xc * ya
         + xb * yc + xc * yb) / 12,
    ])


def _fan_r(p: np.ndarray, q: np.ndarray) -> float:
    """∫∫ r dA over the signed triangle (0, p, q), by quadrature (module docstring)."""
    cross = p[0] * q[1] - p[1] * q[0]
    d = q - p
    if cross == 0.0 or d @ d == 0.0:  # through the origin, or an edge below 1e-160 long
        return 0.0
    t_star = float(np.clip(-(p @ d) / (d @ d), 0.0, 1.0))
    pts = [t_star] if 0.0 < t_star < 1.0 else None
    with warnings.catch_warnings():
        # quad's "roundoff error detected": the integral is then at machine precision
        warnings.simplefilter("ignore", IntegrationWarning)
        val, _ = quad(lambda t: float(np.hypot(*(p + t * d))), 0.0, 1.0, points=pts,
                      epsabs=0.0, epsrel=1e-12, limit=200)
    return cross / 3.0 * val


def _polygons(geom):
    if isinstance(geom, shapely.Polygon):
        return [geom] if not geom.is_empty else []
    if hasattr(geom, "geoms"):
        return [p for g in geom.geoms for p in _polygons(g)]
    return []


def _triangles(poly):
    """shapely's constrained Delaunay triangles of a polygon.  GEOS's triangulator gives
    up on some slivers an intersection leaves (two jaw and region edges 1e-15 apart, from
    the rotation's rounding); for those, the Delaunay triangles of its vertices whose
    centroid lies in it (exact for a convex polygon, and a sliver's whole area is ~1e-14)."""
    try:
        return shapely.constrained_delaunay_triangles(poly).geoms
    except shapely.errors.GEOSException:
        tris = shapely.delaunay_triangles(poly).geoms
        return [t for t in tris if poly.covers(t.centroid)]


def oracle_moments_of(geom) -> np.ndarray:
    """The 7 moments of a shapely (multi)polygon about the origin."""
    out = np.zeros(7)
    for poly in _polygons(geom):
        for tri in _triangles(poly):
            out[:6] += _triangle_moments(np.asarray(tri.exterior.coords)[:3])
        poly = shapely.geometry.polygon.orient(poly, 1.0)  # exterior CCW, holes CW
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)
            out[6] += sum(_fan_r(c[i], c[i + 1]) for i in range(len(c) - 1))
    return out


def to_jaw_frame(geom, placement):
    x, y, a = placement
    c, s = np.cos(a), np.sin(a)
    m = np.array([[c, -s], [s, c]])  # row @ m = R(-a) row
    return shapely.transform(geom, lambda pts: (pts - (x, y)) @ m)


def oracle_patch_moments(region: Region, jaw, pl) -> np.ndarray:
    poly = shapely_of(region)
    out = np.zeros((len(pl), 7))
    for i, p in enumerate(pl):
        patch = shapely.intersection(poly, shapely.Polygon(place(jaw, p)))
        out[i] = oracle_moments_of(to_jaw_frame(patch, p))
    return out


def tolerance(jaw) -> np.ndarray:
    """1e-9 of the jaw's own moment, at least 1e-9 × area × size^degree."""
    full = oracle_moments_of(shapely.Polygon(jaw))
    size = float(np.ptp(jaw, axis=0).max())
    return 1e-9 * np.maximum(np.abs(full), full[0] * size ** DEGREE)


def check(region, jaw, pl, backend=None):
    backend = backend or FastBackend()
    got = backend.patch_moments(region, jaw, pl)
    assert got.shape == (len(pl), 7) and got.dtype == np.float64
    # column 0 is overlap_areas, bit for bit
    np.testing.assert_array_equal(got[:, 0], backend.overlap_areas(region, jaw, pl))
    want = oracle_patch_moments(region, jaw, pl)
    err = np.abs(got - want)
    tol = tolerance(jaw)
    assert (err <= tol).all(), (err / tol).max(axis=0)
    return got


# --- strategies ---------------------------------------------------------------------------


@st.composite
def rotated_regions(draw):
    """A region of ``geometries.regions`` (grid boxes, holes), rotated by a random angle
    about a random point, or a blob: a buffered union of random triangles and boxes with
    a hole."""
    if draw(st.booleans()):
        region = draw(regions())
        if draw(st.booleans()):
            return region
        geom = shapely.affinity.rotate(shapely_of(region), draw(st.floats(0, 360)),
                                       origin=(draw(st.floats(-20, 20)), draw(st.floats(-20, 20))))
        return region_from_shapely(shapely.make_valid(geom))
    parts = []
    for _ in range(draw(st.integers(1, 4))):
        x, y = draw(st.floats(-40, 30)), draw(st.floats(-40, 30))
        w, h = draw(st.floats(5, 40)), draw(st.floats(5, 40))
        if draw(st.booleans()):
            parts.append(shapely.box(x, y, x + w, y + h))
        else:
            parts.append(shapely.Polygon([(x, y), (x + w, y + draw(st.floats(-10, 10))), (x, y + h)]))
    geom = shapely.union_all(parts).buffer(draw(st.floats(0.5, 4)), quad_segs=3)
    hole = shapely.Point(draw(st.floats(-30, 30)), draw(st.floats(-30, 30))).buffer(
        draw(st.floats(1, 8)), quad_segs=4)
    geom = shapely.make_valid(geom.difference(hole))
    polys = [g for g in _polygons(geom) if g.area > 1]
    return region_from_shapely(shapely.MultiPolygon(polys) if polys else shapely.box(0, 0, 30, 30))


# --- properties against the oracle --------------------------------------------------------


@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
@PROPERTY
@given(region=rotated_regions(), pl=placements(k_max=8), variant=st.sampled_from(range(len(VARIANTS))))
def test_matches_the_oracle(jaw, region, pl, variant):
    check(region, jaw, pl, VARIANTS[variant])


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(region=regions(snap=5.0), jaw=st.sampled_from([RECT_JAW, L_JAW]),
       quarter=st.booleans(), variant=st.sampled_from(range(len(VARIANTS))))
def test_jaw_edges_on_region_edges_and_vertices(region, jaw, quarter, variant):
    """Grid-aligned boxes and placements on the same 5 mm grid at multiples of 90°: jaw
    edges lie on region edges, jaw corners on region vertices."""
    x0, y0, x1, y1 = region.bounds
    xs, ys = np.arange(x0 - 10, x1 + 10, 10.0), np.arange(y0 - 15, y1 + 15, 15.0)
    angles = np.arange(4) * np.pi / 2 if quarter else np.array([0.0, np.pi])
    gx, gy, ga = np.meshgrid(xs, ys, angles, indexing="ij")
    pl = np.column_stack([gx.ravel(), gy.ravel(), ga.ravel()])
    check(region, jaw, pl[:: max(1, len(pl) // 40)], VARIANTS[variant])


@pytest.mark.parametrize("jaw", JAWS.values(), ids=JAWS.keys())
@settings(max_examples=20, deadline=None, derandomize=True)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), a=st.floats(0, 7), holes=st.booleans())
def test_far_away_is_zero_and_fully_inside_is_the_jaw(jaw, x, y, a, holes):
    big = shapely.box(-200, -200, 200, 200)
    if holes:  # holes far from the placement: kept-whole rings right of, left of, below it
        big = big.difference(shapely.union_all([shapely.Point(x + dx, y + dy).buffer(3, quad_segs=4)
                                                for dx, dy in ((60, 0), (-60, 5), (0, -70), (70, 70))]))
    region = region_from_shapely(big)
    pl = np.array([[x, y, a], [x + 1000.0, y, a], [x, y - 1000.0, a], [x - 500.0, y + 700.0, a]])
    got = FastBackend().patch_moments(region, jaw, pl)
    full = oracle_moments_of(shapely.Polygon(jaw))
    tol = tolerance(jaw)
    assert (np.abs(got[0] - full) <= tol).all()
    assert (np.abs(got[0] - jaw_moments(jaw_trapezoids(jaw))) <= tol).all()
    assert (got[1:] == 0.0).all()


@settings(max_examples=15, deadline=None, derandomize=True)
@given(region=rotated_regions(), pl=placements(k_max=6), jaw=st.sampled_from(list(JAWS.values())),
       dx=st.sampled_from([1e4, -3e4]), dy=st.sampled_from([2e4, -1e4]))
def test_far_from_the_region_origin(region, pl, jaw, dx, dy):
    """Region and placements 10-30 km (in mm) from the region's origin: the kernel works
    relative to the jaw's origin, so the moments keep the accuracy of the coordinates."""
    moved = Region([r + (dx, dy) for r in region.rings])
    check(moved, jaw, pl + (dx, dy, 0.0))


# --- analytic -----------------------------------------------------------------------------


def _ngon_moments(n, r):
    """Area and ∫∫ r dA of the regular n-gon of circumradius r about its centre, closed form:
    n fan triangles with h = r cos(π/n), t = ± r sin(π/n)."""
    h, t = r * np.cos(np.pi / n), r * np.sin(np.pi / n)
    area = n * r * r * np.sin(2 * np.pi / n) / 2
    return area, n * h / 3 * (t * r + h * h * np.arcsinh(t / h))


@pytest.mark.parametrize("r", [0.5, 7.0, 150.0])
def test_disc_jaw_mean_radius_is_two_thirds(r):
    jaw = _ngon(256, r, 0.01)
    region = Region([np.array([[-1e3, -1e3], [1e3, -1e3], [1e3, 1e3], [-1e3, 1e3]]) * r])
    pl = np.array([[3.0 * r, -2.0 * r, 0.0], [0.0, 0.0, 1.3], [-100.0 * r, 5.0, 4.0]])
    got = FastBackend().patch_moments(region, jaw, pl)
    area, sr = _ngon_moments(256, r)
    assert np.allclose(got[:, 0], area, rtol=1e-12, atol=0)
    assert np.allclose(got[:, 6], sr, rtol=1e-12, atol=0)
    assert np.allclose(got[:, 1:3], 0.0, atol=1e-12 * area * r)
    # the polygon's own error against the disc: mean r of a regular 256-gon vs 2R/3
    assert got[0, 6] / got[0, 0] == pytest.approx(2 * r / 3, rel=2e-4)


def test_square_mean_radius():
    s = 4.0
    jaw = np.array([[-s, -s], [s, -s], [s, s], [-s, s]]) / 2
    m = jaw_moments(jaw_trapezoids(jaw))
    # mean r of a centred square: s (√2 + asinh 1) / 6 = 0.38259785... s
    assert m[6] / m[0] == pytest.approx(s * (np.sqrt(2) + np.arcsinh(1.0)) / 6, rel=1e-14)
    assert m[6] / m[0] == pytest.approx(0.38259785 * s, rel=1e-7)
    assert m[3] == pytest.approx(s ** 4 / 12) and m[4] == pytest.approx(s ** 4 / 12)


def test_annulus_patch():
    """A jaw disc over a round hole at its centre: the patch is an annulus (of polygons)."""
    n, r1, r2 = 256, 3.0, 9.0
    outer = _ngon(n, r2, 0.0)
    hole = _ngon(n, r1, 0.0)[::-1] + (40.0, 30.0)
    region = Region([np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 80.0], [0.0, 80.0]]), hole])
    got = FastBackend().patch_moments(region, outer, np.array([[40.0, 30.0, 0.0]]))[0]
    a2, s2 = _ngon_moments(n, r2)
    a1, s1 = _ngon_moments(n, r1)
    assert got[0] == pytest.approx(a2 - a1, rel=1e-12)
    assert got[6] == pytest.approx(s2 - s1, rel=1e-11)
    assert got[6] / got[0] == pytest.approx(2 / 3 * (r2 ** 3 - r1 ** 3) / (r2 ** 2 - r1 ** 2), rel=2e-4)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(x0=st.floats(-30, 30), y0=st.floats(-30, 30), y1=st.floats(-30, 30), slope=st.floats(-5, 5),
       jaw=st.sampled_from(list(JAWS.values())))
def test_edge_moments_column_zero_is_the_edge_integral(x0, y0, y1, slope, jaw):
    traps = jaw_trapezoids(jaw)
    m = edge_moments(x0, y0, y1, slope, traps)
    assert m.shape == (1, 7)
    assert m[0, 0] == edge_integrals(x0, y0, y1, slope, traps)[0]
    assert np.isfinite(m).all()


def test_empty_inputs():
    region = Region([np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])])
    assert FastBackend().patch_moments(region, RECT_JAW, np.zeros((0, 3))).shape == (0, 7)
    assert (FastBackend().patch_moments(Region([]), RECT_JAW, np.zeros((2, 3))) == 0).all()
