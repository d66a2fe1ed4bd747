"""Batched overlap areas by Green's theorem: all placements of a face in one compiled pass.

Method
------
Work in the jaw's frame.  For a placement ``(x, y, a)`` a region point ``p`` lands at
``R(-a) p - τ`` with ``τ = R(-a) (x, y)``: rotating the region once per distinct angle
leaves only a translation per placement, and the jaw ``J`` is fixed.

*The integrand.*  Let ``φ(x, y) = ∫_{-∞}^{x} 1_J(s, y) ds`` (the length of the jaw's
horizontal slice left of ``x``).  Then ``∂φ/∂x = 1_J`` and, by Green's theorem (or slice
by slice in ``y``: each horizontal line crosses the region's boundary finitely often)::

    area(J ∩ R) = ∫∫ w_R 1_J dA = Σ_edges e of R  ∫_e φ(x, y) dy

where ``w_R`` is the winding number (0 or 1 for a valid region: outer rings CCW, holes
CW, rings not crossing).  The jaw, even a non-convex one, is cut once into trapezoids with
horizontal bases (slabs between its vertex heights), so on each trapezoid
``φ = relu(x - x_l(y)) - relu(x - x_r(y))`` with linear ``x_l, x_r``; along an edge clipped
to the trapezoid's height range both arguments are linear, and the mean of ``relu`` of a
linear function has a closed form.  This integral is *exact and has no special cases*: it
is a continuous function of the edge's end points, so an edge lying on a jaw edge, a
vertex on a jaw edge or corner, a jaw equal to a hole or to the outline are ordinary
inputs -- nothing is classified as inside / outside / on, and a rounding error ``δ`` in a
coordinate changes the area by at most about ``δ ×`` (jaw size).  **That is the degeneracy
rule: none is needed.**

*Locality.*  An edge entirely left of the jaw (``x ≤ x_min(J)``) or outside its height
range contributes 0.  An edge entirely right of the jaw (``x > x_max(J)``) contributes
``A(y1) - A(y0)`` with ``A(t)`` the jaw area below height ``t`` (clamped to the jaw's
height range): it does not depend on the edge's x, so along a chain of consecutive
far-right pieces the terms *telescope* to ``A(end) - A(start)``.  The far-right edges
therefore sum to ``Σ ± A(y)`` over the chain ends only -- the points where the boundary
crosses into or out of the far-right zone, which lie on one grid line.  Those ends are
listed once per angle and grid column, sorted by height with running sums of their signs:
ends above the jaw add ``± area(J)`` (one binary search and a running sum), ends below it
add 0, and only the few within the jaw's height range are evaluated.

*Small rings.*  A ring whose box (at an angle) is within 1.5 × the jaw's box is kept
whole: it adds 0 when its box is apart from the jaw's (a closed ring right of the jaw
telescopes to 0 as well), its signed area when its box lies in one of the jaw's
trapezoids (``φ`` is ``x`` plus a function of ``y`` there), and otherwise its edges one
by one.  A plate's holes under the jaw then cost O(1) each.

The other rings' edges are cut at the lines of a grid (cells the jaw's size) into
*pieces* (the cut points are new vertices, a perturbation of one rounding error), and
each piece is filed under the cell of its lower-left corner ``(κ(x_min), ρ(y_min))`` with
monotone cell functions ``κ, ρ``.  "Far right" means ``κ(x_min) > κ(x_max(J) + τ_x)``: an
integer comparison used identically by the chain-end lists and the candidate filter, so
every piece is counted exactly once.  Monotonicity alone (no exact cell containment)
proves that the candidate cells -- columns ``κ(x_min(J)) - s_x … κ(x_max(J))`` and rows
``ρ(y_min(J)) - s_y … ρ(y_max(J))``, with ``s`` the widest cell span of any piece --
hold every piece that is not far right and not trivially zero.

*Cost.*  Per angle: one pass over the pieces to cut, file and list them.  Per placement:
two binary searches and a window of a few cells; per (placement, nearby piece) pair
~60 flops.  Output-sensitive: a placement far from every edge costs the same as one on a
four-edge face.  Memory is O(pieces of one angle); nothing grows with the grid.

*Moments.*  ``patch_moments`` runs the same traversal with ``φ_f(x, y) = ∫_{-∞}^{x}
1_J(s, y) f(s, y) ds`` for ``f = 1, u, v, u², v², uv, r`` (Green's theorem holds for any
integrand).  On a trapezoid, ``∫_e φ_f dy`` over an edge's part within its heights is the
integral of ``f`` over the polygon between the trapezoid's left side and
``clamp(x(y), x_l(y), x_r(y))`` -- a path with at most two breakpoints (where the edge
crosses a side) -- so it is a polygon moment, exact in closed form: Green's theorem for
the polynomials, the fan formula for ``∫∫ r dA``.  No case is classified here either.  A
far-right chain end adds ``±`` the jaw's moments below its height (``G(t)``), one above
the jaw ``±`` all of them; a small ring inside a trapezoid adds its own moments.  The
area column is the area code's own arithmetic in the same order, so it equals
``overlap_areas`` bit for bit.

*Implementation.*  The loops are compiled (Cython, built when gripdb is installed;
``_fastkernel.pyx`` says why).
"""

