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

from libc.math cimport INFINITY, asinh, cos, fabs, log, sin, sqrt
from libc.stdlib cimport free, malloc, qsort

ctypedef long long i64


# ---- row layouts ---------------------------------------------------------------------------
# The arrays passed in are C-contiguous float64 rows; the kernel reads them through these
# structs (a row of k doubles is a struct of k doubles, which has no padding -- checked at
# import), so no field is read at a bare offset.  The *_COLS constants are the row widths
# the entry points check.

cdef struct Point:
    # a row of ``pts``: a region vertex
    double x, y


cdef struct Placement:
    # a row of ``pl``: the jaw's reference point and angle in the region's frame
    double x, y, angle


cdef struct Box:
    # ``jbox``: the jaw's bounding box in its own frame
    double xmin, ymin, xmax, ymax


cdef struct Trap:
    # a row of ``fast.jaw_trapezoids``: between heights y0 < y1 the jaw spans x_l(y) ..
    # x_r(y), linear from (xl0, xr0) at y0 to (xl1, xr1) at y1; sl, sr = dx/dy of the sides
    double y0, y1, xl0, xl1, xr0, xr1, sl, sr


cdef enum:
    POINT_COLS = 2
    PLACEMENT_COLS = 3
    BOX_COLS = 4
    TRAP_COLS = 8


if (sizeof(Point) != POINT_COLS * sizeof(double) or sizeof(Box) != BOX_COLS * sizeof(double)
        or sizeof(Placement) != PLACEMENT_COLS * sizeof(double)
        or sizeof(Trap) != TRAP_COLS * sizeof(double)):
    raise ImportError("gripdb.clipping._fastkernel: a row struct is padded on this platform")


cdef struct Event:
    # a chain end on a column's line: its height and sign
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


cdef inline double _min(double a, double b) noexcept nogil:
    return a if a < b else b


cdef inline double _max(double a, double b) noexcept nogil:
    return a if a > b else b


cdef inline double _slope(double dx, double dy) noexcept nogil:
    """dx/dy; 0 for a segment flatter than 1e-150, which counts as horizontal (it adds less
    than jaw width × 1e-150)."""
    return dx / dy if (dy > 1e-150 or dy < -1e-150) else 0.0


cdef inline void _running_sum(i64* a, i64 n) noexcept nogil:
    """``a[k + 1] += a[k]`` for k < n: counts in ``a[1..n]`` become starts ``a[0..n]``."""
    cdef i64 k
    for k in range(n):
        a[k + 1] += a[k]


# ---- the jaw: trapezoids with horizontal bases ------------------------------------------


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


cdef inline double _xl(const Trap* t, double y) noexcept nogil:
    """The trapezoid's left side at height y."""
    return t.xl0 + t.sl * (y - t.y0)


cdef inline double _xr(const Trap* t, double y) noexcept nogil:
    """The trapezoid's right side at height y."""
    return t.xr0 + t.sr * (y - t.y0)


cdef double _edge_integral(double x0, double y0, double y1, double slope,
                           const Trap* tr, int nt) noexcept nogil:
    """∫_e φ dy for the segment from (x0, y0) to height y1 (jaw frame), slope = dx/dy."""
    cdef double acc = 0.0, ya, yb, h, xa, xb
    cdef int i
    cdef const Trap* t
    for i in range(nt):
        t = &tr[i]
        ya = _clamp(y0, t.y0, t.y1)
        yb = _clamp(y1, t.y0, t.y1)
        h = yb - ya
        if h == 0.0:
            continue
        xa = x0 + slope * (ya - y0)
        xb = x0 + slope * (yb - y0)
        acc += h * (_relu_mean(xa - _xl(t, ya), xb - _xl(t, yb))
                    - _relu_mean(xa - _xr(t, ya), xb - _xr(t, yb)))
    return acc


cdef double _area_below(double v, const Trap* tr, int nt) noexcept nogil:
    """Jaw area below height v."""
    cdef double acc = 0.0, tt, w0, w1
    cdef int i
    cdef const Trap* t
    for i in range(nt):
        t = &tr[i]
        if v <= t.y0:
            continue
        tt = v if v < t.y1 else t.y1
        w0 = t.xr0 - t.xl0
        w1 = t.xr1 - t.xl1
        acc += (tt - t.y0) * (w0 + 0.5 * (w1 - w0) * (tt - t.y0) / (t.y1 - t.y0))
    return acc


# ---- moments: the same integrals with f = (1, u, v, u², v², uv, r) --------------------
# ``∫_e φ_f dy`` with ``φ_f(x, y) = ∫_{-∞}^{x} 1_J(s, y) f(s, y) ds``: on one trapezoid and
# the part of an edge within its heights, ``clamp(x(y), x_l(y), x_r(y))`` is linear between
# at most two breakpoints, so the integral is ``f`` over the polygon left of that path and
# right of ``x_l`` -- a polygon moment, exact by Green's theorem (the polynomial ones) and
# the fan formula (∫∫ r dA).  Column 0 of every moment vector is the area code's own
# formula, so it equals ``overlap_areas`` bit for bit.  Hand-written: no library has polygon
# moments with ∫∫ r dA, and these run per (placement, piece) inside the nogil loops.

cdef struct Sums:
    # raw Green sums of one polygon (cross products times the edge polynomials) and ∫∫ r dA
    double u, v, uu, vv, uv, r


cdef inline void _zero_sums(Sums* s) noexcept nogil:
    s.u = 0.0; s.v = 0.0; s.uu = 0.0; s.vv = 0.0; s.uv = 0.0; s.r = 0.0


cdef inline double _asinh_diff(double t1, double t2, double r1, double r2,
                               double ah) noexcept nogil:
    """asinh(t2/|h|) - asinh(t1/|h|) with r_i = sqrt(h² + t_i²), ah = |h|.  With t1, t2 of
    one sign (made >= 0 by odd symmetry) it is one log, log((t2 + r2) / (t1 + r1)), of sums
    of non-negative terms: no cancellation (log(t + ρ) of a negative t would cancel), and
    an absolute error of a few ulps, as the asinh terms have.  Of opposite signs the two
    asinh terms add, so they are taken as they are."""
    if (t1 >= 0.0) != (t2 >= 0.0):
        return asinh(t2 / ah) - asinh(t1 / ah)
    if t1 < 0.0:
        return -log((r2 - t2) / (r1 - t1))
    return log((t2 + r2) / (t1 + r1))


