"""Contact-patch moments: closed forms against analytic shapes, and every exact backend's
``patch_moments`` against an independent oracle (shapely + triangle quadrature)."""

from __future__ import annotations

import numpy as np
import pytest

from gripdb.moments import (
    MOMENT_FIELDS,
    SUMMARY_FIELDS,
    edge_moments,
    grouped_moments,
    padded_moments,
    patch_summaries,
    patch_summary,
    polygon_moments,
    translate_moments,
)

#: mean distance from the centre of a unit square: (√2 + asinh 1) / 6
SQUARE_MEAN_R = (np.sqrt(2.0) + np.arcsinh(1.0)) / 6.0


def rect(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def ngon(n, r, centre=(0.0, 0.0), phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.c_[centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)]


def _corner_r(x, y):
    """∫_0^x ∫_0^y sqrt(u² + v²) dv du, odd in x and in y (the rectangle's closed form)."""
    ax, ay = abs(x), abs(y)
    if ax == 0 or ay == 0:
        return 0.0
    d = np.hypot(ax, ay)
    f = (2 * ax * ay * d + ax**3 * np.arcsinh(ay / ax) + ay**3 * np.arcsinh(ax / ay)) / 6.0
    return float(np.sign(x) * np.sign(y) * f)


def rect_moments(x0, y0, x1, y1):
    """A rectangle's seven integrals by separation of variables (and the corner formula)."""
    w, h = x1 - x0, y1 - y0
    sr = _corner_r(x1, y1) - _corner_r(x0, y1) - _corner_r(x1, y0) + _corner_r(x0, y0)
    return np.array([
        w * h,
        h * (x1**2 - x0**2) / 2,
        w * (y1**2 - y0**2) / 2,
        h * (x1**3 - x0**3) / 3,
        w * (y1**3 - y0**3) / 3,
        (x1**2 - x0**2) * (y1**2 - y0**2) / 4,
        sr,
    ])


def test_fields():
    assert MOMENT_FIELDS == ("area", "su", "sv", "suu", "svv", "suv", "sr")
    assert polygon_moments([]).shape == (7,)
    assert not polygon_moments([]).any()
    assert not polygon_moments([np.array([[0.0, 0.0], [1.0, 1.0]])]).any()  # not a ring


@pytest.mark.parametrize("s", [1.0, 0.01, 250.0])
def test_centred_square(s):
    m = polygon_moments([rect(-s / 2, -s / 2, s / 2, s / 2)])
    assert m[0] == pytest.approx(s * s, rel=1e-14)
    assert m[1:3] == pytest.approx([0, 0], abs=1e-15 * s**3)
    assert m[3] == pytest.approx(s**4 / 12, rel=1e-13)
    assert m[4] == pytest.approx(s**4 / 12, rel=1e-13)
    assert m[5] == pytest.approx(0, abs=1e-15 * s**4)
    assert m[6] / m[0] == pytest.approx(0.38259785 * s, rel=3e-8)
    assert m[6] / m[0] == pytest.approx(SQUARE_MEAN_R * s, rel=1e-13)


@pytest.mark.parametrize("box", [(1, 2, 4, 7), (-3, 0.5, 2, 1.5), (-9, -8, -2, -1), (0, 0, 3, 1),
                                 (-1e-3, 20, 1e-3, 40)])
def test_rectangles_off_centre(box):
    x0, y0, x1, y1 = box
    m = polygon_moments([rect(*box)])
    want = rect_moments(*box)
    scale = np.array([1, 1, 1, 2, 2, 2, 1.0])
    reach = max(map(abs, box))
    assert np.abs(m - want).max() <= 1e-13 * want[0] * reach**scale.max()
    assert m[6] == pytest.approx(want[6], rel=1e-12)
    # parallel-axis theorem: about the centroid the second moments are w³h/12, wh³/12, 0
    s = patch_summary(m)
    w, h = x1 - x0, y1 - y0
    assert s["centroid_u"] == pytest.approx((x0 + x1) / 2, rel=1e-13, abs=1e-15)
    assert s["centroid_v"] == pytest.approx((y0 + y1) / 2, rel=1e-13)
    cu, cv = s["centroid_u"], s["centroid_v"]
    assert s["suu"] - m[0] * cu**2 == pytest.approx(w**3 * h / 12, rel=1e-9, abs=1e-12 * reach**4)
    assert s["svv"] - m[0] * cv**2 == pytest.approx(w * h**3 / 12, rel=1e-9, abs=1e-12 * reach**4)
    assert s["suv"] - m[0] * cu * cv == pytest.approx(0, abs=1e-12 * reach**4)


@pytest.mark.parametrize("n", [3, 5, 6, 17, 100])
def test_regular_ngon(n):
    r = 3.0
    a, b = r * np.cos(np.pi / n), r * np.sin(np.pi / n)  # apothem, half side
    area = n * a * b
    polar = n * (a**3 * b / 2 + a * b**3 / 6)
    # ∫∫ r dA of one of the n triangles: ∫_0^a ∫_{-xb/a}^{xb/a} sqrt(x² + y²) dy dx
    #   = (a/3) (b r + a² asinh(b/a))
    sr = n * a / 3 * (b * r + a * a * np.arcsinh(b / a))
    m = polygon_moments([ngon(n, r, phase=0.3)])
    assert m == pytest.approx([area, 0, 0, polar / 2, polar / 2, 0, sr], rel=1e-12, abs=1e-12)


def test_disc_and_annulus():
    n = 512
    err = 2 * (np.pi / n) ** 2  # the inscribed polygon's relative deficit, order (π/n)²
    R = 7.0
    m = polygon_moments([ngon(n, R)])
    assert m[6] / m[0] == pytest.approx(2 * R / 3, rel=err)
    assert m[3] + m[4] == pytest.approx(np.pi * R**4 / 2, rel=2 * err)
    R1, R2 = 2.0, 5.0
    m = polygon_moments([ngon(n, R2), ngon(n, R1)[::-1]])  # hole clockwise
    assert m[0] == pytest.approx(np.pi * (R2**2 - R1**2), rel=err)
    assert m[6] / m[0] == pytest.approx(2 / 3 * (R2**3 - R1**3) / (R2**2 - R1**2), rel=err)
    assert m[1:3] == pytest.approx([0, 0], abs=1e-12)


def test_reverse_orientation_negates():
    rings = [rect(-2, -1, 5, 3), ngon(7, 0.7, centre=(1, 1))[::-1]]
    m = polygon_moments(rings)
    back = polygon_moments([r[::-1] for r in rings])
    assert np.array_equal(back, -m) or np.allclose(back, -m, rtol=1e-14, atol=1e-14)
    assert m[0] > 0


@pytest.mark.parametrize("offset", [(3.0, -2.0), (-0.25, 10.0), (0.0, 0.0)])
def test_translation(offset):
    rings = [rect(-2, -1, 5, 3), ngon(9, 1.2, centre=(1.5, 1))[::-1], ngon(5, 0.5, centre=(10, 0))]
    m = polygon_moments(rings)
    moved = polygon_moments([r + offset for r in rings])
    want = translate_moments(m, offset)
    assert moved[:6] == pytest.approx(want[:6], rel=1e-12, abs=1e-11)
    assert np.isnan(want[6])
    # the mean radius about the moved origin is the mean distance from -offset: the
    # triangle inequality bounds its change by |offset|
    d = np.hypot(*offset)
    assert abs(moved[6] - m[6]) <= d * m[0] * (1 + 1e-12) + 1e-12


def test_edge_and_padded_forms_agree():
    rings = [rect(-2, -1, 5, 3), ngon(6, 2.0, centre=(-1, 2))]
    per = [polygon_moments([r]) for r in rings]
    polys = np.zeros((3, 6, 2))
    polys[0, :4] = rings[0]
    polys[1] = rings[1]
    polys[2, :2] = [[1, 1], [2, 2]]  # two vertices: nothing
    got = padded_moments(polys, np.array([4, 6, 2]))
    assert got[:2] == pytest.approx(np.array(per), rel=1e-14, abs=1e-14)
    assert not got[2].any()
    e = edge_moments(rings[0], np.roll(rings[0], -1, axis=0))
    assert e.shape == (4, 7)
    assert e.sum(axis=0) == pytest.approx(per[0], rel=1e-14)
    # an edge whose line passes through the origin adds nothing, not NaN
    assert not edge_moments(np.array([1.0, 1.0]), np.array([3.0, 3.0])).any()
    assert np.isfinite(edge_moments(np.array([1.0, 1e-300]), np.array([2.0, 2e-300]))).all()
    assert not edge_moments(np.array([1.0, 2.0]), np.array([1.0, 2.0])).any()  # zero length


def test_grouped_moments():
    rings = [rect(-2, -1, 5, 3), ngon(6, 1.0, centre=(1, 1))[::-1], np.array([[0.0, 0.0], [1.0, 1.0]]),
             ngon(5, 2.0, centre=(-3, 4))]
    groups = [2, 2, 0, 3]
    got = grouped_moments(np.concatenate(rings), [len(r) for r in rings], groups, 5)
    assert got.shape == (5, 7)
    assert not got[[0, 1, 4]].any()  # a two-vertex ring, and no rings
    assert got[2] == pytest.approx(polygon_moments(rings[:2]), rel=1e-14, abs=1e-14)
    assert got[3] == pytest.approx(polygon_moments(rings[3:]), rel=1e-14, abs=1e-14)
    assert not grouped_moments(np.zeros((0, 2)), [], [], 3).any()


def test_summaries():
    m = polygon_moments([rect(1, 2, 4, 7)])
    s = patch_summary(m)
    assert tuple(s) == SUMMARY_FIELDS
    assert s["area"] == pytest.approx(15)
    assert s["j"] == pytest.approx(s["suu"] + s["svv"])
    assert s["mean_radius"] == pytest.approx(m[6] / m[0])
    empty = patch_summary(np.zeros(7))
    assert empty["centroid_u"] is None and empty["centroid_v"] is None and empty["mean_radius"] is None
    assert empty["area"] == 0 and empty["j"] == 0
    assert patch_summary(m, min_area=20)["mean_radius"] is None
    many = patch_summaries(np.stack([m, np.zeros(7), 2 * m]))
    assert set(many) == set(SUMMARY_FIELDS)
    assert np.isnan(many["centroid_u"][1]) and np.isnan(many["mean_radius"][1])
    assert many["mean_radius"][0] == pytest.approx(many["mean_radius"][2])
    assert many["j"][2] == pytest.approx(2 * s["j"])
    for k in SUMMARY_FIELDS:
        assert many[k][0] == pytest.approx(s[k])


# --------------------------------------------------------------------------------------
# the backends' patch_moments against an independent oracle
# --------------------------------------------------------------------------------------

import shapely  # noqa: E402
from geometries import L_JAW, RECT_JAW, placements, region_from_shapely, regions, shapely_of  # noqa: E402
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from gripdb.clipping.base import (  # noqa: E402
    ClippingBackend,
    MomentsUnavailable,
    has_patch_moments,
    to_jaw_frame,
)
from gripdb.clipping.clipper import clipper_scale  # noqa: E402
from gripdb.geometry import Region, orient, place  # noqa: E402
from gripdb.plugins import get_registry  # noqa: E402

#: each field's degree in (u, v): its error scales with the jaw's reach to that power
DEGREE = np.array([0, 1, 1, 2, 2, 2, 1])
#: the oracle and the floating-point backends: relative to jaw area × reach**degree
REL_TOL = 1e-9


def moment_backends():
    reg = get_registry()
    return [e.obj for e in reg.all("backend")
            if e.obj.exact and has_patch_moments(e.obj) and e.obj.unavailable_reason() is None]


BACKENDS = moment_backends()

# Gauss–Legendre on [0, 1], on sub-intervals graded geometrically toward 0 (ratio 1/5,
# down to 5**-20 ≈ 1e-14): |p + t (q - p)| is smooth except near its minimum, where the
# intervals are split (see _radial_integral)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_BREAKS = np.concatenate([[0.0], 0.2 ** np.arange(20, -1, -1)])
_NODES = ((_BREAKS[:-1, None] + _BREAKS[1:, None]) / 2
          + (_BREAKS[1:, None] - _BREAKS[:-1, None]) / 2 * _GL_X[None]).ravel()
_WEIGHTS = ((_BREAKS[1:, None] - _BREAKS[:-1, None]) / 2 * _GL_W[None]).ravel()


def _radial_integral(p, q):
    """∫_0^1 |p + t (q - p)| dt for many segments by quadrature, split at the point of the
    segment nearest the origin and graded toward it (the integrand's only kink)."""
    d = q - p
    dd = np.einsum("ij,ij->i", d, d)
    t0 = np.clip(-np.einsum("ij,ij->i", p, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    total = np.zeros(len(p))
    for side, length in ((-1.0, t0), (1.0, 1.0 - t0)):
        t = t0[:, None] + side * length[:, None] * _NODES[None]
        pts = p[:, None, :] + t[..., None] * d[:, None, :]
        total += length * (np.hypot(pts[..., 0], pts[..., 1]) * _WEIGHTS[None]).sum(axis=1)
    return total


def oracle_triangle_moments(tris: np.ndarray) -> np.ndarray:
    """The seven integrals over counter-clockwise triangles ``(n, 3, 2)``, summed.

    Polynomials by the exact per-triangle formulas (``∫x² = A/12 (Σxᵢ² + (Σxᵢ)²)``, ...);
    ``∫∫ r dA`` by splitting each triangle at the origin into three signed triangles
    ``(0, a, b)`` and integrating those in Duffy coordinates ``s (a + t (b - a))``, where
    the ``s`` integral is exact (1/3) and the ``t`` integral is :func:`_radial_integral`."""
    if len(tris) == 0:
        return np.zeros(7)
    x, y = tris[..., 0], tris[..., 1]
    area = 0.5 * ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0]))
    sx, sy = x.sum(axis=1), y.sum(axis=1)
    out = np.zeros(7)
    out[0] = area.sum()
    out[1] = (area * sx / 3).sum()
    out[2] = (area * sy / 3).sum()
    out[3] = (area / 12 * ((x * x).sum(axis=1) + sx * sx)).sum()
    out[4] = (area / 12 * ((y * y).sum(axis=1) + sy * sy)).sum()
    out[5] = (area / 12 * ((x * y).sum(axis=1) + sx * sy)).sum()
    a = tris.reshape(-1, 2)
    b = np.roll(tris, -1, axis=1).reshape(-1, 2)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    out[6] = (cross / 3 * _radial_integral(a, b)).sum()
    return out