from __future__ import annotations

import numpy as np

from ..geometry import Region
from .base import ClippingBackend


def jaw_trapezoids(jaw: np.ndarray) -> np.ndarray:
    """Cut a simple polygon into trapezoids with horizontal bases.

    Returns ``(t, 8)`` rows ``(y0, y1, xl0, xl1, xr0, xr1, sl, sr)``: between heights
    ``y0 < y1`` the trapezoid spans ``x_l(y) .. x_r(y)``, linear from ``(xl0, xr0)`` at
    ``y0`` to ``(xl1, xr1)`` at ``y1`` with slopes ``sl, sr`` (dx/dy; exactly 0 for a
    vertical side).  The union of the trapezoids is the polygon (even-odd pairing of the
    edges crossing each slab, which is exact for a simple polygon).
    """
    jaw = np.asarray(jaw, dtype=np.float64)
    a, b = jaw, np.roll(jaw, -1, axis=0)
    levels = np.unique(jaw[:, 1])
    rows = []
    for y0, y1 in zip(levels[:-1], levels[1:], strict=True):
        mid = 0.5 * (y0 + y1)
        lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
        cross = np.flatnonzero((lo < mid) & (hi > mid))
        ea, eb = a[cross], b[cross]

        def x_at(y, ea=ea, eb=eb):
            return ea[:, 0] + (eb[:, 0] - ea[:, 0]) * (y - ea[:, 1]) / (eb[:, 1] - ea[:, 1])

        xm, xa, xb = x_at(mid), x_at(y0), x_at(y1)
        order = np.argsort(xm, kind="stable")
        xa, xb = xa[order], xb[order]
        for i in range(0, len(order) - 1, 2):
            sl = 0.0 if xa[i] == xb[i] else (xb[i] - xa[i]) / (y1 - y0)
            sr = 0.0 if xa[i + 1] == xb[i + 1] else (xb[i + 1] - xa[i + 1]) / (y1 - y0)
            rows.append((y0, y1, xa[i], xb[i], xa[i + 1], xb[i + 1], sl, sr))
    return np.array(rows, dtype=np.float64).reshape(-1, 8)


def ring_arrays(region: Region) -> tuple[np.ndarray, np.ndarray]:
    """A region's rings (those with 2 or more vertices) as the kernel takes them: all
    vertices ``(n, 2)`` float64, contiguous, and each ring's length as int32."""
    rings = [r for r in region.rings if len(r) >= 2]
    if not rings:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int32)
    pts = np.ascontiguousarray(np.concatenate(rings), dtype=np.float64)
    return pts, np.array([len(r) for r in rings], dtype=np.int32)


def _kernel():
    """The compiled module (``None`` in a checkout whose extension was never built)."""
    try:
        from . import _fastkernel
    except ImportError:
        return None
    return _fastkernel


def grid_in_region(region: Region, distance: float, nx: int, ny: int,
                   eps: float = 1e-9) -> np.ndarray | None:
    """Which points of an ``nx × ny`` grid from the region's bounds minimum, step
    ``distance``, lie in the closed region (as ``Region.contains`` with ``eps``): ``(nx·ny,)``
    bool in grid order, computed row by row by the kernel; ``None`` when it is not built."""
    kernel = _kernel()
    if kernel is None:
        return None
    xmin, ymin, xmax, ymax = region.bounds
    pts, sizes = ring_arrays(region)
    out = np.zeros(nx * ny, dtype=np.uint8)
    if len(sizes):
        tol = eps * max(xmax - xmin, ymax - ymin, 1.0)
        kernel.grid_in_region(pts, sizes, float(xmin), float(ymin), float(distance), nx, ny, tol, out)
    return out.astype(bool)


def area_below(t, traps: np.ndarray) -> np.ndarray:
    """Jaw area below each height in ``t``, from its trapezoids (the kernel's own formula)."""
    k = _kernel()
    return np.array([k.area_below(float(v), traps) for v in np.ravel(t)])


def jaw_moments(traps: np.ndarray) -> np.ndarray:
    """The jaw's 7 moments (``gripdb.moments.MOMENT_FIELDS``) from its trapezoids, about
    its origin (the kernel's own formulas)."""
    return np.array(_kernel().jaw_moments(np.ascontiguousarray(traps, dtype=np.float64)))


