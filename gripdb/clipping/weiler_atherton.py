"""Weiler–Atherton polygon clipping, written from scratch (numpy + standard library only).

This is the paper's comparison method (reference/gripping-points-via-polygon-clipping.md,
§2.1 and Table 2): clip two concave polygons *with holes* against each other by walking the
two boundaries and switching from one to the other where they meet.  It is the slow, exact
reference backend that faster backends can be checked against.

Inputs follow :mod:`gripdb.geometry`: a polygon is a list of rings, ``(k, 2)`` float arrays
(a repeated closing vertex is tolerated), read with the **non-zero** rule, outer rings CCW
and holes CW.  A polygon may have several outer rings and holes; its rings do not cross each
other and may touch at points.  They may even share edges (two outer rings side by side, as
the triangles of a mesh face do), as long as they never overlap: the winding number of each
polygon must be 0 or 1 everywhere, which is what makes every classification below local.

Algorithm
---------
1. *Preparation.*  Rings are cleaned (closing duplicate, repeated vertices and zero-area rings
   dropped) and every vertex lying in the interior of an edge of the same polygon is inserted
   into that edge, so that rings of one polygon only ever meet at common vertices and shared
   edges coincide exactly.  Per polygon we keep edge and ring bounding boxes, a map from
   coordinates to the vertices sitting there, the end points of shared edges, and per-ring
   prefix sums of the shoelace terms.  The backend caches this on the
   :class:`~gripdb.geometry.Region` and skips placements whose jaw bounding box misses the
   region; a jaw box that touches no edge box is decided by a single point test.
2. *Intersections.*  Edge pairs with touching bounding boxes get four orientation
   predicates.  A vertex of one polygon on an edge (closed segment) of the other gives a
   *vertex node*, keyed by its exact coordinates, so that every edge of both polygons through
   that point meets in the same node -- vertex on vertex, vertex on edge, ends of a collinear
   overlap alike.  A strict crossing of two edge interiors gives a *crossing node*; its
   coordinates are rounded, but only its topology is ever used.
3. *Vertex lists.*  The nodes on each ring are sorted along it (edge, then parameter; near ties
   re-sorted with exact rational parameters): the Weiler–Atherton doubly threaded vertex
   lists.  Nodes cut every ring of both polygons into *chains*, each lying wholly inside or
   wholly outside the other polygon (or on its boundary).
4. *Entry/exit labelling.*  At each node all edges of both polygons through it are sorted by
   angle (exact comparisons for near ties).  Going round the node counter-clockwise, a
   polygon's winding number rises by one across each of its outgoing rays and drops by one
   across each incoming ray, and it is 0 or 1, so the sector just after an outgoing ray is
   inside (1) and after an incoming ray outside (0): the winding number of both polygons in
   every sector follows locally.  The chain leaving along a ray belongs to the result boundary
   iff the result (inside both) lies on its left and not on its right -- for an ordinary
   subject chain that is "the clip is on its left", i.e. the subject *enters* the clip there.
5. *Traversal.*  The result boundary is the subject chains entering the clip plus the clip
   chains entering the subject.  Walking them, and at each node leaving along the next result
   ray clockwise from the arrival (i.e. switching between the subject's and the clip's vertex
   list exactly where Weiler–Atherton switches), yields the output rings.  Rings of either
   polygon without any node are kept whole when one of their vertices is inside the other
   polygon (containment either way; nothing when they are disjoint).  Output rings passing a
   point twice (pieces touching at a vertex, a hole touching the outline) are split there, so
   every ring is simple.  The area needs no traversal: by Green's theorem it is half the sum
   of the shoelace terms of the result chains, O(1) per chain from the prefix sums.

Degeneracies: exact predicates + explicit overlapping-edge handling
-------------------------------------------------------------------
We chose *exact classification with explicit handling of coincident edges* over symbolic
perturbation: perturbing the jaw would turn every exactly shared edge into a zero-width
sliver that must be found and removed again to return valid rings, and for gripper grids
(placements on a 5 mm grid at multiples of 60 or 90 degrees, rectilinear CAD faces) these
coincidences are the common case, not the exception.  Concretely:

* Orientation predicates are evaluated in floating point with Shewchuk's static error bound;
  undecided cases are recomputed exactly (error-free products and :func:`math.fsum`, whose
  correctly rounded sum has the exact sign; :class:`fractions.Fraction` near underflow).
  Angular comparisons and parameter ties also fall back to fractions.  Input coordinates are
  taken as exact; rounded crossing coordinates never feed a predicate.
* **Edges collinear with / overlapping jaw edges**: the overlap's end points are vertex nodes,
  so the overlap is one chain on both lists, and at its start node the two rays fall in one
  angular group.  Same direction: both interiors lie on its left, it bounds the result and is
  taken once (from the subject).  Opposite direction: the interiors lie on opposite sides and
  it is dropped from both.
* **Vertices touching edges, jaw edges passing exactly through face vertices, vertex on
  vertex**: the node gathers every ray through the point; a touch that does not cross puts
  both rays of the touching ring in one sector of the other polygon, so nothing switches.
* **Jaw equal to the outline**: all edges are same-direction overlaps, the result is the
  face.  **Jaw equal to a hole**: all opposite-direction overlaps, the result is empty.
* **Jaw inside a hole, hole inside the jaw, no intersections at all** (containment either way,
  or disjoint): no nodes; each ring is decided by one exact point-in-polygon test of a vertex
  (a ring without nodes lies entirely on one side of the other boundary).
* **Multiple outer rings, rings touching or sharing edges**: at a node where a polygon's rays
  cancel in pairs (a shared edge) its winding number is the same all round and is found by one
  point test; end points of shared edges inside the other polygon's box become nodes, so no
  chain runs from the boundary onto an interior shared edge.

For *near*-degenerate input (edges crossing at ~1e-16 rad after a rotation) the topology is
still exact, but rounded crossing points can make output rings spike or pinch by ~1e-15, and
a ring can pass 1e-15 beside its own vertex.  Output rings are therefore cleaned at a
tolerance of 1e-10 x the input size: near-collinear vertices and spikes are dropped, and
near self-touches are snapped exact and split (``_split_ring``).  Areas come from the exact
topology, not from the cleaned rings, and are unaffected.

Limitations: coordinates must stay below about 1e150 in magnitude (products must not
overflow).  Each polygon must satisfy the contract *exactly*: rings overlapping in slivers
(winding number 2, e.g. a T-junction turned by a rotation so the vertex sits 1e-15 off the
edge) are outside it and may be classified wrongly near the sliver.
"""

