"""Weiler–Atherton polygon clipping, written from scratch (numpy + standard library only).

This is the paper's comparison method (reference/gripping-points-via-polygon-clipping.md,
§2.1 and Table 2): clip two concave polygons *with holes* against each other by walking the
two boundaries and switching from one to the other at their intersections.  It is the slow,
exact reference backend; the fast backends are tested against it and against shapely.

Inputs follow :mod:`gripdb.geometry`: a polygon is a list of rings, ``(k, 2)`` float arrays
without a repeated closing vertex, read with the **non-zero** rule, outer rings CCW and holes
CW.  A polygon may have several outer rings and holes; its rings do not cross each other and
may touch at points (never along a segment).  The winding number of each polygon is
therefore 0 or 1 everywhere, which is what lets every classification below be local.

Algorithm
---------
1. *Preparation.*  Rings are cleaned (closing duplicate, repeated vertices and zero-area rings
   dropped) and every point where one ring touches the interior of an edge of another ring of
   the same polygon is inserted as a vertex of that edge, so that self-touches are always
   vertex-to-vertex.  Per polygon we keep edge bounding boxes, ring bounding boxes, a map from
   coordinates to the vertices sitting there, and per-ring prefix sums of the shoelace terms.
   The backend caches all of this on the :class:`~gripdb.geometry.Region`.
2. *Intersection detection.*  Edge pairs with touching bounding boxes get four orientation
   predicates.  From them: a vertex of one polygon lying on an edge of the other (closed
   segment) is a *vertex node* -- keyed by its exact coordinates, so every edge of both
   polygons through that point meets in the same node, whether it is a vertex-vertex touch, a
   vertex on an edge, or the end of a collinear overlap; a strict crossing of two edge
   interiors is a *crossing node* (its coordinates are computed; only its topology matters).
3. *Vertex lists.*  Each ring's nodes are sorted along the ring (by edge, then by parameter
   on the edge; near ties are re-sorted with exact rational parameters), which is the
   Weiler–Atherton doubly-threaded vertex list: every node is on one subject ring and one
   clip ring (or several, where rings touch), and cuts both into *chains*.
4. *Entry/exit labelling.*  At every node all the edges through it of both polygons are
   sorted by angle (exactly).  Because each polygon's winding number is 0/1, the sector just
   counter-clockwise of an outgoing boundary ray is inside that polygon and the sector just
   counter-clockwise of an incoming ray is outside.  So the chain leaving a node along a
   subject ray is *inside the clip* (an "entry" of the subject into the clip) iff the nearest
   clip ray clockwise of it is an outgoing one, and symmetrically for clip chains.
5. *Traversal.*  The result boundary is the subject chains inside the clip plus the clip
   chains inside the subject.  Walking them -- at the end of a chain leave the node along the
   next result ray clockwise, i.e. switch between the subject's and the clip's vertex list
   exactly where Weiler–Atherton switches -- yields the output rings; rings (of either
   polygon) with no node at all are kept whole when one of their vertices is inside the
   other polygon (containment either way, or no overlap at all).  Rings that pass a point
   twice (two result pieces touching at a vertex, a hole touching the outline) are split
   there, so every output ring is simple.  The area needs no traversal: by Green's theorem it
   is half the sum of the shoelace terms of all result chains, which the prefix sums give in
   O(1) per chain.

Degeneracies: exact predicates + explicit overlapping-edge handling
-------------------------------------------------------------------
We chose *exact classification with explicit handling of coincident edges* over symbolic
perturbation.  Perturbing the jaw would turn every exactly-shared edge into a zero-width
sliver that must be recognised and removed again to return valid rings, whereas for the
gripper problem the degenerate configurations (jaw edges on face edges, jaw corners on face
vertices) are the common ones on grid placements at multiples of 90 degrees.  Concretely:

* Orientation predicates are evaluated in floating point with Shewchuk's static error bound;
  undecided cases are recomputed exactly (error-free products + :func:`math.fsum`, whose
  correctly rounded result has the exact sign).  Angular comparisons and parameter ties use
  :class:`fractions.Fraction`.  Input coordinates are taken as exact; only the coordinates of
  proper crossings are rounded, and they never feed a predicate.
* **Collinear / overlapping edges**: the overlap's end points are vertex nodes, so the
  overlapping part is a single chain on both lists.  At its start node the subject ray and
  the clip ray coincide.  Same direction: both interiors are on its left, so it belongs to
  the result -- taken once, from the subject, the clip copy is dropped.  Opposite direction
  (the interiors lie on opposite sides): it is dropped from both.
* **Vertex touching an edge / jaw edges through face vertices / vertex on vertex**: the node
  gathers every ray through the point; a touch that does not cross is classified correctly
  because both rays of the touching ring fall in the same sector of the other polygon.
* **Jaw equal to the outline**: every edge is a same-direction overlap -> the outline (area
  of the face under the jaw).  **Jaw equal to a hole**: every edge is an opposite-direction
  overlap -> empty.  **Jaw inside a hole / hole inside the jaw / jaw inside the face / no
  overlap**: no nodes, decided by one point-in-polygon test per ring (a ring without nodes is
  entirely on one side of the other boundary, so the test point is never on it).
* **Multiple outer rings, holes touching the outline**: handled by the node-wise angular
  classification and the splitting of output rings at repeated points.

Limitations: rings of one polygon must not share an edge segment (as in
:mod:`gripdb.geometry`); coordinates should stay within about 1e-150..1e150 in magnitude (or
be 0) so the error-free products do not underflow or overflow.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cmp_to_key

import numpy as np

from ..geometry import Region, place_many
from .base import ClippingBackend

__all__ = ["WeilerAthertonBackend", "intersection", "intersection_area"]

_EPS = 2.0**-53
#: Shewchuk's ``ccwerrboundA``: |fl(det) - det| <= this * (|left| + |right|)
_ORIENT_ERR = (3.0 + 16.0 * _EPS) * _EPS
_SPLITTER = 134217729.0  # 2**27 + 1, Veltkamp splitting constant
#: angular gap (radians) under which two rays at a node are compared exactly
_ANGLE_TIE = 1e-12
#: parameter gap under which events on one edge are ordered exactly
_PARAM_TIE = 1e-9
#: |sin| of the crossing angle under which a crossing parameter is treated as inaccurate
_ILL_CONDITIONED = 1e-4
#: placements handled per vectorised bounding-box block in the backend
_CHUNK = 1024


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


def _orient_signs(ax, ay, bx, by, cx, cy) -> np.ndarray:
    """Sign (-1, 0, 1) of the orientation of c relative to the directed line a -> b."""
    left = (bx - ax) * (cy - ay)
    right = (by - ay) * (cx - ax)
    det = left - right
    err = _ORIENT_ERR * (np.abs(left) + np.abs(right))
    sign = np.sign(det).astype(np.int8)
    # err == 0 means both products are exactly zero, hence det is exactly zero
    unsure = (np.abs(det) <= err) & (err > 0)
    if unsure.any():
        idx = np.nonzero(unsure)[0]
        sign[idx] = _orient_exact(ax[idx], ay[idx], bx[idx], by[idx], cx[idx], cy[idx])
    return sign


def _cross_dir_sign(p1, p2, q1, q2) -> int:
    """Exact sign of ``(p2 - p1) x (q2 - q1)`` for float 2-tuples."""
    left = (p2[0] - p1[0]) * (q2[1] - q1[1])
    right = (p2[1] - p1[1]) * (q2[0] - q1[0])
    det = left - right
    err = _ORIENT_ERR * (abs(left) + abs(right))
    if det > err:
        return 1
    if det < -err:
        return -1
    if err == 0.0:
        return 0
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
        x, y = r[:, 0], r[:, 1]
        if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) == 0.0:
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
        """Non-zero winding test for points not on the boundary, ``(k, 2) -> (k,) bool``."""
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(pts), dtype=bool)
        ax, ay, bx, by = self.V[:, 0], self.V[:, 1], self.W[:, 0], self.W[:, 1]
        for lo in range(0, len(pts), 256):
            px, py = pts[lo:lo + 256, 0:1], pts[lo:lo + 256, 1:2]
            cross = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
            up = (ay <= py) & (by > py) & (cross > 0)
            down = (ay > py) & (by <= py) & (cross < 0)
            out[lo:lo + 256] = (up.sum(axis=1) - down.sum(axis=1)) != 0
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
            nid = self._node(("x", ge, gf), pt, None)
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

        ``status[(nid, poly, edge)] = (inside_other, coincident_with_same_direction)``.
        """
        n = len(rays)
        for i, (_, poly, g, is_out, _, _) in enumerate(rays):
            if not is_out:
                continue
            inside, dup = False, False
            same = [j for j in range(n) if gid[j] == gid[i] and rays[j][1] != poly]
            if same:
                inside = rays[same[0]][3]
                dup = inside
            else:
                for step in range(1, n):
                    j = (i - step) % n
                    if rays[j][1] != poly:
                        inside = rays[j][3]
                        break
            status[(nid, poly, g)] = (inside, dup)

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
        A, B = self.A, self.B
        O = A.origin
        status: dict = {}
        node_rays = []
        for nid in range(len(self.node_pt)):
            rays, gid = self._node_rays(nid)
            self._label(nid, rays, gid, status)
            node_rays.append(rays)
        total = 0.0
        chains = []  # (start node, end node, end in-ray (poly, edge), points) when want_rings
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
                    inside, dup = status[(e1[3], poly, e1[4])]
                    if not inside or (poly == 1 and dup):
                        continue
                    e2 = lst[(idx + 1) % m]
                    loc2 = e2[0] if idx + 1 < m else e2[0] + L
                    lo = e1[0] + 1
                    hi = loc2 if e2[1] == 1 else loc2 - 1
                    p1 = self.node_pt[e1[3]]
                    p2 = self.node_pt[e2[3]]
                    x1, y1 = p1[0] - O[0], p1[1] - O[1]
                    x2, y2 = p2[0] - O[0], p2[1] - O[1]
                    if hi < lo:
                        total += x1 * y2 - x2 * y1
                    else:
                        vl = P.Vl[s0 + lo % L]
                        vh = P.Vl[s0 + hi % L]
                        lx, ly = vl[0] - O[0], vl[1] - O[1]
                        hx, hy = vh[0] - O[0], vh[1] - O[1]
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
            cand = [r for r in range(len(P.rlen)) if r not in entries
                    and P.rbox[r, 0] >= qx0 and P.rbox[r, 1] >= qy0
                    and P.rbox[r, 2] <= qx1 and P.rbox[r, 3] <= qy1]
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
        rings = []
        for pts in loops:
            rings.extend(_split_ring(pts))
        for ring in whole:
            rings.extend(_split_ring(list(map(tuple, ring.tolist()))))
        return rings