def oracle_moments(region, jaw, pls) -> np.ndarray:
    """shapely's region ∩ placed jaw, triangulated (constrained Delaunay), in the jaw frame."""
    poly = shapely_of(region)
    out = np.zeros((len(pls), 7))
    for k, pl in enumerate(pls):
        inter = shapely.intersection(poly, shapely.Polygon(place(jaw, pl)))
        parts = [g for g in shapely.get_parts(inter) if isinstance(g, shapely.Polygon) and g.area > 0]
        if not parts:
            continue
        tris = [np.asarray(t.exterior.coords)[:3]
                for p in parts for t in shapely.get_parts(shapely.constrained_delaunay_triangles(p))]
        tris = to_jaw_frame(np.array(tris).reshape(-1, 3, 2), pl)
        x, y = tris[..., 0], tris[..., 1]
        cw = ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])) < 0
        tris[cw] = tris[cw][:, ::-1]
        out[k] = oracle_triangle_moments(tris)
    return out


def test_the_oracle_against_closed_forms():
    for box in [(1, 2, 4, 7), (-3, 0.5, 2, 1.5), (-9, -8, -2, -1)]:
        r = rect(*box)
        tris = np.array([r[[0, 1, 2]], r[[0, 2, 3]]])
        assert oracle_triangle_moments(tris) == pytest.approx(rect_moments(*box), rel=1e-12)
    # the origin on an edge and at a vertex of the triangles
    tris = np.array([rect(-1, -1, 1, 1)[[0, 1, 2]], rect(-1, -1, 1, 1)[[0, 2, 3]]])
    assert oracle_triangle_moments(tris)[6] / 4 == pytest.approx(SQUARE_MEAN_R * 2, rel=1e-12)