from __future__ import annotations

import hashlib
import math
from fractions import Fraction
from functools import cmp_to_key

import numpy as np

from ..geometry import Region, place_many, signed_area
from .base import ClippingBackend

__all__ = ["WeilerAthertonBackend", "intersection", "intersection_area"]

_EPS = 2.0**-53
#: Shewchuk's ``ccwerrboundA``: |fl(det) - det| <= this * (|left| + |right|)
_ORIENT_ERR = (3.0 + 16.0 * _EPS) * _EPS
_SPLITTER = 134217729.0  # 2**27 + 1, Veltkamp splitting constant
#: products below this may have underflowed (error bounds and error-free products fail)
_TINY = 1e-250
_TINY_COORD = 1e-100
#: angular gap (radians) under which two rays at a node are compared exactly
_ANGLE_TIE = 1e-12
#: parameter gap under which events on one edge are ordered exactly
_PARAM_TIE = 1e-9
#: |sin| of the crossing angle under which a crossing parameter is treated as inaccurate
_ILL_CONDITIONED = 1e-4
#: output vertices closer than this (relative to the inputs' size) to the line through their
#: neighbours are dropped (see ``_clean_loop``)
_RING_CLEAN_REL = 1e-10
#: placements handled per vectorised bounding-box block in the backend, and the largest
#: (placements x region edges) mask built at once
_CHUNK = 1024
_CHUNK_CELLS = 4_000_000


# --------------------------------------------------------------------------------------
# exact predicates
# --------------------------------------------------------------------------------------


