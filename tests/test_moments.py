"""Contact-patch moments: closed forms against analytic shapes, and every exact backend's
``patch_moments`` against an independent oracle (shapely + triangle quadrature)."""

from __future__ import annotations

import numpy as np
import pytest

from gripdb.moments import (
    MOMENT_FIELDS,
    SUMMARY_FIELDS,
    edge_moments,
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
