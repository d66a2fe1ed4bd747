"""The paper's 3-D OBBTree reference (VTK): what it really returns, not the exact area."""

import builtins

import numpy as np
import pytest

from gripdb.clipping.obbtree import INSTALL_HINT, ObbTreeBackend, _chain_area
from gripdb.geometry import Region, orient

RECT_JAW = np.array([[-10.0, -15.0], [10.0, -15.0], [10.0, 15.0], [-10.0, 15.0]])  # 600 mm²


def rect_face(x0, y0, x1, y1):
    ring = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    tris = np.array([ring[[0, 1, 2]], ring[[0, 2, 3]]])
    return Region(rings=[ring], triangles=tris)


def holed_face():
    """100 × 60 plate with a 12 × 12 hole at x 64..76, y 24..36, meshed as 8 triangles."""
    outer = np.array([[0, 0], [100, 0], [100, 60], [0, 60]], dtype=float)
    hole = np.array([[64, 24], [76, 24], [76, 36], [64, 36]], dtype=float)
    o, h = outer, hole
    quads = [(o[0], o[1], h[1], h[0]), (o[1], o[2], h[2], h[1]),
             (o[2], o[3], h[3], h[2]), (o[3], o[0], h[0], h[3])]
    tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    return Region(rings=[outer, orient(hole, ccw=False)], triangles=tris)


def test_available_when_vtk_is_installed():
    pytest.importorskip("vtk")
    be = ObbTreeBackend()
    assert be.unavailable_reason() is None
    assert be.name == "obbtree" and not be.exact and be.slow


def test_install_hint_when_vtk_cannot_be_imported(monkeypatch):
    real_import = builtins.__import__

    def no_vtk(name, *args, **kwargs):
        if name == "vtk" or name.startswith(("vtk.", "vtkmodules")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_vtk)
    assert ObbTreeBackend().unavailable_reason() == INSTALL_HINT
    assert "pip install" in INSTALL_HINT and "reference" in INSTALL_HINT


def test_rectangle_face_jaw_inside_on_an_edge_and_over_a_corner():
    pytest.importorskip("vtk")
    face = rect_face(0, 0, 100, 60)
    pl = np.array([
        [50, 30, 0.0],           # wholly inside: the contact loop is the jaw itself
        [20, 30, 0.7],           # turned, still inside
        [100, 30, 0.0],          # centre on the right edge: half off, one straight chord
        [0, 0, 0.0],             # centre on the corner: the chord cuts the corner off
        [300, 300, 0.0],         # far away: no output
    ])
    got = ObbTreeBackend().overlap_areas(face, RECT_JAW, pl)
    # float32 contact points: exact to ~1e-7 of the jaw's area, not to 1e-12
    assert got[:3] == pytest.approx([600, 600, 300], rel=1e-6)
    # exact is 10 × 15 = 150; the L-shaped contact line closed by its chord gives half
    assert got[3] == pytest.approx(75, rel=1e-6)
    assert got[4] == 0.0


def test_holed_face_runs_and_misses_the_hole():
    pytest.importorskip("vtk")
    face = holed_face()
    pl = np.array([
        [30, 30, 0.0],           # clear of the hole: right
        [70, 30, 0.0],           # jaw x 60..80, y 15..45: the whole hole lies inside it
        [62, 30, 0.0],           # jaw x 52..72: over the hole's left part
        [40, 30, 1.0],           # turned, clear of the hole: right
    ])
    got = ObbTreeBackend().overlap_areas(face, RECT_JAW, pl)
    assert np.isfinite(got).all() and (got >= 0).all()
    assert got[[0, 3]] == pytest.approx([600, 600], rel=1e-6)
    # exact 600 - 144 = 456: the hole lies inside the jaw, no contact line sees it
    assert got[1] == pytest.approx(600, rel=1e-6)
    # exact 600 - 8 * 12 = 504: the jaw's edge crosses the hole; the two ends of the open
    # contact line are joined by a straight chord through the hole, which is not subtracted
    assert got[2] == pytest.approx(600, rel=1e-6)


def test_no_output_is_zero():
    pytest.importorskip("vtk")
    small = rect_face(-2, -2, 2, 2)  # wholly under the jaw: no contact lines at all
    be = ObbTreeBackend()
    assert be.overlap_areas(small, RECT_JAW, np.array([[0.0, 0.0, 0.0]])).tolist() == [0.0]
    assert be.overlap_areas(small, RECT_JAW, np.zeros((0, 3))).shape == (0,)
    empty = Region(rings=[], triangles=np.zeros((0, 3, 2)))
    assert be.overlap_areas(empty, RECT_JAW, np.array([[0.0, 0.0, 0.0]])).tolist() == [0.0]


def test_chain_area_joins_segments_and_closes_chords():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    loop = np.stack([square, np.roll(square, -1, axis=0)], axis=1)[[2, 0, 3, 1]]
    assert _chain_area(loop, 1e-9) == pytest.approx(1.0)
    # an open U (three sides) is closed by its chord: the same square
    assert _chain_area(loop[[0, 1, 3]], 1e-9) == pytest.approx(1.0)
    # end points a hair apart still join
    jitter = loop + np.array([[[0, 0], [1e-12, 0]]])
    assert _chain_area(jitter, 1e-9) == pytest.approx(1.0)
    assert _chain_area(np.zeros((0, 2, 2)), 1e-9) == 0.0