cdef inline double _fan(double x1, double y1, double x2, double y2, double r1,
                        double r2) noexcept nogil:
    """∫∫ r dA over the triangle (0, p1, p2), signed: (h/6) [t ρ + h² asinh(t/|h|)] from t1
    to t2 (h the signed distance of the edge's line from the origin, t along it, and
    ρ = sqrt(h² + t²) = |p|, given as r1, r2).  0 for a point edge and for |h| < 1e-154
    (there h³ log(1/h) is below the rounding of anything else)."""
    cdef double dx = x2 - x1, dy = y2 - y1, L, h, h2, t1, t2
    if dy == 0.0:
        L = dx if dx > 0.0 else -dx
    else:
        L = sqrt(dx * dx + dy * dy)
    if L == 0.0:
        return 0.0
    h = (x1 * y2 - x2 * y1) / L
    h2 = h * h
    if h2 == 0.0:
        return 0.0
    t1 = (x1 * dx + y1 * dy) / L
    t2 = (x2 * dx + y2 * dy) / L
    return h / 6.0 * (t2 * r2 - t1 * r1 + h2 * _asinh_diff(t1, t2, r1, r2, fabs(h)))


cdef inline void _edge_sums(Sums* s, double x0, double y0, double x1, double y1, double r0,
                            double r1) noexcept nogil:
    """One polygon edge's terms of the moment sums (r0, r1: the end points' |p|)."""
    cdef double cr = x0 * y1 - x1 * y0
    s.u += cr * (x0 + x1)
    s.v += cr * (y0 + y1)
    s.uu += cr * (x0 * x0 + x0 * x1 + x1 * x1)
    s.vv += cr * (y0 * y0 + y0 * y1 + y1 * y1)
    s.uv += cr * (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0)
    s.r += _fan(x0, y0, x1, y1, r0, r1)


cdef inline void _add_sums(double* m, const Sums* s, double sign) noexcept nogil:
    """m[1:7] += sign × the moments of the sums (m[0], the area, is the caller's)."""
    m[1] += sign * s.u / 6.0
    m[2] += sign * s.v / 6.0
    m[3] += sign * s.uu / 12.0
    m[4] += sign * s.vv / 12.0
    m[5] += sign * s.uv / 24.0
    m[6] += sign * s.r


cdef inline void _polygon_sums(Sums* s, const double* x, const double* y, int n) noexcept nogil:
    """A polygon's moment sums (n <= 6 vertices; each |p| computed once)."""
    cdef int i
    cdef double r[6]
    for i in range(n):
        r[i] = sqrt(x[i] * x[i] + y[i] * y[i])
    for i in range(n - 1):
        _edge_sums(s, x[i], y[i], x[i + 1], y[i + 1], r[i], r[i + 1])
    _edge_sums(s, x[n - 1], y[n - 1], x[0], y[0], r[n - 1], r[0])


cdef void _edge_moments(double* m, double x0, double y0, double y1, double slope,
                        const Trap* tr, int nt) noexcept nogil:
    """m[1:7] += ∫_e φ_f dy for the segment of ``_edge_integral`` (same clamping): per
    trapezoid, the polygon between its left side and the clamped edge."""
    cdef double ya, yb, h, xa, xb, dla, dlb, dra, drb, lam, t, yy
    cdef double px[6]
    cdef double py[6]
    cdef double br[2]
    cdef int i, j, n, nb
    cdef const Trap* tp
    cdef Sums s
    _zero_sums(&s)
    for i in range(nt):
        tp = &tr[i]
        ya = _clamp(y0, tp.y0, tp.y1)
        yb = _clamp(y1, tp.y0, tp.y1)
        h = yb - ya
        if h == 0.0:
            continue
        xa = x0 + slope * (ya - y0)
        xb = x0 + slope * (yb - y0)
        dla = xa - _xl(tp, ya)
        dlb = xb - _xl(tp, yb)
        if dla <= 0.0 and dlb <= 0.0:
            continue  # the edge is left of this trapezoid: φ_f = 0 on it
        dra = xa - _xr(tp, ya)
        drb = xb - _xr(tp, yb)
        # the breakpoints: where the edge crosses the left and the right side
        nb = 0
        if (dla < 0.0 < dlb) or (dlb < 0.0 < dla):
            br[nb] = dla / (dla - dlb)
            nb += 1
        if (dra < 0.0 < drb) or (drb < 0.0 < dra):
            br[nb] = dra / (dra - drb)
            nb += 1
        if nb == 2 and br[1] < br[0]:
            t = br[0]
            br[0] = br[1]
            br[1] = t
        px[0] = _xl(tp, ya)
        py[0] = ya
        px[1] = _clamp(xa, px[0], _xr(tp, ya))
        py[1] = ya
        n = 2
        for j in range(nb):
            lam = br[j]
            yy = ya + lam * h
            px[n] = _clamp(xa + lam * (xb - xa), _xl(tp, yy), _xr(tp, yy))
            py[n] = yy
            n += 1
        px[n] = _clamp(xb, _xl(tp, yb), _xr(tp, yb))
        py[n] = yb
        px[n + 1] = _xl(tp, yb)
        py[n + 1] = yb
        _polygon_sums(&s, px, py, n + 2)
    _add_sums(m, &s, 1.0)


cdef inline void _trap_sums(Sums* s, const Trap* tp, double tt) noexcept nogil:
    """The sums of trapezoid tp cut at height tt (y0 < tt <= y1)."""
    cdef double px[4]
    cdef double py[4]
    px[0] = tp.xl0
    py[0] = tp.y0
    px[1] = tp.xr0
    py[1] = tp.y0
    px[2] = _xr(tp, tt)
    py[2] = tt
    px[3] = _xl(tp, tt)
    py[3] = tt
    _polygon_sums(s, px, py, 4)


cdef void _below_moments(double* m, double sign, double v, const Trap* tr, int nt,
                         const Sums* full) noexcept nogil:
    """m[1:7] += sign × the jaw's moments below height v (each trapezoid cut at v; those
    wholly below it from ``full``, each trapezoid's own sums, when given)."""
    cdef int i
    cdef const Trap* tp
    cdef Sums s
    _zero_sums(&s)
    for i in range(nt):
        tp = &tr[i]
        if v <= tp.y0:
            continue
        if full != NULL and v >= tp.y1:
            s.u += full[i].u
            s.v += full[i].v
            s.uu += full[i].uu
            s.vv += full[i].vv
            s.uv += full[i].uv
            s.r += full[i].r
        else:
            _trap_sums(&s, tp, v if v < tp.y1 else tp.y1)
    _add_sums(m, &s, sign)