def tolerance(jaw, scale_tol):
    """Per field: ``scale_tol`` × jaw area × reach**degree."""
    reach = float(np.hypot(jaw[:, 0], jaw[:, 1]).max())
    return scale_tol * shapely.Polygon(jaw).area * reach ** DEGREE


def backend_tolerance(backend, region, jaw):
    """The bound a backend is held to: :data:`REL_TOL`, and for pyclipper's integer grid
    (vatti) a few grid steps along the jaw's outline on top (clipper.jaw_intersections)."""
    tol = tolerance(jaw, REL_TOL)
    if backend.name == "vatti":
        step = 1.0 / clipper_scale(region, jaw)
        perimeter = shapely.Polygon(jaw).length
        reach = float(np.hypot(jaw[:, 0], jaw[:, 1]).max())
        tol = tol + 4 * step * perimeter * reach ** DEGREE * np.array([1, 2, 2, 3, 3, 3, 2])
    return tol


@st.composite
def jaws(draw):
    """A simple counter-clockwise jaw, often non-convex: the rectangle, the L, or a star
    polygon around the origin, its vertices often snapped to the 5 mm grid of the regions
    (so that jaw edges lie exactly on region edges)."""
    kind = draw(st.sampled_from(["rect", "L", "star", "star-snapped"]))
    if kind == "rect":
        return RECT_JAW
    if kind == "L":
        return L_JAW
    n = draw(st.integers(3, 9))
    steps = np.array(draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n)))
    ang = 2 * np.pi * np.cumsum(steps) / steps.sum()
    rad = np.array(draw(st.lists(st.floats(4.0, 20.0), min_size=n, max_size=n)))
    pts = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    if kind == "star-snapped":
        pts = np.round(pts / 5.0) * 5.0
        keep = np.r_[True, np.any(pts[1:] != pts[:-1], axis=1)]
        pts = pts[keep]
        if len(pts) > 1 and np.array_equal(pts[0], pts[-1]):
            pts = pts[:-1]
    poly = shapely.Polygon(pts) if len(pts) >= 3 else shapely.Polygon()
    assume(poly.is_valid and poly.area > 10)
    return orient(pts, ccw=True)