def _split_ring(pts) -> list[np.ndarray]:
    """Split a closed point sequence at repeated points into simple rings."""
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
    out = []
    for loop in loops:
        if len(loop) < 3:
            continue
        r = np.array(loop, dtype=np.float64)
        x, y = r[:, 0], r[:, 1]
        a2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
        span = float(np.ptp(r, axis=0).max())
        if abs(a2) <= 1e-13 * span * span:
            continue
        out.append(r)
    return out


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
        several outer rings are allowed, rings may touch at points but not cross.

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
        cached = region.cache.get(self._CACHE_KEY)
        sig = tuple((id(r), len(r)) for r in region.rings)
        if cached is not None and cached[0] == sig:
            return cached[1]
        A = _Poly(region.rings)
        region.cache[self._CACHE_KEY] = (sig, A)
        return A

    def overlap_areas(
        self, region: Region, jaw: np.ndarray, placements: np.ndarray
    ) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        k = len(placements)
        areas = np.zeros(k, dtype=np.float64)
        A = self._prepare(region)
        jaw_rings = _clean_rings([jaw])
        if k == 0 or len(A.V) == 0 or not jaw_rings:
            return areas
        jaw0 = jaw_rings[0]
        x, y = jaw0[:, 0], jaw0[:, 1]
        if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0:
            jaw0 = jaw0[::-1].copy()
        template = _Poly([jaw0], normalize=False)
        placed = place_many(jaw0, placements) + 0.0  # (k, m, 2)
        jaw_area = 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
        ax0, ay0, ax1, ay1 = A.bbox
        for lo in range(0, k, _CHUNK):
            J = placed[lo:lo + _CHUNK]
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
                areas[lo + free[inside]] = jaw_area
            for i in np.nonzero(any_touch)[0].tolist():
                B = _Poly.single_ring(template, J[i], A.origin)
                ea = np.nonzero(touch[i])[0]
                total, _ = _Overlay(A, B, ea, None).run(want_rings=False)
                areas[lo + i] = max(0.5 * total, 0.0)
        return areas
