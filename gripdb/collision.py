"""Does a gripper's body meet the part?  All placements of one face pair at once.

Method
------
Work in face A's frame ``(e1, e2, n_A)``: coordinates ``(X, Y, Z)`` with ``Z`` the height
above face A's plane along its outward normal (the part lies at ``Z < 0`` near the face).
Every grasp of the pair shares the grasp y axis ``-n_A``, and each body volume
(:meth:`gripdb.body.GripperBody.volumes`) is a prism whose ``(u, v)`` footprint is placed
in ``(X, Y)`` exactly like the jaw (a vertex ``(u, v)`` lands at ``(x, y) + R(angle)(u, v)``)
and whose ``y`` range is a ``Z`` range ``[z0, z1]`` fixed by the grasp's width.

A prism ``F × [z0, z1]`` meets the part's material iff ``F`` meets the *shadow* of the
part's material inside the slab ``z0 <= Z <= z1`` (its projection along ``Z``) with
positive area.  The compiled batch kernel of :mod:`gripdb.clipping.fast` is linear in the
rings it is given (Green's theorem: a sum over edges), so for a ring set whose winding
number ``W(X, Y)`` is ``>= 0`` everywhere and positive exactly on the shadow, one call
gives ``∫ W`` over the placed footprint for every placement: positive iff the footprint
meets the shadow.

The ring set of a closed part
-----------------------------
Along a column ``(X, Y)`` a closed solid is a union of intervals ``[a_i, b_i]``: ``a_i``
where the column enters through a *down-facing* triangle (outward normal with ``n_Z <
0``), ``b_i`` where it leaves through an *up-facing* one.  An interval meets the slab iff
``b_i >= z0`` and ``a_i <= z1``, and since ``a_i >= z1`` implies ``b_i >= z0``::

    #{intervals meeting the slab} = #{b_i >= z0} - #{a_i > z1}          (A)
                                  = #{a_i <= z1} - #{b_i < z0}          (B)

Projected along ``Z``, an up-facing triangle is counter-clockwise (winding +1 on its
shadow) and a down-facing one clockwise (-1), so (A) is the winding number of *the
up-facing surface clipped to Z >= z0 plus the down-facing surface clipped to Z >= z1*, in
their own orientations, and (B) minus that of the down-facing surface clipped to ``Z <=
z1`` plus the up-facing surface clipped to ``Z <= z0``.  Walls (``n_Z = 0``) are met by
no column of positive measure and are left out.  No cross-section is needed, and each
slab takes whichever of (A) and (B) has fewer vertices (for a finger's slab outside the
part one of them is empty; for a palm's slab spanning the part, (A) is the faces looking
towards +Z).

*Few rings.*  The triangles are grouped once per part by plane (outward normal and
offset, rounded); a group's triangles sum, as a chain of directed edges, to the group's
*boundary*: the edges whose twin triangle lies in another group (the shared ones cancel).
Those are strung into rings once per part (with the closedness check and the grouping, in
two compiled calls).  A group wholly on
the kept side of its cut plane enters with its boundary rings: a planar face of a CAD part
with hundreds of triangles is its outline and holes.  Only groups that straddle their cut
plane (and groups whose triangles do not all face one way in a frame) go in triangle by
triangle: those wholly on the kept side whole, those crossing their cut clipped (keeping a
ring's winding on the kept side).  Per slab, the whole groups' boundaries and the wholly
kept triangles are one chain again: an edge whose twin's triangle is in it too cancels
(both are the same two vertices, so exactly), and the rest is strung into rings -- a
curved surface of small groups wholly in the slab enters as its outline.  Nothing is
unioned.  Every vertex is rotated once per frame rotation (shared by every pair with that
face-A normal), so a vertex has one 2-D position in every ring, and a crossing point is
computed from its edge's lower vertex id, the same for both triangles of the edge.  Each
slab's ring set is cached by its heights, so the palm and finger slabs of pairs sharing a
face are built once.  A slab's ring set is one compiled call
(:mod:`gripdb._collisionkernel`), as are a rotation's per-group heights and the culling.

*Culling.*  On a grid of the placements' centres (cells about the footprint's radius),
rings whose box is farther than the radius from every occupied cell are dropped,
placements whose cell no kept ring's widened box covers are free without the kernel, and a
slab with no rings leaves the volume free for the whole pair.

An open (not watertight) mesh has no inside: its shadow is the projections of its
non-wall triangles clipped to the slab, each turned counter-clockwise, so a volume wholly
inside an open part's "material" is not seen.

A mesh is *closed* when every directed edge has exactly one reverse twin (watertight,
consistently wound) and its signed volume is positive (wound outward).

Grazing
-------
Contact and shallow penetration are free: a volume collides when the part's material meets
the volume *shrunk by* ``tol`` on every side (the slab by ``tol`` at both ends, the
footprint eroded by ``tol``) with an overlap area above ``tol²``.  So material that enters
a volume by at most ``tol`` never counts, and material deeper than ``tol`` (by more than
the binning slack below and rounding) does.  The pads' own contact with faces A and B is
zero-depth and never counts.

Width per placement
-------------------
Finger B is rigid and parallel to finger A: its pad plane sits where finger B, closing,
first touches face B's plane over its pad, at depth ``zb = max`` over finger B's placed
pad vertices of the plane-to-plane distance (:func:`finger_b_depth`).  For exactly parallel
faces ``zb`` is the width ``w``; for a face B tilted by the pair angle (up to 1°) it varies
per placement (a box at ``y = +w/2`` would cut into face B by up to ``tan(angle) ×`` the
pad's radius).  The effective clearance ``min(c, (opening_max − zb)/2)`` varies with it.
Placements are therefore binned so that every slab end varies by at most ``bin_width``
(default ``tol/2``) within a bin, and each bin uses one slab covering all its placements'
slabs: conservative by at most ``bin_width``.  When that needs more than ``max_bins``
bins, the bin width is doubled until it fits (more conservative; still never a collision
missed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .body import GripperBody, Volume, effective_clearance
from .contours import Frame
from .geometry import signed_areas

try:
    from . import _collisionkernel as _ck
except ImportError as exc:  # pragma: no cover - a checkout whose extensions were never built
    raise ImportError("gripdb._collisionkernel is not built; run pip install -e .") from exc

#: a triangle is a wall (no shadow) when its normal's Z component is below this fraction
_WALL = 1e-12
#: plane groups: unit normals rounded to this, plane offsets to this many mm (a face split
#: by the rounding is two groups: more rings, never a wrong shadow)
_NORMAL_Q = 1e-4
_OFFSET_Q = 1e-2


@dataclass
class _Groups:
    """A closed part's triangles grouped by plane, each group with its rings (rotation
    free: computed once per part).  A group of more than ``_CHAIN_MIN`` triangles has its
    boundary strung into rings; a smaller one keeps its triangles as its rings."""

    tri_normal: np.ndarray  # (f, 3) cross products (not normalized)
    tri_norm: np.ndarray  # (f,) their lengths
    tri_group: np.ndarray  # (f,) group, -1 for a zero-area triangle
    g_normal: np.ndarray  # (g, 3) unit normal of the group's first triangle
    g_dev: np.ndarray  # (g,) largest distance of a group vertex from that triangle's plane
    g_vstart: np.ndarray  # (g,) each group's first vertex in ring_vids
    g_nv: np.ndarray  # (g,) ring vertices per group
    g_nt: np.ndarray  # (g,) triangles per group
    tri_order: np.ndarray  # (t,) triangles in a group, sorted by group
    tri_sorted_group: np.ndarray  # (t,) group of each entry of tri_order
    ring_vids: np.ndarray  # (N,) vertex ids of all rings, group by group
    ring_sizes: np.ndarray  # (r,) int32
    ring_group: np.ndarray  # (r,)
    vert_group: np.ndarray  # (N,) group of each ring vertex
    ring_eids: np.ndarray  # (N,) the directed edge (3t + k) leaving each ring vertex
    g_rstart: np.ndarray = None  # (g,) each group's first ring
    g_nr: np.ndarray = None  # (g,) rings per group
    g_tstart: np.ndarray = None  # (g,) each group's first entry in tri_order

    def __post_init__(self):
        ng = len(self.g_nt)
        self.g_nt = np.ascontiguousarray(self.g_nt, dtype=np.int64)
        self.g_nv = np.ascontiguousarray(self.g_nv, dtype=np.int64)
        self.g_vstart = np.ascontiguousarray(self.g_vstart, dtype=np.int64)
        self.g_nr = np.bincount(self.ring_group, minlength=ng).astype(np.int64)
        self.g_rstart = np.cumsum(self.g_nr) - self.g_nr
        self.g_tstart = np.cumsum(self.g_nt) - self.g_nt
        self.ring_vids = np.ascontiguousarray(self.ring_vids, dtype=np.int64)
        self.ring_sizes = np.ascontiguousarray(self.ring_sizes, dtype=np.int32)
        self.tri_order = np.ascontiguousarray(self.tri_order, dtype=np.int64)
        self.g_normal = np.ascontiguousarray(self.g_normal, dtype=np.float64)
        self.g_dev = np.ascontiguousarray(self.g_dev, dtype=np.float64)
        self.tri_normal = np.ascontiguousarray(self.tri_normal, dtype=np.float64)
        self.tri_norm = np.ascontiguousarray(self.tri_norm, dtype=np.float64)
        self.ring_eids = np.ascontiguousarray(self.ring_eids, dtype=np.int64)


#: culling slack (mm) added to the footprint's radius against rounding
_PAD = 1e-6
#: groups with more triangles than this are strung into boundary rings
_CHAIN_MIN = 2
#: a group whose normal's Z component is within this of 0 in a frame may hold triangles
#: facing both ways (its normals are rounded to _NORMAL_Q): its triangles go in one by one
_NEAR_WALL = 4 * _NORMAL_Q


@dataclass
class _RingSet:
    """A slab's shadow for the kernel: rings (rotated coordinates), ``sign`` times whose
    winding number is >= 0 and positive exactly on the shadow; each ring's box."""

    pts: np.ndarray  # (n, 2)
    sizes: np.ndarray  # (r,) int32
    sign: float
    box: np.ndarray  # (r, 4) xmin, ymin, xmax, ymax
    total: np.ndarray  # (4,)


