"""Face pairs: antiparallel surfaces facing away from each other (an outside grip)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .faces import Surface


@dataclass
class FacePair:
    """Surfaces ``a`` and ``b`` (indices) with outward normals pointing away from each other.

    ``separation`` is the distance between the planes (mean of both ways), ``angle_deg``
    the angle between ``n_a`` and ``-n_b``.
    """

    index: int
    a: int
    b: int
    separation: float
    angle_deg: float


def find_pairs(
    surfaces: list[Surface],
    centroids: np.ndarray,
    angle_deg: float = 1.0,
    min_area: float = 0.0,
) -> list[FacePair]:
    """All antiparallel outward pairs among ``surfaces`` within ``angle_deg``.

    The gripper's opening range is applied later (per run), so one part's pairs serve every
    gripper.  Surfaces below ``min_area`` are left out.

    Parameters
    ----------
    centroids : (s, 3) float
        A point on each surface (its corner centroid).
    """
    idx = np.array([s.index for s in surfaces if s.area >= min_area], dtype=np.int64)
    if len(idx) < 2:
        return []
    normals = np.array([surfaces[i].normal for i in idx])
    offsets = np.array([surfaces[i].offset for i in idx])
    chord = 2 * np.sin(np.radians(angle_deg) / 2) + 1e-12
    tree = cKDTree(normals)
    hits = tree.query_ball_point(-normals, chord)
    out: list[FacePair] = []
    for ia, row in enumerate(hits):
        for ib in row:
            if ib <= ia:
                continue
            a, b = int(idx[ia]), int(idx[ib])
            na, nb = normals[ia], normals[ib]
            # B lies behind A (inside the part) and A behind B: the normals point apart
            sep_ab = offsets[ia] - na @ centroids[b]
            sep_ba = offsets[ib] - nb @ centroids[a]
            if sep_ab <= 0 or sep_ba <= 0:
                continue
            cosang = np.clip(-(na @ nb), -1.0, 1.0)
            out.append(
                FacePair(-1, a, b, float(0.5 * (sep_ab + sep_ba)), float(np.degrees(np.arccos(cosang))))
            )
    out.sort(key=lambda p: (p.a, p.b))
    for k, p in enumerate(out):
        p.index = k
    return out
