"""Contour extraction: the boundary of a planar face as closed 2-D rings.

As in the paper: an edge used by one triangle of the face is a boundary edge (edges shared
by two triangles of the face cancel); the boundary edges are strung together into rings.
Directed edges keep the triangles' winding, so with outward normals the outer ring runs
counter-clockwise and hole rings clockwise in the face's frame, whatever their nesting.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import _meshkernel as _mk
from .errors import InputError
from .geometry import Later, Region, signed_area, unique_ids

if TYPE_CHECKING:
    from . import stages


@dataclass(frozen=True)
class Frame:
    """A plane's 2-D frame: ``p = origin + a·e1 + b·e2``, with ``e1 × e2 = normal``."""

    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    normal: np.ndarray

    @classmethod
    def from_plane(cls, normal: np.ndarray, offset: float) -> Frame:
        """The paper's frame: the minimal rotation that turns ``normal`` onto +z, applied
        backwards to x and y, so axis-aligned faces get axis-aligned frames."""
        return cls.many(np.asarray(normal, dtype=np.float64)[None], np.array([float(offset)]))[0]

    @classmethod
    def many(cls, normals: np.ndarray, offsets: np.ndarray) -> list[Frame]:
        """:meth:`from_plane` for many planes at once (the same frames, vectorized)."""
        n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        c = n[:, 2]
        down = c < -1 + 1e-12
        # Rᵀx and Rᵀy of Rodrigues' rotation about k = n × z = (n_y, -n_x, 0), written out
        f = 1.0 / np.where(down, 1.0, 1 + c)
        kx, ky = n[:, 1], -n[:, 0]
        e1 = np.column_stack([1 - ky * ky * f, kx * ky * f, ky])
        e1[down] = (1.0, 0.0, 0.0)
        e1 -= np.einsum("ij,ij->i", e1, n)[:, None] * n
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(n, e1)
        origin = np.asarray(offsets, dtype=np.float64)[:, None] * n
        return [cls(origin=o, e1=a, e2=b, normal=m) for o, a, b, m in zip(origin, e1, e2, n, strict=True)]

    def to_2d(self, points: np.ndarray) -> np.ndarray:
        d = np.asarray(points, dtype=np.float64) - self.origin
        return np.stack([d @ self.e1, d @ self.e2], axis=-1)

    def to_3d(self, points2d: np.ndarray) -> np.ndarray:
        p = np.asarray(points2d, dtype=np.float64)
        return self.origin + p[..., :1] * self.e1 + p[..., 1:2] * self.e2

    def as_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("origin", "e1", "e2", "normal")}

    @classmethod
    def from_dict(cls, d: dict) -> Frame:
        return cls(**{k: np.asarray(d[k], dtype=np.float64) for k in ("origin", "e1", "e2", "normal")})


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed edges ``(e, 2)`` of a triangle set that no other triangle of it shares."""
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    if len(directed) == 0:
        return directed
    # one hash table of the undirected edges, compiled (gripdb._meshkernel.boundary_mask):
    # np.unique's counts by a hash table are many times slower on numpy 2.3+, a sort of the
    # edge keys was a third of a large part's contour time
    return directed[_mk.boundary_mask(faces)]


def string_rings(edges: np.ndarray, points2d: dict[int, np.ndarray] | np.ndarray) -> list[list[int]]:
    """String directed boundary edges into closed rings of vertex ids.

    Where several boundary edges leave one vertex (rings touching there), the way on is
    the edge that closes the face's corner: the first one met turning clockwise from the
    way back, so the corner's wedge holds no other edge.  A ring that comes back to a
    vertex is then split there, so every ring is simple (a hole touching the outline at a
    vertex stays a hole, two squares touching at a corner stay two squares).
    """
    pairs = edges.tolist()
    succ = dict(pairs)
    if len(succ) == len(pairs):
        return _string_simple_rings(pairs, succ)
    return _string_touching_rings(pairs, points2d)


def _string_touching_rings(pairs: list[list[int]], points2d) -> list[list[int]]:
    """:func:`string_rings` in general (rings may touch at vertices)."""
    out: dict[int, list[int]] = {}
    for a, b in pairs:
        out.setdefault(a, []).append(b)
    used: set[tuple[int, int]] = set()
    rings = []
    for a0, b0 in pairs:
        if (a0, b0) in used:
            continue
        ring = [a0]
        used.add((a0, b0))
        prev, cur = a0, b0
        while cur != a0:
            ring.append(cur)
            nxt = [b for b in out.get(cur, []) if (cur, b) not in used]
            if not nxt:
                raise InputError("a face's boundary does not close (open or non-manifold face)")
            if len(nxt) > 1:
                back = points2d[prev] - points2d[cur]
                ang_back = np.arctan2(back[1], back[0])

                def wedge(b, ang_back=ang_back, cur=cur):
                    d = points2d[b] - points2d[cur]
                    # counter-clockwise sweep from the candidate to the way back: the
                    # corner's interior; the smallest holds no other edge
                    return (ang_back - np.arctan2(d[1], d[0])) % (2 * np.pi)

                nxt.sort(key=wedge)
            prev, cur = cur, nxt[0]
            used.add((prev, cur))
        rings.extend(_split_at_repeats(ring))
    return rings


def _string_simple_rings(pairs: list[list[int]], succ: dict[int, int]) -> list[list[int]]:
    """:func:`string_rings` where one boundary edge leaves each vertex (no rings touch:
    most faces), the same rings in the same order: each ring is followed from its first
    edge in ``pairs`` through ``succ``, and no vertex comes back but the first (no split)."""
    seen: set[int] = set()
    rings = []
    for a0, b0 in pairs:
        if a0 in seen:
            continue
        ring = [a0]
        seen.add(a0)
        cur = b0
        while cur != a0:
            if cur in seen or cur not in succ:
                raise InputError("a face's boundary does not close (open or non-manifold face)")
            ring.append(cur)
            seen.add(cur)
            cur = succ[cur]
        if len(ring) >= 3:
            rings.append(ring)
    return rings


def _split_at_repeats(ring: list[int]) -> list[list[int]]:
    """Split a closed walk that visits a vertex twice into simple loops."""
    stack: list[int] = []
    where: dict[int, int] = {}
    loops = []
    for v in ring + [ring[0]]:
        if v in where:
            k = where[v]
            loop = stack[k:]
            for u in loop[1:]:
                del where[u]
            del stack[k + 1 :]
            if len(loop) >= 3:
                loops.append(loop)
        else:
            where[v] = len(stack)
            stack.append(v)
    return loops


def simplify_ring(ring: np.ndarray, eps: float) -> np.ndarray:
    """Drop vertices that lie on the straight line through their neighbours (within
    ``eps``): triangulations leave many, and clipping cost grows with vertex count.
    (:func:`simplify_rings` of one ring.)"""
    return simplify_rings([ring], eps)[0]


def simplify_rings(rings: list[np.ndarray], eps: float) -> list[np.ndarray]:
    """:func:`simplify_ring` of every ring, all rings in one set of array operations per
    pass: a large part's thousands of small rings each took ~10 passes of ~20 small numpy
    calls, most of its contour time.  Each pass decides every vertex from its neighbours in
    its own ring, with the same arithmetic as one ring alone (the same results, bit for
    bit); a ring leaves the batch when a pass drops nothing or it is down to 3 vertices.
    (Neither numpy nor shapely does this: shapely's ``simplify`` is Douglas-Peucker, which
    drops other vertices.)  A ring that loses nothing is returned as it was given."""
    out = list(rings)
    lens = np.array([len(r) for r in rings], dtype=np.int64)
    todo = np.flatnonzero(lens > 3)
    if not len(todo):
        return out
    pts = np.concatenate([rings[k] for k in todo])
    rid = np.repeat(todo, lens[todo])  # each vertex's ring (sorted)
    changed = np.zeros(len(rings), dtype=bool)
    while len(pts):
        n = len(pts)
        first = np.ones(n, dtype=bool)
        first[1:] = rid[1:] != rid[:-1]
        starts = np.flatnonzero(first)
        ends = np.append(starts[1:], n) - 1
        at = np.arange(n)
        pi, ni = at - 1, at + 1
        pi[starts], ni[ends] = ends, starts
        prev, nxt = pts[pi], pts[ni]
        seg = nxt - prev
        length = np.linalg.norm(seg, axis=1)
        cross = np.abs(seg[:, 0] * (pts[:, 1] - prev[:, 1]) - seg[:, 1] * (pts[:, 0] - prev[:, 0]))
        dev = cross / np.where(length > 0, length, 1.0)
        # on the segment (not a spike back over itself)
        t = np.einsum("ij,ij->i", pts - prev, seg) / np.where(length > 0, length**2, 1.0)
        drop = (dev <= eps) & (t > 0) & (t < 1)
        # never drop two neighbours in one pass: each decision assumed its neighbours stay;
        # in a run of neighbouring candidates every other one goes (a subdivided straight
        # edge then halves per pass, instead of losing one vertex per pass); runs end at
        # the end of a ring
        idx = np.flatnonzero(drop)
        mask = np.ones(n, dtype=bool)
        if len(idx):
            ring_of = rid[idx]
            new_ring = np.ones(len(idx), dtype=bool)
            new_ring[1:] = ring_of[1:] != ring_of[:-1]
            run = new_ring.copy()
            run[1:] |= np.diff(idx) > 1
            run_start = idx[run][np.cumsum(run) - 1]
            keep_drop = (idx - run_start) % 2 == 0
            # a ring's run through its last and first vertex: its last vertex stays
            lo = np.flatnonzero(new_ring)
            hi = np.append(lo[1:], len(idx)) - 1
            k = np.searchsorted(starts, idx[lo], side="right") - 1  # the ring among the rings
            wrap = (hi > lo) & (idx[lo] == starts[k]) & (idx[hi] == ends[k])
            keep_drop[hi[wrap]] = False
            mask[idx[keep_drop]] = False
            changed[ring_of] = True
        # rings that dropped nothing are done, and so are rings now down to 3 vertices
        has_drop = np.zeros(len(starts), dtype=bool)
        if len(idx):
            has_drop[np.searchsorted(starts, idx, side="right") - 1] = True
        left = np.add.reduceat(mask, starts)
        done = (~has_drop | (left <= 3))[np.cumsum(first) - 1]
        pts, rid = pts[mask], rid[mask]
        done = done[mask]
        if done.any():
            d_pts, d_rid = pts[done], rid[done]
            if len(d_rid):
                cut = np.flatnonzero(d_rid[1:] != d_rid[:-1]) + 1
                for r_k, piece in zip(d_rid[np.append(0, cut)].tolist(), np.split(d_pts, cut),
                                      strict=True):
                    if changed[r_k]:
                        out[r_k] = piece.copy()
            pts, rid = pts[~done], rid[~done]
    return out


class BoundaryContours:
    """The built-in contour stage (``--contours boundary``), a
    :class:`gripdb.stages.ContourExtractor`."""

    name = "boundary"
    description = "boundary edges (used once in a face) strung into outer and hole rings"

    def rings(
        self, vertices: np.ndarray, faces: np.ndarray, frame: Frame, eps: float
    ) -> list[np.ndarray]:
        """Rings ``[(k, 2), ...]`` of the triangle set ``faces`` in ``frame``: outer rings
        counter-clockwise, holes clockwise; collinear vertices removed."""
        return self.rings_many(vertices, [faces], [frame], eps)[0]

    def rings_many(
        self, vertices: np.ndarray, faces_list: list[np.ndarray], frames: list[Frame], eps: float
    ) -> list[list[np.ndarray]]:
        """:meth:`rings` of several triangle sets (each in its own frame), their rings
        simplified together (:func:`simplify_rings`): the same rings, one batch."""
        raw, owner = [], []
        for k, (faces, frame) in enumerate(zip(faces_list, frames, strict=True)):
            edges = boundary_edges(faces)
            ids = unique_ids(edges)
            pts = _Points(ids, frame.to_2d(vertices[ids]))
            for ring in string_rings(edges, pts):
                raw.append(pts.of(ring))
                owner.append(k)
        out: list[list[np.ndarray]] = [[] for _ in faces_list]
        for k, r in zip(owner, simplify_rings(raw, eps), strict=True):
            if len(r) >= 3 and abs(signed_area(r)) > eps * eps:
                out[k].append(r)
        return out


class _Points:
    """The 2-D points of sorted vertex ids: ``pts[v]`` one, ``pts.of(ring)`` a ring's."""

    def __init__(self, ids: np.ndarray, xy: np.ndarray):
        self.ids, self.xy = ids, xy

    def __getitem__(self, v: int) -> np.ndarray:
        return self.xy[int(np.searchsorted(self.ids, v))]

    def of(self, ring: list[int]) -> np.ndarray:
        return self.xy[np.searchsorted(self.ids, ring)]