@pytest.mark.skipif(not BACKENDS, reason="no exact backend with patch moments is available")
@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(region=regions(), jaw=jaws(), pl=placements(k_max=6),
       far=st.sampled_from([(0.0, 0.0), (0.0, 0.0), (1000.0, -2500.0)]))
def test_patch_moments_match_the_oracle_and_each_other(region, jaw, pl, far):
    if far != (0.0, 0.0):  # the same case far from the region frame's origin
        region = Region([r + far for r in region.rings], triangles=region.triangles + far)
        pl = pl + (*far, 0.0)
    want = oracle_moments(region, jaw, pl)
    got = {}
    for be in BACKENDS:
        m = be.patch_moments(region, jaw, pl)
        assert m.shape == (len(pl), 7) and m.dtype == np.float64, be.name
        tol = backend_tolerance(be, region, jaw)
        err = np.abs(m - want)
        assert (err <= tol).all(), (be.name, np.argwhere(err > tol).tolist(), m, want)
        areas = be.overlap_areas(region, jaw, pl)
        assert np.abs(m[:, 0] - areas).max() <= tol[0], (be.name, m[:, 0], areas)
        got[be.name] = (m, tol)
    names = sorted(got)
    for a in names:
        for b in names:
            if a < b:
                ma, ta = got[a]
                mb, tb = got[b]
                assert (np.abs(ma - mb) <= ta + tb).all(), (a, b, ma, mb)