_EMPTY = _RingSet(np.zeros((0, 2)), np.zeros(0, dtype=np.int32), 1.0, np.zeros((0, 4)), np.zeros(4))


class _Oriented:
    """A part in one face frame's rotation (no origin offset): per-group heights and
    facing, and the ring sets of the slabs asked for so far."""

    def __init__(self, solid: PartSolid, rot: np.ndarray):
        self.solid, self.rot = solid, rot
        self.slabs: dict = {}
        g = solid._groups
        self.g = g
        if g is None:  # open part: triangles only
            tris = solid.vertices[solid.faces] @ rot.T
            e = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            keep = np.abs(e[:, 2]) > _WALL * np.linalg.norm(e, axis=1)
            self.tris = np.ascontiguousarray(tris[keep])
            self.tzmin, self.tzmax = self.tris[:, :, 2].min(axis=1), self.tris[:, :, 2].max(axis=1)
            return
        self.z = z = np.ascontiguousarray(solid.vertices @ rot[2])
        (self.gzmin, self.gzmax, self.gsign, self.loose, self.loose_sign,
         (self.up_hi, self.dn_hi, self.up_lo, self.dn_lo)) = _ck.orient(
            z, g.g_normal, g.g_dev, g.g_vstart, g.g_nv, g.ring_vids, g.g_tstart, g.g_nt,
            g.tri_order, solid.faces, g.tri_normal, g.tri_norm, float(rot[2, 0]),
            float(rot[2, 1]), float(rot[2, 2]), _NEAR_WALL, _WALL)
        # slab ends beyond these select the same groups: clamped, such slabs share a cache entry
        self.z_floor = min(self.up_lo, self.dn_lo) - 1.0
        self.z_ceil = max(self.up_hi, self.dn_hi) + 1.0
        self.v2 = None

    def rings(self, lo: float, hi: float) -> _RingSet:
        """The ring set of the slab ``lo <= Z <= hi`` (rotated heights), cached."""
        if self.g is not None:
            lo, hi = max(lo, self.z_floor), min(hi, self.z_ceil)
        key = (round(lo, 9), round(hi, 9))
        got = self.slabs.get(key)
        if got is None:
            if len(self.slabs) > 512:
                self.slabs.clear()
            got = self.slabs[key] = (self._closed_rings(lo, hi) if self.g is not None
                                     else self._open_rings(lo, hi))
        return got

    def _open_rings(self, lo, hi) -> _RingSet:
        sel = np.flatnonzero((self.tzmax > lo) & (self.tzmin < hi))
        if len(sel) == 0:
            return _EMPTY
        pts, sizes = _clip_project(self.tris[sel], lo, hi)
        return _ring_set(pts, sizes, 1.0)

    def _closed_rings(self, lo, hi) -> _RingSet:
        # (A) is empty when nothing up-facing reaches lo and nothing down-facing reaches hi;
        # (B) when nothing down-facing is as low as hi and nothing up-facing as low as lo
        if (self.up_hi < lo and self.dn_hi < hi) or (self.dn_lo > hi and self.up_lo > lo):
            return _EMPTY
        if self.v2 is None:
            self.v2 = np.ascontiguousarray(self.solid.vertices @ self.rot[:2].T)
        g = self.g
        got = _ck.slab_rings(float(lo), float(hi), self.gzmin, self.gzmax, self.gsign, g.g_nv,
                             g.g_vstart, g.g_tstart, g.g_nt, g.ring_eids, g.tri_order,
                             self.solid.faces, self.solid._twin, self.v2, self.z, self.loose,
                             self.loose_sign)
        if got is None:
            return _EMPTY
        pts, sizes, box, above, total = got
        return _RingSet(pts, sizes, 1.0 if above else -1.0, box, total)


