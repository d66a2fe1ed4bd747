"""The paper's triangle–triangle reference: the face's own mesh triangles against the
jaw's triangles, summing the areas of the coplanar triangle-pair intersections.

Each jaw triangle is convex, so a face triangle ∩ jaw triangle is computed by clipping the
face triangle against the jaw triangle's three half-planes (Sutherland–Hodgman), done in
numpy for all face triangles near the jaw at once.  The face's triangles tile it without
overlap, so the pair areas add up to the jaw ∩ face area -- and, the moments being
integrals too, the pair polygons' moments add up to the contact patch's
(:meth:`TrianglesBackend.patch_moments`; no rings of the union are formed).
"""

from __future__ import annotations

import numpy as np

from ..geometry import Region, place, signed_area
from ..moments import padded_moments
from .base import ClippingBackend, to_jaw_frame


def _triangulate(jaw: np.ndarray) -> np.ndarray:
    """Jaw polygon → triangles ``(k, 3, 2)`` counter-clockwise (manifold3d's ear clipper)."""
    import manifold3d as m3d

    idx = np.asarray(m3d.triangulate([np.asarray(jaw, dtype=np.float64)]))
    tris = np.asarray(jaw, dtype=np.float64)[idx]
    flip = np.array([signed_area(t) < 0 for t in tris])
    tris[flip] = tris[flip][:, ::-1]
    return tris


def clip_convex(polys: np.ndarray, counts: np.ndarray, convex: np.ndarray):
    """Clip many polygons by one convex CCW polygon.

    Parameters
    ----------
    polys : (n, m, 2) float
        Vertices, padded; polygon ``i`` uses its first ``counts[i]``.
    convex : (c, 2) float

    Returns
    -------
    polys, counts : the clipped polygons in the same padded layout.
    """
    for k in range(len(convex)):
        a, b = convex[k], convex[(k + 1) % len(convex)]
        n, m = polys.shape[:2]
        if n == 0:
            break
        d = b - a
        side = d[0] * (polys[..., 1] - a[1]) - d[1] * (polys[..., 0] - a[0])  # >= 0: inside
        idx = np.arange(m)
        valid = idx[None, :] < counts[:, None]
        nxt = (idx[None, :] + 1) % np.maximum(counts[:, None], 1)
        p_next = np.take_along_axis(polys, nxt[..., None].repeat(2, axis=2), axis=1)
        s_next = np.take_along_axis(side, nxt, axis=1)
        inside = side >= 0
        inside_next = s_next >= 0
        cross = valid & (inside != inside_next)
        denom = np.where(cross, side - s_next, 1.0)
        t = np.where(cross, side / denom, 0.0)
        inter = polys + t[..., None] * (p_next - polys)
        # each vertex emits itself (if inside) then the crossing (if any): 2 slots a vertex
        out = np.stack([polys, inter], axis=2).reshape(n, 2 * m, 2)
        keep = np.stack([valid & inside, cross], axis=2).reshape(n, 2 * m)
        new_counts = keep.sum(axis=1)
        order = np.argsort(~keep, axis=1, kind="stable")
        polys = np.take_along_axis(out, order[..., None].repeat(2, axis=2), axis=1)
        counts = new_counts
        width = max(int(counts.max()) if len(counts) else 0, 1)
        polys = polys[:, :width]
    return polys, counts


def padded_area(polys: np.ndarray, counts: np.ndarray) -> np.ndarray:
    m = polys.shape[1]
    idx = np.arange(m)
    nxt = (idx[None, :] + 1) % np.maximum(counts[:, None], 1)
    p_next = np.take_along_axis(polys, nxt[..., None].repeat(2, axis=2), axis=1)
    valid = idx[None, :] < counts[:, None]
    cross = polys[..., 0] * p_next[..., 1] - p_next[..., 0] * polys[..., 1]
    return 0.5 * np.where(valid, cross, 0.0).sum(axis=1)


class TrianglesBackend(ClippingBackend):
    name = "triangles"
    requires = ("manifold3d",)
    description = "the paper's triangle-triangle reference: face triangles against jaw triangles"
    slow = True

    def _clipped(self, region: Region, jaw: np.ndarray, placements: np.ndarray):
        """``(k, polys, counts)`` for each placement ``k`` and jaw triangle that has face
        triangles near it: those face triangles clipped by it (region frame, CCW)."""
        if region.triangles is None or len(region.triangles) == 0 or len(placements) == 0:
            return
        tris = np.asarray(region.triangles, dtype=np.float64)
        # wind every face triangle counter-clockwise (its area then counts positively)
        sa = 0.5 * ((tris[:, 1, 0] - tris[:, 0, 0]) * (tris[:, 2, 1] - tris[:, 0, 1])
                    - (tris[:, 2, 0] - tris[:, 0, 0]) * (tris[:, 1, 1] - tris[:, 0, 1]))
        tris = np.where((sa < 0)[:, None, None], tris[:, ::-1], tris)
        lo, hi = tris.min(axis=1), tris.max(axis=1)
        jaw_tris = _triangulate(jaw)
        for k, pl in enumerate(placements):
            placed = np.array([place(t, pl) for t in jaw_tris])
            for jt in placed:
                jlo, jhi = jt.min(axis=0), jt.max(axis=0)
                near = np.flatnonzero(((lo <= jhi) & (hi >= jlo)).all(axis=1))
                if len(near) == 0:
                    continue
                polys, counts = clip_convex(tris[near], np.full(len(near), 3), jt)
                yield k, polys, counts

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        for k, polys, counts in self._clipped(region, jaw, placements):
            out[k] += float(padded_area(polys, counts).sum())
        return out

    def patch_moments(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        """The moments of the contact patch as the sum of those of the clipped triangle
        pairs (moved into the jaw frame), which tile it; see
        :meth:`gripdb.clipping.base.ClippingBackend.patch_moments`."""
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros((len(placements), 7))
        for k, polys, counts in self._clipped(region, jaw, placements):
            out[k] += padded_moments(to_jaw_frame(polys, placements[k]), counts).sum(axis=0)
        return out