def _two_prod(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dekker's error-free product: ``a * b == p + e`` exactly (no over/underflow)."""
    p = a * b
    c = _SPLITTER * a
    ah = c - (c - a)
    al = a - ah
    c = _SPLITTER * b
    bh = c - (c - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


def _orient_exact(ax, ay, bx, by, cx, cy) -> np.ndarray:
    """Exact sign of ``(b - a) x (c - a)`` for float arrays, via error-free products."""
    # (b-a)x(c-a) = bx*cy - bx*ay - ax*cy - by*cx + by*ax + ay*cx
    terms = []
    for u, v, sgn in ((bx, cy, 1.0), (bx, ay, -1.0), (ax, cy, -1.0),
                      (by, cx, -1.0), (by, ax, 1.0), (ay, cx, 1.0)):
        p, e = _two_prod(u, v)
        terms.append(sgn * p)
        terms.append(sgn * e)
    rows = np.stack(terms, axis=1).tolist()
    out = np.empty(len(rows), dtype=np.int8)
    for i, row in enumerate(rows):
        s = math.fsum(row)
        out[i] = (s > 0) - (s < 0)
    return out


def _orient_fraction(ax, ay, bx, by, cx, cy) -> int:
    F = Fraction
    det = (F(bx) - F(ax)) * (F(cy) - F(ay)) - (F(by) - F(ay)) * (F(cx) - F(ax))
    return (det > 0) - (det < 0)


def _orient_signs(ax, ay, bx, by, cx, cy) -> np.ndarray:
    """Sign (-1, 0, 1) of the orientation of c relative to the directed line a -> b."""
    dx1, dy2 = bx - ax, cy - ay
    dy1, dx2 = by - ay, cx - ax
    left = dx1 * dy2
    right = dy1 * dx2
    det = left - right
    err = _ORIENT_ERR * (np.abs(left) + np.abs(right))
    sign = np.sign(det).astype(np.int8)
    # err == 0 means both products are exactly zero -- hence det too -- unless a product of
    # two non-zero factors underflowed; tiny products void the error bound as well
    tiny = (((np.abs(left) < _TINY) & (dx1 != 0) & (dy2 != 0))
            | ((np.abs(right) < _TINY) & (dy1 != 0) & (dx2 != 0)))
    unsure = ((np.abs(det) <= err) & (err > 0)) | tiny
    if unsure.any():
        idx = np.nonzero(unsure)[0]
        co = np.stack([ax[idx], ay[idx], bx[idx], by[idx], cx[idx], cy[idx]], axis=1)
        # the error-free products of raw coordinates need them all far from underflow
        slow = tiny[idx] | np.any((co != 0) & (np.abs(co) < _TINY_COORD), axis=1)
        fast = idx[~slow]
        if len(fast):
            sign[fast] = _orient_exact(ax[fast], ay[fast], bx[fast], by[fast], cx[fast],
                                       cy[fast])
        for i, row in zip(idx[slow].tolist(), co[slow].tolist(), strict=True):
            sign[i] = _orient_fraction(*row)
    return sign


def _cross_dir_sign(p1, p2, q1, q2) -> int:
    """Exact sign of ``(p2 - p1) x (q2 - q1)`` for float 2-tuples."""
    left = (p2[0] - p1[0]) * (q2[1] - q1[1])
    right = (p2[1] - p1[1]) * (q2[0] - q1[0])
    det = left - right
    err = _ORIENT_ERR * (abs(left) + abs(right))
    if abs(left) + abs(right) >= _TINY:
        if det > err:
            return 1
        if det < -err:
            return -1
    elif left == 0.0 and right == 0.0 and (p2[0] == p1[0] or q2[1] == q1[1]) and (
            p2[1] == p1[1] or q2[0] == q1[0]):
        return 0  # both products exactly zero: a factor is zero
    F = Fraction
    det = (F(p2[0]) - F(p1[0])) * (F(q2[1]) - F(q1[1])) - (F(p2[1]) - F(p1[1])) * (
        F(q2[0]) - F(q1[0])
    )
    return (det > 0) - (det < 0)


def _half(p1, p2) -> int:
    """0 for directions in the upper half plane [0, pi), 1 for [pi, 2 pi); exact."""
    dy = p2[1] - p1[1]
    if dy > 0 or (dy == 0 and p2[0] > p1[0]):
        return 0
    return 1


def _ray_cmp(r1, r2) -> int:
    # rays are (angle, poly, edge, is_out, from_point, to_point)
    h1, h2 = _half(r1[4], r1[5]), _half(r2[4], r2[5])
    if h1 != h2:
        return h1 - h2
    return -_cross_dir_sign(r1[4], r1[5], r2[4], r2[5])


def _exact_param(info, a, b) -> Fraction:
    """Exact parameter along edge a -> b of an event (see ``_Overlay._add_event``)."""
    F = Fraction
    if info[0] == "v":
        p = info[1]
        k = 0 if abs(b[0] - a[0]) >= abs(b[1] - a[1]) else 1
        return (F(p[k]) - F(a[k])) / (F(b[k]) - F(a[k]))
    # crossing of edge (pa, pb) of A with edge (pc, pd) of B; which = 0 -> A's t, 1 -> B's u
    _, pa, pb, pc, pd, which = info
    rx, ry = F(pb[0]) - F(pa[0]), F(pb[1]) - F(pa[1])
    sx, sy = F(pd[0]) - F(pc[0]), F(pd[1]) - F(pc[1])
    cx, cy = F(pc[0]) - F(pa[0]), F(pc[1]) - F(pa[1])
    den = rx * sy - ry * sx
    num = cx * sy - cy * sx if which == 0 else cx * ry - cy * rx
    return num / den


# --------------------------------------------------------------------------------------
# prepared polygons
# --------------------------------------------------------------------------------------


def _clean_rings(rings) -> list[np.ndarray]:
    out = []
    for ring in rings:
        r = np.asarray(ring, dtype=np.float64).reshape(-1, 2)
        if len(r) >= 2 and np.array_equal(r[0], r[-1]):
            r = r[:-1]
        if len(r) >= 2:
            keep = np.any(r != np.roll(r, 1, axis=0), axis=1)
            r = r[keep]
        if len(r) < 3:
            continue
        if signed_area(r) == 0.0:
            continue
        out.append(np.ascontiguousarray(r) + 0.0)  # + 0.0 turns -0.0 into 0.0
    return out


def _insert_touch_points(rings: list[np.ndarray]) -> list[np.ndarray]:
    """Insert every vertex lying in the interior of an edge of the same polygon into it."""
    if len(rings) == 0:
        return rings
    V = np.concatenate(rings)
    starts = np.cumsum([0] + [len(r) for r in rings])
    nxt = np.arange(len(V)) + 1
    nxt[starts[1:] - 1] = starts[:-1]
    W = V[nxt]
    ex0, ex1 = np.minimum(V[:, 0], W[:, 0]), np.maximum(V[:, 0], W[:, 0])
    ey0, ey1 = np.minimum(V[:, 1], W[:, 1]), np.maximum(V[:, 1], W[:, 1])
    inserts: dict[int, list] = {}
    n = len(V)
    for lo in range(0, n, 512):
        P = V[lo:lo + 512]
        m = ((P[:, 0:1] >= ex0) & (P[:, 0:1] <= ex1) & (P[:, 1:2] >= ey0) & (P[:, 1:2] <= ey1))
        m &= ~np.all(P[:, None, :] == V[None, :, :], axis=2)
        m &= ~np.all(P[:, None, :] == W[None, :, :], axis=2)
        pi, ei = np.nonzero(m)
        if len(pi) == 0:
            continue
        p = P[pi]
        s = _orient_signs(V[ei, 0], V[ei, 1], W[ei, 0], W[ei, 1], p[:, 0], p[:, 1])
        for k in np.nonzero(s == 0)[0]:
            inserts.setdefault(int(ei[k]), []).append(p[k])
    if not inserts:
        return rings
    out = []
    for r_i, ring in enumerate(rings):
        pts = []
        for j in range(len(ring)):
            g = starts[r_i] + j
            pts.append(ring[j])
            if g in inserts:
                a, b = V[g], W[g]
                k = 0 if abs(b[0] - a[0]) >= abs(b[1] - a[1]) else 1
                extra = {tuple(q) for q in inserts[g]}
                sgn = 1.0 if b[k] > a[k] else -1.0
                for q in sorted(extra, key=lambda q: sgn * q[k]):
                    pts.append(np.array(q))
        out.append(np.array(pts, dtype=np.float64))
    return out


class _Poly:
    """A polygon (list of rings) prepared for clipping."""

    def __init__(self, rings, normalize: bool = True, origin=None):
        rings = _clean_rings(rings)
        if normalize:
            rings = _insert_touch_points(rings)
        self.rings = rings
        lens = np.array([len(r) for r in rings], dtype=np.int64)
        self.rstart = (np.cumsum(lens) - lens).astype(np.int64)
        self.rlen = lens
        self.V = np.concatenate(rings) if rings else np.zeros((0, 2))
        n = len(self.V)
        if origin is None and n:
            lo, hi = self.V.min(axis=0), self.V.max(axis=0)
            origin = (lo + hi) / 2
        self.ring_of = np.repeat(np.arange(len(rings)), lens)
        nxt = np.arange(n) + 1
        prv = np.arange(n) - 1
        if len(rings):
            nxt[self.rstart + lens - 1] = self.rstart
            prv[self.rstart] = self.rstart + lens - 1
        self.nxt, self.prv = nxt, prv
        # end points of edges that another ring of the polygon runs along in the opposite
        # direction (rings sharing an edge): the edge is not on the polygon's boundary, so
        # chains must be cut there (see ``_Overlay.__init__``)
        directed = {(tuple(p), tuple(q)) for p, q in zip(self.V.tolist(), self.V[nxt].tolist(),
                                                          strict=True)}
        shared = {pt for p, q in directed if (q, p) in directed for pt in (p, q)}
        self.shared = np.array(sorted(shared), dtype=np.float64).reshape(-1, 2)
        self._finish(origin)

    @classmethod
    def single_ring(cls, template: _Poly, V: np.ndarray, origin) -> _Poly:
        """Same topology as ``template`` (one simple ring), new coordinates (a placed jaw).

        The per-placement fast path of :meth:`_finish`, in plain Python for a few vertices.
        """
        self = cls.__new__(cls)
        self.rings = [V]
        self.rstart, self.rlen = template.rstart, template.rlen
        self.ring_of, self.nxt, self.prv = template.ring_of, template.nxt, template.prv
        self.prvl = template.prvl
        self.shared = template.shared
        self.V = V
        self.W = W = V[self.nxt]
        self.xmin, self.xmax = np.minimum(V[:, 0], W[:, 0]), np.maximum(V[:, 0], W[:, 0])
        self.ymin, self.ymax = np.minimum(V[:, 1], W[:, 1]), np.maximum(V[:, 1], W[:, 1])
        self.origin = origin
        self.Vl = Vl = V.tolist()
        self.Wl = Vl[1:] + Vl[:1]
        self.groups = {(p[0], p[1]): [i] for i, p in enumerate(Vl)}
        ox, oy = float(origin[0]), float(origin[1])
        terms = [(p[0] - ox) * (q[1] - oy) - (q[0] - ox) * (p[1] - oy)
                 for p, q in zip(Vl, self.Wl, strict=True)]
        pref = [0.0]
        for t in terms + terms:
            pref.append(pref[-1] + t)
        self.pref = [pref]
        self.rarea2 = [math.fsum(terms)]
        xs, ys = [p[0] for p in Vl], [p[1] for p in Vl]
        self.bbox = (min(xs), min(ys), max(xs), max(ys))
        self.rbox = np.array([self.bbox])
        return self

    def _finish(self, origin) -> None:
        V = self.V
        self.W = W = V[self.nxt]
        self.xmin, self.xmax = np.minimum(V[:, 0], W[:, 0]), np.maximum(V[:, 0], W[:, 0])
        self.ymin, self.ymax = np.minimum(V[:, 1], W[:, 1]), np.maximum(V[:, 1], W[:, 1])
        self.origin = np.zeros(2) if origin is None else np.asarray(origin, dtype=np.float64)
        self.Vl = Vl = V.tolist()
        self.Wl = W.tolist()
        self.prvl = self.prv.tolist()
        self.groups: dict[tuple, list[int]] = {}
        for i, p in enumerate(Vl):
            self.groups.setdefault((p[0], p[1]), []).append(i)
        if not Vl:
            self.bbox = (np.inf, np.inf, -np.inf, -np.inf)
            self.pref, self.rbox, self.rarea2 = [], np.zeros((0, 4)), np.zeros(0)
            return
        # per-ring shoelace prefix sums (twice the area), relative to the origin, over the
        # ring traversed twice so that any cyclic range of edges is one subtraction
        R, S = V - self.origin, W - self.origin
        terms = R[:, 0] * S[:, 1] - S[:, 0] * R[:, 1]
        self.pref = []
        rbox, rarea2 = [], []
        for s, L in zip(self.rstart.tolist(), self.rlen.tolist(), strict=True):
            tr = terms[s:s + L]
            self.pref.append(np.concatenate([[0.0], np.cumsum(np.concatenate([tr, tr]))]).tolist())
            rarea2.append(float(tr.sum()))
            ring = V[s:s + L]
            rbox.append((*ring.min(axis=0).tolist(), *ring.max(axis=0).tolist()))
        self.rbox, self.rarea2 = np.array(rbox), np.array(rarea2)
        self.bbox = (float(self.rbox[:, 0].min()), float(self.rbox[:, 1].min()),
                     float(self.rbox[:, 2].max()), float(self.rbox[:, 3].max()))

    def contains_points(self, pts: np.ndarray) -> np.ndarray:
        """Non-zero winding test, exact for points off the boundary: ``(k, 2) -> (k,) bool``.

        Crossing rule on the ray to +x, half-open in y, with the exact orientation predicate,
        so a point within rounding distance of an edge is still put on the right side.
        """
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(pts), dtype=bool)
        ay, by = self.V[:, 1], self.W[:, 1]
        for lo in range(0, len(pts), 256):
            py = pts[lo:lo + 256, 1:2]
            up = (ay <= py) & (by > py)
            down = (ay > py) & (by <= py)
            pi, ei = np.nonzero(up | down)
            if len(pi) == 0:
                continue
            p = pts[lo + pi]
            a, b = self.V[ei], self.W[ei]
            o = _orient_signs(a[:, 0], a[:, 1], b[:, 0], b[:, 1], p[:, 0], p[:, 1])
            w = np.where(up[pi, ei], o > 0, 0) - np.where(down[pi, ei], o < 0, 0)
            out[lo:lo + 256] = np.bincount(pi, weights=w, minlength=len(py)) != 0
        return out


# --------------------------------------------------------------------------------------
# the overlay
# --------------------------------------------------------------------------------------


class _Overlay:
    """One Weiler–Atherton clip of prepared polygons ``A`` (subject) and ``B`` (clip)."""

    def __init__(self, A: _Poly, B: _Poly, ea=None, eb=None):
        self.A, self.B = A, B
        self.P = (A, B)
        self.node_pt: list[tuple] = []
        self.node_vkey: list = []
        self.node_int: list = []  # per node: ([A edges], [B edges]) with the node inside
        self.node_id: dict = {}
        self.events = ({}, {})  # per polygon: edge -> {node: (t, info, ill)}
        ea = np.arange(len(A.V)) if ea is None else np.asarray(ea, dtype=np.int64)
        eb = np.arange(len(B.V)) if eb is None else np.asarray(eb, dtype=np.int64)
        self._detect(ea, eb)
        # end points of shared edges inside the other polygon's box become nodes too, so no
        # chain runs from the polygon's boundary onto such an interior edge
        for poly in (0, 1):
            sh = self.P[poly].shared
            if len(sh):
                x0, y0, x1, y1 = self.P[1 - poly].bbox
                inside = (sh[:, 0] >= x0) & (sh[:, 0] <= x1) & (sh[:, 1] >= y0) & (sh[:, 1] <= y1)
                for x, y in sh[inside].tolist():
                    self._node((x, y), (x, y), (x, y))

    # -- step 2: intersections ---------------------------------------------------------

    def _node(self, key, pt, vkey):
        nid = self.node_id.get(key)
        if nid is None:
            nid = len(self.node_pt)
            self.node_id[key] = nid
            self.node_pt.append(pt)
            self.node_vkey.append(vkey)
            self.node_int.append(([], []))
        return nid

    def _add_event(self, poly, edge, nid, t, info, ill=False):
        ev = self.events[poly].setdefault(edge, {})
        if nid not in ev:
            ev[nid] = (t, info, ill)
            self.node_int[nid][poly].append(edge)

    def _detect(self, ea, eb):
        A, B = self.A, self.B
        if len(ea) == 0 or len(eb) == 0:
            return
        m = ((A.xmin[ea][:, None] <= B.xmax[eb][None, :])
             & (B.xmin[eb][None, :] <= A.xmax[ea][:, None])
             & (A.ymin[ea][:, None] <= B.ymax[eb][None, :])
             & (B.ymin[eb][None, :] <= A.ymax[ea][:, None]))
        pi, pj = np.nonzero(m)
        if len(pi) == 0:
            return
        e, f = ea[pi], eb[pj]
        npair = len(e)
        # four orientation tests per pair in one vectorised call: the end points c, d of
        # the B edge against the A edge's line (a, b), and a, b against (c, d)
        ab = np.concatenate([A.V[e], A.W[e]])
        cd = np.concatenate([B.V[f], B.W[f]])
        L0 = np.concatenate([A.V[e], A.V[e], B.V[f], B.V[f]])
        L1 = np.concatenate([A.W[e], A.W[e], B.W[f], B.W[f]])
        pts = np.concatenate([cd, ab])
        o = _orient_signs(L0[:, 0], L0[:, 1], L1[:, 0], L1[:, 1], pts[:, 0], pts[:, 1])
        # a vertex of one polygon on an edge (closed) of the other
        zero = np.nonzero(o == 0)[0]
        if len(zero):
            z0, z1 = L0[zero], L1[zero]
            zp = pts[zero]
            inbox = ((np.minimum(z0[:, 0], z1[:, 0]) <= zp[:, 0])
                     & (zp[:, 0] <= np.maximum(z0[:, 0], z1[:, 0]))
                     & (np.minimum(z0[:, 1], z1[:, 1]) <= zp[:, 1])
                     & (zp[:, 1] <= np.maximum(z0[:, 1], z1[:, 1])))
            for k in zero[inbox].tolist():
                block, q = divmod(k, npair)
                onto = 0 if block < 2 else 1
                g = int(e[q]) if onto == 0 else int(f[q])
                P = self.P[onto]
                pa, pb = P.Vl[g], P.Wl[g]
                key = (float(pts[k, 0]), float(pts[k, 1]))
                nid = self._node(key, key, key)
                if key[0] == pa[0] and key[1] == pa[1] or key[0] == pb[0] and key[1] == pb[1]:
                    continue  # vertex on vertex: the node's rays come from the vertex map
                ax_ = 0 if abs(pb[0] - pa[0]) >= abs(pb[1] - pa[1]) else 1
                t = (key[ax_] - pa[ax_]) / (pb[ax_] - pa[ax_])
                self._add_event(onto, g, nid, t, ("v", key))
        # proper crossings of two edge interiors
        o = o.reshape(4, npair)
        cross = np.nonzero((o[0] * o[1] < 0) & (o[2] * o[3] < 0))[0]
        for ge, gf in zip(e[cross].tolist(), f[cross].tolist(), strict=True):
            pa, pb, pc, pd = A.Vl[ge], A.Wl[ge], B.Vl[gf], B.Wl[gf]
            rx, ry = pb[0] - pa[0], pb[1] - pa[1]
            sx, sy = pd[0] - pc[0], pd[1] - pc[1]
            cx, cy = pc[0] - pa[0], pc[1] - pa[1]
            den = rx * sy - ry * sx
            ill = abs(den) < _ILL_CONDITIONED * math.hypot(rx, ry) * math.hypot(sx, sy)
            if ill:  # nearly parallel: the float parameters may be far off (or den == 0)
                t = float(_exact_param(("x", pa, pb, pc, pd, 0), pa, pb))
                u = float(_exact_param(("x", pa, pb, pc, pd, 1), pc, pd))
            else:
                t = min(max((cx * sy - cy * sx) / den, 0.0), 1.0)
                u = min(max((cx * ry - cy * rx) / den, 0.0), 1.0)
            pt = (pa[0] + t * rx + 0.0, pa[1] + t * ry + 0.0)
            # keyed by the two segments, so coincident edges of one polygon (rings sharing
            # an edge) crossed by the same edge of the other meet in one node
            key = ("x", frozenset(((pa[0], pa[1]), (pb[0], pb[1]))),
                   frozenset(((pc[0], pc[1]), (pd[0], pd[1]))))
            nid = self._node(key, pt, None)
            self._add_event(0, ge, nid, t, ("x", pa, pb, pc, pd, 0), ill)
            self._add_event(1, gf, nid, u, ("x", pa, pb, pc, pd, 1), ill)

    # -- step 4: labelling at the nodes ----------------------------------------------------

    def _node_rays(self, nid):
        """All boundary rays through a node, sorted counter-clockwise, with group ids."""
        rays = []
        vkey = self.node_vkey[nid]
        for poly in (0, 1):
            P = self.P[poly]
            out_edges, in_edges = [], []
            if vkey is not None:
                for i in P.groups.get(vkey, ()):
                    out_edges.append(i)
                    in_edges.append(P.prvl[i])
            for g in self.node_int[nid][poly]:
                out_edges.append(g)
                in_edges.append(g)
            for g in out_edges:
                p1, p2 = P.Vl[g], P.Wl[g]
                ang = math.atan2(p2[1] - p1[1] + 0.0, p2[0] - p1[0] + 0.0)
                rays.append((ang, poly, g, True, p1, p2))
            for g in in_edges:
                p1, p2 = P.Wl[g], P.Vl[g]
                ang = math.atan2(p2[1] - p1[1] + 0.0, p2[0] - p1[0] + 0.0)
                rays.append((ang, poly, g, False, p1, p2))
        rays.sort(key=lambda r: r[0])
        n = len(rays)
        tight = any(rays[i + 1][0] - rays[i][0] <= _ANGLE_TIE for i in range(n - 1))
        tight = tight or (n > 1 and rays[0][0] + 2 * math.pi - rays[-1][0] <= _ANGLE_TIE)
        if not tight:
            return rays, list(range(n))
        rays.sort(key=cmp_to_key(_ray_cmp))
        gid = [0] * n
        for i in range(1, n):
            same = _ray_cmp(rays[i - 1], rays[i]) == 0
            gid[i] = gid[i - 1] if same else gid[i - 1] + 1
        return rays, gid

    def _label(self, nid, rays, gid, status):
        """Entry/exit label of every outgoing ray at a node.

        The rays cut the neighbourhood of the node into sectors.  Going counter-clockwise,
        a polygon's winding number rises by one across each of its outgoing rays and drops
        by one across each incoming ray, so all its sector values follow from one known
        sector: the one just after a group of coincident rays with a non-zero net count is
        1 after an outgoing and 0 after an incoming ray (the winding number is 0 or 1).  If
        all of a polygon's rays cancel in coincident pairs (two of its rings sharing an
        edge) its winding number is the same all round, given by one point test.  The chain
        leaving along an outgoing ray bounds the result iff the result (inside both
        polygons) is on its left and not on its right; of several coincident such rays
        (a shared edge) only the first is kept.

        Sets ``status[(nid, poly, edge)]`` to that boolean.
        """
        ngroups = gid[-1] + 1
        net = [[0, 0] for _ in range(ngroups)]
        for r, g in zip(rays, gid, strict=True):
            net[g][r[1]] += 1 if r[3] else -1
        after = []  # per polygon: winding number in the sector just CCW of each group
        for q in (0, 1):
            g0 = next((g for g in range(ngroups) if net[g][q] != 0), None)
            if g0 is None:
                after.append([self._constant_winding(nid, q)] * ngroups)
                continue
            vals = [0] * ngroups
            v = 1 if net[g0][q] > 0 else 0
            vals[g0] = v
            for k in range(1, ngroups):
                g = (g0 + k) % ngroups
                v += net[g][q]
                vals[g] = v
            after.append(vals)
        a0, a1 = after
        taken = set()
        for i in sorted(range(len(rays)), key=lambda i: rays[i][1]):
            r, g = rays[i], gid[i]
            if not r[3]:
                continue
            left = a0[g] != 0 and a1[g] != 0
            right = a0[g - 1] != 0 and a1[g - 1] != 0
            inc = left and not right and g not in taken
            if inc:
                taken.add(g)
            status[(nid, r[1], r[2])] = inc

    def _constant_winding(self, nid, q) -> int:
        """Winding number (0/1) of polygon ``q`` all round a node where its rays cancel.

        A vertex node has exact coordinates; the half-open crossing rule then evaluates the
        winding number at the node nudged infinitesimally, which is the constant.  A crossing
        node's coordinates are rounded and may sit on the wrong side of a nearby vertex, so
        there we test the midpoint of the (shared) edge through it instead: the winding
        number is the same on both sides of that edge, all along it.
        """
        P = self.P[q]
        if self.node_vkey[nid] is not None:
            pt = self.node_pt[nid]
        else:
            g = self.node_int[nid][q][0]
            a, b = P.Vl[g], P.Wl[g]
            pt = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
        return int(P.contains_points(np.array([pt]))[0])

    # -- steps 3 and 5 ---------------------------------------------------------------------

    def _ring_entries(self, poly):
        """Nodes on each ring of one polygon, in ring order: ring -> [entry]."""
        P = self.P[poly]
        per_ring: dict[int, list] = {}
        ring_of, rstart = P.ring_of, P.rstart
        for nid, vkey in enumerate(self.node_vkey):
            if vkey is None:
                continue
            for i in P.groups.get(vkey, ()):
                r = int(ring_of[i])
                per_ring.setdefault(r, []).append((i - int(rstart[r]), 0, 0.0, nid, i, None, False))
        for g, ev in self.events[poly].items():
            r = int(ring_of[g])
            loc = g - int(rstart[r])
            lst = per_ring.setdefault(r, [])
            for nid, (t, info, ill) in ev.items():
                lst.append((loc, 1, t, nid, g, info, ill))
        for r, lst in per_ring.items():
            lst.sort(key=lambda x: (x[0], x[1], x[2]))
            # exact re-ordering of close events on one edge
            i = 0
            while i < len(lst):
                j = i + 1
                while j < len(lst) and lst[j][0] == lst[i][0] and lst[j][1] == 1 == lst[i][1]:
                    j += 1
                if j - i >= 2:
                    run = lst[i:j]
                    tight = any(x[6] for x in run) or any(
                        run[k + 1][2] - run[k][2] <= _PARAM_TIE for k in range(len(run) - 1))
                    if tight:
                        g = run[0][4]
                        a, b = P.Vl[g], P.Wl[g]
                        run.sort(key=lambda x, a=a, b=b: _exact_param(x[5], a, b))
                        lst[i:j] = run
                i = j
            per_ring[r] = lst
        return per_ring

    def run(self, want_rings: bool = False):
        """Twice the signed area of ``A ∩ B`` and, if asked, its rings."""
        ox, oy = float(self.A.origin[0]), float(self.A.origin[1])
        status: dict = {}
        node_rays = []
        for nid in range(len(self.node_pt)):
            rays, gid = self._node_rays(nid)
            self._label(nid, rays, gid, status)
            node_rays.append(rays)
        total = 0.0
        chains = []  # (start node, end node, points), only when want_rings
        out_map, in_map = {}, {}
        whole = []
        for poly in (0, 1):
            P, Q = self.P[poly], self.P[1 - poly]
            entries = self._ring_entries(poly)
            for r, lst in entries.items():
                L = int(P.rlen[r])
                s0 = int(P.rstart[r])
                pref = P.pref[r]
                m = len(lst)
                for idx in range(m):
                    e1 = lst[idx]
                    if not status[(e1[3], poly, e1[4])]:
                        continue
                    e2 = lst[(idx + 1) % m]
                    loc2 = e2[0] if idx + 1 < m else e2[0] + L
                    lo = e1[0] + 1
                    hi = loc2 if e2[1] == 1 else loc2 - 1
                    p1 = self.node_pt[e1[3]]
                    p2 = self.node_pt[e2[3]]
                    x1, y1 = p1[0] - ox, p1[1] - oy
                    x2, y2 = p2[0] - ox, p2[1] - oy
                    if hi < lo:
                        total += x1 * y2 - x2 * y1
                    else:
                        vl = P.Vl[s0 + lo % L]
                        vh = P.Vl[s0 + hi % L]
                        lx, ly = vl[0] - ox, vl[1] - oy
                        hx, hy = vh[0] - ox, vh[1] - oy
                        total += (x1 * ly - lx * y1) + (pref[hi] - pref[lo]) + (hx * y2 - x2 * hy)
                    if want_rings:
                        pts = [p1]
                        if hi >= lo:
                            idxs = s0 + (np.arange(lo, hi + 1) % L)
                            pts.extend(map(tuple, P.V[idxs].tolist()))
                        in_edge = e2[4] if e2[1] == 1 else P.prvl[e2[4]]
                        ci = len(chains)
                        chains.append((e1[3], e2[3], pts))
                        out_map[(e1[3], poly, e1[4])] = ci
                        in_map[(e2[3], poly, in_edge)] = ci
            # rings without any node: entirely inside or entirely outside the other polygon
            qx0, qy0, qx1, qy1 = Q.bbox
            rb = P.rbox
            boxed = np.nonzero((rb[:, 0] >= qx0) & (rb[:, 1] >= qy0) & (rb[:, 2] <= qx1)
                               & (rb[:, 3] <= qy1))[0].tolist()
            cand = [r for r in boxed if r not in entries]
            if cand:
                inside = Q.contains_points(P.V[P.rstart[cand]])
                for r, ins in zip(cand, inside.tolist(), strict=True):
                    if ins:
                        total += P.rarea2[r]
                        if want_rings:
                            whole.append(P.rings[r])
        if not want_rings:
            return total, None
        return total, self._trace(chains, out_map, in_map, node_rays, whole)

    def _trace(self, chains, out_map, in_map, node_rays, whole):
        link = {}
        for nid, rays in enumerate(node_rays):
            n = len(rays)
            claimed = set()
            for i, (_, poly, g, is_out, _, _) in enumerate(rays):
                if is_out or (nid, poly, g) not in in_map:
                    continue
                cin = in_map[(nid, poly, g)]
                for step in range(1, n + 1):
                    j = (i - step) % n
                    rj = rays[j]
                    if rj[3] and (nid, rj[1], rj[2]) in out_map:
                        cout = out_map[(nid, rj[1], rj[2])]
                        if cout not in claimed:
                            claimed.add(cout)
                            link[cin] = cout
                            break
        used = [False] * len(chains)
        loops = []
        for c0 in range(len(chains)):
            if used[c0]:
                continue
            pts = []
            c = c0
            while c is not None and not used[c]:
                used[c] = True
                pts.extend(chains[c][2])
                c = link.get(c)
            loops.append(pts)
        boxes = [self.A.bbox, self.B.bbox]
        span = max(max(b[2] - b[0], b[3] - b[1]) for b in boxes if b[2] >= b[0])
        tol = _RING_CLEAN_REL * span
        rings = []
        for pts in loops:
            rings.extend(_split_ring(pts, tol))
        for ring in whole:
            rings.extend(_split_ring(list(map(tuple, ring.tolist())), tol))
        return rings


def _split_ring(pts, tol: float) -> list[np.ndarray]:
    """Turn a closed point sequence into simple rings.

    Split at repeated points (pieces touching at a vertex, a hole touching the outline), drop
    spikes and vertices within ``tol`` of the line through their neighbours
    (:func:`_clean_loop`), and snap a vertex lying within ``tol`` of a non-adjacent edge or
    vertex of its own ring onto it, then split there too: with near-degenerate input a ring can
    pass 1e-15 beside its own vertex (a neck narrower than the rounding of the crossing points),
    which floating point sees as a self-touch.
    """
    out = []
    work = [list(pts)]
    budget = 10 * len(pts) + 10
    while work:
        for loop in _split_repeated(work.pop()):
            loop = _clean_loop(loop, tol)
            if len(loop) < 3:
                continue
            snapped = _snap_near_touch(loop, tol) if budget > 0 else None
            if snapped is not None:
                budget -= 1
                work.append(snapped)
                continue
            r = np.array(loop, dtype=np.float64)
            a2 = 2.0 * signed_area(r)
            span = float(np.ptp(r, axis=0).max())
            if abs(a2) <= tol * span:  # narrower than the tolerance everywhere
                continue
            out.append(r)
    return out


def _split_repeated(pts) -> list[list]:
    """Split a closed point sequence at exactly repeated points."""
    stack: list = []
    index: dict = {}
    loops = []
    for p in pts:
        p = (p[0] + 0.0, p[1] + 0.0)
        i = index.get(p)
        if i is None:
            index[p] = len(stack)
            stack.append(p)
        else:
            loops.append(stack[i:])
            for q in stack[i + 1:]:
                del index[q]
            del stack[i + 1:]
    loops.append(stack)
    return loops


def _snap_near_touch(loop: list, tol: float) -> list | None:
    """``loop`` with one near self-touch made exact, or None when there is none."""
    n = len(loop)
    if n < 4:
        return None
    P = np.array(loop)
    A, B = P, np.roll(P, -1, axis=0)
    d = B - A
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    rel = P[:, None, :] - A[None, :, :]  # vertex i against edge j
    t = np.clip(np.einsum("ijk,jk->ij", rel, d) / dd[None, :], 0.0, 1.0)
    dist = np.hypot(*(rel - t[..., None] * d[None, :, :]).transpose(2, 0, 1))
    idx = np.arange(n)
    adjacent = (idx[None, :] == idx[:, None]) | (idx[None, :] == (idx[:, None] - 1) % n)
    near = (dist <= tol) & ~adjacent
    if not near.any():
        return None
    i, j = (int(v) for v in np.argwhere(near)[0])
    p = loop[i]
    if t[i, j] <= 0.0 or t[i, j] >= 1.0:  # next to a vertex of that edge: merge the two
        k = j if t[i, j] <= 0.0 else (j + 1) % n
        if k == i or (k - i) % n in (1, n - 1):
            return None
        out = list(loop)
        out[i] = loop[k]
        return out
    return loop[:j + 1] + [p] + loop[j + 1:]


def _clean_loop(loop: list, tol: float) -> list:
    """Drop vertices within rounding distance of the line through their neighbours.

    With exact input degeneracies this only removes collinear vertices.  With *near*
    degeneracies (edges crossing at an angle of ~1e-16) the rounded crossing points can form
    spikes or slivers narrower than the rounding error, which would make a ring
    self-intersect in floating point; they are removed here.  Areas are never computed from
    these rings, so the cleaning cannot bias them.
    """
    if len(loop) < 3:
        return loop
    pts = list(loop)
    i = 0
    stable = 0  # vertices checked since the last removal; a full turn means done
    while len(pts) >= 3 and stable < len(pts):
        n = len(pts)
        i %= n
        prev, p, nxt = pts[i - 1], pts[i], pts[(i + 1) % n]
        dx, dy = nxt[0] - prev[0], nxt[1] - prev[1]
        d = math.hypot(dx, dy)
        if d <= tol or abs(dx * (p[1] - prev[1]) - dy * (p[0] - prev[0])) <= tol * d:
            del pts[i]
            i -= 1  # the previous vertex has a new neighbour: check it again
            stable = 0
        else:
            i += 1
            stable += 1
    return pts


# --------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------


def _overlay_polys(subject, clip) -> _Overlay:
    A = _Poly(subject)
    B = _Poly(clip, origin=A.origin)
    ax0, ay0, ax1, ay1 = A.bbox
    bx0, by0, bx1, by1 = B.bbox
    ea = np.nonzero((A.xmax >= bx0) & (A.xmin <= bx1) & (A.ymax >= by0) & (A.ymin <= by1))[0]
    eb = np.nonzero((B.xmax >= ax0) & (B.xmin <= ax1) & (B.ymax >= ay0) & (B.ymin <= ay1))[0]
    return _Overlay(A, B, ea, eb)


def intersection(subject: list[np.ndarray], clip: list[np.ndarray]) -> list[np.ndarray]:
    """Rings of ``subject ∩ clip``.

    Parameters
    ----------
    subject, clip : list of (k, 2) float
        Rings under the non-zero rule, outer rings counter-clockwise, holes clockwise;
        several outer rings are allowed; rings may touch at points or share edges but not
        cross or overlap (winding number 0 or 1).

    Returns
    -------
    rings : list of (k, 2) float
        Simple rings of the intersection with the same convention (outer CCW, holes CW);
        rings may touch each other at points.  Empty when the intersection has no area.
    """
    ov = _overlay_polys(subject, clip)
    _, rings = ov.run(want_rings=True)
    return rings


def intersection_area(subject: list[np.ndarray], clip: list[np.ndarray]) -> float:
    """Area of ``subject ∩ clip`` (same conventions as :func:`intersection`)."""
    ov = _overlay_polys(subject, clip)
    total, _ = ov.run(want_rings=False)
    return max(0.5 * total, 0.0)


class WeilerAthertonBackend(ClippingBackend):
    """Exact Weiler–Atherton clipping of the placed jaw against the region, one by one."""

    name = "weiler-atherton"
    description = "Weiler-Atherton clipping with exact predicates (pure numpy, slow reference)"
    exact = True

    _CACHE_KEY = "weiler-atherton"

    def _prepare(self, region: Region) -> _Poly:
        """The region's prepared polygon, cached on it (keyed by a digest of its rings)."""
        cached = region.cache.get(self._CACHE_KEY)
        h = hashlib.blake2b(digest_size=16)
        for r in region.rings:
            a = np.ascontiguousarray(r, dtype=np.float64)
            h.update(str(a.shape).encode())
            h.update(a.tobytes())
        sig = h.digest()
        if cached is not None and cached[0] == sig:
            return cached[1]
        A = _Poly(region.rings)
        region.cache[self._CACHE_KEY] = (sig, A)
        return A

    def _placed_overlays(self, region: Region, jaw: np.ndarray, placements: np.ndarray):
        """The placements whose jaw meets the region, each once, in order: ``(i, None,
        jaw_i)`` when the jaw lies wholly inside the region (its bounding box touches no
        region edge and a vertex is inside), ``(i, overlay, jaw_i)`` when its box touches
        a region edge (``overlay.run`` gives the intersection); ``jaw_i`` is the placed
        jaw ring.  Placements whose jaw misses the region are left out."""
        A = self._prepare(region)
        jaw_rings = _clean_rings([jaw])
        if len(placements) == 0 or len(A.V) == 0 or not jaw_rings:
            return
        jaw0 = jaw_rings[0]
        if signed_area(jaw0) < 0:
            jaw0 = jaw0[::-1].copy()
        template = _Poly([jaw0], normalize=False)
        placed = place_many(jaw0, placements) + 0.0  # (k, m, 2)
        ax0, ay0, ax1, ay1 = A.bbox
        chunk = max(1, min(_CHUNK, _CHUNK_CELLS // len(A.V)))  # bounds the (chunk, n) mask
        for lo in range(0, len(placements), chunk):
            J = placed[lo:lo + chunk]
            jx0, jy0 = J[:, :, 0].min(axis=1), J[:, :, 1].min(axis=1)
            jx1, jy1 = J[:, :, 0].max(axis=1), J[:, :, 1].max(axis=1)
            near = (jx1 >= ax0) & (jx0 <= ax1) & (jy1 >= ay0) & (jy0 <= ay1)
            touch = np.zeros((len(J), len(A.V)), dtype=bool)
            if near.any():
                nn = np.nonzero(near)[0]
                touch[nn] = ((A.xmax[None, :] >= jx0[nn, None]) & (A.xmin[None, :] <= jx1[nn, None])
                             & (A.ymax[None, :] >= jy0[nn, None])
                             & (A.ymin[None, :] <= jy1[nn, None]))
            any_touch = touch.any(axis=1)
            # jaw bounding box touches no edge: the jaw is wholly inside or wholly outside
            free = np.nonzero(near & ~any_touch)[0]
            if len(free):
                inside = A.contains_points(J[free, 0, :])
                for i in free[inside].tolist():
                    yield lo + i, None, J[i]
            for i in np.nonzero(any_touch)[0].tolist():
                B = _Poly.single_ring(template, J[i], A.origin)
                yield lo + i, _Overlay(A, B, np.nonzero(touch[i])[0], None), J[i]

    def overlap_areas(
        self, region: Region, jaw: np.ndarray, placements: np.ndarray
    ) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        areas = np.zeros(len(placements), dtype=np.float64)
        jaw_rings = _clean_rings([jaw])
        jaw_area = abs(signed_area(jaw_rings[0])) if jaw_rings else 0.0
        for i, overlay, _ in self._placed_overlays(region, jaw, placements):
            if overlay is None:
                areas[i] = jaw_area
            else:
                total, _ = overlay.run(want_rings=False)
                areas[i] = max(0.5 * total, 0.0)
        return areas

    def _patch_rings(self, region: Region, jaw: np.ndarray, placements: np.ndarray):
        """The intersection rings the overlay traces (``run(want_rings=True)``: the same
        walk that gives the areas, cleaned at 1e-10 × the input size, see the module
        docstring), or the placed jaw when it lies wholly inside."""
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out: list[list[np.ndarray]] = [[] for _ in range(len(placements))]
        for i, overlay, placed in self._placed_overlays(region, jaw, placements):
            out[i] = [placed] if overlay is None else overlay.run(want_rings=True)[1]
        return iter(out)