def _clip_triangles(p: np.ndarray, d: np.ndarray, keep_above: bool) -> tuple[np.ndarray, np.ndarray]:
    """Triangles ``(n, 3, 2)`` (projected corners) each crossing its cut: ``d (n, 3)`` the
    corners' heights above it.  Keeps ``d >= 0`` (or ``<= 0``), in the triangles' own
    orientation: a triangle (one corner kept) or a quad (two kept) per row.  Returns the
    ring vertices ``(N, 2)`` and sizes ``(n,)`` int32."""
    if not keep_above:
        d = -d
    inside = d >= 0
    cnt = inside.sum(axis=1)
    n = len(p)
    # the odd corner out first: the kept one of a triangle, the dropped one of a quad
    odd = np.where(cnt == 1, np.argmax(inside, axis=1), np.argmin(inside, axis=1))
    idx = (odd[:, None] + np.arange(3)) % 3
    q = np.take_along_axis(p, idx[:, :, None], axis=1)
    e = np.take_along_axis(d, idx, axis=1)
    # crossings on the edges odd -> odd+1 and odd+2 -> odd (the other edge does not cross)
    t01 = (e[:, 0] / (e[:, 0] - e[:, 1]))[:, None]
    t20 = (e[:, 2] / (e[:, 2] - e[:, 0]))[:, None]
    x01 = q[:, 0] + t01 * (q[:, 1] - q[:, 0])
    x20 = q[:, 2] + t20 * (q[:, 0] - q[:, 2])
    tri = cnt == 1
    out = np.empty((n, 4, 2))
    # kept corner alone: (q0, x01, x20); two kept: (q1, q2, x20, x01)
    out[:, 0] = np.where(tri[:, None], q[:, 0], q[:, 1])
    out[:, 1] = np.where(tri[:, None], x01, q[:, 2])
    out[:, 2] = x20
    out[:, 3] = x01
    sizes = np.where(tri, 3, 4).astype(np.int32)
    keep = np.ones((n, 4), dtype=bool)
    keep[:, 3] = ~tri
    return out[keep], sizes


