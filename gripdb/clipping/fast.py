"""Batched overlap areas by Green's theorem: all placements of a face in one numpy pass.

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
``A(y1) - A(y0)`` with ``A(t)`` the jaw area below height ``t``: it does not depend on
the edge's x, so the far-right edges sum to ``area(J) · M(c) + Σ jumps`` where

* ``M(c) = Σ_{far-right pieces} [y0 ≤ c] - [y1 ≤ c]`` at the jaw's bottom ``c``: read
  from a table built once per angle (vertices sorted by height × grid column), and
* the jumps are the vertices *strictly inside* the jaw's height range where a far-right
  piece meets a piece that is not far right; that neighbour is always one of the
  placement's candidate pieces, so each jump is found from the candidate side.

The region's edges are cut at the lines of a grid (cells about the jaw's size) into
*pieces* (the cut points are new vertices, a perturbation of one rounding error), and
each piece is filed under the cell of its lower-left corner ``(κ(x_min), ρ(y_min))`` with
monotone cell functions ``κ, ρ``.  "Far right" means ``κ(x_min) > κ(x_max(J) + τ_x)``: an
integer comparison used identically by the table, the candidate filter and the jump test,
so every piece is counted exactly once.  Monotonicity alone (no exact cell containment)
proves that the candidate cells -- columns ``κ(x_min(J)) - s_x … κ(x_max(J))`` and rows
``ρ(y_min(J)) - s_y … ρ(y_max(J))``, with ``s`` the widest cell span of any piece --
hold every piece that is not far right and not trivially zero, and every jump vertex.

*Cost.*  Per call: one pass over (angles × pieces) to build the grids and tables; per
placement a few cell look-ups; per (placement, nearby piece) pair ~60 flops.  Placements
are processed in bounded chunks, so peak memory is O(chunk + pieces × columns), not
O(grid).
"""

from __future__ import annotations

import numpy as np

from ..geometry import Region
from .base import ClippingBackend

#: placements processed together (bounds the per-pair temporaries)
_CHUNK = 20_000
_PAIRS = 16_384
#: the (angles × columns × vertices) count tables are kept below this many entries
_TABLE_MAX = 8_000_000