cdef bint _box_in_jaw(double x0, double y0, double x1, double y1, const Trap* tr,
                     int nt) noexcept nogil:
    """Whether the box lies in one of the jaw's trapezoids (then in the jaw); the sides
    are linear, so checking them at the box's bottom and top heights is enough."""
    cdef int i
    cdef const Trap* t
    for i in range(nt):
        t = &tr[i]
        if y0 < t.y0 or y1 > t.y1:
            continue
        if (_xl(t, y0) <= x0 and _xl(t, y1) <= x0
                and _xr(t, y0) >= x1 and _xr(t, y1) >= x1):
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
    # One angle's region, rotated by R(-a) and cut at the grid lines; built by ``_build``
    # step by step (the step that fills a field is named with it) and read by
    # ``_placements``.  Ownership: every pointer but ``nxt`` is malloc'ed by its step and
    # freed only by ``_free_angle`` -- also after a failed step, which returns -1 and
    # leaves the whole struct to the caller.  Scratch arrays of a step are its own locals,
    # freed before it returns.
    # -- grid (_place_grid): origin, cell size, cells; column-major cell k = col * nrow + row
    double ox, oy, cw, ch
    i64 ncol, nrow
    i64 n_e, n_v
    # -- per region vertex (_rotate_region, _place_grid); nxt is borrowed from the caller:
    #    the next vertex of the same ring, so edge i runs from vertex i to vertex nxt[i]
    const i64* nxt
    double* rx
    double* ry
    i64* ci
    i64* ri
    # -- small rings, kept whole (_keep_small_rings)
    unsigned char* small  # per region vertex: its ring is kept whole
    double* rslope        # per vertex of a small ring: dx/dy of its edge
    Ring* rings           # the small rings by the cell of their box's lower-left corner:
    i64* rcstart          #   rings[rcstart[k]:rcstart[k + 1]] in cell k
    i64 sxr, syr          # the widest cell span of a small ring's box
    # -- piece vertices (_cut_edges): piece q runs from (vx[q], vy[q]) to vertex vnext[q];
    #    edge i's pieces are first[i] .. first[i + 1] - 1, in order along it
    i64* first
    double* vx
    double* vy
    i64* vnext
    i64* vprev
    # -- pieces by the cell of their lower-left corner (_file_pieces): per piece vertex its
    #    column pcol; in cell order, pieces cstart[k] .. cstart[k + 1] - 1 of cell k
    i64* pcol
    i64* cstart
    double* px0
    double* py0
    double* py1
    double* pslope
    double* pxmax
    i64 sx, sy            # the widest cell span of a piece
    # -- far-right chain ends per column (_list_chain_ends): column gg's are
    #    ev[estart[gg]:estart[gg + 1]], sorted by height; eP[k] = Σ ev[:k].s
    i64* estart
    Event* ev
    double* eP


cdef void _null_angle(Angle* g) noexcept nogil:
    g.nxt = NULL; g.rx = NULL; g.ry = NULL; g.ci = NULL; g.ri = NULL
    g.small = NULL; g.rslope = NULL; g.rings = NULL; g.rcstart = NULL
    g.first = NULL; g.vx = NULL; g.vy = NULL; g.vnext = NULL; g.vprev = NULL
    g.pcol = NULL; g.cstart = NULL
    g.px0 = NULL; g.py0 = NULL; g.py1 = NULL; g.pslope = NULL; g.pxmax = NULL
    g.estart = NULL; g.ev = NULL; g.eP = NULL


cdef void _free_angle(Angle* g) noexcept nogil:
    free(g.rx); free(g.ry); free(g.ci); free(g.ri)
    free(g.small); free(g.rslope); free(g.rings); free(g.rcstart)
    free(g.first); free(g.vx); free(g.vy); free(g.vnext); free(g.vprev)
    free(g.pcol); free(g.cstart)
    free(g.px0); free(g.py0); free(g.py1); free(g.pslope); free(g.pxmax)
    free(g.estart); free(g.ev); free(g.eP)
    _null_angle(g)


cdef inline i64 _lower_left_cell(const Angle* g, double x0, double y0, double x1, double y1,
                                 i64* span_x, i64* span_y, i64* col) noexcept nogil:
    """The cell of the box's lower-left corner ``(x0, y0)``, clamped into the grid, with
    its column in ``*col``; widens ``*span_x, *span_y`` to the box's span in cells."""
    cdef i64 c0 = _cell(x0, g.ox, g.cw)
    cdef i64 r0 = _cell(y0, g.oy, g.ch)
    cdef i64 k
    k = _cell(x1, g.ox, g.cw) - c0
    span_x[0] = k if k > span_x[0] else span_x[0]
    k = _cell(y1, g.oy, g.ch) - r0
    span_y[0] = k if k > span_y[0] else span_y[0]
    c0 = 0 if c0 < 0 else (g.ncol - 1 if c0 > g.ncol - 1 else c0)
    r0 = 0 if r0 < 0 else (g.nrow - 1 if r0 > g.nrow - 1 else r0)
    col[0] = c0
    return c0 * g.nrow + r0


cdef int _rotate_region(Angle* g, const Point* pts, double c, double s, double* xmax,
                        double* ymax) noexcept nogil:
    """Step 1: the region's vertices rotated by R(-a) -> ``rx, ry``; their box's lower-left
    corner -> ``ox, oy`` (the grid's origin), its upper-right one -> ``*xmax, *ymax``."""
    cdef i64 i
    g.rx = <double*>malloc(g.n_e * sizeof(double))
    g.ry = <double*>malloc(g.n_e * sizeof(double))
    if not (g.rx and g.ry):
        return -1
    g.ox = INFINITY
    g.oy = INFINITY
    xmax[0] = -INFINITY
    ymax[0] = -INFINITY
    for i in range(g.n_e):
        g.rx[i] = c * pts[i].x + s * pts[i].y
        g.ry[i] = -s * pts[i].x + c * pts[i].y
        g.ox = _min(g.rx[i], g.ox)
        g.oy = _min(g.ry[i], g.oy)
        xmax[0] = _max(g.rx[i], xmax[0])
        ymax[0] = _max(g.ry[i], ymax[0])
    return 0


cdef int _place_grid(Angle* g, double xmax, double ymax, double cw, double ch) noexcept nogil:
    """Step 2: the grid over the rotated region -> ``cw, ch, ncol, nrow``, and each vertex's
    cell -> ``ci, ri``.  A jaw far smaller than the face gets coarser cells (doubled until
    there are at most max(8 n_e, 4096)), so the cell index stays O(vertices)."""
    cdef i64 i
    g.ci = <i64*>malloc(g.n_e * sizeof(i64))
    g.ri = <i64*>malloc(g.n_e * sizeof(i64))
    if not (g.ci and g.ri):
        return -1
    g.ncol = _cell(xmax, g.ox, cw) + 1
    g.nrow = _cell(ymax, g.oy, ch) + 1
    while g.ncol * g.nrow > (8 * g.n_e if 8 * g.n_e > 4096 else 4096):
        cw *= 2.0
        ch *= 2.0
        g.ncol = _cell(xmax, g.ox, cw) + 1
        g.nrow = _cell(ymax, g.oy, ch) + 1
    g.cw = cw
    g.ch = ch
    for i in range(g.n_e):
        g.ci[i] = _cell(g.rx[i], g.ox, cw)
        g.ri[i] = _cell(g.ry[i], g.oy, ch)
    return 0


