# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled loops of the body collision check (the method is in ``collision.py``'s
docstring): a slab's ring set in one call, and the culling of rings and placements.

Why compiled: built with numpy, a slab's ring set took 30-40 numpy calls (some 0.2 ms) of
fixed cost, more than the kernel spends on it.  The arithmetic is the numpy version's
(float64, no fast-math), so nothing depends on the compiler.
"""

import numpy as np

from libc.math cimport INFINITY, fabs, rint, sqrt

ctypedef long long i64


cdef inline void _cross(const double* v2, const double* z, i64 i, i64 j, double c,
                        double* out) noexcept nogil:
    """Where the edge between vertices ``i`` and ``j`` (heights on either side of ``c``)
    crosses height ``c``, computed from the lower vertex id so that the two triangles
    sharing the edge get the same point."""
    cdef double di, dj, t
    if j < i:
        i, j = j, i
    di = z[i] - c
    dj = z[j] - c
    t = di / (di - dj)
    out[0] = v2[2 * i] + t * (v2[2 * j] - v2[2 * i])
    out[1] = v2[2 * i + 1] + t * (v2[2 * j + 1] - v2[2 * i + 1])


cdef inline int _tri_kind(const double* z, const i64* f, double c, bint above) noexcept nogil:
    """0: dropped, 1: wholly on the kept side, 2: crossing the cut."""
    cdef double d0 = z[f[0]] - c, d1 = z[f[1]] - c, d2 = z[f[2]] - c
    if not above:
        d0, d1, d2 = -d0, -d1, -d2
    if d0 >= 0 and d1 >= 0 and d2 >= 0:
        return 1
    if d0 > 0 or d1 > 0 or d2 > 0:
        return 2
    return 0


cdef inline int _tri_count(const double* z, const i64* f, double c, bint above) noexcept nogil:
    """Vertices of a crossing triangle's kept part (3 or 4)."""
    cdef int k, cnt = 0
    cdef double d
    for k in range(3):
        d = z[f[k]] - c
        if (d >= 0) if above else (d <= 0):
            cnt += 1
    return 3 if cnt == 1 else 4


cdef inline i64 _emit_tri(const double* v2, const double* z, const i64* f, double c, bint above,
                          int kind, double* pts) noexcept nogil:
    """Write a kept triangle or the kept part of a crossing one (own orientation); returns
    the vertex count."""
    cdef int k, cnt = 0, odd = -1
    cdef bint ins[3]
    cdef i64 q0, q1, q2
    cdef double d
    if kind == 1:
        for k in range(3):
            pts[2 * k] = v2[2 * f[k]]
            pts[2 * k + 1] = v2[2 * f[k] + 1]
        return 3
    for k in range(3):
        d = z[f[k]] - c
        ins[k] = (d >= 0) if above else (d <= 0)
        cnt += ins[k]
    # the odd corner out first: the kept one of a triangle, the dropped one of a quad
    for k in range(3):
        if ins[k] == (cnt == 1):
            odd = k
            break
    q0, q1, q2 = f[odd], f[(odd + 1) % 3], f[(odd + 2) % 3]
    if cnt == 1:  # (q0, x01, x20)
        pts[0] = v2[2 * q0]
        pts[1] = v2[2 * q0 + 1]
        _cross(v2, z, q0, q1, c, pts + 2)
        _cross(v2, z, q2, q0, c, pts + 4)
        return 3
    # (q1, q2, x20, x01)
    pts[0] = v2[2 * q1]
    pts[1] = v2[2 * q1 + 1]
    pts[2] = v2[2 * q2]
    pts[3] = v2[2 * q2 + 1]
    _cross(v2, z, q2, q0, c, pts + 4)
    _cross(v2, z, q0, q1, c, pts + 6)
    return 4


cdef inline i64 _end(const i64* pf, i64 e) noexcept nogil:
    """The end vertex of directed edge ``e`` (corner ``e % 3`` to the next of triangle ``e // 3``)."""
    return pf[e + 1] if e % 3 != 2 else pf[e - 2]


