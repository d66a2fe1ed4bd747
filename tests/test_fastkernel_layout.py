"""The compiled kernel reads its rows by field (``Trap``, ``Placement``, ``Point``, ``Box``
structs in ``_fastkernel.pyx``): a trapezoid whose eight fields all differ, checked against
formulas written with the fields' names, and row widths checked at the entry points."""

import numpy as np
import pytest

from gripdb.clipping import fast
from gripdb.geometry import Region

kernel = fast._kernel()
pytestmark = pytest.mark.skipif(kernel is None, reason="compiled kernel not built")

# (y0, y1, xl0, xl1, xr0, xr1, sl, sr): left side -4 -> -2, right side 6 -> 1 over y -3 .. 5
Y0, Y1, XL0, XL1, XR0, XR1 = -3.0, 5.0, -4.0, -2.0, 6.0, 1.0
SL, SR = (XL1 - XL0) / (Y1 - Y0), (XR1 - XR0) / (Y1 - Y0)
TRAP = np.array([[Y0, Y1, XL0, XL1, XR0, XR1, SL, SR]])


def _width(y):
    return (XR0 + SR * (y - Y0)) - (XL0 + SL * (y - Y0))


@pytest.mark.parametrize("v", [-10.0, -3.0, -1.0, 0.5, 4.9, 5.0, 50.0])
def test_area_below_reads_heights_and_sides_by_name(v):
    t = min(max(v, Y0), Y1)
    want = (t - Y0) * (_width(Y0) + _width(t)) / 2  # a trapezoid's area
    assert kernel.area_below(v, TRAP) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("x0, y0, y1, slope", [
    (0.0, -10.0, 10.0, 0.0), (-3.0, -2.0, 4.0, 0.7), (5.0, 6.0, -6.0, -0.3), (20.0, -5.0, 8.0, 0.0),
    (-30.0, -5.0, 8.0, 1.0)])
def test_edge_integral_reads_the_sides_by_name(x0, y0, y1, slope):
    # ∫ φ dy along the segment, φ(x, y) = the jaw's slice left of x: the midpoint rule
    # over the part of the segment within the jaw's heights (φ = 0 elsewhere)
    lo, hi = max(min(y0, y1), Y0), min(max(y0, y1), Y1)
    ys = np.linspace(lo, hi, 200_001)
    ym = 0.5 * (ys[1:] + ys[:-1])
    xm = x0 + slope * (ym - y0)
    xl, xr = XL0 + SL * (ym - Y0), XR0 + SR * (ym - Y0)
    want = float(np.sum(np.clip(xm - xl, 0.0, xr - xl) * np.diff(ys))) * np.sign(y1 - y0)
    assert kernel.edge_integral(x0, y0, y1, slope, TRAP) == pytest.approx(want, abs=1e-6)


def test_the_overlap_of_a_placement_reads_x_y_and_angle_by_name():
    square = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    jaw = np.array([[-10.0, -15.0], [10.0, -15.0], [10.0, 15.0], [-10.0, 15.0]])
    # (x, y, angle): the 20 x 30 jaw 5 in from an edge covers 5 x 30 or 10 x 20 of the
    # square, 15 x 20 turned a quarter (its 30 side along x), all of it inside
    pl = np.array([[-5.0, 50.0, 0.0], [50.0, -5.0, 0.0], [-5.0, 50.0, np.pi / 2], [50.0, 50.0, 0.3]])
    got = fast.FastBackend().overlap_areas(Region(rings=[square]), jaw, pl)
    assert got == pytest.approx([150.0, 200.0, 200.0, 600.0], abs=1e-9)


def test_row_widths_are_checked():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    sizes = np.array([3], dtype=np.int32)
    pl = np.zeros((2, 3))
    traps = TRAP
    box = np.array([-4.0, -3.0, 6.0, 5.0])
    args = dict(pts=pts, sizes=sizes, pl=pl, traps=traps, jbox=box)
    bad = {"pts": np.zeros((3, 3)), "pl": np.zeros((2, 2)), "traps": np.zeros((1, 7)),
           "jbox": np.zeros(3)}
    for name, value in bad.items():
        a = {**args, name: value}
        with pytest.raises(ValueError):
            kernel.overlap_areas(a["pts"], a["sizes"], a["pl"], a["traps"], a["jbox"], 40.0,
                                 10.0, 10.0, 1.0, 1.0, np.zeros(2))
    with pytest.raises(ValueError):
        kernel.grid_in_region(np.zeros((3, 3)), sizes, 0.0, 0.0, 1.0, 2, 2, 1e-9,
                              np.zeros(4, dtype=np.uint8))
