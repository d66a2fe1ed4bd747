# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled loops of a part's cleaning and face clustering (``mesh.py``, ``faces.py``):
hash tables and counting sorts in one pass each, where numpy needs a sort of millions of
rows (issue 19, a 2 M-triangle part: numpy's sorts were most of its ingest time).

Every function here has a plain numpy reference in ``tests/test_large_parts.py`` that
gives the same result, checked over generated meshes.  The arithmetic is float64 written
out operation for operation, built without fast-math and without fused multiply-adds
(``-ffp-contract=off`` in pyproject.toml), so nothing depends on the compiler.  Ids are
checked against the arrays they index before any loop (the loops do not check bounds): a
bad id is an ``IndexError``, as numpy's indexing gives.
"""

import numpy as np

cimport cython
from libc.math cimport INFINITY, fabs, rint, sqrt
from libc.stdlib cimport free, malloc, qsort, realloc

ctypedef long long i64
ctypedef unsigned long long u64

ctypedef fused fling:
    float
    double


cdef inline u64 _mix3(i64 a, i64 b, i64 c) noexcept nogil:
    """One 64-bit hash of three integers (multiply-xor-shift mixing)."""
    cdef u64 h = <u64>a * 0x9E3779B97F4A7C15ULL
    h ^= h >> 29
    h += <u64>b
    h *= 0xBF58476D1CE4E5B9ULL
    h ^= h >> 31
    h += <u64>c
    h *= 0x94D049BB133111EBULL
    h ^= h >> 32
    return h


cdef int _check_ids(const i64* ids, i64 m, i64 n, str what) except -1:
    """``IndexError`` unless every one of the ``m`` ids is in ``0 .. n - 1``."""
    cdef i64 k
    for k in range(m):
        if ids[k] < 0 or ids[k] >= n:
            raise IndexError(f"{what} {ids[k]} is out of bounds for {n}")
    return 0


cdef int _check_ids_from(const i64* ids, i64 m, i64 base, i64 n) except -1:
    """``IndexError`` unless every one of the ``m`` ids is in ``base .. base + n - 1``."""
    cdef i64 k
    for k in range(m):
        if ids[k] < base or ids[k] - base >= n:
            raise IndexError(f"vertex id {ids[k]} is out of bounds for {n}")
    return 0


cdef int _check_faces(const i64[:, ::1] faces, i64 n_vertices) except -1:
    if faces.shape[0]:
        _check_ids(&faces[0, 0], 3 * faces.shape[0], n_vertices, "vertex id")
    return 0


cdef int _check_groups(const i64[::1] order, const i64[::1] bounds, i64 n_faces) except -1:
    """The triangle ids of the groups, and the groups' bounds (increasing, within order)."""
    cdef i64 g
    if order.shape[0]:
        _check_ids(&order[0], order.shape[0], n_faces, "triangle id")
    if bounds.shape[0] == 0:
        raise IndexError("no group bounds")
    for g in range(bounds.shape[0] - 1):
        if bounds[g] < 0 or bounds[g + 1] < bounds[g] or bounds[g + 1] > order.shape[0]:
            raise IndexError("group bounds out of order")
    return 0


cdef inline i64 _key(double x, double unit, double scale) noexcept nogil:
    """A coordinate's merge key: numpy's ``rint(x * unit * scale)`` as int64 (the
    multiplication by ``unit`` skipped for 1, as the numpy cleaning skips it)."""
    if unit != 1.0:
        x = x * unit
    x = x * scale
    return <i64>rint(x)


cdef struct _Slot:
    u64 h   # the hash of the id's key
    i64 k   # the id, -1 for an empty slot


cdef struct _Table:
    # open addressing (linear probing) over ids 0..n-1, a slot holding an id and its hash
    # (so that a probe reads one slot, and growing rehashes without the keys)
    _Slot* slots
    i64 mask
    i64 n
    int shift


cdef int _tab_init(_Table* t, i64 expected) except -1:
    cdef i64 cap = 64, i
    cdef int shift = 58
    while cap < 2 * expected:
        cap <<= 1
        shift -= 1
    t.slots = <_Slot*>malloc(cap * sizeof(_Slot))
    if t.slots == NULL:
        raise MemoryError()
    for i in range(cap):
        t.slots[i].k = -1
    t.mask = cap - 1
    t.shift = shift
    t.n = 0
    return 0


cdef inline i64 _tab_start(const _Table* t, u64 h) noexcept nogil:
    return <i64>(h >> t.shift)


cdef int _tab_grow(_Table* t) except -1:
    cdef i64 old_cap = t.mask + 1, cap = 2 * old_cap, i, slot
    cdef _Slot* old = t.slots
    t.slots = <_Slot*>malloc(cap * sizeof(_Slot))
    if t.slots == NULL:
        t.slots = old
        raise MemoryError()
    for i in range(cap):
        t.slots[i].k = -1
    t.mask = cap - 1
    t.shift -= 1
    for i in range(old_cap):
        if old[i].k >= 0:
            slot = _tab_start(t, old[i].h)
            while t.slots[slot].k >= 0:
                slot = (slot + 1) & t.mask
            t.slots[slot] = old[i]
    free(old)
    return 0


cdef inline i64 _tab_add(_Table* t, i64 slot, u64 h) except -1:
    """A new id in the empty ``slot``; the table grows past half full."""
    cdef i64 k = t.n
    t.slots[slot].k = k
    t.slots[slot].h = h
    t.n += 1
    if 2 * t.n > t.mask + 1:
        _tab_grow(t)
    return k


def merge_corners(const fling[:, ::1] v, const unsigned char[::1] used, double unit, double scale):
    """trimesh's ``merge_vertices`` of the used rows of ``v`` (positions times ``unit``,
    times ``scale`` = 10 ** digits, rounded half to even: one group per rounded position,
    the first occurrence kept, numbered in order of first occurrence), in one pass:
    ``(first, index)``, the rows kept (increasing) and each row's new number (-1 unused)."""
    if used.shape[0] != v.shape[0]:
        raise IndexError("one used flag per row is needed")
    cdef i64 m = v.shape[0], r, k, slot, cap_keys
    cdef i64 a, b, c
    cdef u64 h
    cdef i64* keys = NULL
    cdef i64* grown
    cdef _Table t
    t.slots = NULL
    index_a = np.empty(m, dtype=np.int64)
    first_a = np.empty(m, dtype=np.int64)
    cdef i64[::1] index = index_a
    cdef i64[::1] first = first_a
    # an STL's corners are ~6 per vertex: the table and the keys start small and grow
    cap_keys = m // 8 + 16
    try:
        _tab_init(&t, cap_keys)
        keys = <i64*>malloc(3 * cap_keys * sizeof(i64))
        if keys == NULL:
            raise MemoryError()
        for r in range(m):
            if not used[r]:
                index[r] = -1
                continue
            a = _key(v[r, 0], unit, scale)
            b = _key(v[r, 1], unit, scale)
            c = _key(v[r, 2], unit, scale)
            h = _mix3(a, b, c)
            slot = _tab_start(&t, h)
            while True:
                k = t.slots[slot].k
                if k < 0:
                    if t.n == cap_keys:
                        cap_keys *= 2
                        grown = <i64*>realloc(keys, 3 * cap_keys * sizeof(i64))
                        if grown == NULL:
                            raise MemoryError()
                        keys = grown
                    keys[3 * t.n] = a
                    keys[3 * t.n + 1] = b
                    keys[3 * t.n + 2] = c
                    first[t.n] = r
                    index[r] = _tab_add(&t, slot, h)
                    break
                if t.slots[slot].h == h and keys[3 * k] == a and keys[3 * k + 1] == b and keys[3 * k + 2] == c:
                    index[r] = k
                    break
                slot = (slot + 1) & t.mask
        return first_a[:t.n].copy(), index_a
    finally:
        free(t.slots)
        free(keys)


cdef inline void _sort3(i64* p) noexcept nogil:
    cdef i64 x
    if p[0] > p[1]:
        x = p[0]; p[0] = p[1]; p[1] = x
    if p[1] > p[2]:
        x = p[1]; p[1] = p[2]; p[2] = x
    if p[0] > p[1]:
        x = p[0]; p[0] = p[1]; p[1] = x


def first_triangles(const i64[:, ::1] faces):
    """The first triangle of each distinct vertex set (the same three vertices in any
    order are one triangle), in increasing order: trimesh's
    ``unique_rows(np.sort(faces, axis=1))`` kept in order."""
    cdef i64 n = faces.shape[0], t, k, slot, f
    cdef i64 p[3]
    cdef i64 q[3]
    cdef u64 h
    cdef _Table tab
    tab.slots = NULL
    first_a = np.empty(n, dtype=np.int64)
    cdef i64[::1] first = first_a
    try:
        _tab_init(&tab, n)
        for t in range(n):
            p[0], p[1], p[2] = faces[t, 0], faces[t, 1], faces[t, 2]
            _sort3(p)
            h = _mix3(p[0], p[1], p[2])
            slot = _tab_start(&tab, h)
            while True:
                k = tab.slots[slot].k
                if k < 0:
                    first[tab.n] = t
                    _tab_add(&tab, slot, h)
                    break
                if tab.slots[slot].h == h:
                    f = first[k]
                    q[0], q[1], q[2] = faces[f, 0], faces[f, 1], faces[f, 2]
                    _sort3(q)
                    if q[0] == p[0] and q[1] == p[1] and q[2] == p[2]:
                        break
                slot = (slot + 1) & tab.mask
        return first_a[:tab.n].copy()
    finally:
        free(tab.slots)


cdef int _cmp_i64(const void* x, const void* y) noexcept nogil:
    cdef i64 a = (<const i64*>x)[0], b = (<const i64*>y)[0]
    return (a > b) - (a < b)


cdef enum:
    # a bucket longer than this is sorted by qsort, not by insertion (a fan of thousands
    # of triangles around one vertex: a cone's apex)
    _INSERTION_MAX = 32


cdef object _edge_buckets(const i64[:, ::1] faces, i64 n_vertices, int* shift_out, i64 base=0):
    """The directed edges (edge ``3t + j`` runs from corner ``j`` to corner ``j + 1`` of
    triangle ``t``) sorted by undirected key ``(min, max)``, ties by edge number: each as
    ``max << shift | edge`` in the bucket of its smaller vertex (a counting sort by that
    vertex, then each bucket's few edges sorted as integers, which keeps ties in edge
    order); ``(packed (3n,), ends (n_vertices,))``, bucket ``v`` ending at ``ends[v]``.
    Vertex ids are taken less ``base`` (ids ``base .. base + n_vertices - 1``)."""
    if faces.shape[0]:
        _check_ids_from(&faces[0, 0], 3 * faces.shape[0], base, n_vertices)
    cdef i64 n = faces.shape[0], ne = 3 * n, e, t, j, i, x, y, lo, s, w, nb, val
    cdef int shift = 1
    while (<i64>1 << shift) < ne:
        shift += 1
    if n_vertices > 0 and shift + (n_vertices - 1).bit_length() > 63:
        raise OverflowError("too many vertices and edges to sort in 64 bits")
    packed_a = np.empty(ne, dtype=np.int64)
    end_a = np.zeros(n_vertices + 1, dtype=np.int64)
    cdef i64[::1] packed = packed_a
    cdef i64[::1] end = end_a
    with nogil:
        for t in range(n):
            for j in range(3):
                x = faces[t, j] - base
                y = faces[t, (j + 1) % 3] - base
                end[(x if x < y else y) + 1] += 1
        for i in range(n_vertices):
            end[i + 1] += end[i]
        # (end[v] is where vertex v's bucket starts; filling moves it to where it ends)
        for t in range(n):
            for j in range(3):
                x = faces[t, j] - base
                y = faces[t, (j + 1) % 3] - base
                lo = x if x < y else y
                s = end[lo]
                packed[s] = ((x if x > y else y) << shift) | (3 * t + j)
                end[lo] = s + 1
        s = 0
        for i in range(n_vertices):
            w = end[i]
            nb = w - s
            if nb > _INSERTION_MAX:
                qsort(&packed[s], nb, sizeof(i64), _cmp_i64)
            elif nb > 1:
                for j in range(s + 1, w):
                    val = packed[j]
                    x = j - 1
                    while x >= s and packed[x] > val:
                        packed[x + 1] = packed[x]
                        x -= 1
                    packed[x + 1] = val
            s = w
    shift_out[0] = shift
    return packed_a, end_a[:n_vertices]


def edge_runs(const i64[:, ::1] faces, i64 n_vertices):
    """The directed edges of ``faces`` in the order of a stable argsort of their
    undirected key ``(min, max)``, and where each run of one undirected edge starts:
    ``(order (3n,), starts (r + 1,))``, ``starts[-1] == 3n``."""
    cdef int shift
    packed_a, end_a = _edge_buckets(faces, n_vertices, &shift)
    cdef i64[::1] packed = packed_a
    cdef i64[::1] end = end_a
    cdef i64 ne = packed.shape[0], k, v, s, w, nr = 0, low = (<i64>1 << shift) - 1
    order_a = np.empty(ne, dtype=np.int64)
    starts_a = np.empty(ne + 1, dtype=np.int64)
    cdef i64[::1] order = order_a
    cdef i64[::1] starts = starts_a
    with nogil:
        s = 0
        for v in range(n_vertices):
            w = end[v]
            for k in range(s, w):
                order[k] = packed[k] & low
                if k == s or (packed[k] >> shift) != (packed[k - 1] >> shift):
                    starts[nr] = k
                    nr += 1
            s = w
        starts[nr] = ne
    return order_a, starts_a[:nr + 1].copy()


def edge_facts(const i64[:, ::1] faces, i64 n_vertices):
    """A mesh's edges counted once (``mesh._Edges``): ``(watertight, wound, pairs,
    open_triangles)``: whether every undirected edge has exactly two directed edges,
    whether no directed edge repeats, the triangle pairs ``(p, 2)`` across each
    two-edge edge (in the order of :func:`edge_runs`), and the sorted triangles on an edge
    that has not two."""
    cdef int shift
    packed_a, end_a = _edge_buckets(faces, n_vertices, &shift)
    cdef i64[::1] packed = packed_a
    cdef i64[::1] end = end_a
    cdef i64 n = faces.shape[0], ne = packed.shape[0], low = (<i64>1 << shift) - 1
    cdef i64 v, s, w, r, q, k, e, np_ = 0, at_lo, at_hi, nbad = 0
    cdef bint watertight = ne > 0, wound = True
    pairs_a = np.empty((ne // 2 + 1, 2), dtype=np.int64)
    bad_a = np.zeros(n, dtype=np.uint8)
    cdef i64[:, ::1] pairs = pairs_a
    cdef unsigned char[::1] bad = bad_a
    with nogil:
        s = 0
        for v in range(n_vertices):
            w = end[v]
            r = s
            while r < w:  # runs of one larger vertex inside bucket v
                q = r + 1
                while q < w and (packed[q] >> shift) == (packed[r] >> shift):
                    q += 1
                # the run's edges start at v or at the larger vertex: a directed edge
                # repeats when two start at the same end
                at_lo = 0
                for k in range(r, q):
                    e = packed[k] & low
                    if faces[e // 3, e % 3] == v:
                        at_lo += 1
                at_hi = (q - r) - at_lo
                if at_lo > 1 or at_hi > 1:
                    wound = False
                if q - r == 2:
                    pairs[np_, 0] = (packed[r] & low) // 3
                    pairs[np_, 1] = (packed[r + 1] & low) // 3
                    np_ += 1
                else:
                    watertight = False
                    for k in range(r, q):
                        bad[(packed[k] & low) // 3] = 1
                        nbad += 1
                r = q
            s = w
    open_tris = np.flatnonzero(bad_a) if nbad else np.zeros(0, dtype=np.int64)
    return bool(watertight), bool(wound), pairs_a[:np_].copy(), open_tris.astype(np.int64)


def boundary_mask(const i64[:, ::1] faces):
    """Whether each directed edge of ``faces`` (as :func:`edge_runs` numbers them) is the
    only one of its undirected edge: ``(3n,)`` bool; by a counting sort of the edges where
    the vertex ids are dense enough (a large face's), else by one hash table."""
    cdef i64 n = faces.shape[0], ne = 3 * n, e, x, y, lo, hi, k, slot, vmin, vmax, v, s, w, r, q
    cdef u64 h
    cdef int shift
    if ne == 0:
        return np.zeros(0, dtype=bool)
    vmin = vmax = faces[0, 0]
    for e in range(n):
        for k in range(3):
            vmin = min(vmin, faces[e, k])
            vmax = max(vmax, faces[e, k])
    if vmax - vmin < 4 * ne:
        packed_a, end_a = _edge_buckets(faces, vmax - vmin + 1, &shift, vmin)
        return _alone(packed_a, end_a, shift)
    cdef _Table tab
    tab.slots = NULL
    ids_a = np.empty(ne, dtype=np.int64)
    key_a = np.empty(2 * ne, dtype=np.int64)
    cnt_a = np.zeros(ne, dtype=np.int64)
    cdef i64[::1] ids = ids_a
    cdef i64[::1] key = key_a
    cdef i64[::1] cnt = cnt_a
    try:
        _tab_init(&tab, ne // 2 + 1)
        for e in range(ne):
            x = faces[e // 3, e % 3]
            y = faces[e // 3, (e % 3 + 1) % 3]
            lo = x if x < y else y
            hi = y if x < y else x
            h = _mix3(lo, hi, 0)
            slot = _tab_start(&tab, h)
            while True:
                k = tab.slots[slot].k
                if k < 0:
                    key[2 * tab.n] = lo
                    key[2 * tab.n + 1] = hi
                    k = _tab_add(&tab, slot, h)
                    break
                if tab.slots[slot].h == h and key[2 * k] == lo and key[2 * k + 1] == hi:
                    break
                slot = (slot + 1) & tab.mask
            ids[e] = k
            cnt[k] += 1
    finally:
        free(tab.slots)
    out_a = np.empty(ne, dtype=bool)
    cdef unsigned char[::1] out = out_a.view(np.uint8)
    for e in range(ne):
        out[e] = cnt[ids[e]] == 1
    return out_a


cdef object _alone(packed_a, end_a, int shift):
    """The edges alone in their run of the sorted buckets (:func:`_edge_buckets`)."""
    cdef i64[::1] packed = packed_a
    cdef i64[::1] end = end_a
    cdef i64 nv = end.shape[0], ne = packed.shape[0], low = (<i64>1 << shift) - 1, v, s, w, r, q
    out_a = np.zeros(ne, dtype=bool)
    cdef unsigned char[::1] out = out_a.view(np.uint8)
    with nogil:
        s = 0
        for v in range(nv):
            w = end[v]
            r = s
            while r < w:
                q = r + 1
                while q < w and (packed[q] >> shift) == (packed[r] >> shift):
                    q += 1
                if q - r == 1:
                    out[packed[r] & low] = 1
                r = q
            s = w
    return out_a


cdef inline double _dot(const double* a, const double* b) noexcept nogil:
    cdef double s = a[0] * b[0]
    s += a[1] * b[1]
    s += a[2] * b[2]
    return s


cdef inline i64 _find(i64* parent, i64 x) noexcept nogil:
    while parent[x] != x:
        parent[x] = parent[parent[x]]  # path halving
        x = parent[x]
    return x


def components(i64 n, const i64[:, ::1] edges):
    """Connected components of the undirected graph on ``n`` nodes with edges ``(p, 2)``:
    ``(count, labels)``, numbered as scipy's ``connected_components`` numbers them (in
    order of each component's smallest node), by union-find."""
    if edges.shape[0]:
        _check_ids(&edges[0, 0], 2 * edges.shape[0], n, "node")
    cdef i64 m = edges.shape[0], k, x, y, i, nc = 0
    parent_a = np.arange(n, dtype=np.int64)
    labels_a = np.empty(n, dtype=np.int64)
    cdef i64[::1] parent = parent_a
    cdef i64[::1] labels = labels_a
    if n == 0:
        return 0, labels_a
    cdef i64* p = &parent[0]
    with nogil:
        for k in range(m):
            x = _find(p, edges[k, 0])
            y = _find(p, edges[k, 1])
            if x < y:  # the smaller node is the root: every root is its component's minimum
                p[y] = x
            elif y < x:
                p[x] = y
        for i in range(n):
            x = _find(p, i)
            if x == i:
                labels[i] = nc
                nc += 1
            else:
                labels[i] = labels[x]  # (x < i: labelled already)
    return nc, labels_a


def triangle_normals(const double[:, ::1] vertices, const i64[:, ::1] faces):
    """Unit normals ``(n, 3)`` and areas ``(n,)`` of the triangles: the cross product of
    the edges from corner 0 (as ``gripdb.geometry.cross3`` forms it), its length the
    square root of the squares summed in order, a zero normal for a zero length (the
    numbers of ``gripdb.faces``' numpy version, operation for operation)."""
    _check_faces(faces, vertices.shape[0])
    cdef i64 n = faces.shape[0], t, i0, i1, i2
    cdef double u0, u1, u2, w0, w1, w2, c0, c1, c2, ln, q
    normals_a = np.empty((n, 3))
    areas_a = np.empty(n)
    cdef double[:, ::1] nrm = normals_a
    cdef double[::1] area = areas_a
    with nogil:
        for t in range(n):
            i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
            u0 = vertices[i1, 0] - vertices[i0, 0]
            u1 = vertices[i1, 1] - vertices[i0, 1]
            u2 = vertices[i1, 2] - vertices[i0, 2]
            w0 = vertices[i2, 0] - vertices[i0, 0]
            w1 = vertices[i2, 1] - vertices[i0, 1]
            w2 = vertices[i2, 2] - vertices[i0, 2]
            c0 = u1 * w2
            c0 -= u2 * w1
            c1 = u2 * w0
            c1 -= u0 * w2
            c2 = u0 * w1
            c2 -= u1 * w0
            q = c0 * c0
            q += c1 * c1
            q += c2 * c2
            ln = sqrt(q)
            area[t] = 0.5 * ln
            if not ln > 0:
                ln = 1.0
            nrm[t, 0] = c0 / ln
            nrm[t, 1] = c1 / ln
            nrm[t, 2] = c2 / ln
    return normals_a, areas_a


def body_volumes(const double[:, ::1] vertices, const i64[:, ::1] faces,
                 const i64[::1] body, i64 n_bodies):
    """Six times each body's signed volume: the sum, in triangle order, of each
    triangle's ``a · (b × c)`` (``(n_bodies,)``)."""
    _check_faces(faces, vertices.shape[0])
    if body.shape[0] != faces.shape[0]:
        raise IndexError("one body label per triangle is needed")
    if body.shape[0]:
        _check_ids(&body[0], body.shape[0], n_bodies, "body label")
    cdef i64 n = faces.shape[0], t, i0, i1, i2
    cdef double c0, c1, c2, det
    out_a = np.zeros(n_bodies)
    cdef double[::1] out = out_a
    with nogil:
        for t in range(n):
            i0, i1, i2 = faces[t, 0], faces[t, 1], faces[t, 2]
            c0 = vertices[i1, 1] * vertices[i2, 2]
            c0 -= vertices[i1, 2] * vertices[i2, 1]
            c1 = vertices[i1, 2] * vertices[i2, 0]
            c1 -= vertices[i1, 0] * vertices[i2, 2]
            c2 = vertices[i1, 0] * vertices[i2, 1]
            c2 -= vertices[i1, 1] * vertices[i2, 0]
            det = vertices[i0, 0] * c0
            det += vertices[i0, 1] * c1
            det += vertices[i0, 2] * c2
            out[body[t]] += det
    return out_a


def coplanar_pairs(const double[:, ::1] vertices, const i64[:, ::1] faces,
                   const double[:, ::1] normals, const i64[:, ::1] pairs,
                   double cos_max, double ptol):
    """For each pair ``(i, j)`` of triangles: their unit normals within the coplanar angle
    (``n_i · n_j >= cos_max``) and every corner of each within ``ptol`` of the other's
    plane (``|n_i · p - n_i · c_i| <= ptol``, ``c_i`` triangle i's corner 0).  ``(p,)``
    bool; dot products summed in order."""
    _check_faces(faces, vertices.shape[0])
    if normals.shape[0] != faces.shape[0]:
        raise IndexError("one normal per triangle is needed")
    if pairs.shape[0]:
        _check_ids(&pairs[0, 0], 2 * pairs.shape[0], faces.shape[0], "triangle id")
    cdef i64 m = pairs.shape[0], k, i, j, c
    cdef double s, di, dj
    cdef bint ok
    out_a = np.empty(m, dtype=bool)
    cdef unsigned char[::1] out = out_a.view(np.uint8)
    with nogil:
        for k in range(m):
            i, j = pairs[k, 0], pairs[k, 1]
            s = _dot(&normals[i, 0], &normals[j, 0])
            ok = s >= cos_max
            if ok:
                di = _dot(&normals[i, 0], &vertices[faces[i, 0], 0])
                dj = _dot(&normals[j, 0], &vertices[faces[j, 0], 0])
            c = 0
            while ok and c < 3:
                ok = (fabs(_dot(&normals[i, 0], &vertices[faces[j, c], 0]) - di) <= ptol
                      and fabs(_dot(&normals[j, 0], &vertices[faces[i, c], 0]) - dj) <= ptol)
                c += 1
            out[k] = ok
    return out_a


cdef double _height_sum(const double[:, ::1] vertices, const i64[:, ::1] faces,
                        const i64[::1] order, i64 lo, i64 hi, double n0, double n1,
                        double n2) noexcept nogil:
    """The sum of the heights along ``n`` of the corners of triangles ``order[lo:hi]``,
    in order."""
    cdef double h = 0.0
    cdef i64 k, c, v
    for k in range(lo, hi):
        for c in range(3):
            v = faces[order[k], c]
            h += (n0 * vertices[v, 0] + n1 * vertices[v, 1]) + n2 * vertices[v, 2]
    return h


def plane_fits(const double[:, ::1] vertices, const i64[:, ::1] faces,
               const double[:, ::1] normals, const double[::1] areas,
               const i64[::1] order, const i64[::1] bounds, double ptol):
    """Each group's plane (group ``g`` the triangles ``order[bounds[g]:bounds[g + 1]]``):
    its unit normal, the area-weighted sum of its triangles' normals; its offset, the mean
    height of its corners along that normal; its area; and whether every corner lies
    within ``ptol`` of the plane (a single triangle always does).  ``(normal (g, 3),
    offset (g,), area (g,), flat (g,) bool)``; sums in triangle order."""
    _check_faces(faces, vertices.shape[0])
    _check_groups(order, bounds, faces.shape[0])
    if normals.shape[0] != faces.shape[0] or areas.shape[0] != faces.shape[0]:
        raise IndexError("one normal and area per triangle are needed")
    cdef i64 ng = bounds.shape[0] - 1, g, k, t, c, v, cnt
    cdef double n0, n1, n2, ln, h, d, dev, a, q
    normal_a = np.empty((ng, 3))
    offset_a = np.empty(ng)
    area_a = np.empty(ng)
    flat_a = np.empty(ng, dtype=bool)
    cdef double[:, ::1] nout = normal_a
    cdef double[::1] oout = offset_a
    cdef double[::1] aout = area_a
    cdef unsigned char[::1] fout = flat_a.view(np.uint8)
    with nogil:
        for g in range(ng):
            n0 = n1 = n2 = a = 0.0
            for k in range(bounds[g], bounds[g + 1]):
                t = order[k]
                n0 += normals[t, 0] * areas[t]
                n1 += normals[t, 1] * areas[t]
                n2 += normals[t, 2] * areas[t]
                a += areas[t]
            q = n0 * n0
            q += n1 * n1
            q += n2 * n2
            ln = sqrt(q)
            n0, n1, n2 = n0 / ln, n1 / ln, n2 / ln
            cnt = 3 * (bounds[g + 1] - bounds[g])
            d = _height_sum(vertices, faces, order, bounds[g], bounds[g + 1], n0, n1, n2) / cnt
            dev = 0.0
            for k in range(bounds[g], bounds[g + 1]):
                t = order[k]
                for c in range(3):
                    v = faces[t, c]
                    dev = max(dev, fabs(((n0 * vertices[v, 0] + n1 * vertices[v, 1]) + n2 * vertices[v, 2]) - d))
            nout[g, 0], nout[g, 1], nout[g, 2] = n0, n1, n2
            oout[g] = d
            aout[g] = a
            # (normals that cancel: no plane, not flat; a NaN deviation is not below ptol)
            fout[g] = cnt == 3 or (ln > 0 and dev <= ptol)
    return normal_a, offset_a, area_a, flat_a


def mean_heights(const double[:, ::1] vertices, const i64[:, ::1] faces,
                 const i64[::1] order, const i64[::1] bounds, const double[:, ::1] normals):
    """The mean height along ``normals[g]`` of the corners of each group's triangles
    (group ``g`` the triangles ``order[bounds[g]:bounds[g + 1]]``): ``(g,)``."""
    _check_faces(faces, vertices.shape[0])
    _check_groups(order, bounds, faces.shape[0])
    if normals.shape[0] < bounds.shape[0] - 1:
        raise IndexError("one normal per group is needed")
    cdef i64 ng = bounds.shape[0] - 1, g, k, t, c, v, cnt
    cdef double h
    out_a = np.empty(ng)
    cdef double[::1] out = out_a
    with nogil:
        for g in range(ng):
            cnt = 3 * (bounds[g + 1] - bounds[g])
            h = _height_sum(vertices, faces, order, bounds[g], bounds[g + 1],
                            normals[g, 0], normals[g, 1], normals[g, 2])
            out[g] = h / cnt if cnt else 0.0
    return out_a


def corner_means(const double[:, ::1] vertices, const i64[:, ::1] faces,
                 const i64[::1] order, const i64[::1] bounds):
    """The mean of the corners of each group's triangles (group ``g`` the triangles
    ``order[bounds[g]:bounds[g + 1]]``): ``(g, 3)``, zero for an empty group."""
    _check_faces(faces, vertices.shape[0])
    _check_groups(order, bounds, faces.shape[0])
    cdef i64 ng = bounds.shape[0] - 1, g, k, t, c, v, cnt
    cdef double x, y, z
    out_a = np.zeros((ng, 3))
    cdef double[:, ::1] out = out_a
    with nogil:
        for g in range(ng):
            x = y = z = 0.0
            cnt = 0
            for k in range(bounds[g], bounds[g + 1]):
                t = order[k]
                for c in range(3):
                    v = faces[t, c]
                    x += vertices[v, 0]
                    y += vertices[v, 1]
                    z += vertices[v, 2]
                    cnt += 1
            if cnt:
                out[g, 0], out[g, 1], out[g, 2] = x / cnt, y / cnt, z / cnt
    return out_a


def group_order(const i64[::1] labels, i64 n_labels):
    """The items of each label, in order: ``(order, bounds)``, label ``g``'s items
    ``order[bounds[g]:bounds[g + 1]]`` increasing (``np.argsort(labels, kind="stable")``
    by a counting sort)."""
    if labels.shape[0]:
        _check_ids(&labels[0], labels.shape[0], n_labels, "label")
    cdef i64 n = labels.shape[0], i, s
    order_a = np.empty(n, dtype=np.int64)
    bounds_a = np.zeros(n_labels + 1, dtype=np.int64)
    cdef i64[::1] order = order_a
    cdef i64[::1] bounds = bounds_a
    pos_a = np.empty(n_labels, dtype=np.int64)
    cdef i64[::1] pos = pos_a
    with nogil:
        for i in range(n):
            bounds[labels[i] + 1] += 1
        for i in range(n_labels):
            bounds[i + 1] += bounds[i]
            pos[i] = bounds[i]
        for i in range(n):
            s = pos[labels[i]]
            order[s] = i
            pos[labels[i]] = s + 1
    return order_a, bounds_a


cdef enum:
    # triangles summed into one partial sum before it joins the total (a two-level sum:
    # its rounding grows with the block, not with the millions of triangles)
    _SUM_BLOCK = 4096


def volume_integrals(const double[:, ::1] vertices, const i64[:, ::1] faces, double rx,
                     double ry, double rz):
    """The ten polyhedral integrals of a closed mesh about the point ``(rx, ry, rz)``
    (Eberly, "Polyhedral Mass Properties": the subexpressions trimesh's
    ``triangles.mass_properties`` forms, each triangle's cross product ``(b - a) × (c - b)``):
    ``(10,)``: volume; first moments x, y, z; second moments xx, yy, zz; products xy, yz,
    zx.  One pass, no temporaries (numpy's form makes a dozen ``(n, 3)`` arrays)."""
    _check_faces(faces, vertices.shape[0])
    cdef i64 n = faces.shape[0], t, i, k, nxt
    cdef double p[3][3]
    cdef double cr[3]
    cdef double f1[3]
    cdef double f2[3]
    cdef double f3[3]
    cdef double g0[3]
    cdef double g1[3]
    cdef double g2[3]
    cdef double part[10]
    cdef double total[10]
    cdef double u0, u1, u2, w0, w1, w2, sq
    cdef double ref[3]
    ref[0], ref[1], ref[2] = rx, ry, rz
    for i in range(10):
        part[i] = 0.0
        total[i] = 0.0
    with nogil:
        for t in range(n):
            for i in range(3):
                for k in range(3):
                    p[i][k] = vertices[faces[t, i], k] - ref[k]
            u0, u1, u2 = p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]
            w0, w1, w2 = p[2][0] - p[1][0], p[2][1] - p[1][1], p[2][2] - p[1][2]
            cr[0] = u1 * w2 - u2 * w1
            cr[1] = u2 * w0 - u0 * w2
            cr[2] = u0 * w1 - u1 * w0
            for k in range(3):
                f1[k] = p[0][k] + p[1][k] + p[2][k]
                sq = p[0][k] * p[0][k] + p[1][k] * p[1][k]
                f2[k] = sq + p[0][k] * p[1][k] + p[2][k] * f1[k]
                f3[k] = (p[0][k] + p[1][k]) * sq + p[2][k] * f2[k]
                g0[k] = f2[k] + (p[0][k] + f1[k]) * p[0][k]
                g1[k] = f2[k] + (p[1][k] + f1[k]) * p[1][k]
                g2[k] = f2[k] + (p[2][k] + f1[k]) * p[2][k]
            part[0] += cr[0] * f1[0]
            for k in range(3):
                part[1 + k] += cr[k] * f2[k]
                part[4 + k] += cr[k] * f3[k]
                nxt = (k + 1) % 3
                part[7 + k] += cr[k] * (p[0][nxt] * g0[k] + p[1][nxt] * g1[k] + p[2][nxt] * g2[k])
            if (t + 1) % _SUM_BLOCK == 0 or t == n - 1:
                for i in range(10):
                    total[i] += part[i]
                    part[i] = 0.0
    out = np.array([total[i] for i in range(10)])
    return out / np.array([6, 24, 24, 24, 60, 60, 60, 120, 120, 120], dtype=np.float64)


def frame_bounds(const double[:, ::1] vertices, const i64[:, ::1] faces, const i64[::1] order,
                 const i64[::1] bounds, const double[:, ::1] origins, const double[:, ::1] e1,
                 const double[:, ::1] e2):
    """The 2-D bounding box ``(xmin, ymin, xmax, ymax)`` of each group's triangle corners
    in its own frame (group ``g`` the triangles ``order[bounds[g]:bounds[g + 1]]``, frame
    ``p = origins[g] + x e1[g] + y e2[g]``): ``(g, 4)``, NaN for an empty group."""
    _check_faces(faces, vertices.shape[0])
    _check_groups(order, bounds, faces.shape[0])
    if min(origins.shape[0], e1.shape[0], e2.shape[0]) < bounds.shape[0] - 1:
        raise IndexError("one frame per group is needed")
    cdef i64 ng = bounds.shape[0] - 1, g, k, t, c, v
    cdef double d0, d1, d2, x, y, x0, y0, x1, y1
    out_a = np.full((ng, 4), np.nan)
    cdef double[:, ::1] out = out_a
    with nogil:
        for g in range(ng):
            if bounds[g + 1] == bounds[g]:
                continue
            x0 = y0 = INFINITY
            x1 = y1 = -INFINITY
            for k in range(bounds[g], bounds[g + 1]):
                t = order[k]
                for c in range(3):
                    v = faces[t, c]
                    d0 = vertices[v, 0] - origins[g, 0]
                    d1 = vertices[v, 1] - origins[g, 1]
                    d2 = vertices[v, 2] - origins[g, 2]
                    x = (d0 * e1[g, 0] + d1 * e1[g, 1]) + d2 * e1[g, 2]
                    y = (d0 * e2[g, 0] + d1 * e2[g, 1]) + d2 * e2[g, 2]
                    x0, x1 = min(x0, x), max(x1, x)
                    y0, y1 = min(y0, y), max(y1, y)
            out[g, 0], out[g, 1], out[g, 2], out[g, 3] = x0, y0, x1, y1
    return out_a


def is_range(const i64[::1] ids):
    """Whether ``ids`` is ``0, 1, ..., n - 1`` (an STL's corners, each used once in order)."""
    cdef i64 i, n = ids.shape[0]
    for i in range(n):
        if ids[i] != i:
            return False
    return True