#: alias kept for plugins written against 0.1
ContourExtractor = BoundaryContours


def projections_apart(pairs: list[tuple[int, int]], regions: list, frames: list[Frame]) -> np.ndarray:
    """For each pair ``(a, b)`` of surfaces, whether b's rings projected into a's frame
    (as :func:`gripdb.placement.project_region` does) certainly miss a's rings: b's 2-D
    bounding box, mapped into a's frame, lies apart from a's bounding box by more than a
    margin (1e-6 of the coordinates' reach: far more than the clipper's rounding, so a
    pair said apart has an overlap of exactly 0).  False where a region has no rings."""
    out = np.zeros(len(pairs), dtype=bool)
    if not pairs:
        return out
    box = np.full((len(regions), 4), np.nan)
    for i, r in enumerate(regions):
        if r is not None and r.rings:
            box[i] = r.bounds
    ab = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    a, b = ab[:, 0], ab[:, 1]
    origin, e1, e2 = (np.array([getattr(f, k) for f in frames]) for k in ("origin", "e1", "e2"))
    # the four corners of b's box, in 3-D, then in a's frame
    xs = box[b][:, [0, 2, 2, 0]]
    ys = box[b][:, [1, 1, 3, 3]]
    p3 = origin[b][:, None] + xs[..., None] * e1[b][:, None] + ys[..., None] * e2[b][:, None]
    d = p3 - origin[a][:, None]
    u = np.einsum("pkj,pj->pk", d, e1[a])
    v = np.einsum("pkj,pj->pk", d, e2[a])
    reach = np.nanmax(np.abs(np.concatenate([box[a], u, v], axis=1)), axis=1, initial=1.0)
    margin = 1e-6 * reach
    with np.errstate(invalid="ignore"):
        far = ((u.max(axis=1) < box[a, 0] - margin) | (u.min(axis=1) > box[a, 2] + margin)
               | (v.max(axis=1) < box[a, 1] - margin) | (v.min(axis=1) > box[a, 3] + margin))
    out[:] = far & ~np.isnan(box[a]).any(axis=1) & ~np.isnan(box[b]).any(axis=1)
    return out