cdef void _measure_ring(const Angle* g, i64 a0, i64 n, Ring* ring) noexcept nogil:
    """The rotated ring of vertices [a0, a0 + n): its box and signed area (shoelace)."""
    cdef i64 i, j
    cdef double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY, area = 0.0
    for i in range(a0, a0 + n):
        j = g.nxt[i]
        x0 = _min(g.rx[i], x0)
        y0 = _min(g.ry[i], y0)
        x1 = _max(g.rx[i], x1)
        y1 = _max(g.ry[i], y1)
        area += g.rx[i] * g.ry[j] - g.rx[j] * g.ry[i]
    ring.xmin = x0
    ring.ymin = y0
    ring.xmax = x1
    ring.ymax = y1
    ring.area = 0.5 * area
    ring.start = a0
    ring.n = n


cdef void _classify_rings(Angle* g, const int* sizes, i64 n_rings, double rw, double rh,
                          Ring* found, i64* cell) noexcept nogil:
    """Marks the vertices of the rings within ``rw × rh`` (``small``), gives their edges
    slopes (``rslope``) and spans (``sxr, syr``); ``found[r]``, ``cell[r]`` = ring r and its
    cell (-1: not small), and the number of small rings per cell in ``rcstart[1:]``."""
    cdef i64 r, i, a0 = 0, col = 0
    cdef bint small
    cdef Ring ring
    for r in range(n_rings):
        _measure_ring(g, a0, sizes[r], &ring)
        small = ring.xmax - ring.xmin <= rw and ring.ymax - ring.ymin <= rh
        for i in range(a0, a0 + sizes[r]):
            g.small[i] = small
        cell[r] = -1
        if small:
            for i in range(a0, a0 + sizes[r]):
                g.rslope[i] = _slope(g.rx[g.nxt[i]] - g.rx[i], g.ry[g.nxt[i]] - g.ry[i])
            cell[r] = _lower_left_cell(g, ring.xmin, ring.ymin, ring.xmax, ring.ymax,
                                       &g.sxr, &g.syr, &col)
            g.rcstart[cell[r] + 1] += 1
            found[r] = ring
        a0 += sizes[r]


cdef int _keep_small_rings(Angle* g, const int* sizes, i64 n_rings, double rw,
                           double rh) noexcept nogil:
    """Step 3: the rings within ``rw × rh`` stay whole (a hole under the jaw is then O(1)):
    ``small, rslope, sxr, syr``, and the rings filed by the cell of their box's lower-left
    corner -> ``rings, rcstart``.  Scratch: each ring and its cell, a fill pointer per cell."""
    cdef i64 r, k, n_cells = g.ncol * g.nrow
    cdef int ret = -1
    cdef Ring* found = <Ring*>malloc((n_rings + 1) * sizeof(Ring))
    cdef i64* cell = <i64*>malloc((n_rings + 1) * sizeof(i64))
    cdef i64* fill = <i64*>malloc((n_cells + 1) * sizeof(i64))
    g.small = <unsigned char*>malloc(g.n_e * sizeof(unsigned char))
    g.rslope = <double*>malloc(g.n_e * sizeof(double))
    g.rcstart = <i64*>malloc((n_cells + 1) * sizeof(i64))
    if found and cell and fill and g.small and g.rslope and g.rcstart:
        for k in range(n_cells + 1):
            g.rcstart[k] = 0
        g.sxr = 0
        g.syr = 0
        _classify_rings(g, sizes, n_rings, rw, rh, found, cell)
        _running_sum(g.rcstart, n_cells)
        # file in cell order (a counting sort)
        g.rings = <Ring*>malloc((g.rcstart[n_cells] + 1) * sizeof(Ring))
        if g.rings:
            for k in range(n_cells):
                fill[k] = g.rcstart[k]
            for r in range(n_rings):
                if cell[r] >= 0:
                    g.rings[fill[cell[r]]] = found[r]
                    fill[cell[r]] += 1
            ret = 0
    free(found)
    free(cell)
    free(fill)
    return ret


cdef inline double _line(double origin, double size, i64 cell, i64 k, i64 d) noexcept nogil:
    """The k-th grid line (k = 0, 1, ...) crossed leaving ``cell`` in direction ``d = ±1``:
    line ``cell + 1 + k`` going up, ``cell - k`` going down."""
    return origin + (cell + (1 + k if d > 0 else -k)) * size


cdef void _cut_edge(Angle* g, i64 i, i64 j, i64 p) noexcept nogil:
    """The vertices of edge i -> j's pieces, from ``vx[p], vy[p]`` on: its start, then the
    column and row lines it crosses, in order along it."""
    cdef double ax = g.rx[i], ay = g.ry[i], bx = g.rx[j], by = g.ry[j]
    cdef i64 dc = 1 if g.ci[j] > g.ci[i] else -1
    cdef i64 dr = 1 if g.ri[j] > g.ri[i] else -1
    cdef i64 nc = (g.ci[j] - g.ci[i]) * dc
    cdef i64 nr = (g.ri[j] - g.ri[i]) * dr
    cdef i64 kc = 0, kr = 0  # column, row lines passed so far
    cdef double tc = 2.0, tr = 2.0  # where along the edge the next ones are crossed
    g.vx[p] = ax
    g.vy[p] = ay
    p += 1
    if nc:
        tc = _clamp((_line(g.ox, g.cw, g.ci[i], 0, dc) - ax) / (bx - ax), 0.0, 1.0)
    if nr:
        tr = _clamp((_line(g.oy, g.ch, g.ri[i], 0, dr) - ay) / (by - ay), 0.0, 1.0)
    while kc < nc or kr < nr:
        if kr >= nr or (kc < nc and tc <= tr):
            g.vx[p] = _line(g.ox, g.cw, g.ci[i], kc, dc)
            g.vy[p] = ay + tc * (by - ay)
            kc += 1
            if kc < nc:
                tc = _clamp((_line(g.ox, g.cw, g.ci[i], kc, dc) - ax) / (bx - ax), 0.0, 1.0)
        else:
            g.vx[p] = ax + tr * (bx - ax)
            g.vy[p] = _line(g.oy, g.ch, g.ri[i], kr, dr)
            kr += 1
            if kr < nr:
                tr = _clamp((_line(g.oy, g.ch, g.ri[i], kr, dr) - ay) / (by - ay), 0.0, 1.0)
        p += 1


cdef int _cut_edges(Angle* g) noexcept nogil:
    """Step 4: the edges of the rings not kept whole, cut at the grid lines into pieces ->
    ``first, n_v, vx, vy``, linked ring-wise -> ``vnext, vprev``."""
    cdef i64 i, j, q, nc, nr
    g.first = <i64*>malloc((g.n_e + 1) * sizeof(i64))
    if not g.first:
        return -1
    g.first[0] = 0
    for i in range(g.n_e):
        j = g.nxt[i]
        nc = g.ci[j] - g.ci[i]
        nr = g.ri[j] - g.ri[i]
        g.first[i + 1] = g.first[i] + (
            0 if g.small[i] else 1 + (nc if nc >= 0 else -nc) + (nr if nr >= 0 else -nr))
    g.n_v = g.first[g.n_e]
    g.vx = <double*>malloc(g.n_v * sizeof(double))
    g.vy = <double*>malloc(g.n_v * sizeof(double))
    g.vnext = <i64*>malloc(g.n_v * sizeof(i64))
    g.vprev = <i64*>malloc(g.n_v * sizeof(i64))
    if not (g.vx and g.vy and g.vnext and g.vprev):
        return -1
    for i in range(g.n_e):
        if g.small[i]:
            continue
        j = g.nxt[i]
        _cut_edge(g, i, j, g.first[i])
        for q in range(g.first[i], g.first[i + 1] - 1):
            g.vnext[q] = q + 1
        g.vnext[g.first[i + 1] - 1] = g.first[j]
    for q in range(g.n_v):
        g.vprev[g.vnext[q]] = q
    return 0