def jaw_trapezoids(jaw: np.ndarray) -> np.ndarray:
    """Cut a simple polygon into trapezoids with horizontal bases.

    Returns ``(t, 6)`` rows ``(y0, y1, xl0, xl1, xr0, xr1)``: between heights ``y0 < y1``
    the trapezoid spans ``x_l(y) .. x_r(y)``, linear from ``(xl0, xr0)`` at ``y0`` to
    ``(xl1, xr1)`` at ``y1``.  The union of the trapezoids is the polygon (even-odd pairing
    of the edges crossing each slab, which is exact for a simple polygon).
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
            rows.append((y0, y1, xa[i], xb[i], xa[i + 1], xb[i + 1]))
    return np.array(rows, dtype=np.float64).reshape(-1, 6)


def _relu_mean(p, q):
    """Mean of ``max(s, 0)`` for ``s`` running linearly from ``p`` to ``q``.

    One formula for every sign pattern: ``(p⁺ + q⁺)² / (2 (|p| + |q|))`` -- it is
    ``(p + q) / 2`` when both are ≥ 0, ``m² / (2 (m - n))`` when they straddle 0
    (``m > 0 > n``) and 0 when both are ≤ 0; no cancellation in any case.
    """
    s = np.maximum(p, 0.0) + np.maximum(q, 0.0)
    den = np.abs(p) + np.abs(q)
    return s * s / (2.0 * np.maximum(den, 1e-300))


def edge_integrals(x0, y0, y1, slope, traps: np.ndarray):
    """``∫_e φ dy`` for segments from ``(x0, y0)`` to height ``y1`` in the jaw frame, with
    ``slope = dx/dy`` (0 for horizontal segments, which contribute nothing)."""
    out = np.zeros_like(y0)
    for t0, t1, xl0, xl1, xr0, xr1 in traps:
        ya = np.clip(y0, t0, t1)
        yb = np.clip(y1, t0, t1)
        h = yb - ya
        xa = x0 + slope * (ya - y0)
        xb = x0 + slope * (yb - y0)
        if xl0 == xl1 and xr0 == xr1:
            pa, pb, qa, qb = xa - xl0, xb - xl0, xa - xr0, xb - xr0
        else:
            sl = (xl1 - xl0) / (t1 - t0)
            sr = (xr1 - xr0) / (t1 - t0)
            pa, pb = xa - (xl0 + sl * (ya - t0)), xb - (xl0 + sl * (yb - t0))
            qa, qb = xa - (xr0 + sr * (ya - t0)), xb - (xr0 + sr * (yb - t0))
        out += h * (_relu_mean(pa, pb) - _relu_mean(qa, qb))
    return out


def area_below(t, traps: np.ndarray):
    """Jaw area below height ``t`` (array), from its trapezoids."""
    out = np.zeros_like(t)
    for t0, t1, xl0, xl1, xr0, xr1 in traps:
        tt = np.clip(t, t0, t1)
        w0, w1 = xr0 - xl0, xr1 - xl1
        out += (tt - t0) * (w0 + 0.5 * (w1 - w0) * (tt - t0) / (t1 - t0))
    return out


def _group(values: np.ndarray):
    """``np.unique(values, return_inverse=True)``, cheaper for few distinct values."""
    order = np.argsort(values, kind="stable")
    v = values[order]
    new = np.empty(len(v), dtype=bool)
    new[0] = True
    np.not_equal(v[1:], v[:-1], out=new[1:])
    inv = np.empty(len(v), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return v[new], inv


class _Grid:
    """The region rotated to every angle, cut into grid pieces, with its count table."""

    def __init__(self, rings, angles, cell_w, cell_h):
        pts = np.concatenate(rings)
        n_e = len(pts)
        sizes = np.array([len(r) for r in rings])
        ring_start = np.repeat(np.cumsum(sizes) - sizes, sizes)
        ring_end = np.repeat(np.cumsum(sizes), sizes)
        nxt = np.arange(1, n_e + 1)
        nxt[nxt == ring_end] = ring_start[nxt == ring_end]
        k_n = len(angles)
        c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
        px = c * pts[:, 0] + s * pts[:, 1]  # (K, E): R(-a) p
        py = -s * pts[:, 0] + c * pts[:, 1]
        self.ox, self.oy = px.min(axis=1), py.min(axis=1)
        self.cw, self.ch = cell_w, cell_h
        kk = np.repeat(np.arange(k_n), n_e)
        ax, ay = px.ravel(), py.ravel()
        bx, by = px[:, nxt].ravel(), py[:, nxt].ravel()
        ca, cb = self.col(ax, kk), self.col(bx, kk)
        ra, rb = self.row(ay, kk), self.row(by, kk)
        self.ncol = int(max(ca.max(), 0)) + 1
        self.nrow = int(max(ra.max(), 0)) + 1
        # --- cut every edge at the grid lines it crosses -------------------------------
        n_c, n_r = np.abs(cb - ca), np.abs(rb - ra)
        eid = np.arange(k_n * n_e)
        parts_t, parts_x, parts_y, parts_e = [np.full(len(eid), -1.0)], [ax], [ay], [eid]
        for n, lo, ox_or_oy, size, is_x in (
            (n_c, np.minimum(ca, cb), self.ox, cell_w, True),
            (n_r, np.minimum(ra, rb), self.oy, cell_h, False),
        ):
            tot = int(n.sum())
            if tot == 0:
                continue
            e = np.repeat(eid, n)
            j = lo[e] + 1 + (np.arange(tot) - np.repeat(np.cumsum(n) - n, n))
            line = ox_or_oy[kk[e]] + j * size
            if is_x:
                d = bx[e] - ax[e]
                t = np.clip((line - ax[e]) / d, 0.0, 1.0)
                xs, ys = line, ay[e] + t * (by[e] - ay[e])
            else:
                d = by[e] - ay[e]
                t = np.clip((line - ay[e]) / d, 0.0, 1.0)
                xs, ys = ax[e] + t * (bx[e] - ax[e]), line
            parts_t.append(t)
            parts_x.append(xs)
            parts_y.append(ys)
            parts_e.append(e)
        pt, pe = np.concatenate(parts_t), np.concatenate(parts_e)
        order = np.lexsort((pt, pe))
        vx = np.concatenate(parts_x)[order]
        vy = np.concatenate(parts_y)[order]
        ve = pe[order]
        n_v = len(vx)
        # pieced rings: vertex i → i + 1, except the last vertex of a ring
        ring_id = (kk * n_e + ring_start[eid % n_e])[ve]
        last = np.ones(n_v, dtype=bool)
        last[:-1] = ring_id[1:] != ring_id[:-1]
        first_of_ring = np.flatnonzero(np.r_[True, last[:-1]])
        vnext = np.arange(1, n_v + 1)
        vnext[last] = first_of_ring
        vprev = np.empty(n_v, dtype=np.int64)
        vprev[vnext] = np.arange(n_v)
        vk = kk[ve]
        wx, wy = vx[vnext], vy[vnext]
        xmin, ymin = np.minimum(vx, wx), np.minimum(vy, wy)
        pcol, prow = self.col(xmin, vk), self.row(ymin, vk)
        self.sx = int(max((self.col(np.maximum(vx, wx), vk) - pcol).max(), 0))
        self.sy = int(max((self.row(np.maximum(vy, wy), vk) - prow).max(), 0))
        pcol = np.clip(pcol, 0, self.ncol - 1)
        prow = np.clip(prow, 0, self.nrow - 1)
        # --- file the pieces by cell (angle, column, row), column-major ------------------
        cell = (vk * self.ncol + pcol) * self.nrow + prow
        by_cell = np.argsort(cell, kind="stable")
        n_cells = k_n * self.ncol * self.nrow
        self.start = np.zeros(n_cells + 1, dtype=np.int64)
        np.cumsum(np.bincount(cell, minlength=n_cells), out=self.start[1:])
        inv = np.empty(n_v, dtype=np.int64)
        inv[by_cell] = np.arange(n_v)
        # piece arrays in cell order; neighbours by their cell-order index
        self.x0, self.y0 = vx[by_cell], vy[by_cell]
        self.y1 = wy[by_cell]
        dy = self.y1 - self.y0
        # dx/dy; pieces flatter than 1e-150 count as horizontal (they add < jaw width × 1e-150)
        flat = np.abs(dy) <= 1e-150
        self.slope = np.divide(wx[by_cell] - self.x0, dy, out=np.zeros_like(dy), where=~flat)
        self.pcol = pcol[by_cell]
        self.prev_col = pcol[vprev][by_cell]
        self.next_col = pcol[vnext][by_cell]
        # --- count table M[k, g, n]: Σ over the n lowest vertices of angle k of
        #     [piece starting there is in columns ≥ g] - [piece ending there is] ---------
        yorder = np.lexsort((vy, vk))
        self.ysorted = vy[yorder]
        self.kstart = np.searchsorted(vk[yorder], np.arange(k_n + 1))
        rank = np.empty(n_v, dtype=np.int64)
        rank[yorder] = np.arange(n_v) - self.kstart[vk[yorder]]
        self.vmax = int(np.diff(self.kstart).max()) + 1
        g1 = self.ncol + 1
        size = k_n * g1 * self.vmax
        base = vk * g1 * self.vmax + rank + 1
        z = np.bincount(base + pcol * self.vmax, minlength=size).astype(np.int32)
        z -= np.bincount(base + pcol[vprev] * self.vmax, minlength=size).astype(np.int32)
        z = z.reshape(k_n, g1, self.vmax)
        z = np.cumsum(z[:, ::-1], axis=1)[:, ::-1]  # entry g: columns ≥ g
        self.table = np.cumsum(z, axis=2).ravel()

    def col(self, x, k):
        return np.floor((x - self.ox[k]) / self.cw).astype(np.int64)

    def row(self, y, k):
        return np.floor((y - self.oy[k]) / self.ch).astype(np.int64)


class FastBackend(ClippingBackend):
    """Exact, batched: Green's theorem over a grid of region pieces (see module docstring)."""

    name = "fast"
    description = "batched exact areas (Green's theorem, numpy): all placements of a face at once"
    exact = True

    def __init__(self, cell: float = 0.5, chunk: int = _CHUNK, pairs: int = _PAIRS):
        #: grid cell size as a multiple of the jaw's bounding box
        self.cell = float(cell)
        #: placements per batch, and (placement, piece) pairs per inner batch
        self.chunk = int(chunk)
        self.pairs = int(pairs)

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        rings = [np.asarray(r, dtype=np.float64) for r in region.rings if len(r) >= 2]
        if len(placements) == 0 or not rings:
            return out
        jaw = np.asarray(jaw, dtype=np.float64)
        traps = jaw_trapezoids(jaw)
        jaw_area = float(area_below(np.array([np.inf]), traps)[0])
        jx0, jy0 = jaw.min(axis=0)
        jx1, jy1 = jaw.max(axis=0)
        angles, kidx = _group(placements[:, 2])
        n_pieces = sum(len(r) for r in rings) * 3
        # angle batches small enough for the count tables
        per = max(1, _TABLE_MAX // max(n_pieces * 16, 1))
        for a0 in range(0, len(angles), per):
            sel = np.flatnonzero((kidx >= a0) & (kidx < a0 + per))
            grid = _Grid(rings, angles[a0 : a0 + per], self.cell * (jx1 - jx0), self.cell * (jy1 - jy0))
            for c0 in range(0, len(sel), self.chunk):
                idx = sel[c0 : c0 + self.chunk]
                out[idx] = self._areas(grid, traps, jaw_area, (jx0, jy0, jx1, jy1),
                                       placements[idx], kidx[idx] - a0)
        return out

    def _areas(self, g: _Grid, traps, jaw_area, jbox, pl, k):
        jx0, jy0, jx1, jy1 = jbox
        n = len(pl)
        c, s = np.cos(pl[:, 2]), np.sin(pl[:, 2])
        tx = c * pl[:, 0] + s * pl[:, 1]
        ty = -s * pl[:, 0] + c * pl[:, 1]
        ylo, yhi = ty + jy0, ty + jy1
        c_right = g.col(tx + jx1, k)
        gstar = np.clip(c_right + 1, 0, g.ncol)
        c_lo = np.maximum(g.col(tx + jx0, k) - g.sx, 0)
        c_hi = np.minimum(c_right, g.ncol - 1)
        r_lo = np.maximum(g.row(ylo, k) - g.sy, 0)
        r_hi = np.minimum(g.row(yhi, k), g.nrow - 1)
        # far-right pieces: area × M(bottom of the jaw)
        nb = np.empty(n, dtype=np.int64)
        if g.kstart.size == 2:
            nb[:] = np.searchsorted(g.ysorted, ylo, side="right")
        else:
            by_k = np.argsort(k, kind="stable")
            bounds = np.searchsorted(k[by_k], np.arange(len(g.kstart)))
            for a in range(len(g.kstart) - 1):
                i = by_k[bounds[a] : bounds[a + 1]]
                if len(i):
                    ys = g.ysorted[g.kstart[a] : g.kstart[a + 1]]
                    nb[i] = np.searchsorted(ys, ylo[i], side="right")
        m = g.table[(k * (g.ncol + 1) + gstar) * g.vmax + nb]
        out = jaw_area * m.astype(np.float64)
        # candidate pieces: per column one contiguous run of rows
        n_cols = int(max((c_hi - c_lo).max(initial=-1) + 1, 0))
        if n_cols == 0:
            return out
        cols = c_lo[:, None] + np.arange(n_cols)
        ok = (cols <= c_hi[:, None]) & (r_lo <= r_hi)[:, None]
        cell0 = (k[:, None] * g.ncol + np.minimum(cols, g.ncol - 1)) * g.nrow
        r_a = np.minimum(r_lo, g.nrow - 1)[:, None]
        lo = g.start[cell0 + r_a].ravel()
        cnt = (g.start[cell0 + np.maximum(r_hi[:, None], r_a) + 1] - lo.reshape(n, -1)) * ok
        # bounded batches of (placement, piece) pairs: memory and cache
        per_pl = np.cumsum(cnt.sum(axis=1))
        cnt = cnt.ravel()
        p0 = 0
        while p0 < n:
            done = per_pl[p0 - 1] if p0 else 0
            p1 = max(int(np.searchsorted(per_pl, done + self.pairs, side="right")), p0 + 1)
            self._pairs(g, traps, jaw_area, out, p0, p1, n_cols, lo, cnt, tx, ty, ylo, yhi, gstar)
            p0 = p1
        return out

    @staticmethod
    def _pairs(g, traps, jaw_area, out, p0, p1, n_cols, lo, cnt, tx, ty, ylo, yhi, gstar):
        cnt = cnt[p0 * n_cols : p1 * n_cols]
        total = int(cnt.sum())
        if total == 0:
            return
        csum = np.cumsum(cnt) - cnt
        owner = np.repeat(np.arange(len(cnt)), cnt)
        piece = lo[p0 * n_cols :][owner] + (np.arange(total) - csum[owner])
        owner //= n_cols
        owner += p0
        dx, dy = tx[owner], ty[owner]
        y0, y1 = g.y0[piece], g.y1[piece]
        contrib = edge_integrals(g.x0[piece] - dx, y0 - dy, y1 - dy, g.slope[piece], traps)
        # jumps of M inside the jaw's height range, where a far-right piece meets this one
        gs, lo_y, hi_y = gstar[owner], ylo[owner], yhi[owner]
        j0 = (g.prev_col[piece] >= gs) & (y0 > lo_y) & (y0 < hi_y)
        j1 = (g.next_col[piece] >= gs) & (y1 > lo_y) & (y1 < hi_y)
        if j0.any():
            contrib[j0] -= jaw_area - area_below(y0[j0] - dy[j0], traps)
        if j1.any():
            contrib[j1] += jaw_area - area_below(y1[j1] - dy[j1], traps)
        out[p0:p1] += np.bincount(owner - p0, weights=contrib, minlength=p1 - p0)