def edge_moments(x0, y0, y1, slope, traps: np.ndarray) -> np.ndarray:
    """``∫_e φ_f dy`` for the 7 integrands, one row per segment (as :func:`edge_integrals`;
    column 0 is its value)."""
    k = _kernel()
    return np.array([k.edge_moments(float(a), float(b), float(c), float(d), traps)
                     for a, b, c, d in zip(np.ravel(x0), np.ravel(y0), np.ravel(y1),
                                           np.ravel(slope), strict=True)]).reshape(-1, 7)


def edge_integrals(x0, y0, y1, slope, traps: np.ndarray) -> np.ndarray:
    """``∫_e φ dy`` for segments from ``(x0, y0)`` to height ``y1`` in the jaw frame, with
    ``slope = dx/dy`` (the kernel's own formula, one segment at a time)."""
    k = _kernel()
    return np.array([k.edge_integral(float(a), float(b), float(c), float(d), traps)
                     for a, b, c, d in zip(np.ravel(x0), np.ravel(y0), np.ravel(y1),
                                           np.ravel(slope), strict=True)])


class FastBackend(ClippingBackend):
    """Exact, batched: Green's theorem over a grid of region pieces (see module docstring)."""

    name = "fast"
    description = "batched exact areas (Green's theorem, compiled): all placements of a face at once"
    exact = True

    # defaults measured on the samples (bench: cell 0.5-1.5 x ring 0-2); 1.0 / 1.5 was
    # fastest there by 10-15 %, and 30 % slower than cell 0.5 on a 10,000-vertex disc
    def __init__(self, cell: float = 1.0, ring: float = 1.5):
        #: grid cell size as a multiple of the jaw's bounding box
        self.cell = float(cell)
        #: rings up to this multiple of the jaw's box are kept whole (O(1) when inside)
        self.ring = float(ring)
        self._jaws: dict[bytes, tuple] = {}

    def missing(self) -> str | None:
        if _kernel() is None:
            return ("its compiled kernel is not built in this checkout; "
                    "run: python -m pip install -e .")
        return None

    def _jaw(self, jaw: np.ndarray) -> tuple:
        """Trapezoids, box and area of a jaw, computed once per jaw polygon."""
        key = jaw.tobytes() + str(jaw.shape).encode()
        got = self._jaws.get(key)
        if got is None:
            traps = jaw_trapezoids(jaw)
            box = np.array([*jaw.min(axis=0), *jaw.max(axis=0)], dtype=np.float64)
            area = float(_kernel().area_below(np.inf, traps))
            size = (box[2] - box[0], box[3] - box[1])
            cells = (self.cell * size[0], self.cell * size[1], self.ring * size[0], self.ring * size[1])
            if len(self._jaws) > 64:
                self._jaws.clear()
            got = self._jaws[key] = (traps, box, area, cells)
        return got

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        pts, sizes = ring_arrays(region)
        return self.ring_overlap_areas(pts, sizes, jaw, placements)

    def ring_overlap_areas(self, pts: np.ndarray, sizes: np.ndarray, jaw: np.ndarray,
                           placements: np.ndarray) -> np.ndarray:
        """:meth:`overlap_areas` for rings given as the kernel takes them (see
        :func:`ring_arrays`).  The integral is linear in the rings, so rings that overlap
        give ``∫ winding`` over the placed jaw (the collision check's shadows use that)."""
        pl = np.ascontiguousarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(pl))
        if len(pl) == 0 or not len(sizes):
            return out
        traps, box, area, (cw, ch, rw, rh) = self._jaw(np.asarray(jaw, dtype=np.float64))
        _kernel().overlap_areas(np.ascontiguousarray(pts, dtype=np.float64),
                                np.ascontiguousarray(sizes, dtype=np.int32), pl, traps, box, area,
                                cw, ch, rw, rh, out)
        return out

    def patch_moments(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        """``(k, 7)``: the moments of each contact patch ``region ∩ jaw placed`` (fields
        ``gripdb.moments.MOMENT_FIELDS``: ∫∫ 1, u, v, u², v², uv, r dA) in the jaw's own
        frame about its origin, computed by the kernel's traversal (module docstring,
        *Moments*).  Column 0 equals :meth:`overlap_areas` at the same placements."""
        pl = np.ascontiguousarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros((len(pl), 7))
        pts, sizes = ring_arrays(region)
        if len(pl) == 0 or not len(sizes):
            return out
        traps, box, area, (cw, ch, rw, rh) = self._jaw(np.asarray(jaw, dtype=np.float64))
        _kernel().patch_moments(pts, sizes, pl, traps, box, area, cw, ch, rw, rh, out)
        return out