cdef int _file_pieces(Angle* g) noexcept nogil:
    """Step 5: the pieces filed by the cell of their lower-left corner (a counting sort) ->
    ``pcol, sx, sy, cstart`` and, in cell order, ``px0, py0, py1, pslope, pxmax``.
    Scratch: each piece's cell, a fill pointer per cell."""
    cdef i64 q, w, k, n_cells = g.ncol * g.nrow
    cdef int ret = -1
    cdef i64* cell = <i64*>malloc(g.n_v * sizeof(i64))
    cdef i64* fill = <i64*>malloc((n_cells + 1) * sizeof(i64))
    g.pcol = <i64*>malloc(g.n_v * sizeof(i64))
    g.cstart = <i64*>malloc((n_cells + 1) * sizeof(i64))
    g.px0 = <double*>malloc(g.n_v * sizeof(double))
    g.py0 = <double*>malloc(g.n_v * sizeof(double))
    g.py1 = <double*>malloc(g.n_v * sizeof(double))
    g.pslope = <double*>malloc(g.n_v * sizeof(double))
    g.pxmax = <double*>malloc(g.n_v * sizeof(double))
    if (cell and fill and g.pcol and g.cstart and g.px0 and g.py0 and g.py1 and g.pslope
            and g.pxmax):
        g.sx = 0
        g.sy = 0
        for k in range(n_cells + 1):
            g.cstart[k] = 0
        for q in range(g.n_v):
            w = g.vnext[q]
            cell[q] = _lower_left_cell(g, _min(g.vx[q], g.vx[w]), _min(g.vy[q], g.vy[w]),
                                       _max(g.vx[q], g.vx[w]), _max(g.vy[q], g.vy[w]),
                                       &g.sx, &g.sy, &g.pcol[q])
            g.cstart[cell[q] + 1] += 1
        _running_sum(g.cstart, n_cells)
        for k in range(n_cells):
            fill[k] = g.cstart[k]
        for q in range(g.n_v):
            w = g.vnext[q]
            k = fill[cell[q]]
            fill[cell[q]] += 1
            g.px0[k] = g.vx[q]
            g.py0[k] = g.vy[q]
            g.py1[k] = g.vy[w]
            g.pslope[k] = _slope(g.vx[w] - g.vx[q], g.vy[w] - g.vy[q])
            g.pxmax[k] = _max(g.vx[q], g.vx[w])
        ret = 0
    free(cell)
    free(fill)
    return ret


cdef inline double _chain_end(const Angle* g, i64 v, i64* lo, i64* hi) noexcept nogil:
    """Vertex v joins piece vprev[v] (column cp) to piece v (column cn): for the columns
    ``lo <= gg < hi`` a far-right chain starts there (cp < cn: sign -1, returned) or ends
    (+1)."""
    cdef i64 cp = g.pcol[g.vprev[v]]
    cdef i64 cn = g.pcol[v]
    lo[0] = cp if cp < cn else cn
    hi[0] = cp if cp > cn else cn
    return -1.0 if cn > cp else 1.0


cdef int _list_chain_ends(Angle* g) noexcept nogil:
    """Step 6: where the pieces right of column gg begin or end, for every gg, sorted by
    height with running sums of their signs -> ``estart, ev, eP``.  Scratch: a fill
    pointer per column."""
    cdef i64 v, gg, k, lo = 0, hi = 0, n_ev
    cdef double sign
    cdef i64* fill
    g.estart = <i64*>malloc((g.ncol + 1) * sizeof(i64))
    if not g.estart:
        return -1
    for gg in range(g.ncol + 1):
        g.estart[gg] = 0
    for v in range(g.n_v):
        _chain_end(g, v, &lo, &hi)
        for gg in range(lo, hi):
            g.estart[gg + 1] += 1
    _running_sum(g.estart, g.ncol)
    n_ev = g.estart[g.ncol]
    g.ev = <Event*>malloc((n_ev + 1) * sizeof(Event))
    g.eP = <double*>malloc((n_ev + 1) * sizeof(double))
    fill = <i64*>malloc((g.ncol + 1) * sizeof(i64))
    if not (g.ev and g.eP and fill):
        free(fill)
        return -1
    for gg in range(g.ncol):
        fill[gg] = g.estart[gg]
    for v in range(g.n_v):
        sign = _chain_end(g, v, &lo, &hi)
        for gg in range(lo, hi):
            g.ev[fill[gg]].y = g.vy[v]
            g.ev[fill[gg]].s = sign
            fill[gg] += 1
    free(fill)
    for gg in range(g.ncol):
        if g.estart[gg + 1] - g.estart[gg] > 1:
            qsort(g.ev + g.estart[gg], g.estart[gg + 1] - g.estart[gg], sizeof(Event), _cmp_event)
    g.eP[0] = 0.0
    for k in range(n_ev):
        g.eP[k + 1] = g.eP[k] + g.ev[k].s
    return 0


cdef int _build(Angle* g, const Point* pts, const i64* nxt, i64 n_e, const int* sizes,
                i64 n_rings, double c, double s, double cw, double ch, double rw,
                double rh) noexcept nogil:
    """Rotate the region by R(-a); keep the rings within ``rw × rh`` whole; cut the other
    rings' edges at the grid lines into pieces, file the pieces by cell (column-major) and
    list the far-right chain ends per grid column.  Returns -1 when out of memory (the
    caller frees ``g``)."""
    cdef double xmax = 0.0, ymax = 0.0
    _free_angle(g)
    g.nxt = nxt
    g.n_e = n_e
    if _rotate_region(g, pts, c, s, &xmax, &ymax) != 0:
        return -1
    if _place_grid(g, xmax, ymax, cw, ch) != 0:
        return -1
    if _keep_small_rings(g, sizes, n_rings, rw, rh) != 0:
        return -1
    if _cut_edges(g) != 0:
        return -1
    if _file_pieces(g) != 0:
        return -1
    return _list_chain_ends(g)


# ---- placements: grouped by angle, then each one's terms ---------------------------------