def slab_rings(double lo, double hi,
               const double[::1] gzmin, const double[::1] gzmax, const signed char[::1] gsign,
               const i64[::1] g_nv, const i64[::1] g_vstart, const i64[::1] g_tstart,
               const i64[::1] g_nt, const i64[::1] ring_eids, const i64[::1] tri_order,
               const i64[:, ::1] faces, const i64[::1] twin,
               const double[:, ::1] v2, const double[::1] z,
               const i64[::1] loose, const signed char[::1] loose_sign):
    """The ring set of the slab ``lo <= Z <= hi`` of a closed part (rotated coordinates):
    ``(pts (n, 2), sizes (r,) int32, box (r, 4), above, total (4,))`` -- ``above`` picks
    formula (A) of the module docstring of :mod:`gripdb.collision` (else (B), whose winding
    is <= 0), ``total`` the rings' overall box -- or ``None`` for an empty set.

    Per group: its height range ``gzmin..gzmax``, facing ``gsign`` (0: its triangles are in
    ``loose`` with their own facing), its ring vertices' leaving edges ``g_vstart..+g_nv``
    of ``ring_eids`` (its boundary), its triangles ``g_tstart..+g_nt`` of ``tri_order``;
    ``twin``: each directed edge's reverse; ``v2``, ``z``: every vertex's rotated (X, Y)
    and Z.  Whole groups and wholly kept triangles go in as one chain of directed edges:
    an edge whose twin's triangle is in it too cancels (the same two vertices, so exactly),
    and the rest is strung into rings.  Triangles crossing their cut go in clipped, one ring
    each."""
    cdef i64 ng = gzmin.shape[0], nf = faces.shape[0], nvert = v2.shape[0]
    cdef i64 g, k, r, i, t, e, n_a = 0, n_b = 0, nv = 0, nr = 0, a0, m, ne = 0, nclip = 0
    cdef i64 nloose = loose.shape[0], v, w
    cdef double cut, x0, y0, x1, y1
    cdef bint above
    cdef int kind
    cdef signed char s
    cdef const double* pz = &z[0]
    cdef const double* pv = &v2[0, 0]
    cdef const i64* pf = &faces[0, 0]
    if ng == 0 and nloose == 0:
        return None
    # which side: (A) keeps groups above their cut, (B) below; fewer vertices wins
    for g in range(ng):
        s = gsign[g]
        if s == 0:
            continue
        cut = lo if s > 0 else hi
        if gzmin[g] >= cut:
            n_a += g_nv[g]
        if gzmax[g] <= cut:
            n_b += g_nv[g]
    above = n_a <= n_b
    # pass 1: triangle states (1 wholly kept, 2 crossing) and counts
    state_a = np.zeros(nf, dtype=np.uint8)
    cdef unsigned char[::1] state = state_a
    for g in range(ng):
        s = gsign[g]
        if s == 0:
            continue
        cut = lo if s > 0 else hi
        if (gzmin[g] >= cut) if above else (gzmax[g] <= cut):
            for k in range(g_tstart[g], g_tstart[g] + g_nt[g]):
                state[tri_order[k]] = 1
            ne += g_nv[g]
        elif gzmax[g] > cut and gzmin[g] < cut:
            for k in range(g_tstart[g], g_tstart[g] + g_nt[g]):
                t = tri_order[k]
                kind = _tri_kind(pz, pf + 3 * t, cut, above)
                state[t] = <unsigned char>kind
                if kind == 1:
                    ne += 3
                elif kind == 2:
                    nv += _tri_count(pz, pf + 3 * t, cut, above)
                    nclip += 1
    for k in range(nloose):
        cut = lo if loose_sign[k] > 0 else hi
        t = loose[k]
        kind = _tri_kind(pz, pf + 3 * t, cut, above)
        state[t] = <unsigned char>kind
        if kind == 1:
            ne += 3
        elif kind == 2:
            nv += _tri_count(pz, pf + 3 * t, cut, above)
            nclip += 1
    # the chain: kept edges whose twin's triangle is not wholly kept
    edges_a = np.empty(ne, dtype=np.int64)
    cdef i64[::1] edges = edges_a
    m = 0
    for g in range(ng):
        s = gsign[g]
        if s == 0:
            continue
        cut = lo if s > 0 else hi
        if (gzmin[g] >= cut) if above else (gzmax[g] <= cut):
            for i in range(g_vstart[g], g_vstart[g] + g_nv[g]):
                e = ring_eids[i]
                if state[twin[e] // 3] != 1:
                    edges[m] = e
                    m += 1
        elif gzmax[g] > cut and gzmin[g] < cut:
            for k in range(g_tstart[g], g_tstart[g] + g_nt[g]):
                t = tri_order[k]
                if state[t] == 1:
                    for e in range(3 * t, 3 * t + 3):
                        if state[twin[e] // 3] != 1:
                            edges[m] = e
                            m += 1
    for k in range(nloose):
        t = loose[k]
        if state[t] == 1:
            for e in range(3 * t, 3 * t + 3):
                if state[twin[e] // 3] != 1:
                    edges[m] = e
                    m += 1
    ne = m
    if ne == 0 and nclip == 0:
        return None
    # string the chain: edges bucketed by start vertex, then walked (in- and out-degrees
    # agree at every vertex, so a walk from an edge only stops back at its start)
    head_a = np.zeros(nvert + 1, dtype=np.int64)
    cdef i64[::1] head = head_a
    byv_a = np.empty(ne, dtype=np.int64)
    cdef i64[::1] byv = byv_a
    for k in range(ne):
        head[pf[edges[k]] + 1] += 1
    for v in range(nvert):
        head[v + 1] += head[v]
    for k in range(ne):
        v = pf[edges[k]]
        byv[head[v]] = edges[k]
        head[v] += 1
    for v in range(nvert, 0, -1):  # back to starts; head[v] is now the next unused of v
        head[v] = head[v - 1]
    head[0] = 0
    # bucket ends: the start of the next vertex's bucket, before any is consumed
    ends_a = np.empty(nvert, dtype=np.int64)
    cdef i64[::1] bend = ends_a
    for v in range(nvert):
        bend[v] = head[v + 1]
    # every remaining edge is one ring vertex; rings at most ne + nclip
    pts_a = np.empty((nv + ne, 2))
    sizes_a = np.empty(ne + nclip, dtype=np.int32)
    cdef double[:, ::1] pts = pts_a
    cdef int[::1] sizes = sizes_a
    cdef double* pp = &pts[0, 0]
    nv = 0
    nr = 0
    for v in range(nvert):
        while head[v] < bend[v]:
            # a new ring from vertex v
            a0 = nv
            w = v
            while True:
                if head[w] >= bend[w]:
                    break  # back at the ring's start (degrees agree)
                e = byv[head[w]]
                head[w] += 1
                pp[2 * nv] = pv[2 * w]
                pp[2 * nv + 1] = pv[2 * w + 1]
                nv += 1
                w = _end(pf, e)
                if w == v:
                    break
            sizes[nr] = <int>(nv - a0)
            nr += 1
    # crossing triangles, clipped
    for g in range(ng):
        s = gsign[g]
        if s == 0:
            continue
        cut = lo if s > 0 else hi
        if not ((gzmin[g] >= cut) if above else (gzmax[g] <= cut)) and gzmax[g] > cut and gzmin[g] < cut:
            for k in range(g_tstart[g], g_tstart[g] + g_nt[g]):
                t = tri_order[k]
                if state[t] == 2:
                    m = _emit_tri(pv, pz, pf + 3 * t, cut, above, 2, pp + 2 * nv)
                    nv += m
                    sizes[nr] = <int>m
                    nr += 1
    for k in range(nloose):
        t = loose[k]
        if state[t] == 2:
            cut = lo if loose_sign[k] > 0 else hi
            m = _emit_tri(pv, pz, pf + 3 * t, cut, above, 2, pp + 2 * nv)
            nv += m
            sizes[nr] = <int>m
            nr += 1
    # ring boxes
    box_a = np.empty((nr, 4))
    cdef double[:, ::1] box = box_a
    cdef double tx0 = INFINITY, ty0 = INFINITY, tx1 = -INFINITY, ty1 = -INFINITY
    a0 = 0
    for r in range(nr):
        x0 = y0 = INFINITY
        x1 = y1 = -INFINITY
        for i in range(a0, a0 + sizes[r]):
            if pp[2 * i] < x0:
                x0 = pp[2 * i]
            if pp[2 * i] > x1:
                x1 = pp[2 * i]
            if pp[2 * i + 1] < y0:
                y0 = pp[2 * i + 1]
            if pp[2 * i + 1] > y1:
                y1 = pp[2 * i + 1]
        box[r, 0] = x0
        box[r, 1] = y0
        box[r, 2] = x1
        box[r, 3] = y1
        tx0 = min(tx0, x0)
        ty0 = min(ty0, y0)
        tx1 = max(tx1, x1)
        ty1 = max(ty1, y1)
        a0 += sizes[r]
    return pts_a[:nv], sizes_a[:nr], box_a, above, np.array([tx0, ty0, tx1, ty1])


def cull(const double[:, ::1] pts, const int[::1] sizes, const double[:, ::1] box,
         const double[:, ::1] pl, double radius, double pad):
    """Rings and placements that can meet: ``(n_kept, pts, sizes, cand)`` with the rings
    whose box comes within ``radius`` of some placement centre's grid cell (``pts, sizes``
    ``None`` when all are kept), and ``cand`` (k,) bool the placements whose footprint disc
    (``radius``) may meet some kept ring's box (its grid cell neighbourhood).  Conservative: a ring or placement is dropped only when no footprint
    disc can reach it.  ``pad`` widens every test (rounding)."""
    cdef i64 n = pl.shape[0], nr = sizes.shape[0], i, r, k, cx, cy, ncx, ncy, x, y
    cdef i64 nk = 0, nvk = 0, v, a0
    cdef double rr = radius + pad, px0 = INFINITY, py0 = INFINITY, px1 = -INFINITY
    cdef double py1 = -INFINITY, cell
    for i in range(n):
        px0 = min(px0, pl[i, 0])
        py0 = min(py0, pl[i, 1])
        px1 = max(px1, pl[i, 0])
        py1 = max(py1, pl[i, 1])
    cell = max(rr, 1e-9)
    ncx = <i64>((px1 - px0) / cell) + 1
    ncy = <i64>((py1 - py0) / cell) + 1
    while ncx * ncy > 4 * n + 64:  # a coarser grid for sparse placements
        cell *= 2.0
        ncx = <i64>((px1 - px0) / cell) + 1
        ncy = <i64>((py1 - py0) / cell) + 1
    occ_a = np.zeros((ncy + 1) * (ncx + 1), dtype=np.int32)
    cdef int[::1] occ = occ_a
    # occ: a summed-area table of the occupied cells
    for i in range(n):
        cx = <i64>((pl[i, 0] - px0) / cell)
        cy = <i64>((pl[i, 1] - py0) / cell)
        cx = min(max(cx, 0), ncx - 1)
        cy = min(max(cy, 0), ncy - 1)
        occ[(cy + 1) * (ncx + 1) + cx + 1] = 1
    for y in range(1, ncy + 1):
        for x in range(1, ncx + 1):
            occ[y * (ncx + 1) + x] += (occ[(y - 1) * (ncx + 1) + x] + occ[y * (ncx + 1) + x - 1]
                                       - occ[(y - 1) * (ncx + 1) + x - 1])
    keep_a = np.zeros(nr, dtype=np.uint8)
    cdef unsigned char[::1] keep = keep_a
    cdef i64 c0, c1, r0, r1
    cdef double qx0 = INFINITY, qy0 = INFINITY, qx1 = -INFINITY, qy1 = -INFINITY
    for r in range(nr):
        # cells whose centres' box could be within rr of the ring's box
        if box[r, 2] + rr < px0 or box[r, 0] - rr > px1 or box[r, 3] + rr < py0 or box[r, 1] - rr > py1:
            continue
        c0 = max(<i64>((box[r, 0] - rr - px0) / cell) - 1, 0)
        c1 = min(<i64>((box[r, 2] + rr - px0) / cell) + 1, ncx - 1)
        r0 = max(<i64>((box[r, 1] - rr - py0) / cell) - 1, 0)
        r1 = min(<i64>((box[r, 3] + rr - py0) / cell) + 1, ncy - 1)
        if c0 > c1 or r0 > r1:
            continue
        if (occ[(r1 + 1) * (ncx + 1) + c1 + 1] - occ[r0 * (ncx + 1) + c1 + 1]
                - occ[(r1 + 1) * (ncx + 1) + c0] + occ[r0 * (ncx + 1) + c0]) > 0:
            keep[r] = 1
            nk += 1
            nvk += sizes[r]
            qx0 = min(qx0, box[r, 0])
            qy0 = min(qy0, box[r, 1])
            qx1 = max(qx1, box[r, 2])
            qy1 = max(qy1, box[r, 3])
    cand_a = np.zeros(n, dtype=np.uint8)
    if nk == 0:
        return 0, None, None, cand_a.view(bool)
    cdef unsigned char[::1] cand = cand_a
    # placements: the kept rings' boxes marked on the same grid (dilated by rr)
    cov_a = np.zeros((ncy + 1) * (ncx + 1), dtype=np.int32)
    cdef int[::1] cov = cov_a
    for r in range(nr):
        if not keep[r]:
            continue
        c0 = max(<i64>((box[r, 0] - rr - px0) / cell) - 1, 0)
        c1 = min(<i64>((box[r, 2] + rr - px0) / cell) + 1, ncx - 1)
        r0 = max(<i64>((box[r, 1] - rr - py0) / cell) - 1, 0)
        r1 = min(<i64>((box[r, 3] + rr - py0) / cell) + 1, ncy - 1)
        # difference array, summed below
        cov[r0 * (ncx + 1) + c0] += 1
        cov[r0 * (ncx + 1) + c1 + 1] -= 1
        cov[(r1 + 1) * (ncx + 1) + c0] -= 1
        cov[(r1 + 1) * (ncx + 1) + c1 + 1] += 1
    for y in range(ncy + 1):
        for x in range(ncx + 1):
            if x > 0:
                cov[y * (ncx + 1) + x] += cov[y * (ncx + 1) + x - 1]
    for y in range(1, ncy + 1):
        for x in range(ncx + 1):
            cov[y * (ncx + 1) + x] += cov[(y - 1) * (ncx + 1) + x]
    for i in range(n):
        if (pl[i, 0] + rr < qx0 or pl[i, 0] - rr > qx1 or pl[i, 1] + rr < qy0
                or pl[i, 1] - rr > qy1):
            continue
        cx = min(max(<i64>((pl[i, 0] - px0) / cell), 0), ncx - 1)
        cy = min(max(<i64>((pl[i, 1] - py0) / cell), 0), ncy - 1)
        if cov[cy * (ncx + 1) + cx] > 0:
            cand[i] = 1
    if nk == nr:
        return nk, None, None, cand_a.view(bool)
    out_pts_a = np.empty((nvk, 2))
    out_sizes_a = np.empty(nk, dtype=np.int32)
    cdef double[:, ::1] op = out_pts_a
    cdef int[::1] osz = out_sizes_a
    a0 = 0
    v = 0
    k = 0
    for r in range(nr):
        if keep[r]:
            for i in range(a0, a0 + sizes[r]):
                op[v, 0] = pts[i, 0]
                op[v, 1] = pts[i, 1]
                v += 1
            osz[k] = sizes[r]
            k += 1
        a0 += sizes[r]
    return nk, out_pts_a, out_sizes_a, cand_a.view(bool)


def orient(const double[::1] z, const double[:, ::1] g_normal, const double[::1] g_dev,
           const i64[::1] g_vstart, const i64[::1] g_nv, const i64[::1] ring_vids,
           const i64[::1] g_tstart, const i64[::1] g_nt, const i64[::1] tri_order,
           const i64[:, ::1] faces, const double[:, ::1] tri_normal, const double[::1] tri_norm,
           double rz0, double rz1, double rz2, double near_wall, double wall):
    """A closed part's groups in a rotation whose third axis is ``(rz0, rz1, rz2)``, ``z``
    the vertices' heights along it: ``(gzmin, gzmax, gsign, loose, loose_sign, (up_hi,
    dn_hi, up_lo, dn_lo))`` -- each group's height range (its ring vertices, widened by
    ``g_dev``), facing (+1, -1, or 0 when its normal's Z is within ``near_wall``: then its
    triangles are ``loose`` with their own facing, walls within ``wall`` × their norm left
    out), and the extreme heights of up- and down-facing material."""
    cdef i64 ng = g_dev.shape[0], g, i, k, t, nl = 0
    cdef double lo, hi, gd, nz, zz, up_hi = -INFINITY, dn_hi = -INFINITY
    cdef double up_lo = INFINITY, dn_lo = INFINITY
    cdef signed char ts
    gzmin_a = np.empty(ng)
    gzmax_a = np.empty(ng)
    gsign_a = np.empty(ng, dtype=np.int8)
    cdef double[::1] gzmin = gzmin_a
    cdef double[::1] gzmax = gzmax_a
    cdef signed char[::1] gsign = gsign_a
    for g in range(ng):
        lo = INFINITY
        hi = -INFINITY
        for i in range(g_vstart[g], g_vstart[g] + g_nv[g]):
            zz = z[ring_vids[i]]
            if zz < lo:
                lo = zz
            if zz > hi:
                hi = zz
        gzmin[g] = lo - g_dev[g]
        gzmax[g] = hi + g_dev[g]
        gd = g_normal[g, 0] * rz0 + g_normal[g, 1] * rz1 + g_normal[g, 2] * rz2
        if gd <= near_wall and gd >= -near_wall:
            gsign[g] = 0
            nl += g_nt[g]
        elif gd > 0:
            gsign[g] = 1
            up_hi = max(up_hi, gzmax[g])
            up_lo = min(up_lo, gzmin[g])
        else:
            gsign[g] = -1
            dn_hi = max(dn_hi, gzmax[g])
            dn_lo = min(dn_lo, gzmin[g])
    loose_a = np.empty(nl, dtype=np.int64)
    lsign_a = np.empty(nl, dtype=np.int8)
    cdef i64[::1] loose = loose_a
    cdef signed char[::1] lsign = lsign_a
    nl = 0
    for g in range(ng):
        if gsign[g] != 0:
            continue
        for k in range(g_tstart[g], g_tstart[g] + g_nt[g]):
            t = tri_order[k]
            nz = tri_normal[t, 0] * rz0 + tri_normal[t, 1] * rz1 + tri_normal[t, 2] * rz2
            if nz > wall * tri_norm[t]:
                ts = 1
            elif nz < -wall * tri_norm[t]:
                ts = -1
            else:
                continue
            loose[nl] = t
            lsign[nl] = ts
            nl += 1
            lo = min(min(z[faces[t, 0]], z[faces[t, 1]]), z[faces[t, 2]])
            hi = max(max(z[faces[t, 0]], z[faces[t, 1]]), z[faces[t, 2]])
            if ts > 0:
                up_hi = max(up_hi, hi)
                up_lo = min(up_lo, lo)
            else:
                dn_hi = max(dn_hi, hi)
                dn_lo = min(dn_lo, lo)
    return gzmin_a, gzmax_a, gsign_a, loose_a[:nl].copy(), lsign_a[:nl].copy(), (up_hi, dn_hi, up_lo, dn_lo)


def closed_twins(const double[:, ::1] vertices, const i64[:, ::1] faces):
    """A mesh's closedness check and per-triangle data (the part's set-up, with
    :func:`plane_groups`): ``None`` when some directed edge ``a -> b`` (edge ``3t + k`` runs
    from corner ``k`` to corner ``k + 1`` of triangle ``t``) is not the only ``a -> b`` or
    has not exactly one reverse ``b -> a``; else ``(twin (3f,), tn (f, 3), t0 (f, 3))``:
    each edge's reverse twin, the triangles' cross products (of their corners relative to
    vertex 0) and their first corners relative to vertex 0 (the arithmetic of the numpy
    version, operation for operation)."""
    cdef i64 nf = faces.shape[0], nv = vertices.shape[0], e, a, b, t, k, j
    if nf < 4:
        return None
    cdef i64[::1] pf = <i64[:3 * nf]> &faces[0, 0]
    # open addressing on the directed edge (a, b): a table of edge ids (the key is read back
    # from the faces), at least twice the edges
    cdef i64 cap = 1, mask, slot, kk, c
    cdef int shift = 64
    while cap < 6 * nf:
        cap <<= 1
        shift -= 1
    mask = cap - 1
    table_a = np.full(cap, -1, dtype=np.int64)
    cdef i64[::1] table = table_a
    for e in range(3 * nf):
        a = pf[e]
        b = pf[e + 1] if e % 3 != 2 else pf[e - 2]
        kk = a * nv + b
        slot = <i64>((<unsigned long long>kk * 0x9E3779B97F4A7C15ULL) >> shift)
        while table[slot] >= 0:
            c = table[slot]
            if pf[c] == a and (pf[c + 1] if c % 3 != 2 else pf[c - 2]) == b:  # a second a -> b
                return None
            slot = (slot + 1) & mask
        table[slot] = e
    twin_a = np.empty(3 * nf, dtype=np.int64)
    cdef i64[::1] twin = twin_a
    for e in range(3 * nf):
        a = pf[e]
        b = pf[e + 1] if e % 3 != 2 else pf[e - 2]
        kk = b * nv + a
        slot = <i64>((<unsigned long long>kk * 0x9E3779B97F4A7C15ULL) >> shift)
        while True:
            c = table[slot]
            if c < 0:  # no b -> a
                return None
            if pf[c] == b and (pf[c + 1] if c % 3 != 2 else pf[c - 2]) == a:
                twin[e] = c
                break
            slot = (slot + 1) & mask
    t0_a = np.empty((nf, 3))
    tn_a = np.empty((nf, 3))
    cdef double[:, ::1] t0 = t0_a
    cdef double[:, ::1] tn = tn_a
    cdef double u0, u1, u2, w0, w1, w2, c0, c1, c2
    for t in range(nf):
        c0 = vertices[faces[t, 0], 0] - vertices[0, 0]
        c1 = vertices[faces[t, 0], 1] - vertices[0, 1]
        c2 = vertices[faces[t, 0], 2] - vertices[0, 2]
        t0[t, 0] = c0
        t0[t, 1] = c1
        t0[t, 2] = c2
        u0 = (vertices[faces[t, 1], 0] - vertices[0, 0]) - c0
        u1 = (vertices[faces[t, 1], 1] - vertices[0, 1]) - c1
        u2 = (vertices[faces[t, 1], 2] - vertices[0, 2]) - c2
        w0 = (vertices[faces[t, 2], 0] - vertices[0, 0]) - c0
        w1 = (vertices[faces[t, 2], 1] - vertices[0, 1]) - c1
        w2 = (vertices[faces[t, 2], 2] - vertices[0, 2]) - c2
        tn[t, 0] = u1 * w2 - u2 * w1
        tn[t, 1] = u2 * w0 - u0 * w2
        tn[t, 2] = u0 * w1 - u1 * w0
    return twin_a, tn_a, t0_a


cdef inline double _dot3(double a0, double a1, double a2, double b0, double b1, double b2) noexcept nogil:
    cdef double s = 0.0
    s += a0 * b0
    s += a1 * b1
    s += a2 * b2
    return s


def plane_groups(const i64[:, ::1] faces, const i64[::1] twin, const double[:, ::1] tn,
                 const double[:, ::1] vertices, double nq_inv, double oq_inv, i64 chain_min):
    """A closed mesh's plane groups and their rings (``collision._Groups``'s fields, in
    ``_Groups``' order from ``tri_normal``), or ``None`` when a group's rounded normals
    disagree (a hash collision: the caller splits).  Triangles are keyed by their rounded
    unit normal and plane offset (hashed), sorted by key then index; a group of more than
    ``chain_min`` triangles has its boundary edges (twin in another group, ascending) strung
    into rings -- at a vertex the k-th edge coming in is followed by the k-th going out, a
    ring starts after its smallest edge and ends with it, rings by smallest edge -- and a
    smaller one keeps its triangles as rings."""
    cdef i64 nf = faces.shape[0], nv = vertices.shape[0], t, k, i, j, g, n_ok = 0, ng, e, a, b
    cdef i64 m, r0, nr, nvid, cur
    cdef double l, vx = vertices[0, 0], vy = vertices[0, 1], vz = vertices[0, 2]
    cdef unsigned long long h
    cdef long long NOAREA = (1 << 40) - 1
    ln_a = np.empty(nf)
    n_a = np.empty((nf, 3))
    q_a = np.empty((nf, 3), dtype=np.int64)
    key_a = np.empty(nf, dtype=np.int64)
    cdef double[::1] ln = ln_a
    cdef double[:, ::1] n = n_a
    cdef i64[:, ::1] q = q_a
    cdef i64[::1] key = key_a
    cdef i64 off
    for t in range(nf):
        l = sqrt(_dot3(tn[t, 0], tn[t, 1], tn[t, 2], tn[t, 0], tn[t, 1], tn[t, 2]))
        ln[t] = l
        if not l > 0:
            l = 1.0
        else:
            n_ok += 1
        for k in range(3):
            n[t, k] = tn[t, k] / l
            q[t, k] = <i64>rint(n[t, k] * nq_inv) + (1 << 20)
        j = faces[t, 0]
        off = <i64>rint(_dot3(n[t, 0], n[t, 1], n[t, 2], vertices[j, 0] - vx, vertices[j, 1] - vy,
                              vertices[j, 2] - vz) * oq_inv)
        h = <unsigned long long>((q[t, 0] << 42) | (q[t, 1] << 21) | q[t, 2]) * 0x9E3779B97F4A7C15ULL
        h = (h ^ <unsigned long long>off) * 0xBF58476D1CE4E5B9ULL
        key[t] = <i64>(h >> 24)
        if not ln[t] > 0:
            key[t] = NOAREA
    if nf < (1 << 22):  # key * nf + index fits in 62 bits
        order_a = np.sort(key_a * nf + np.arange(nf)) % nf
    else:
        order_a = np.argsort(key_a, kind="stable")
    cdef i64[::1] order = order_a
    new_a = np.empty(nf, dtype=np.uint8)
    cdef unsigned char[::1] new = new_a
    new[0] = 1
    for i in range(1, nf):
        new[i] = key[order[i]] != key[order[i - 1]]
    if n_ok < nf:
        for i in range(n_ok):
            if key[order[i]] == NOAREA:
                new[n_ok] = 1
                break
    tsg_a = np.empty(n_ok, dtype=np.int64)
    cdef i64[::1] tsg = tsg_a
    g = -1
    for i in range(n_ok):
        g += new[i]
        tsg[i] = g
    ng = g + 1
    tri_order_a = order_a[:n_ok].copy()
    cdef i64[::1] tri_order = tri_order_a
    grp_a = np.full(nf, -1, dtype=np.int64)
    cdef i64[::1] grp = grp_a
    g_nt_a = np.zeros(ng, dtype=np.int64)
    g_first_a = np.empty(ng, dtype=np.int64)
    cdef i64[::1] g_nt = g_nt_a
    cdef i64[::1] g_first = g_first_a
    for i in range(n_ok):
        t = tri_order[i]
        g = tsg[i]
        grp[t] = g
        if new[i]:
            g_first[g] = t
        g_nt[g] += 1
    g_normal_a = np.empty((ng, 3))
    cdef double[:, ::1] g_normal = g_normal_a
    for g in range(ng):
        for k in range(3):
            g_normal[g, k] = n[g_first[g], k]
    for i in range(n_ok):  # the facing test relies on a group's normals agreeing
        t = tri_order[i]
        j = g_first[tsg[i]]
        if q[t, 0] != q[j, 0] or q[t, 1] != q[j, 1] or q[t, 2] != q[j, 2]:
            return None
    g_dev_a = np.zeros(ng)
    cdef double[::1] g_dev = g_dev_a
    cdef double d_g, dk
    g_tstart_a = np.empty(ng, dtype=np.int64)
    cdef i64[::1] g_tstart = g_tstart_a
    i = 0
    for g in range(ng):
        g_tstart[g] = i
        i += g_nt[g]
    for g in range(ng):
        if g_nt[g] <= chain_min:
            continue
        j = faces[g_first[g], 0]
        d_g = _dot3(g_normal[g, 0], g_normal[g, 1], g_normal[g, 2], vertices[j, 0] - vx,
                    vertices[j, 1] - vy, vertices[j, 2] - vz)
        for i in range(g_tstart[g], g_tstart[g] + g_nt[g]):
            t = tri_order[i]
            for k in range(3):
                j = faces[t, k]
                dk = fabs(_dot3(g_normal[g, 0], g_normal[g, 1], g_normal[g, 2], vertices[j, 0] - vx,
                                vertices[j, 1] - vy, vertices[j, 2] - vz) - d_g)
                if dk > g_dev[g]:
                    g_dev[g] = dk
    # rings, group by group: at most 3 vertices per triangle
    cdef i64[::1] pf = <i64[:3 * nf]> &faces[0, 0]
    vids_a = np.empty(3 * n_ok, dtype=np.int64)
    eids_a = np.empty(3 * n_ok, dtype=np.int64)
    vg_a = np.empty(3 * n_ok, dtype=np.int64)
    sizes_a = np.empty(3 * n_ok, dtype=np.int32)
    rg_a = np.empty(3 * n_ok, dtype=np.int64)
    g_nv_a = np.zeros(ng, dtype=np.int64)
    g_vstart_a = np.zeros(ng, dtype=np.int64)
    cdef i64[::1] vids = vids_a
    cdef i64[::1] eids = eids_a
    cdef i64[::1] vg = vg_a
    cdef int[::1] sizes = sizes_a
    cdef i64[::1] rg = rg_a
    cdef i64[::1] g_nv = g_nv_a
    cdef i64[::1] g_vstart = g_vstart_a
    head_a = np.full(nv, -1, dtype=np.int64)  # per vertex: first unused out-edge (local id)
    tail_a = np.full(nv, -1, dtype=np.int64)
    cdef i64[::1] head = head_a
    cdef i64[::1] tail = tail_a
    be_a = np.empty(3 * n_ok, dtype=np.int64)  # a group's boundary edges, ascending
    lnk_a = np.empty(3 * n_ok, dtype=np.int64)  # out-list links, then the successor
    seen_a = np.zeros(3 * n_ok, dtype=np.uint8)
    cdef i64[::1] be = be_a
    cdef i64[::1] lnk = lnk_a
    cdef i64[::1] nxt = np.empty(3 * n_ok, dtype=np.int64)
    cdef unsigned char[::1] seen = seen_a
    nvid = 0
    nr = 0
    for g in range(ng):
        g_vstart[g] = nvid
        if g_nt[g] <= chain_min:
            for i in range(g_tstart[g], g_tstart[g] + g_nt[g]):
                t = tri_order[i]
                for k in range(3):
                    vids[nvid] = faces[t, k]
                    eids[nvid] = 3 * t + k
                    vg[nvid] = g
                    nvid += 1
                sizes[nr] = 3
                rg[nr] = g
                nr += 1
            g_nv[g] = nvid - g_vstart[g]
            continue
        m = 0
        for i in range(g_tstart[g], g_tstart[g] + g_nt[g]):
            t = tri_order[i]
            for k in range(3):
                e = 3 * t + k
                if grp[twin[e] // 3] != g:
                    be[m] = e
                    m += 1
        # triangles of a group are in ascending index order, so be[] ascends
        for i in range(m):
            a = pf[be[i]]
            lnk[i] = -1
            if head[a] < 0:
                head[a] = i
            else:
                lnk[tail[a]] = i
            tail[a] = i
        for i in range(m):
            e = be[i]
            b = pf[e + 1] if e % 3 != 2 else pf[e - 2]
            j = head[b]
            head[b] = lnk[j]
            nxt[i] = j
        for i in range(m):
            head[pf[be[i]]] = -1
            seen[i] = 0
        for i in range(m):
            if seen[i]:
                continue
            r0 = nvid
            cur = i
            while True:
                cur = nxt[cur]
                seen[cur] = 1
                vids[nvid] = pf[be[cur]]
                eids[nvid] = be[cur]
                vg[nvid] = g
                nvid += 1
                if cur == i:
                    break
            sizes[nr] = <int>(nvid - r0)
            rg[nr] = g
            nr += 1
        g_nv[g] = nvid - g_vstart[g]
    return (ln_a, grp_a, g_normal_a, g_dev_a, g_vstart_a, g_nv_a, g_nt_a, tri_order_a, tsg_a,
            vids_a[:nvid].copy(), sizes_a[:nr].copy(), rg_a[:nr].copy(), vg_a[:nvid].copy(),
            eids_a[:nvid].copy())
