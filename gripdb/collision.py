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
part's material inside the slab ``z0 <= Z <= z1`` (its projection along ``Z``).  For a
closed part the shadow is the union of

* the projections of the boundary triangles clipped to the slab (a column through the slab
  that meets the solid either crosses its boundary inside the slab ...), and
* the part's cross-section at the slab's mid-height (... or lies wholly inside it: this
  catches a volume buried in the material).

Each clipped triangle (walls parallel to ``Z`` project to nothing and are dropped) is
turned counter-clockwise and all of them, with the cross-section's rings, form one ring set
whose winding number is positive exactly on the shadow.  The compiled batch kernel of
:mod:`gripdb.clipping.fast` is linear in the rings (Green's theorem), so one call gives,
for every placement, ``∫ winding`` over the placed footprint: positive iff the footprint
meets the shadow with positive area.  An open (not watertight) mesh has no inside: its
shadow is the clipped triangles alone, so a volume wholly inside an open part's "material"
is not seen.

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
from .geometry import place_many

#: a triangle is a wall (no shadow) when its normal's Z component is below this fraction
_WALL = 1e-12


@dataclass
class _Rotated:
    """A part's triangles in one face frame's rotation (no origin offset)."""

    tris: np.ndarray  # (n, 3, 3) X, Y, Z of non-wall triangles
    zmin: np.ndarray  # (n,)
    zmax: np.ndarray  # (n,)
    manifold: object = None  # the rotated manifold (closed parts), or None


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
        The mesh is watertight and manifold3d accepts it as a solid: volumes buried in the
        material are found.  Otherwise only the surface counts (see the module docstring).
    """

    vertices: np.ndarray
    faces: np.ndarray
    closed: bool = field(init=False)
    _centre: np.ndarray = field(init=False, repr=False)
    _manifold: object = field(init=False, repr=False, default=None)
    _rotations: dict = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        self._centre = 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))
        self._manifold = _to_manifold(self.vertices - self._centre, self.faces)
        self.closed = self._manifold is not None

    @classmethod
    def from_part(cls, part) -> PartSolid:
        """From a :class:`gripdb.mesh.Part`."""
        return cls(part.vertices, part.faces)

    def rotated(self, frame: Frame) -> _Rotated:
        """The triangles in ``frame``'s axes (cached per rotation)."""
        rot = np.array([frame.e1, frame.e2, frame.normal], dtype=np.float64)
        key = np.round(rot, 12).tobytes()
        got = self._rotations.get(key)
        if got is None:
            tris = self.vertices[self.faces] @ rot.T
            e = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
            keep = np.abs(e[:, 2]) > _WALL * np.linalg.norm(e, axis=1)
            tris = np.ascontiguousarray(tris[keep])
            man = None
            if self._manifold is not None:
                man = self._manifold.transform(np.column_stack([rot, np.zeros(3)]))
            if len(self._rotations) > 256:
                self._rotations.clear()
            got = self._rotations[key] = _Rotated(tris, tris[:, :, 2].min(axis=1),
                                                  tris[:, :, 2].max(axis=1), man)
        return got

    def shadow(self, frame: Frame, z0: float, z1: float,
               merge: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The shadow of the material in ``z0 <= Z <= z1`` (heights above ``frame``'s plane)
        as rings for the kernel: all vertices ``(n, 2)`` and ring sizes ``(r,)`` int32 in
        ``frame``'s 2-D coordinates; the winding number is positive exactly on the shadow.
        ``merge=True`` unions the rings first (manifold3d ``CrossSection``, positive fill
        rule): fewer, non-overlapping rings, which pays off over many placements."""
        r = self.rotated(frame)
        off = float(frame.normal @ frame.origin)
        lo, hi = z0 + off, z1 + off  # heights in the rotated (un-offset) coordinates
        sel = np.flatnonzero((r.zmax > lo) & (r.zmin < hi))
        pts, sizes = _clip_project(r.tris[sel], lo, hi)
        d2 = np.array([frame.e1 @ frame.origin, frame.e2 @ frame.origin])
        pts -= d2
        if r.manifold is not None:
            c = self._centre
            h = 0.5 * (lo + hi) - float(frame.normal @ c)
            polys = r.manifold.slice(h).to_polygons()
            if len(polys):
                shift = np.array([frame.e1 @ c, frame.e2 @ c]) - d2
                rings = [np.asarray(p, dtype=np.float64) + shift for p in polys if len(p) >= 3]
                if rings:
                    pts = np.concatenate([pts, *rings])
                    sizes = np.concatenate([sizes, [len(p) for p in rings]]).astype(np.int32)
        if merge and len(sizes):
            import manifold3d as m3d

            rings = np.split(pts, np.cumsum(sizes)[:-1])
            polys = [np.asarray(p, dtype=np.float64) for p in m3d.CrossSection(rings).to_polygons()
                     if len(p) >= 3]
            if not polys:
                return np.zeros((0, 2)), np.zeros(0, dtype=np.int32)
            pts, sizes = np.concatenate(polys), np.array([len(p) for p in polys])
        return np.ascontiguousarray(pts), np.ascontiguousarray(sizes, dtype=np.int32)


#: placements in one slab from which the shadow's rings are unioned before the kernel runs
#: (measured on the samples: the union costs about as much as ~1000 placements' kernel time
#: over unmerged triangles)
MERGE_MIN_PLACEMENTS = 1000


def _to_manifold(vertices: np.ndarray, faces: np.ndarray):
    """A manifold3d solid of a watertight mesh, or ``None`` (open, or not a 2-manifold).
    manifold3d 3.x flags a bad mesh in ``status()``, 4.x raises: both are handled."""
    import manifold3d as m3d
    import trimesh

    tm = trimesh.Trimesh(vertices, faces, process=False)
    if not (tm.is_watertight and tm.is_winding_consistent):
        return None
    try:
        mesh = m3d.Mesh64(vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
                          tri_verts=np.ascontiguousarray(faces, dtype=np.uint64))
        man = m3d.Manifold(mesh)
        if man.status() != m3d.Error.NoError or man.is_empty():
            return None
    except Exception:  # manifold3d >= 4 raises ManifoldError for a non-manifold mesh
        return None
    if man.volume() <= 0:
        return None
    return man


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
    whole_area = _shoelace(whole)
    rings = [whole[np.abs(whole_area) > 0]]
    flips = [whole_area[np.abs(whole_area) > 0] < 0]
    pts_list, size_list = [], []
    w = rings[0]
    w = np.where(flips[0][:, None, None], w[:, ::-1], w)
    pts_list.append(w.reshape(-1, 2))
    size_list.append(np.full(len(w), 3, dtype=np.int32))
    for p, m in parts:
        a = _shoelace(p)  # duplicates (filled slots) add nothing
        ok = np.abs(a) > 0
        p, m, a = p[ok], m[ok], a[ok]
        flip = a < 0
        p = np.where(flip[:, None, None], p[:, ::-1], p)
        m = np.where(flip[:, None], m[:, ::-1], m)
        pts_list.append(p[m])
        size_list.append(m.sum(axis=1).astype(np.int32))
    return np.concatenate(pts_list), np.concatenate(size_list)


def _shoelace(poly: np.ndarray) -> np.ndarray:
    """Signed areas of polygons ``(n, m, 2)``."""
    x, y = poly[..., 0], poly[..., 1]
    return 0.5 * (np.einsum("ij,ij->i", x, np.roll(y, -1, axis=1))
                  - np.einsum("ij,ij->i", np.roll(x, -1, axis=1), y))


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
    if len(out) < 3 or abs(_shoelace(out[None])[0]) <= 0:
        return np.zeros((0, 2))
    return out


def widths_at(frame_a: Frame, normal_b: np.ndarray, offset_b: float, points2d: np.ndarray) -> np.ndarray:
    """Distance along ``-n_A`` from face A's plane at 2-D points ``(..., 2)`` to face B's
    plane (the width formula of :func:`gripdb.frames.grasp_frames`): ``(...)``."""
    on_a = frame_a.to_3d(points2d)
    return (float(offset_b) - on_a @ normal_b) / float(-frame_a.normal @ normal_b)


def finger_b_depth(frame_a: Frame, normal_b: np.ndarray, offset_b: float, placements: np.ndarray,
                   jaw_b: np.ndarray) -> np.ndarray:
    """Where rigid finger B (parallel to finger A) first touches face B's plane over its
    pad: the largest plane-to-plane distance at the placed pad's vertices ``(k,)``.  Equals
    the width for parallel faces; finger B's pad plane is at ``y = zb − w/2``."""
    placed = place_many(jaw_b, placements)
    return widths_at(frame_a, normal_b, offset_b, placed).max(axis=1)


_BACKEND = None


def _areas(pts: np.ndarray, sizes: np.ndarray, foot: np.ndarray, placements: np.ndarray) -> np.ndarray:
    """``∫ winding`` of the ring set over the footprint at each placement (fast kernel)."""
    global _BACKEND
    from .clipping.fast import FastBackend, _kernel

    pl = np.ascontiguousarray(placements, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(pl))
    if len(pl) == 0 or len(sizes) == 0:
        return out
    kernel = _kernel()
    if kernel is None:  # a checkout without the compiled kernel: the pure-Python oracle
        from .clipping.vatti import VattiBackend
        from .geometry import Region

        rings = np.split(pts, np.cumsum(sizes)[:-1])
        return VattiBackend().overlap_areas(Region(rings=rings), foot, pl)
    if _BACKEND is None:
        _BACKEND = FastBackend()
    traps, box, area, (cw, ch, rw, rh) = _BACKEND._jaw(np.ascontiguousarray(foot))
    kernel.overlap_areas(pts, sizes, pl, traps, box, area, cw, ch, rw, rh, out)
    return out


def _bins(z_lo: np.ndarray, z_hi: np.ndarray, width: float, max_bins: int | None) -> np.ndarray:
    """Bin ids ``(k,)``: within a bin both ends vary by less than the (possibly widened)
    bin width."""
    ref_lo, ref_hi = z_lo.min(), z_hi.min()
    if z_lo.max() - ref_lo < width and z_hi.max() - ref_hi < width:
        return np.zeros(len(z_lo), dtype=np.int64)  # parallel faces: one bin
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
    jaw_a = np.asarray(jaw_a, dtype=np.float64)
    jaw_b = jaw_a if jaw_b is None else np.asarray(jaw_b, dtype=np.float64)
    normal_b = np.asarray(normal_b, dtype=np.float64)
    mask = np.zeros(len(pl), dtype=np.uint8)
    if len(pl) == 0:
        return mask
    bw = 0.5 * tol if bin_width is None else float(bin_width)
    w = widths_at(frame_a, normal_b, offset_b, pl[:, :2])
    zb = finger_b_depth(frame_a, normal_b, offset_b, pl, jaw_b)
    c = effective_clearance(body, zb, opening_max)
    for vol in body.volumes(jaw_a, jaw_b):
        foot = _eroded(vol, tol)
        if len(foot) == 0:
            continue
        y_lo, y_hi = vol.y_range(0.5 * w, zb - 0.5 * w, c)
        # grasp y to height above face A: Z = -w/2 - y; shrink by tol at both ends
        z_lo = -0.5 * w - y_hi + tol
        z_hi = -0.5 * w - y_lo - tol
        ids = _bins(z_lo, z_hi, bw, max_bins)
        for b in range(ids.max() + 1):
            sel = np.flatnonzero(ids == b)
            z0, z1 = float(z_lo[sel].min()), float(z_hi[sel].max())
            if not z1 > z0:
                continue
            pts, sizes = part.shadow(frame_a, z0, z1, merge=len(sel) >= MERGE_MIN_PLACEMENTS)
            if len(sizes) == 0:
                continue
            hit = _areas(pts, sizes, foot, pl[sel]) > tol * tol
            mask[sel[hit]] |= vol.bit
    return mask


def collision_free(part: PartSolid, frame_a: Frame, normal_b: np.ndarray, offset_b: float,
                   placements: np.ndarray, jaw_a: np.ndarray, jaw_b: np.ndarray | None,
                   body: GripperBody, opening_max: float, tol: float = 1e-3, **kw) -> np.ndarray:
    """``collision_mask(...) == 0``: ``(k,)`` bool."""
    return collision_mask(part, frame_a, normal_b, offset_b, placements, jaw_a, jaw_b, body,
                          opening_max, tol, **kw) == 0


_ERODED: dict = {}


def _eroded(vol: Volume, tol: float) -> np.ndarray:
    key = (vol.footprint.tobytes(), float(tol))
    got = _ERODED.get(key)
    if got is None:
        if len(_ERODED) > 256:
            _ERODED.clear()
        got = _ERODED[key] = np.ascontiguousarray(erode_convex(vol.footprint, tol))
    return got