cdef i64 _group_angles(const Placement* pl, i64 n, i64* order, i64* gstart,
                       double* gangle) noexcept nogil:
    """Placements grouped by angle: ``order[gstart[r]:gstart[r + 1]]`` have angle
    ``gangle[r]``.  A grid has few angles, so a short table and a counting sort do it in
    O(n); past 64 distinct angles it is a sort."""
    cdef i64 q, r, m = 0, last = 0
    cdef double a
    cdef i64* gid = <i64*>malloc(n * sizeof(i64))
    if gid == NULL:
        return _sort_angles(pl, n, order, gstart, gangle)
    for q in range(n):
        a = pl[q].angle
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
    _running_sum(gstart, m)
    for q in range(n):
        order[gstart[gid[q]]] = q
        gstart[gid[q]] += 1
    # gstart[r] now ends group r: shift back to starts
    for r in range(m, 0, -1):
        gstart[r] = gstart[r - 1]
    gstart[0] = 0
    free(gid)
    return m


cdef i64 _sort_angles(const Placement* pl, i64 n, i64* order, i64* gstart,
                      double* gangle) noexcept nogil:
    """The general case of ``_group_angles``: sort by angle, then cut at changes."""
    cdef i64 q, m = 0
    cdef Keyed* keyed = <Keyed*>malloc(n * sizeof(Keyed))
    if keyed == NULL:  # no memory for the sort: one group per placement, in input order
        for q in range(n):
            order[q] = q
            gstart[q] = q
            gangle[q] = pl[q].angle
        gstart[n] = n
        return n
    for q in range(n):
        keyed[q].a = pl[q].angle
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


cdef struct Window:
    # one placement in the rotated region's frame: the jaw's offset (tx, ty) and box
    # (xlo .. xhi, ylo .. yhi); gc = the column of xhi (pieces filed right of it are "far
    # right"), c_hi, r_hi = the last candidate column and row, clamped into the grid
    double tx, ty, xlo, xhi, ylo, yhi
    i64 gc, c_hi, r_hi


cdef inline void _window(const Angle* g, const Placement* p, double c, double s,
                         const Box* jbox, Window* w) noexcept nogil:
    """The jaw at placement p (whose angle is g's): its offset, box and candidate cells."""
    w.tx = c * p.x + s * p.y
    w.ty = -s * p.x + c * p.y
    w.ylo = w.ty + jbox.ymin
    w.yhi = w.ty + jbox.ymax
    w.xlo = w.tx + jbox.xmin
    w.xhi = w.tx + jbox.xmax
    w.gc = _cell(w.xhi, g.ox, g.cw)
    w.c_hi = w.gc if w.gc < g.ncol - 1 else g.ncol - 1
    w.r_hi = _cell(w.yhi, g.oy, g.ch)
    w.r_hi = w.r_hi if w.r_hi < g.nrow - 1 else g.nrow - 1


# What a placement accumulates: its area, or its 7 moments.  The traversal below is written
# once for both (a fused type: Cython compiles one copy per member, and ``Acc is Area``
# is decided at compile time, so the area copy is the area code alone).
cdef struct Area:
    double a


cdef struct Moments:
    double m[7]


ctypedef fused Acc:
    Area
    Moments


cdef struct Jaw:
    # the jaw as the placement terms read it: trapezoids, area, moments (7, for Moments)
    const Trap* tr
    int nt
    double area
    const double* mom
    const Sums* full  # each trapezoid's own sums (for Moments)


# Each of the three term functions adds its terms to ``acc`` one by one: the sum of a
# placement is accumulated in one fixed order (never as partial sums added), and the area
# (``a``, or ``m[0]``) the same way in both copies.

cdef inline void _far_right_terms(Acc* acc, const Angle* g, const Window* w,
                                  const Jaw* jaw) noexcept nogil:
    """The pieces right of column gc, telescoped to their chain ends on its line: ends
    above the jaw add ± its area (a running sum), ends within its height range ± the jaw
    area below them, ends below it 0 (and the same for each moment)."""
    cdef i64 a0, b0, i0, i1, k
    cdef int j
    if 0 <= w.gc < g.ncol:
        a0 = g.estart[w.gc]
        b0 = g.estart[w.gc + 1]
        if b0 > a0:
            i0 = _first_above(g.ev, a0, b0, w.ylo, True)
            i1 = _first_above(g.ev, i0, b0, w.yhi, False)
            if Acc is Area:
                acc.a += jaw.area * (g.eP[b0] - g.eP[i1])
                for k in range(i0, i1):
                    acc.a += g.ev[k].s * _area_below(g.ev[k].y - w.ty, jaw.tr, jaw.nt)
            else:
                acc.m[0] += jaw.area * (g.eP[b0] - g.eP[i1])
                for j in range(1, 7):
                    acc.m[j] += jaw.mom[j] * (g.eP[b0] - g.eP[i1])
                for k in range(i0, i1):
                    acc.m[0] += g.ev[k].s * _area_below(g.ev[k].y - w.ty, jaw.tr, jaw.nt)
                    _below_moments(acc.m, g.ev[k].s, g.ev[k].y - w.ty, jaw.tr, jaw.nt,
                                   jaw.full)


cdef inline void _edge_terms(Acc* acc, double x0, double y0, double y1, double slope,
                             const Jaw* jaw) noexcept nogil:
    """One segment's ∫_e φ dy (and ∫_e φ_f dy for the moments)."""
    if Acc is Area:
        acc.a += _edge_integral(x0, y0, y1, slope, jaw.tr, jaw.nt)
    else:
        acc.m[0] += _edge_integral(x0, y0, y1, slope, jaw.tr, jaw.nt)
        _edge_moments(acc.m, x0, y0, y1, slope, jaw.tr, jaw.nt)


cdef inline void _near_piece_terms(Acc* acc, const Angle* g, const Window* w,
                                   const Jaw* jaw) noexcept nogil:
    """The other pieces that can touch the jaw: those of a window of cells, each by its
    edge integral (exactly-zero ones skipped: left of the jaw, or above / below it)."""
    cdef i64 c_lo, r_lo, cc, base, q
    cdef double y0, y1
    c_lo = _cell(w.xlo, g.ox, g.cw) - g.sx
    c_lo = c_lo if c_lo > 0 else 0
    r_lo = _cell(w.ylo, g.oy, g.ch) - g.sy
    r_lo = r_lo if r_lo > 0 else 0
    if r_lo <= w.r_hi:
        for cc in range(c_lo, w.c_hi + 1):
            base = cc * g.nrow
            for q in range(g.cstart[base + r_lo], g.cstart[base + w.r_hi + 1]):
                if g.pxmax[q] <= w.xlo:
                    continue
                y0 = g.py0[q]
                y1 = g.py1[q]
                if (y0 >= w.yhi and y1 >= w.yhi) or (y0 <= w.ylo and y1 <= w.ylo):
                    continue
                _edge_terms(acc, g.px0[q] - w.tx, y0 - w.ty, y1 - w.ty, g.pslope[q], jaw)