def region_for(
    vertices: np.ndarray,
    faces: np.ndarray,
    frame: Frame,
    eps: float,
    extractor: stages.ContourExtractor | None = None,
) -> Region:
    """A :class:`Region` (rings and triangles) of a triangle set in ``frame``.

    A single triangle's contour is the triangle itself (curved surfaces give tens of
    thousands of them: stringing edges for each would dominate a large part's analysis)."""
    return regions_for(vertices, [faces], [frame], eps, extractor)[0]


def regions_for(
    vertices: np.ndarray,
    faces_list: list[np.ndarray],
    frames: list[Frame],
    eps: float,
    extractor: stages.ContourExtractor | None = None,
) -> list[Region]:
    """:func:`region_for` of several triangle sets, each in its own frame.  The built-in
    extractor (or a subclass that keeps its ``rings``) does them all in one call,
    :meth:`BoundaryContours.rings_many`; another one's ``rings`` is called for each."""
    multi = [k for k, faces in enumerate(faces_list) if len(faces) != 1]
    rings: dict[int, list[np.ndarray]] = {}
    if multi:
        extractor = extractor or BoundaryContours()
        if getattr(type(extractor), "rings", None) is BoundaryContours.rings:
            got = extractor.rings_many(vertices, [faces_list[k] for k in multi], [frames[k] for k in multi], eps)
        else:
            got = [extractor.rings(vertices, faces_list[k], frames[k], eps) for k in multi]
        rings = dict(zip(multi, got, strict=True))
    out = []
    for k, (faces, frame) in enumerate(zip(faces_list, frames, strict=True)):
        if k in rings:  # (the triangles in 2-D projected when first read: see Region)
            out.append(Region(rings=rings[k], triangles=Later(project_triangles, frame, vertices, faces)))
        else:  # a single triangle
            t2 = project_triangles(frame, vertices, faces)
            ring = t2[0]
            out.append(Region(rings=[ring] if abs(signed_area(ring)) > eps * eps else [], triangles=t2))
    return out


def project_triangles(frame: Frame, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangles ``faces`` of ``vertices`` in ``frame``: ``(t, 3, 2)``."""
    return frame.to_2d(vertices[faces])
