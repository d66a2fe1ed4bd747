# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled loops of the ``fast`` backend (the method is in ``fast.py``'s docstring).

Why compiled: the numpy version of this method (gripdb 0.1's ``fast``) spent about 0.6 ms
of fixed set-up per call -- some 150 numpy calls -- while vatti needs under 60 µs for a
small face, so no numpy formulation could be 50× faster than vatti there; on large faces
it spent its time building (placement, piece) temporaries.  Why Cython rather than a JIT
(numba was measured): it is a build-time dependency only, so a run loads no compiler --
numba cost 0.75 s per process and 14 s for the first compile on a machine.

Exactness does not depend on the compiler: these are the float64 operations of the numpy
version, and no fast-math option is used, so nothing is reordered.  Memory: one angle's
pieces at a time, in buffers grown as needed and freed on every path.
"""

from libc.math cimport INFINITY, cos, sin
from libc.stdlib cimport free, malloc, qsort

ctypedef long long i64


cdef struct Event:
    double y
    double s


cdef struct Keyed:
    double a
    i64 i


cdef struct Ring:
    # a ring smaller than a grid cell, kept whole: box, signed area, vertices [start, start + n)
    double xmin, ymin, xmax, ymax, area
    i64 start, n


cdef int _cmp_event(const void* p, const void* q) noexcept nogil:
    cdef double a = (<const Event*>p).y
    cdef double b = (<const Event*>q).y
    return (a > b) - (a < b)


cdef int _cmp_keyed(const void* p, const void* q) noexcept nogil:
    cdef double a = (<const Keyed*>p).a
    cdef double b = (<const Keyed*>q).a
    return (a > b) - (a < b)


# ---- the jaw: trapezoids with horizontal bases ------------------------------------------
# rows of 8: (t0, t1, xl0, xl1, xr0, xr1, sl, sr); sl, sr = dx/dy of the left, right side


cdef inline double _relu_mean(double p, double q) noexcept nogil:
    """Mean of max(s, 0) for s linear from p to q: (p⁺ + q⁺)² / (2 (|p| + |q|)), which is
    (p + q) / 2 when neither is negative and 0 when neither is positive (those two, by far
    the most common, skip the division)."""
    cdef double s, den
    if p >= 0.0 and q >= 0.0:
        return 0.5 * (p + q)
    if p <= 0.0 and q <= 0.0:
        return 0.0
    s = p if p > 0.0 else q
    den = (p if p >= 0.0 else -p) + (q if q >= 0.0 else -q)
    return s * s / (2.0 * den)


cdef inline double _clamp(double v, double lo, double hi) noexcept nogil:
    return lo if v < lo else (hi if v > hi else v)


cdef double _edge_integral(double x0, double y0, double y1, double slope,
                           const double* tr, int nt) noexcept nogil:
    """∫_e φ dy for the segment from (x0, y0) to height y1 (jaw frame), slope = dx/dy."""
    cdef double acc = 0.0, ya, yb, h, xa, xb
    cdef int i
    cdef const double* t
    for i in range(nt):
        t = tr + 8 * i
        ya = _clamp(y0, t[0], t[1])
        yb = _clamp(y1, t[0], t[1])
        h = yb - ya
        if h == 0.0:
            continue
        xa = x0 + slope * (ya - y0)
        xb = x0 + slope * (yb - y0)
        acc += h * (_relu_mean(xa - (t[2] + t[6] * (ya - t[0])), xb - (t[2] + t[6] * (yb - t[0])))
                    - _relu_mean(xa - (t[4] + t[7] * (ya - t[0])), xb - (t[4] + t[7] * (yb - t[0]))))
    return acc


cdef double _area_below(double v, const double* tr, int nt) noexcept nogil:
    """Jaw area below height v."""
    cdef double acc = 0.0, tt, w0, w1
    cdef int i
    cdef const double* t
    for i in range(nt):
        t = tr + 8 * i
        if v <= t[0]:
            continue
        tt = v if v < t[1] else t[1]
        w0 = t[4] - t[2]
        w1 = t[5] - t[3]
        acc += (tt - t[0]) * (w0 + 0.5 * (w1 - w0) * (tt - t[0]) / (t[1] - t[0]))
    return acc


cdef bint _box_in_jaw(double x0, double y0, double x1, double y1, const double* tr,
                     int nt) noexcept nogil:
    """Whether the box lies in one of the jaw's trapezoids (then in the jaw); the sides
    are linear, so checking them at the box's bottom and top heights is enough."""
    cdef int i
    cdef const double* t
    for i in range(nt):
        t = tr + 8 * i
        if y0 < t[0] or y1 > t[1]:
            continue
        if (t[2] + t[6] * (y0 - t[0]) <= x0 and t[2] + t[6] * (y1 - t[0]) <= x0
                and t[4] + t[7] * (y0 - t[0]) >= x1 and t[4] + t[7] * (y1 - t[0]) >= x1):
            return True
    return False


cdef inline i64 _cell(double v, double origin, double size) noexcept nogil:
    """floor((v - origin) / size): monotone in v, which is all the method relies on."""
    cdef double t = (v - origin) / size
    cdef i64 k
    if t > 1e15:  # far outside any grid (and inside i64)
        t = 1e15
    elif t < -1e15:
        t = -1e15
    k = <i64>t
    return k - 1 if t < k else k


# ---- one angle: the region rotated, cut at the grid lines, filed by cell -----------------


cdef struct Angle:
    # grid
    double ox, oy, cw, ch
    i64 ncol, nrow, sx, sy
    # per region vertex
    double* rx
    double* ry
    i64* ci
    i64* ri
    i64* first
    # per piece vertex
    double* vx
    double* vy
    i64* vnext
    i64* vprev
    i64* pcol
    i64* cell
    # pieces in cell order
    double* px0
    double* py0
    double* py1
    double* pslope
    double* pxmax
    i64* cstart
    i64* fill
    # far-right chain ends per column, sorted by height, with running sums of the signs
    i64* estart
    Event* ev
    double* eP
    # small rings, whole, in cell order (cell of the box's lower-left corner)
    unsigned char* small
    double* rslope
    Ring* rings
    i64* rcstart
    i64 sxr, syr
    const i64* nxt


cdef void _null_angle(Angle* g) noexcept nogil:
    g.rx = NULL; g.ry = NULL; g.ci = NULL; g.ri = NULL; g.first = NULL
    g.vx = NULL; g.vy = NULL; g.vnext = NULL; g.vprev = NULL; g.pcol = NULL; g.cell = NULL
    g.px0 = NULL; g.py0 = NULL; g.py1 = NULL; g.pslope = NULL; g.pxmax = NULL
    g.cstart = NULL; g.fill = NULL; g.estart = NULL; g.ev = NULL; g.eP = NULL
    g.small = NULL; g.rslope = NULL; g.rings = NULL; g.rcstart = NULL; g.nxt = NULL


cdef void _free_angle(Angle* g) noexcept nogil:
    free(g.rx); free(g.ry); free(g.ci); free(g.ri); free(g.first)
    free(g.vx); free(g.vy); free(g.vnext); free(g.vprev); free(g.pcol); free(g.cell)
    free(g.px0); free(g.py0); free(g.py1); free(g.pslope); free(g.pxmax)
    free(g.cstart); free(g.fill); free(g.estart); free(g.ev); free(g.eP)
    free(g.small); free(g.rslope); free(g.rings); free(g.rcstart)
    _null_angle(g)


cdef int _build(Angle* g, const double* pts, const i64* nxt, i64 n_e, const int* sizes,
                i64 n_rings, double c, double s, double cw, double ch, double rw,
                double rh) noexcept nogil:
    """Rotate the region by R(-a); keep the rings within ``rw × rh`` whole; cut the other
    rings' edges at the grid lines into pieces, file the pieces by cell (column-major) and
    list the far-right chain ends per grid column.  Returns -1 when out of memory (the
    caller frees ``g``)."""
    cdef i64 i, j, p, q, w, k, v, gg, nc, nr, kc, kr, dc, dr, n_v, n_cells, n_ev, c0, r0
    cdef i64 cp, cn, lo, hi, r, n_small, a0
    cdef double ax, ay, bx, by, tc, tr, line, xmax, ymax, dy, sign, bx0, by0, bx1, by1, area
    cdef bint small
    cdef Ring* sorted_rings
    _free_angle(g)
    g.nxt = nxt
    g.rx = <double*>malloc(n_e * sizeof(double))
    g.ry = <double*>malloc(n_e * sizeof(double))
    g.ci = <i64*>malloc(n_e * sizeof(i64))
    g.ri = <i64*>malloc(n_e * sizeof(i64))
    g.first = <i64*>malloc((n_e + 1) * sizeof(i64))
    if not (g.rx and g.ry and g.ci and g.ri and g.first):
        return -1
    g.ox = INFINITY
    g.oy = INFINITY
    xmax = -INFINITY
    ymax = -INFINITY
    for i in range(n_e):
        g.rx[i] = c * pts[2 * i] + s * pts[2 * i + 1]
        g.ry[i] = -s * pts[2 * i] + c * pts[2 * i + 1]
        g.ox = g.rx[i] if g.rx[i] < g.ox else g.ox
        g.oy = g.ry[i] if g.ry[i] < g.oy else g.oy
        xmax = g.rx[i] if g.rx[i] > xmax else xmax
        ymax = g.ry[i] if g.ry[i] > ymax else ymax
    g.ncol = _cell(xmax, g.ox, cw) + 1
    g.nrow = _cell(ymax, g.oy, ch) + 1
    # a jaw far smaller than the face: coarser cells, so the cell index stays O(vertices)
    while g.ncol * g.nrow > (8 * n_e if 8 * n_e > 4096 else 4096):
        cw *= 2.0
        ch *= 2.0
        g.ncol = _cell(xmax, g.ox, cw) + 1
        g.nrow = _cell(ymax, g.oy, ch) + 1
    g.cw = cw
    g.ch = ch
    for i in range(n_e):
        g.ci[i] = _cell(g.rx[i], g.ox, cw)
        g.ri[i] = _cell(g.ry[i], g.oy, ch)
    # --- rings within rw x rh stay whole (a hole under the jaw is then O(1)) -------------
    n_cells = g.ncol * g.nrow
    g.small = <unsigned char*>malloc(n_e * sizeof(unsigned char))
    g.rslope = <double*>malloc(n_e * sizeof(double))
    g.rings = <Ring*>malloc((n_rings + 1) * sizeof(Ring))
    g.rcstart = <i64*>malloc((n_cells + 1) * sizeof(i64))
    g.fill = <i64*>malloc((n_cells + g.ncol + 1) * sizeof(i64))
    g.cell = <i64*>malloc((n_e + n_rings + 1) * sizeof(i64))
    if not (g.small and g.rslope and g.rings and g.rcstart and g.fill and g.cell):
        return -1
    for k in range(n_cells + 1):
        g.rcstart[k] = 0
    g.sxr = 0
    g.syr = 0
    a0 = 0
    for r in range(n_rings):
        bx0 = INFINITY
        by0 = INFINITY
        bx1 = -INFINITY
        by1 = -INFINITY
        area = 0.0
        for i in range(a0, a0 + sizes[r]):
            j = nxt[i]
            bx0 = g.rx[i] if g.rx[i] < bx0 else bx0
            by0 = g.ry[i] if g.ry[i] < by0 else by0
            bx1 = g.rx[i] if g.rx[i] > bx1 else bx1
            by1 = g.ry[i] if g.ry[i] > by1 else by1
            area += g.rx[i] * g.ry[j] - g.rx[j] * g.ry[i]
        small = bx1 - bx0 <= rw and by1 - by0 <= rh
        for i in range(a0, a0 + sizes[r]):
            g.small[i] = small
        g.cell[r] = -1
        if small:
            for i in range(a0, a0 + sizes[r]):
                j = nxt[i]
                dy = g.ry[j] - g.ry[i]
                g.rslope[i] = (g.rx[j] - g.rx[i]) / dy if (dy > 1e-150 or dy < -1e-150) else 0.0
            c0 = _cell(bx0, g.ox, cw)
            r0 = _cell(by0, g.oy, ch)
            k = _cell(bx1, g.ox, cw) - c0
            g.sxr = k if k > g.sxr else g.sxr
            k = _cell(by1, g.oy, ch) - r0
            g.syr = k if k > g.syr else g.syr
            c0 = 0 if c0 < 0 else (g.ncol - 1 if c0 > g.ncol - 1 else c0)
            r0 = 0 if r0 < 0 else (g.nrow - 1 if r0 > g.nrow - 1 else r0)
            g.cell[r] = c0 * g.nrow + r0
            g.rcstart[g.cell[r] + 1] += 1
            # the ring's data, filed below once the cell counts are known
            g.rings[r].xmin = bx0
            g.rings[r].ymin = by0
            g.rings[r].xmax = bx1
            g.rings[r].ymax = by1
            g.rings[r].area = 0.5 * area
            g.rings[r].start = a0
            g.rings[r].n = sizes[r]
        a0 += sizes[r]
    for k in range(n_cells):
        g.rcstart[k + 1] += g.rcstart[k]
    for k in range(n_cells):
        g.fill[k] = g.rcstart[k]
    # file in cell order, in place: a second array is not needed since rings are few
    n_small = g.rcstart[n_cells]
    sorted_rings = <Ring*>malloc((n_small + 1) * sizeof(Ring))
    if not sorted_rings:
        return -1
    for r in range(n_rings):
        if g.cell[r] >= 0:
            sorted_rings[g.fill[g.cell[r]]] = g.rings[r]
            g.fill[g.cell[r]] += 1
    free(g.rings)
    g.rings = sorted_rings
    free(g.fill)
    free(g.cell)
    g.fill = NULL
    g.cell = NULL
    # --- pieces: each edge cut at the column and row lines it crosses, in order along it
    g.first[0] = 0
    for i in range(n_e):
        j = nxt[i]
        nc = g.ci[j] - g.ci[i]
        nr = g.ri[j] - g.ri[i]
        g.first[i + 1] = g.first[i] + (
            0 if g.small[i] else 1 + (nc if nc >= 0 else -nc) + (nr if nr >= 0 else -nr))
    n_v = g.first[n_e]
    g.vx = <double*>malloc(n_v * sizeof(double))
    g.vy = <double*>malloc(n_v * sizeof(double))
    g.vnext = <i64*>malloc(n_v * sizeof(i64))
    g.vprev = <i64*>malloc(n_v * sizeof(i64))
    g.pcol = <i64*>malloc(n_v * sizeof(i64))
    g.cell = <i64*>malloc(n_v * sizeof(i64))
    if not (g.vx and g.vy and g.vnext and g.vprev and g.pcol and g.cell):
        return -1
    for i in range(n_e):
        if g.small[i]:
            continue
        j = nxt[i]
        ax = g.rx[i]
        ay = g.ry[i]
        bx = g.rx[j]
        by = g.ry[j]
        p = g.first[i]
        g.vx[p] = ax
        g.vy[p] = ay
        p += 1
        dc = 1 if g.ci[j] > g.ci[i] else -1
        dr = 1 if g.ri[j] > g.ri[i] else -1
        nc = (g.ci[j] - g.ci[i]) * dc
        nr = (g.ri[j] - g.ri[i]) * dr
        # the k-th line crossed: index ci + 1 + k going right, ci - k going left (rows alike)
        kc = 0
        kr = 0
        tc = 2.0
        tr = 2.0
        if nc:
            line = g.ox + (g.ci[i] + (1 if dc > 0 else 0)) * cw
            tc = _clamp((line - ax) / (bx - ax), 0.0, 1.0)
        if nr:
            line = g.oy + (g.ri[i] + (1 if dr > 0 else 0)) * ch
            tr = _clamp((line - ay) / (by - ay), 0.0, 1.0)
        while kc < nc or kr < nr:
            if kr >= nr or (kc < nc and tc <= tr):
                g.vx[p] = g.ox + (g.ci[i] + (1 + kc if dc > 0 else -kc)) * cw
                g.vy[p] = ay + tc * (by - ay)
                kc += 1
                if kc < nc:
                    line = g.ox + (g.ci[i] + (1 + kc if dc > 0 else -kc)) * cw
                    tc = _clamp((line - ax) / (bx - ax), 0.0, 1.0)
            else:
                g.vx[p] = ax + tr * (bx - ax)
                g.vy[p] = g.oy + (g.ri[i] + (1 + kr if dr > 0 else -kr)) * ch
                kr += 1
                if kr < nr:
                    line = g.oy + (g.ri[i] + (1 + kr if dr > 0 else -kr)) * ch
                    tr = _clamp((line - ay) / (by - ay), 0.0, 1.0)
            p += 1
        for q in range(g.first[i], g.first[i + 1] - 1):
            g.vnext[q] = q + 1
        g.vnext[g.first[i + 1] - 1] = g.first[j]
    for q in range(n_v):
        g.vprev[g.vnext[q]] = q
    # --- file the pieces by the cell of their lower-left corner ---------------------------
    g.sx = 0
    g.sy = 0
    for q in range(n_v):
        w = g.vnext[q]
        c0 = _cell(g.vx[q] if g.vx[q] < g.vx[w] else g.vx[w], g.ox, cw)
        r0 = _cell(g.vy[q] if g.vy[q] < g.vy[w] else g.vy[w], g.oy, ch)
        k = _cell(g.vx[q] if g.vx[q] > g.vx[w] else g.vx[w], g.ox, cw) - c0
        g.sx = k if k > g.sx else g.sx
        k = _cell(g.vy[q] if g.vy[q] > g.vy[w] else g.vy[w], g.oy, ch) - r0
        g.sy = k if k > g.sy else g.sy
        c0 = 0 if c0 < 0 else (g.ncol - 1 if c0 > g.ncol - 1 else c0)
        r0 = 0 if r0 < 0 else (g.nrow - 1 if r0 > g.nrow - 1 else r0)
        g.pcol[q] = c0
        g.cell[q] = c0 * g.nrow + r0
    n_cells = g.ncol * g.nrow
    g.cstart = <i64*>malloc((n_cells + 1) * sizeof(i64))
    g.fill = <i64*>malloc((n_cells + g.ncol + 1) * sizeof(i64))
    g.px0 = <double*>malloc(n_v * sizeof(double))
    g.py0 = <double*>malloc(n_v * sizeof(double))
    g.py1 = <double*>malloc(n_v * sizeof(double))
    g.pslope = <double*>malloc(n_v * sizeof(double))
    g.pxmax = <double*>malloc(n_v * sizeof(double))
    g.estart = <i64*>malloc((g.ncol + 1) * sizeof(i64))
    if not (g.cstart and g.fill and g.px0 and g.py0 and g.py1 and g.pslope and g.pxmax
            and g.estart):
        return -1
    for k in range(n_cells + 1):
        g.cstart[k] = 0
    for q in range(n_v):
        g.cstart[g.cell[q] + 1] += 1
    for k in range(n_cells):
        g.cstart[k + 1] += g.cstart[k]
    for k in range(n_cells):
        g.fill[k] = g.cstart[k]
    for q in range(n_v):
        w = g.vnext[q]
        k = g.fill[g.cell[q]]
        g.fill[g.cell[q]] += 1
        g.px0[k] = g.vx[q]
        g.py0[k] = g.vy[q]
        g.py1[k] = g.vy[w]
        dy = g.vy[w] - g.vy[q]
        # pieces flatter than 1e-150 count as horizontal (they add < jaw width × 1e-150)
        g.pslope[k] = (g.vx[w] - g.vx[q]) / dy if (dy > 1e-150 or dy < -1e-150) else 0.0
        g.pxmax[k] = g.vx[q] if g.vx[q] > g.vx[w] else g.vx[w]
    # --- chain ends: where the pieces right of column gg begin or end, for every gg -------
    # vertex v joins piece vprev[v] (column cp) to piece v (column cn): for cp <= gg < cn a
    # far-right chain starts there (sign -1), for cn <= gg < cp one ends (+1)
    for gg in range(g.ncol + 1):
        g.estart[gg] = 0
    for v in range(n_v):
        cp = g.pcol[g.vprev[v]]
        cn = g.pcol[v]
        lo = cp if cp < cn else cn
        hi = cp if cp > cn else cn
        for gg in range(lo, hi):
            g.estart[gg + 1] += 1
    for gg in range(g.ncol):
        g.estart[gg + 1] += g.estart[gg]
    n_ev = g.estart[g.ncol]
    g.ev = <Event*>malloc((n_ev + 1) * sizeof(Event))
    g.eP = <double*>malloc((n_ev + 1) * sizeof(double))
    if not (g.ev and g.eP):
        return -1
    for gg in range(g.ncol):
        g.fill[gg] = g.estart[gg]
    for v in range(n_v):
        cp = g.pcol[g.vprev[v]]
        cn = g.pcol[v]
        lo = cp if cp < cn else cn
        hi = cp if cp > cn else cn
        sign = -1.0 if cn > cp else 1.0
        for gg in range(lo, hi):
            g.ev[g.fill[gg]].y = g.vy[v]
            g.ev[g.fill[gg]].s = sign
            g.fill[gg] += 1
    for gg in range(g.ncol):
        if g.estart[gg + 1] - g.estart[gg] > 1:
            qsort(g.ev + g.estart[gg], g.estart[gg + 1] - g.estart[gg], sizeof(Event), _cmp_event)
    g.eP[0] = 0.0
    for k in range(n_ev):
        g.eP[k + 1] = g.eP[k] + g.ev[k].s
    return 0


cdef i64 _group_angles(const double* pl, i64 n, i64* order, i64* gstart,
                       double* gangle) noexcept nogil:
    """Placements grouped by angle: ``order[gstart[r]:gstart[r + 1]]`` have angle
    ``gangle[r]``.  A grid has few angles, so a short table and a counting sort do it in
    O(n); past 64 distinct angles it is a sort."""
    cdef i64 q, r, m = 0, last = 0, tmp
    cdef double a
    cdef i64* gid = <i64*>malloc(n * sizeof(i64))
    if gid == NULL:
        return _sort_angles(pl, n, order, gstart, gangle)
    for q in range(n):
        a = pl[3 * q + 2]
        if m and gangle[last] == a:
            gid[q] = last
            continue
        r = 0
        while r < m and gangle[r] != a:
            r += 1
        if r == m:
            if m == 64:
                free(gid)
                return _sort_angles(pl, n, order, gstart, gangle)
            gangle[m] = a
            m += 1
        gid[q] = r
        last = r
    for r in range(m + 1):
        gstart[r] = 0
    for q in range(n):
        gstart[gid[q] + 1] += 1
    for r in range(m):
        gstart[r + 1] += gstart[r]
    for q in range(n):
        order[gstart[gid[q]]] = q
        gstart[gid[q]] += 1
    # gstart[r] now ends group r: shift back to starts
    for r in range(m, 0, -1):
        gstart[r] = gstart[r - 1]
    gstart[0] = 0
    free(gid)
    return m


cdef i64 _sort_angles(const double* pl, i64 n, i64* order, i64* gstart,
                      double* gangle) noexcept nogil:
    """The general case of ``_group_angles``: sort by angle, then cut at changes."""
    cdef i64 q, m = 0
    cdef Keyed* keyed = <Keyed*>malloc(n * sizeof(Keyed))
    if keyed == NULL:  # no memory for the sort: one group per placement, in input order
        for q in range(n):
            order[q] = q
            gstart[q] = q
            gangle[q] = pl[3 * q + 2]
        gstart[n] = n
        return n
    for q in range(n):
        keyed[q].a = pl[3 * q + 2]
        keyed[q].i = q
    qsort(keyed, n, sizeof(Keyed), _cmp_keyed)
    for q in range(n):
        order[q] = keyed[q].i
        if q == 0 or keyed[q].a != keyed[q - 1].a:
            gangle[m] = keyed[q].a
            gstart[m] = q
            m += 1
    gstart[m] = n
    free(keyed)
    return m


cdef inline i64 _first_above(const Event* ev, i64 lo, i64 hi, double y, bint strict) noexcept nogil:
    """First index in [lo, hi) with ev.y > y (strict) or >= y; hi when there is none."""
    cdef i64 mid
    while lo < hi:
        mid = (lo + hi) >> 1
        if (ev[mid].y > y) if strict else (ev[mid].y >= y):
            hi = mid
        else:
            lo = mid + 1
    return lo


cdef void _placements(const Angle* g, const double* pl, const i64* order, i64 g0, i64 g1,
                      double c, double s, const double* tr, int nt, const double* jbox,
                      double jaw_area, double* out) noexcept nogil:
    cdef i64 n, i, gc, a0, b0, i0, i1, k, c_lo, c_hi, r_lo, r_hi, cc, base, q
    cdef double x, y, tx, ty, ylo, yhi, xlo, xhi, acc, y0, y1
    cdef const Ring* ring
    for n in range(g0, g1):
        i = order[n]
        x = pl[3 * i]
        y = pl[3 * i + 1]
        tx = c * x + s * y
        ty = -s * x + c * y
        ylo = ty + jbox[1]
        yhi = ty + jbox[3]
        xlo = tx + jbox[0]
        gc = _cell(tx + jbox[2], g.ox, g.cw)
        acc = 0.0
        # pieces right of column gc: telescoped to their chain ends
        if 0 <= gc < g.ncol:
            a0 = g.estart[gc]
            b0 = g.estart[gc + 1]
            if b0 > a0:
                i0 = _first_above(g.ev, a0, b0, ylo, True)
                i1 = _first_above(g.ev, i0, b0, yhi, False)
                acc += jaw_area * (g.eP[b0] - g.eP[i1])
                for k in range(i0, i1):
                    acc += g.ev[k].s * _area_below(g.ev[k].y - ty, tr, nt)
        # the other pieces that can touch the jaw: a window of cells
        c_lo = _cell(xlo, g.ox, g.cw) - g.sx
        c_lo = c_lo if c_lo > 0 else 0
        c_hi = gc if gc < g.ncol - 1 else g.ncol - 1
        r_lo = _cell(ylo, g.oy, g.ch) - g.sy
        r_lo = r_lo if r_lo > 0 else 0
        r_hi = _cell(yhi, g.oy, g.ch)
        r_hi = r_hi if r_hi < g.nrow - 1 else g.nrow - 1
        if r_lo <= r_hi:
            for cc in range(c_lo, c_hi + 1):
                base = cc * g.nrow
                for q in range(g.cstart[base + r_lo], g.cstart[base + r_hi + 1]):
                    # exactly-zero pieces skipped: left of the jaw, or above / below it
                    if g.pxmax[q] <= xlo:
                        continue
                    y0 = g.py0[q]
                    y1 = g.py1[q]
                    if (y0 >= yhi and y1 >= yhi) or (y0 <= ylo and y1 <= ylo):
                        continue
                    acc += _edge_integral(g.px0[q] - tx, y0 - ty, y1 - ty, g.pslope[q], tr, nt)
        # small rings: 0 when apart from the jaw's box (a closed ring right of the jaw
        # telescopes to 0 too), their signed area when inside the jaw, else edge by edge
        c_lo = _cell(xlo, g.ox, g.cw) - g.sxr
        c_lo = c_lo if c_lo > 0 else 0
        r_lo = _cell(ylo, g.oy, g.ch) - g.syr
        r_lo = r_lo if r_lo > 0 else 0
        xhi = tx + jbox[2]
        if r_lo <= r_hi:
            for cc in range(c_lo, c_hi + 1):
                base = cc * g.nrow
                for q in range(g.rcstart[base + r_lo], g.rcstart[base + r_hi + 1]):
                    ring = &g.rings[q]
                    if ring.xmax <= xlo or ring.xmin >= xhi or ring.ymax <= ylo or ring.ymin >= yhi:
                        continue
                    if _box_in_jaw(ring.xmin - tx, ring.ymin - ty, ring.xmax - tx, ring.ymax - ty,
                                   tr, nt):
                        acc += ring.area
                        continue
                    for k in range(ring.start, ring.start + ring.n):
                        acc += _edge_integral(g.rx[k] - tx, g.ry[k] - ty, g.ry[g.nxt[k]] - ty,
                                              g.rslope[k], tr, nt)
        out[i] = acc


def overlap_areas(const double[:, ::1] pts, const int[::1] sizes, const double[:, ::1] pl,
                  const double[:, ::1] traps, const double[::1] jbox, double jaw_area,
                  double cw, double ch, double rw, double rh, double[::1] out):
    """``out[i]`` = area of the jaw at placement ``pl[i] = (x, y, angle)`` ∩ the region
    whose rings are the rows of ``pts`` split by ``sizes`` (non-zero rule, outer rings
    counter-clockwise, holes clockwise); ``traps`` from ``fast.jaw_trapezoids``, ``jbox``
    the jaw's ``(xmin, ymin, xmax, ymax)``, ``cw, ch`` the grid cell size; rings whose
    box (at an angle) is within ``rw × rh`` are kept whole instead of cut into pieces."""
    cdef i64 n_e = pts.shape[0], n = pl.shape[0], start = 0, r, q, g0, g1
    cdef int nt = traps.shape[0], failed = 0
    cdef double c, s
    cdef Angle g
    cdef i64* nxt
    cdef i64 n_groups
    cdef i64* order
    cdef i64* gstart
    cdef double* gangle
    if n == 0 or n_e == 0:
        return
    if pl.shape[1] != 3 or pts.shape[1] != 2 or traps.shape[1] != 8 or jbox.shape[0] != 4 \
            or out.shape[0] != n:
        raise ValueError("overlap_areas: array shapes do not match")
    _null_angle(&g)
    nxt = <i64*>malloc(n_e * sizeof(i64))
    order = <i64*>malloc(n * sizeof(i64))
    gstart = <i64*>malloc((n + 1) * sizeof(i64))
    gangle = <double*>malloc(n * sizeof(double))
    try:
        if not (nxt and order and gstart and gangle):
            raise MemoryError()
        with nogil:
            for r in range(sizes.shape[0]):
                for q in range(start, start + sizes[r] - 1):
                    nxt[q] = q + 1
                nxt[start + sizes[r] - 1] = start
                start += sizes[r]
            n_groups = _group_angles(&pl[0, 0], n, order, gstart, gangle)
            for r in range(n_groups):
                g0 = gstart[r]
                g1 = gstart[r + 1]
                c = cos(gangle[r])
                s = sin(gangle[r])
                if _build(&g, &pts[0, 0], nxt, n_e, &sizes[0], sizes.shape[0], c, s, cw, ch,
                          rw, rh) != 0:
                    failed = 1
                    break
                _placements(&g, &pl[0, 0], order, g0, g1, c, s, &traps[0, 0], nt, &jbox[0],
                            jaw_area, &out[0])
        if failed:
            raise MemoryError()
    finally:
        _free_angle(&g)
        free(nxt)
        free(order)
        free(gstart)
        free(gangle)


def area_below(double v, const double[:, ::1] traps):
    """Jaw area below height ``v`` (the kernel's own formula; for tests and set-up)."""
    if traps.shape[0] == 0:
        return 0.0
    return _area_below(v, &traps[0, 0], traps.shape[0])


def edge_integral(double x0, double y0, double y1, double slope, const double[:, ::1] traps):
    """``∫_e φ dy`` for one segment (the kernel's own formula; for tests)."""
    if traps.shape[0] == 0:
        return 0.0
    return _edge_integral(x0, y0, y1, slope, &traps[0, 0], traps.shape[0])


# ---- grid points in a region --------------------------------------------------------------


def grid_in_region(const double[:, ::1] pts, const int[::1] sizes, double x0, double y0,
                   double d, i64 nx, i64 ny, double tol, unsigned char[::1] out):
    """``out[i * ny + j]`` = whether the grid point ``(x0 + d i, y0 + d j)`` lies in the
    closed region: winding number != 0, or within ``tol`` of a ring's edge.

    The same predicate as ``Region.contains`` (and the same point coordinates as
    ``pipeline.grid``), output-sensitive: each edge adds a difference entry per grid row it
    crosses (the points left of it, along the row), and tests exactly only the few points
    that may lie within ``tol`` of it.  A point more than ``tol`` from every edge has a
    robust side test, so the row-crossing shortcut cannot change its answer; the others
    are on an edge and in the region whatever their winding number."""
    cdef i64 r, a0, i, i2, j, k, q, jlo, ilo, ihi, cut
    cdef double ax, ay, bx, by, py, px, xint, seg2, L, cross, t, w, lo, hi, lo2, hi2, dy
    cdef int up
    cdef int* diff
    if nx <= 0 or ny <= 0:
        return
    if out.shape[0] != nx * ny or pts.shape[1] != 2:
        raise ValueError("grid_in_region: array shapes do not match")
    diff = <int*>malloc(ny * (nx + 1) * sizeof(int))
    if diff == NULL:
        raise MemoryError()
    with nogil:
        for q in range(ny * (nx + 1)):
            diff[q] = 0
        for q in range(nx * ny):
            out[q] = 0
        a0 = 0
        for r in range(sizes.shape[0]):
            for i in range(a0, a0 + sizes[r]):
                k = i + 1 if i + 1 < a0 + sizes[r] else a0
                ax = pts[i, 0]
                ay = pts[i, 1]
                bx = pts[k, 0]
                by = pts[k, 1]
                dy = by - ay
                # --- winding: rows with ay <= y < by (up, +1) or by <= y < ay (down, -1);
                #     the points strictly left of the edge along the row
                if dy != 0.0:
                    up = 1 if dy > 0.0 else -1
                    lo = ay if dy > 0.0 else by
                    hi = by if dy > 0.0 else ay
                    jlo = <i64>((lo - y0) / d) - 1
                    jlo = jlo if jlo > 0 else 0
                    for j in range(jlo, ny):
                        py = y0 + d * j
                        if py >= hi:
                            break
                        if py < lo:
                            continue
                        xint = ax + (bx - ax) * (py - ay) / dy
                        t = (xint - x0) / d
                        if t <= 0.0:
                            continue
                        cut = <i64>t + 1 if t < nx else nx
                        while cut > 0 and x0 + d * (cut - 1) >= xint:
                            cut -= 1
                        while cut < nx and x0 + d * cut < xint:
                            cut += 1
                        diff[j * (nx + 1)] += up
                        diff[j * (nx + 1) + cut] -= up
                # --- on the edge: the candidates within 2 tol of the segment's box and of
                #     its line, tested exactly as Region.contains does
                seg2 = (bx - ax) * (bx - ax) + dy * dy
                L = seg2 ** 0.5
                lo = (ay if ay < by else by) - 2.0 * tol
                hi = (ay if ay > by else by) + 2.0 * tol
                jlo = <i64>((lo - y0) / d) - 1
                jlo = jlo if jlo > 0 else 0
                for j in range(jlo, ny):
                    py = y0 + d * j
                    if py > hi:
                        break
                    if py < lo:
                        continue
                    lo2 = (ax if ax < bx else bx) - 2.0 * tol
                    hi2 = (ax if ax > bx else bx) + 2.0 * tol
                    if dy != 0.0:
                        xint = ax + (bx - ax) * (py - ay) / dy
                        w = tol * L / (dy if dy > 0.0 else -dy) + 2.0 * tol
                        lo2 = lo2 if lo2 > xint - w else xint - w
                        hi2 = hi2 if hi2 < xint + w else xint + w
                    if hi2 < lo2:
                        continue
                    ilo = <i64>((lo2 - x0) / d) - 1
                    ilo = ilo if ilo > 0 else 0
                    ihi = <i64>((hi2 - x0) / d) + 2
                    ihi = ihi if ihi < nx else nx
                    for i2 in range(ilo, ihi):
                        px = x0 + d * i2
                        cross = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
                        t = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / (seg2 if seg2 > 0.0 else 1.0)
                        if (cross if cross >= 0.0 else -cross) <= tol * L and 0.0 <= t <= 1.0:
                            out[i2 * ny + j] = 1
            a0 += sizes[r]
        for j in range(ny):
            q = 0
            for i in range(nx):
                q += diff[j * (nx + 1) + i]
                if q != 0:
                    out[i * ny + j] = 1
    free(diff)