cdef inline void _ring_moments(double* m, const Angle* g, const Ring* ring, double tx,
                               double ty) noexcept nogil:
    """m[1:7] += a whole ring's own moments in the jaw frame (it lies in one trapezoid,
    where φ_f = Φ_f(x, y) - Φ_f(x_l(y), y) and the second term integrates to 0 around it)."""
    cdef i64 k, j
    cdef Sums s
    cdef double x0, y0, x1, y1, r0, r1
    _zero_sums(&s)
    x1 = g.rx[ring.start] - tx
    y1 = g.ry[ring.start] - ty
    r1 = sqrt(x1 * x1 + y1 * y1)
    for k in range(ring.start, ring.start + ring.n):
        j = g.nxt[k]
        x0 = x1
        y0 = y1
        r0 = r1
        x1 = g.rx[j] - tx
        y1 = g.ry[j] - ty
        r1 = sqrt(x1 * x1 + y1 * y1)
        _edge_sums(&s, x0, y0, x1, y1, r0, r1)
    _add_sums(m, &s, 1.0)


cdef inline void _small_ring_terms(Acc* acc, const Angle* g, const Window* w,
                                   const Jaw* jaw) noexcept nogil:
    """The small rings of a window of cells: 0 when apart from the jaw's box (a closed ring
    right of the jaw telescopes to 0 too), their signed area (own moments) when inside
    the jaw, else edge by edge."""
    cdef i64 c_lo, r_lo, cc, base, q, k
    cdef const Ring* ring
    c_lo = _cell(w.xlo, g.ox, g.cw) - g.sxr
    c_lo = c_lo if c_lo > 0 else 0
    r_lo = _cell(w.ylo, g.oy, g.ch) - g.syr
    r_lo = r_lo if r_lo > 0 else 0
    if r_lo <= w.r_hi:
        for cc in range(c_lo, w.c_hi + 1):
            base = cc * g.nrow
            for q in range(g.rcstart[base + r_lo], g.rcstart[base + w.r_hi + 1]):
                ring = &g.rings[q]
                if (ring.xmax <= w.xlo or ring.xmin >= w.xhi or ring.ymax <= w.ylo
                        or ring.ymin >= w.yhi):
                    continue
                if _box_in_jaw(ring.xmin - w.tx, ring.ymin - w.ty, ring.xmax - w.tx,
                               ring.ymax - w.ty, jaw.tr, jaw.nt):
                    if Acc is Area:
                        acc.a += ring.area
                    else:
                        acc.m[0] += ring.area
                        _ring_moments(acc.m, g, ring, w.tx, w.ty)
                    continue
                for k in range(ring.start, ring.start + ring.n):
                    _edge_terms(acc, g.rx[k] - w.tx, g.ry[k] - w.ty, g.ry[g.nxt[k]] - w.ty,
                                g.rslope[k], jaw)


cdef void _placements(Acc* tag, const Angle* g, const Placement* pl, const i64* order,
                      i64 g0, i64 g1, double c, double s, const Jaw* jaw, const Box* jbox,
                      double* out) noexcept nogil:
    """For the placements ``order[g0:g1]`` (all at g's angle): ``out[i]`` (Area) or
    ``out[7 i:7 i + 7]`` (Moments); ``tag`` only picks the copy."""
    cdef i64 n, i
    cdef int j
    cdef Acc acc
    cdef Window w
    for n in range(g0, g1):
        i = order[n]
        _window(g, &pl[i], c, s, jbox, &w)
        if Acc is Area:
            acc.a = 0.0
        else:
            for j in range(7):
                acc.m[j] = 0.0
        _far_right_terms(&acc, g, &w, jaw)
        _near_piece_terms(&acc, g, &w, jaw)
        _small_ring_terms(&acc, g, &w, jaw)
        if Acc is Area:
            out[i] = acc.a
        else:
            for j in range(7):
                out[7 * i + j] = acc.m[j]


cdef void _link_rings(const int* sizes, i64 n_rings, i64* nxt) noexcept nogil:
    """``nxt[q]`` = the vertex after q in its ring (the rings are consecutive runs)."""
    cdef i64 r, q, start = 0
    for r in range(n_rings):
        for q in range(start, start + sizes[r] - 1):
            nxt[q] = q + 1
        nxt[start + sizes[r] - 1] = start
        start += sizes[r]


cdef object _run(Acc* tag, const double[:, ::1] pts, const int[::1] sizes,
                 const double[:, ::1] pl, const double[:, ::1] traps, const double[::1] jbox,
                 const Jaw* jaw, double cw, double ch, double rw, double rh, double* out):
    """The shared body of ``overlap_areas`` and ``patch_moments`` (shapes checked by them):
    placements grouped by angle, one build per angle, then its placements."""
    cdef i64 n_e = pts.shape[0], n = pl.shape[0], r, g0, g1
    cdef int failed = 0
    cdef double c, s
    cdef Angle g
    cdef i64* nxt
    cdef i64 n_groups
    cdef i64* order
    cdef i64* gstart
    cdef double* gangle
    cdef const Point* points = <const Point*>&pts[0, 0]
    cdef const Placement* places = <const Placement*>&pl[0, 0]
    _null_angle(&g)
    nxt = <i64*>malloc(n_e * sizeof(i64))
    order = <i64*>malloc(n * sizeof(i64))
    gstart = <i64*>malloc((n + 1) * sizeof(i64))
    gangle = <double*>malloc(n * sizeof(double))
    try:
        if not (nxt and order and gstart and gangle):
            raise MemoryError()
        with nogil:
            _link_rings(&sizes[0], sizes.shape[0], nxt)
            n_groups = _group_angles(places, n, order, gstart, gangle)
            for r in range(n_groups):
                g0 = gstart[r]
                g1 = gstart[r + 1]
                c = cos(gangle[r])
                s = sin(gangle[r])
                if _build(&g, points, nxt, n_e, &sizes[0], sizes.shape[0], c, s, cw, ch,
                          rw, rh) != 0:
                    failed = 1
                    break
                _placements(tag, &g, places, order, g0, g1, c, s, jaw, <const Box*>&jbox[0],
                            out)
        if failed:
            raise MemoryError()
    finally:
        _free_angle(&g)
        free(nxt)
        free(order)
        free(gstart)
        free(gangle)


def overlap_areas(const double[:, ::1] pts, const int[::1] sizes, const double[:, ::1] pl,
                  const double[:, ::1] traps, const double[::1] jbox, double jaw_area,
                  double cw, double ch, double rw, double rh, double[::1] out):
    """``out[i]`` = area of the jaw at placement ``pl[i] = (x, y, angle)`` ∩ the region
    whose rings are the rows of ``pts`` split by ``sizes`` (non-zero rule, outer rings
    counter-clockwise, holes clockwise); ``traps`` from ``fast.jaw_trapezoids``, ``jbox``
    the jaw's ``(xmin, ymin, xmax, ymax)``, ``cw, ch`` the grid cell size; rings whose
    box (at an angle) is within ``rw × rh`` are kept whole instead of cut into pieces."""
    cdef Jaw jaw
    if pl.shape[0] == 0 or pts.shape[0] == 0:
        return
    if (pl.shape[1] != PLACEMENT_COLS or pts.shape[1] != POINT_COLS
            or traps.shape[1] != TRAP_COLS or jbox.shape[0] != BOX_COLS
            or out.shape[0] != pl.shape[0]):
        raise ValueError("overlap_areas: array shapes do not match")
    jaw.tr = <const Trap*>&traps[0, 0]
    jaw.nt = traps.shape[0]
    jaw.area = jaw_area
    jaw.mom = NULL
    jaw.full = NULL
    _run(<Area*>NULL, pts, sizes, pl, traps, jbox, &jaw, cw, ch, rw, rh, &out[0])