def _ring_set(pts: np.ndarray, sizes: np.ndarray, sign: float) -> _RingSet:
    if len(sizes) == 0:
        return _EMPTY
    st = np.zeros(len(sizes), dtype=np.int64)
    np.cumsum(sizes[:-1], out=st[1:])
    x, y = pts[:, 0], pts[:, 1]
    box = np.column_stack([np.minimum.reduceat(x, st), np.minimum.reduceat(y, st),
                           np.maximum.reduceat(x, st), np.maximum.reduceat(y, st)])
    return _RingSet(np.ascontiguousarray(pts), np.ascontiguousarray(sizes, dtype=np.int32), sign, box,
                    np.array([box[:, 0].min(), box[:, 1].min(), box[:, 2].max(), box[:, 3].max()]))


@dataclass
class PartSolid:
    """A part mesh prepared for collision checks, with per-orientation caches.

    Parameters
    ----------
    vertices : (v, 3) float
        In mm (as :func:`gripdb.mesh.load_part` gives them).
    faces : (f, 3) int
        Triangles wound outward.

    Attributes
    ----------
    closed : bool
        Every directed edge has exactly one reverse twin and the signed volume is positive
        (a watertight, outward-wound solid): volumes buried in the material are found.
        Otherwise only the surface counts (see the module docstring).
    """

    vertices: np.ndarray
    faces: np.ndarray
    closed: bool = field(init=False)
    _twin: np.ndarray | None = field(init=False, repr=False, default=None)
    _normals: tuple | None = field(init=False, repr=False, default=None)
    _groups_cache: object = field(init=False, repr=False, default=None)
    _rotations: dict = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        f = self.faces
        # a triangle naming a vertex twice has no area and (for the edge check) no edges
        bad = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        if bad.any():
            self.faces = f = np.ascontiguousarray(f[~bad])
        self._twin, self._normals = _closed(self.vertices, f)
        self.closed = self._twin is not None

    @classmethod
    def from_part(cls, part) -> PartSolid:
        """From a :class:`gripdb.mesh.Part`."""
        return cls(part.vertices, part.faces)

    @property
    def _groups(self) -> _Groups | None:
        if not self.closed:
            return None
        if self._groups_cache is None:
            self._groups_cache = _plane_groups(self.vertices, self.faces, self._twin, *self._normals)
        return self._groups_cache

    def oriented(self, frame: Frame) -> _Oriented:
        """The part in ``frame``'s axes (cached per rotation)."""
        rot = np.array([frame.e1, frame.e2, frame.normal], dtype=np.float64)
        key = rot.tobytes()
        got = self._rotations.get(key)
        if got is None:
            if len(self._rotations) > 256:
                self._rotations.clear()
            got = self._rotations[key] = _Oriented(self, rot)
        return got

    def shadow(self, frame: Frame, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
        """The shadow of the material in ``z0 <= Z <= z1`` (heights above ``frame``'s plane)
        as rings for the kernel: all vertices ``(n, 2)`` and ring sizes ``(r,)`` int32 in
        ``frame``'s 2-D coordinates; the winding number is >= 0 everywhere and positive
        exactly on the shadow (module docstring)."""
        off = float(frame.normal @ frame.origin)
        rs = self.oriented(frame).rings(z0 + off, z1 + off)
        d2 = np.array([frame.e1 @ frame.origin, frame.e2 @ frame.origin])
        pts, sizes = rs.pts - d2, rs.sizes
        if rs.sign < 0:  # reversing the vertex order reverses every ring (and their order)
            pts, sizes = pts[::-1], sizes[::-1]
        return np.ascontiguousarray(pts), np.ascontiguousarray(sizes)


def _closed(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray | None, tuple | None]:
    """For a closed mesh, each directed edge's reverse twin ``(3f,)`` (edge ``3t + k`` runs
    from corner ``k`` to corner ``k + 1`` of triangle ``t``) and per-triangle data for the
    plane groups (their cross products, as a 1-tuple); ``(None, None)`` when some
    edge is not shared by exactly two triangles in opposite directions, or the signed volume
    is not positive.  The edge check and the per-triangle data are one compiled call."""
    got = _ck.closed_twins(vertices, faces)
    if got is None:
        return None, None
    twin, tn, t0 = got
    # corners relative to a vertex of the part (the volume's sign stays well conditioned)
    if not np.einsum("ij,ij->", t0, tn) > 0:
        return None, None
    return twin, (tn,)


def _plane_groups(vertices: np.ndarray, faces: np.ndarray, twin: np.ndarray, tn: np.ndarray) -> _Groups:
    """Group a closed mesh's triangles by plane (unit normal and offset, rounded and hashed);
    string each large group's boundary (edges whose twin lies in another group) into rings:
    one compiled call (:func:`gripdb._collisionkernel.plane_groups`).  ``tn``: the
    triangles' cross products."""
    got = _ck.plane_groups(faces, twin, tn, vertices, 1.0 / _NORMAL_Q, 1.0 / _OFFSET_Q, _CHAIN_MIN)
    if got is None:  # a hash collision put two planes in one group
        ln = np.sqrt(np.einsum("ij,ij->i", tn, tn))
        return _plane_groups_split(faces, tn, ln > 0)
    (ln, grp, g_normal, g_dev, g_vstart, g_nv, g_nt, tri_order, tsg, vids, sizes, rg, vg,
     eids) = got
    return _Groups(
        tri_normal=tn, tri_norm=ln, tri_group=grp, g_normal=g_normal, g_dev=g_dev,
        g_vstart=g_vstart, g_nv=g_nv, g_nt=g_nt, tri_order=tri_order,
        tri_sorted_group=tsg, ring_vids=vids, ring_sizes=sizes, ring_group=rg, vert_group=vg,
        ring_eids=eids,
    )


def _plane_groups_split(faces, tn, ok) -> _Groups:
    """A hash collision put two planes in one group (rare): every triangle its own group."""
    nf = len(faces)
    ln = np.sqrt(np.einsum("ij,ij->i", tn, tn))
    tri_order = np.flatnonzero(ok)
    grp = np.full(nf, -1, dtype=np.int64)
    grp[tri_order] = np.arange(len(tri_order))
    g_normal = tn[tri_order] / ln[tri_order, None]
    ng = len(tri_order)
    return _Groups(
        tri_normal=tn, tri_norm=ln, tri_group=grp, g_normal=g_normal, g_dev=np.zeros(ng),
        g_vstart=3 * np.arange(ng), g_nv=np.full(ng, 3), g_nt=np.ones(ng, dtype=np.int64),
        tri_order=tri_order, tri_sorted_group=np.arange(ng), ring_vids=faces[tri_order].reshape(-1),
        ring_eids=(3 * tri_order[:, None] + np.arange(3)).reshape(-1),
        ring_sizes=np.full(ng, 3, dtype=np.int32), ring_group=np.arange(ng),
        vert_group=np.repeat(np.arange(ng), 3),
    )


def _clip_plane(poly: np.ndarray, mask: np.ndarray, z: float, keep_above: bool):
    """Clip convex polygons ``(n, m, 3)`` (rows padded by repeating a vertex, ``mask``
    marking real slots) by ``Z >= z`` (or ``<=``).  Returns ``(n, 2m, 3)`` and its mask;
    invalid slots hold the previous valid vertex (so edges stay in order)."""
    n, m, _ = poly.shape
    d = poly[:, :, 2] - z
    if not keep_above:
        d = -d
    inside = d >= 0
    nxt = np.roll(poly, -1, axis=1)
    dn = np.roll(d, -1, axis=1)
    cross = (d >= 0) != (dn >= 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cross, d / (d - dn), 0.0)
    ip = poly + t[..., None] * (nxt - poly)
    ip[:, :, 2] = np.where(cross, z, ip[:, :, 2])
    out = np.empty((n, 2 * m, 3))
    out[:, 0::2], out[:, 1::2] = poly, ip
    om = np.empty((n, 2 * m), dtype=bool)
    # a real edge runs from a slot's last duplicate to the next vertex; zero-length
    # edges between duplicates never cross
    om[:, 0::2], om[:, 1::2] = inside & mask, cross
    _forward_fill(out, om)
    return out, om


def _forward_fill(poly: np.ndarray, mask: np.ndarray) -> None:
    """Replace invalid slots by the previous valid one (cyclically), in place."""
    n, m = mask.shape
    idx = np.where(mask, np.arange(m)[None, :], -1)
    np.maximum.accumulate(idx, axis=1, out=idx)
    # a leading run of invalid slots takes the row's last valid slot
    last = np.where(mask.any(axis=1), m - 1 - np.argmax(mask[:, ::-1], axis=1), 0)
    idx = np.where(idx < 0, last[:, None], idx)
    poly[:] = np.take_along_axis(poly, idx[..., None], axis=1)


def _clip_project(tris: np.ndarray, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangles ``(n, 3, 3)`` clipped to ``z0 <= Z <= z1``, projected to ``(X, Y)`` and
    turned counter-clockwise: ring vertices ``(N, 2)`` and sizes ``(r,)``."""
    if len(tris) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int32)
    mask = np.ones(tris.shape[:2], dtype=bool)
    needs = (tris[:, :, 2].min(axis=1) < z0) | (tris[:, :, 2].max(axis=1) > z1)
    whole = tris[~needs, :, :2]
    parts = []
    if needs.any():
        p, m = _clip_plane(tris[needs], mask[needs], z0, True)
        p, m = _clip_plane(p, m, z1, False)
        keep = m.sum(axis=1) >= 3
        p, m = p[keep], m[keep]
        parts.append((p[:, :, :2], m))
    whole_area = signed_areas(whole)
    rings = [whole[np.abs(whole_area) > 0]]
    flips = [whole_area[np.abs(whole_area) > 0] < 0]
    pts_list, size_list = [], []
    w = rings[0]
    w = np.where(flips[0][:, None, None], w[:, ::-1], w)
    pts_list.append(w.reshape(-1, 2))
    size_list.append(np.full(len(w), 3, dtype=np.int32))
    for p, m in parts:
        a = signed_areas(p)  # duplicates (filled slots) add nothing
        ok = np.abs(a) > 0
        p, m, a = p[ok], m[ok], a[ok]
        flip = a < 0
        p = np.where(flip[:, None, None], p[:, ::-1], p)
        m = np.where(flip[:, None], m[:, ::-1], m)
        pts_list.append(p[m])
        size_list.append(m.sum(axis=1).astype(np.int32))
    return np.concatenate(pts_list), np.concatenate(size_list)


def erode_convex(poly: np.ndarray, d: float) -> np.ndarray:
    """A convex counter-clockwise polygon ``(m, 2)`` with every edge moved inward by ``d``
    (the points at distance >= ``d`` from its outside); ``(0, 2)`` when nothing is left."""
    poly = np.asarray(poly, dtype=np.float64)
    a, b = poly, np.roll(poly, -1, axis=0)
    e = b - a
    ln = np.linalg.norm(e, axis=1)
    ok = ln > 0
    a, e, ln = a[ok], e[ok], ln[ok]
    nrm = np.column_stack([-e[:, 1], e[:, 0]]) / ln[:, None]  # inward for CCW
    c = np.einsum("ij,ij->i", nrm, a) + d  # keep nrm · p >= c
    out = poly.copy()
    for k in range(len(nrm)):
        if len(out) == 0:
            break
        s = out @ nrm[k] - c[k]
        nxt, sn = np.roll(out, -1, axis=0), np.roll(s, -1)
        keep = []
        for p, q, sp, sq in zip(out, nxt, s, sn, strict=True):
            if sp >= 0:
                keep.append(p)
            if (sp >= 0) != (sq >= 0):
                keep.append(p + (sp / (sp - sq)) * (q - p))
        out = np.array(keep).reshape(-1, 2)
    if len(out) < 3 or abs(signed_areas(out[None])[0]) <= 0:
        return np.zeros((0, 2))
    return out


def _width_plane(frame_a: Frame, normal_b: np.ndarray, offset_b: float) -> tuple[float, float, float]:
    """``w(X, Y) = w0 + gx X + gy Y``: the width at a point of face A's frame."""
    nb = np.asarray(normal_b, dtype=np.float64)
    den = float(-frame_a.normal @ nb)
    return ((float(offset_b) - float(frame_a.origin @ nb)) / den,
            -float(frame_a.e1 @ nb) / den, -float(frame_a.e2 @ nb) / den)


def widths_at(frame_a: Frame, normal_b: np.ndarray, offset_b: float, points2d: np.ndarray) -> np.ndarray:
    """Distance along ``-n_A`` from face A's plane at 2-D points ``(..., 2)`` to face B's
    plane (the width formula of :func:`gripdb.frames.grasp_frames`): ``(...)``."""
    w0, gx, gy = _width_plane(frame_a, normal_b, offset_b)
    p = np.asarray(points2d, dtype=np.float64)
    return w0 + gx * p[..., 0] + gy * p[..., 1]


def finger_b_depth(frame_a: Frame, normal_b: np.ndarray, offset_b: float, placements: np.ndarray,
                   jaw_b: np.ndarray) -> np.ndarray:
    """Where rigid finger B (parallel to finger A) first touches face B's plane over its
    pad: the largest plane-to-plane distance at the placed pad's vertices ``(k,)``.  Equals
    the width for parallel faces; finger B's pad plane is at ``y = zb − w/2``."""
    return _widths(frame_a, normal_b, offset_b, np.asarray(placements, dtype=np.float64).reshape(-1, 3),
                   jaw_b)[1]


def _widths(frame_a, normal_b, offset_b, pl, jaw_b) -> tuple[np.ndarray, np.ndarray]:
    """Width ``w`` at each placement's centre and finger B's depth ``zb`` ``(k,)``: ``w``
    is linear in the placement, so ``zb`` is ``w`` plus the pad vertex reaching furthest
    along the width's gradient."""
    w0, gx, gy = _width_plane(frame_a, normal_b, offset_b)
    w = w0 + gx * pl[:, 0] + gy * pl[:, 1]
    if gx == 0.0 and gy == 0.0:
        return w, w
    jaw = np.asarray(jaw_b, dtype=np.float64)
    c, s = np.cos(pl[:, 2])[:, None], np.sin(pl[:, 2])[:, None]
    u, v = jaw[None, :, 0], jaw[None, :, 1]
    return w, w + (gx * (c * u - s * v) + gy * (s * u + c * v)).max(axis=1)


_BACKEND = None


def _areas(pts: np.ndarray, sizes: np.ndarray, foot: np.ndarray, placements: np.ndarray) -> np.ndarray:
    """``∫ winding`` of the ring set over the footprint at each placement (fast kernel)."""
    global _BACKEND
    if _BACKEND is None:
        from .clipping.fast import FastBackend

        _BACKEND = FastBackend()
    return _BACKEND.ring_overlap_areas(pts, sizes, foot, placements)


def _bins(z_lo: np.ndarray, z_hi: np.ndarray, width: float, max_bins: int | None) -> np.ndarray | None:
    """Bin ids ``(k,)``: within a bin both ends vary by less than the (possibly widened)
    bin width; ``None`` for one bin."""
    ref_lo, ref_hi = z_lo.min(), z_hi.min()
    if z_lo.max() - ref_lo < width and z_hi.max() - ref_hi < width:
        return None  # parallel faces: one bin
    while True:
        key = np.column_stack([np.floor((z_lo - ref_lo) / width), np.floor((z_hi - ref_hi) / width)])
        _, ids = np.unique(key, axis=0, return_inverse=True)
        if max_bins is None or ids.max() + 1 <= max_bins:
            return ids.reshape(-1)
        width *= 2.0


def collision_mask(
    part: PartSolid,
    frame_a: Frame,
    normal_b: np.ndarray,
    offset_b: float,
    placements: np.ndarray,
    jaw_a: np.ndarray,
    jaw_b: np.ndarray | None,
    body: GripperBody,
    opening_max: float,
    tol: float = 1e-3,
    bin_width: float | None = None,
    max_bins: int | None = 64,
) -> np.ndarray:
    """Which body volumes meet the part, for every placement of one face pair.

    Parameters
    ----------
    part : PartSolid
    frame_a : Frame
        Face A's 2-D frame (the placements' frame; ``normal`` is face A's outward normal).
    normal_b, offset_b : (3,) float, float
        Face B's plane ``normal_b · p = offset_b``.
    placements : (k, 3) float
        ``(x, y, angle_rad)`` in face A's frame.
    jaw_a, jaw_b : (m, 2) float
        The pads in ``(u, v)`` (``jaw_b=None``: like ``jaw_a``).
    body : GripperBody
    opening_max : float
        The gripper's largest opening (caps the pre-grasp clearance).
    tol : float
        Grazing tolerance in mm (module docstring).
    bin_width, max_bins
        Binning of placements whose slabs differ (tilted face B; module docstring);
        ``bin_width`` defaults to ``tol / 2``; ``max_bins=None`` never widens it.

    Returns
    -------
    mask : (k,) uint8
        Bit 1: finger A (its closing sweep) collides; 2: finger B; 4: the palm.  0 is free.
    """
    pl = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
    mask = np.zeros(len(pl), dtype=np.uint8)
    if len(pl) == 0:
        return mask
    jaw_a = np.asarray(jaw_a, dtype=np.float64)
    jaw_b = jaw_a if jaw_b is None else np.asarray(jaw_b, dtype=np.float64)
    view = part.oriented(frame_a)
    o = frame_a.origin
    off = float(frame_a.normal @ o)
    # placements in the rotated (un-offset) coordinates the ring sets live in
    shifted = pl.copy()
    shifted[:, 0] += float(frame_a.e1 @ o)
    shifted[:, 1] += float(frame_a.e2 @ o)
    cx, cy = shifted[:, 0], shifted[:, 1]
    centres = (cx.min(), cy.min(), cx.max(), cy.max())
    vols = _volumes(body, jaw_a, jaw_b)
    w0, gx, gy = _width_plane(frame_a, normal_b, offset_b)
    if gx == 0.0 and gy == 0.0:  # parallel faces: one width, one slab per volume
        half = 0.5 * w0
        c = float(effective_clearance(body, w0, opening_max))
        for vol in vols:
            foot, radius = _eroded(vol, tol)
            if len(foot) == 0:
                continue
            # grasp y to height above face A: Z = -w/2 - y; shrink by tol at both ends
            z0 = -half - _bound(vol.hi, half, half, c) + tol
            z1 = -half - _bound(vol.lo, half, half, c) - tol
            if not z1 > z0:
                continue
            rs = view.rings(z0 + off, z1 + off)
            if len(rs.sizes):
                mask[_hits(rs, foot, radius, shifted, centres, tol)] |= vol.bit
        return mask
    bw = 0.5 * tol if bin_width is None else float(bin_width)
    w, zb = _widths(frame_a, normal_b, offset_b, pl, jaw_b)
    c = effective_clearance(body, zb, opening_max)
    for vol in vols:
        foot, radius = _eroded(vol, tol)
        if len(foot) == 0:
            continue
        y_lo, y_hi = vol.y_range(0.5 * w, zb - 0.5 * w, c)
        z_lo = -0.5 * w - y_hi + tol
        z_hi = -0.5 * w - y_lo - tol
        ids = _bins(z_lo, z_hi, bw, max_bins)
        for b in range(1 if ids is None else ids.max() + 1):
            sel = None if ids is None else np.flatnonzero(ids == b)
            z0 = float(z_lo.min() if sel is None else z_lo[sel].min())
            z1 = float(z_hi.max() if sel is None else z_hi[sel].max())
            if not z1 > z0:
                continue
            rs = view.rings(z0 + off, z1 + off)
            if len(rs.sizes) == 0:
                continue
            hit = _hits(rs, foot, radius, shifted if sel is None else shifted[sel],
                        centres if sel is None else None, tol)
            if sel is None:
                mask[hit] |= vol.bit
            else:
                mask[sel[hit]] |= vol.bit
    return mask


def _bound(b, half_a: float, half_b: float, clearance: float) -> float:
    """:meth:`gripdb.body.YBound.value` for scalars."""
    a = b.anchor
    if a == "a_contact":
        base = -half_a
    elif a == "a_pre":
        base = -half_a - clearance
    elif a == "b_contact":
        base = half_b
    elif a == "b_pre":
        base = half_b + clearance
    else:
        base = 0.0
    return base + b.offset


def _hits(rs: _RingSet, foot: np.ndarray, radius: float, pl: np.ndarray, centres, tol: float) -> np.ndarray:
    """Indices of the placements ``pl`` (rotated coordinates) whose footprint meets the
    ring set's shadow with an area above ``tol²``."""
    cx, cy = pl[:, 0], pl[:, 1]
    if centres is None:
        centres = (cx.min(), cy.min(), cx.max(), cy.max())
    qx0, qy0, qx1, qy1 = centres[0] - radius, centres[1] - radius, centres[2] + radius, centres[3] + radius
    t = rs.total
    if t[2] < qx0 or t[0] > qx1 or t[3] < qy0 or t[1] > qy1:
        return np.zeros(0, dtype=np.int64)
    nk, pts, sizes, cand = _ck.cull(rs.pts, rs.sizes, rs.box, pl, radius, _PAD)
    if nk == 0:
        return np.zeros(0, dtype=np.int64)
    if pts is None:
        pts, sizes = rs.pts, rs.sizes
    if cand.all():
        idx = None
    else:
        idx = np.flatnonzero(cand)
        if len(idx) == 0:
            return idx
        pl = pl[idx]
    got = rs.sign * _areas(pts, sizes, foot, pl) > tol * tol
    return np.flatnonzero(got) if idx is None else idx[got]


def collision_free(part: PartSolid, frame_a: Frame, normal_b: np.ndarray, offset_b: float,
                   placements: np.ndarray, jaw_a: np.ndarray, jaw_b: np.ndarray | None,
                   body: GripperBody, opening_max: float, tol: float = 1e-3, **kw) -> np.ndarray:
    """``collision_mask(...) == 0``: ``(k,)`` bool."""
    return collision_mask(part, frame_a, normal_b, offset_b, placements, jaw_a, jaw_b, body,
                          opening_max, tol, **kw) == 0


_VOLUMES: dict = {}


def _volumes(body: GripperBody, jaw_a: np.ndarray, jaw_b: np.ndarray) -> list[Volume]:
    try:
        key = (body, jaw_a.tobytes(), jaw_a.shape, jaw_b.tobytes(), jaw_b.shape)
        got = _VOLUMES.get(key)
    except TypeError:  # an unhashable body: no cache
        return body.volumes(jaw_a, jaw_b)
    if got is None:
        if len(_VOLUMES) > 64:
            _VOLUMES.clear()
        got = _VOLUMES[key] = body.volumes(jaw_a, jaw_b)
    return got


_ERODED: dict = {}


def _eroded(vol: Volume, tol: float) -> tuple[np.ndarray, float]:
    """The footprint eroded by ``tol`` and its largest vertex distance from ``(0, 0)``."""
    key = (vol.footprint.tobytes(), float(tol))
    got = _ERODED.get(key)
    if got is None:
        if len(_ERODED) > 256:
            _ERODED.clear()
        foot = np.ascontiguousarray(erode_convex(vol.footprint, tol))
        got = _ERODED[key] = (foot, float(np.sqrt((foot ** 2).sum(axis=1)).max()) if len(foot) else 0.0)
    return got