@pytest.mark.parametrize("be", BACKENDS, ids=lambda b: b.name)
def test_jaw_on_the_outline_on_a_hole_and_off(be):
    """Edges exactly shared: the region is the jaw's footprint (the patch is the jaw), a
    hole of that shape (nothing), and a jaw far away (zeros)."""
    for jaw in (RECT_JAW, L_JAW):
        for pl in ([10.0, 5.0, 0.0], [0.0, 0.0, np.pi / 2], [-5.0, 20.0, np.pi]):
            fp = shapely.Polygon(place(jaw, pl))
            pls = np.array([pl, [500.0, 500.0, 0.3]])
            m = be.patch_moments(region_from_shapely(fp), jaw, pls)
            assert m[0] == pytest.approx(polygon_moments([jaw]), rel=1e-12, abs=1e-9), be.name
            assert not m[1].any(), be.name
            holed = region_from_shapely(fp.buffer(20, join_style="mitre").difference(fp))
            assert np.abs(be.patch_moments(holed, jaw, pls[:1])).max() <= 1e-9, be.name


#: the backends that form the intersection rings (triangles sums per triangle instead)
RING_BACKENDS = [b for b in BACKENDS if any(
    getattr(type(b), k) is not getattr(ClippingBackend, k) for k in ("intersection_rings", "_patch_rings"))]