def patch_moments(const double[:, ::1] pts, const int[::1] sizes, const double[:, ::1] pl,
                  const double[:, ::1] traps, const double[::1] jbox, double jaw_area,
                  double cw, double ch, double rw, double rh, double[:, ::1] out):
    """``out[i]`` = the 7 moments (1, u, v, u², v², uv, r) over the jaw at ``pl[i]`` ∩ the
    region, in the jaw's frame about its origin; arguments as ``overlap_areas`` (same
    traversal), ``out`` ``(k, 7)``.  Column 0 is ``overlap_areas``' value bit for bit."""
    cdef Jaw jaw
    cdef double mom[7]
    cdef int j
    cdef Sums* full
    if pl.shape[0] == 0 or pts.shape[0] == 0:
        return
    if (pl.shape[1] != PLACEMENT_COLS or pts.shape[1] != POINT_COLS
            or traps.shape[1] != TRAP_COLS or jbox.shape[0] != BOX_COLS
            or out.shape[0] != pl.shape[0] or out.shape[1] != 7):
        raise ValueError("patch_moments: array shapes do not match")
    jaw.tr = <const Trap*>&traps[0, 0]
    jaw.nt = traps.shape[0]
    jaw.area = jaw_area
    full = <Sums*>malloc((jaw.nt + 1) * sizeof(Sums))
    if full == NULL:
        raise MemoryError()
    try:
        for j in range(jaw.nt):
            _zero_sums(&full[j])
            _trap_sums(&full[j], &jaw.tr[j], jaw.tr[j].y1)
        for j in range(7):
            mom[j] = 0.0
        _below_moments(mom, 1.0, INFINITY, jaw.tr, jaw.nt, full)
        mom[0] = jaw_area
        jaw.mom = mom
        jaw.full = full
        _run(<Moments*>NULL, pts, sizes, pl, traps, jbox, &jaw, cw, ch, rw, rh, &out[0, 0])
    finally:
        free(full)


def jaw_moments(const double[:, ::1] traps):
    """The jaw's own 7 moments from its trapezoids (the kernel's formulas; for tests)."""
    cdef double mom[7]
    cdef int j
    for j in range(7):
        mom[j] = 0.0
    if traps.shape[0]:
        mom[0] = _area_below(INFINITY, <const Trap*>&traps[0, 0], traps.shape[0])
        _below_moments(mom, 1.0, INFINITY, <const Trap*>&traps[0, 0], traps.shape[0], NULL)
    return [mom[j] for j in range(7)]


def edge_moments(double x0, double y0, double y1, double slope, const double[:, ::1] traps):
    """``∫_e φ_f dy`` for one segment, the 7 of them (the kernel's formulas; for tests)."""
    cdef double mom[7]
    cdef int j
    for j in range(7):
        mom[j] = 0.0
    if traps.shape[0]:
        mom[0] = _edge_integral(x0, y0, y1, slope, <const Trap*>&traps[0, 0], traps.shape[0])
        _edge_moments(mom, x0, y0, y1, slope, <const Trap*>&traps[0, 0], traps.shape[0])
    return [mom[j] for j in range(7)]


def area_below(double v, const double[:, ::1] traps):
    """Jaw area below height ``v`` (the kernel's own formula; for tests and set-up)."""
    if traps.shape[0] == 0:
        return 0.0
    return _area_below(v, <const Trap*>&traps[0, 0], traps.shape[0])


def edge_integral(double x0, double y0, double y1, double slope, const double[:, ::1] traps):
    """``∫_e φ dy`` for one segment (the kernel's own formula; for tests)."""
    if traps.shape[0] == 0:
        return 0.0
    return _edge_integral(x0, y0, y1, slope, <const Trap*>&traps[0, 0], traps.shape[0])


# ---- grid points in a region --------------------------------------------------------------
# The grid's points are (x0 + d i, y0 + d j) for i < nx, j < ny; ``out[i * ny + j]`` is
# point (i, j)'s answer, ``diff[j * (nx + 1) + i]`` row j's difference entry at i.


cdef void _winding_rows(int* diff, double ax, double ay, double bx, double by, double x0,
                        double y0, double d, i64 nx, i64 ny) noexcept nogil:
    """Winding of edge a -> b: on the rows with ay <= y < by (up, +1) or by <= y < ay
    (down, -1), the points strictly left of the edge, as two difference entries a row."""
    cdef double dy = by - ay, lo, hi, py, xint, t
    cdef i64 j, jlo, cut
    cdef int up
    if dy == 0.0:
        return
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


cdef void _points_on_edge(unsigned char* out, double ax, double ay, double bx, double by,
                          double x0, double y0, double d, i64 nx, i64 ny,
                          double tol) noexcept nogil:
    """The points within ``tol`` of edge a -> b set in ``out``: the candidates within 2 tol
    of the segment's box and of its line, tested exactly as Region.contains does."""
    cdef double dy = by - ay, seg2, L, lo, hi, lo2, hi2, py, px, xint, w, cross, t
    cdef i64 j, jlo, ilo, ihi, i2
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
    cdef i64 r, a0, i, j, k, q
    cdef int* diff
    cdef const Point* p
    cdef unsigned char* o
    if nx <= 0 or ny <= 0:
        return
    if out.shape[0] != nx * ny or pts.shape[1] != POINT_COLS:
        raise ValueError("grid_in_region: array shapes do not match")
    diff = <int*>malloc(ny * (nx + 1) * sizeof(int))
    if diff == NULL:
        raise MemoryError()
    p = <const Point*>&pts[0, 0] if pts.shape[0] else NULL
    o = &out[0]
    with nogil:
        for q in range(ny * (nx + 1)):
            diff[q] = 0
        for q in range(nx * ny):
            o[q] = 0
        a0 = 0
        for r in range(sizes.shape[0]):
            for i in range(a0, a0 + sizes[r]):
                k = i + 1 if i + 1 < a0 + sizes[r] else a0
                _winding_rows(diff, p[i].x, p[i].y, p[k].x, p[k].y, x0, y0, d, nx, ny)
                _points_on_edge(o, p[i].x, p[i].y, p[k].x, p[k].y, x0, y0, d, nx, ny, tol)
            a0 += sizes[r]
        for j in range(ny):
            q = 0
            for i in range(nx):
                q += diff[j * (nx + 1) + i]
                if q != 0:
                    o[i * ny + j] = 1
    free(diff)