@pytest.mark.parametrize("be", RING_BACKENDS, ids=lambda b: b.name)
def test_intersection_rings_are_in_the_region_frame(be):
    plate = region_from_shapely(shapely.box(0, 0, 100, 60).difference(shapely.box(60, 20, 80, 40)))
    rings = be.intersection_rings(plate, RECT_JAW, np.array([60.0, 30.0, 0.0]))
    got = shapely.union_all([shapely.Polygon(r) for r in rings if polygon_moments([r])[0] > 0])
    got = got.difference(shapely.union_all([shapely.Polygon(r) for r in rings if polygon_moments([r])[0] < 0]))
    want = shapely.box(50, 15, 70, 45).difference(shapely.box(60, 20, 80, 40))
    assert got.symmetric_difference(want).area <= 1e-9
    assert be.intersection_rings(plate, RECT_JAW, np.array([500.0, 0.0, 0.0])) == []
    assert be.patch_moments(plate, RECT_JAW, np.zeros((0, 3))).shape == (0, 7)


def test_a_backend_without_moments():
    """patch_moments is optional: a plugin backend without it registers and clips; the
    base class's default says which backend it is; obbtree is one of them."""
    from gripdb import stages
    from gripdb.clipping.obbtree import ObbTreeBackend

    class AreasOnly(ClippingBackend):
        name = "areas-only"

        def overlap_areas(self, region, jaw, placements):
            return np.zeros(len(placements))

    class Duck:  # the protocol's surface, no base class, no patch_moments
        name, description, exact, slow, requires = "duck", "", True, False, ()

        def unavailable_reason(self):
            return None

        def overlap_areas(self, region, jaw, placements):
            return np.zeros(len(placements))

    for be in (AreasOnly(), Duck(), ObbTreeBackend()):
        assert stages.missing_members(be, stages.PROTOCOLS["backend"]) == []
        assert not has_patch_moments(be)
    plate = region_from_shapely(shapely.box(0, 0, 10, 10))
    for be in (AreasOnly(), ObbTreeBackend()):
        with pytest.raises(MomentsUnavailable, match=repr(be.name)) as info:
            be.patch_moments(plate, RECT_JAW, np.zeros((1, 3)))
        assert isinstance(info.value, NotImplementedError)
        assert be.name in info.value.one_line() and "fast" in info.value.one_line()
        with pytest.raises(MomentsUnavailable):
            be.intersection_rings(plate, RECT_JAW, np.zeros(3))


def test_a_plugin_backend_with_only_intersection_rings_gets_moments():
    class Rings(ClippingBackend):
        name = "rings"

        def overlap_areas(self, region, jaw, placements):
            return np.array([shapely.intersection(shapely_of(region), shapely.Polygon(place(jaw, p))).area
                             for p in placements])

        def intersection_rings(self, region, jaw, placement):
            inter = shapely.intersection(shapely_of(region), shapely.Polygon(place(jaw, placement)))
            return [orient(np.asarray(p.exterior.coords)[:-1]) for p in shapely.get_parts(inter)
                    if isinstance(p, shapely.Polygon) and not p.is_empty]

    be = Rings()
    assert has_patch_moments(be)
    region = region_from_shapely(shapely.box(0, 0, 100, 60))
    pl = np.array([[0.0, 0.0, 0.4], [50.0, 30.0, 1.0]])
    assert be.patch_moments(region, L_JAW, pl) == pytest.approx(oracle_moments(region, L_JAW, pl), rel=1e-9)
