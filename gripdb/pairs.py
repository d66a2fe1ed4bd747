"""Face pairs: antiparallel surfaces facing away from each other (an outside grip)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
    from scipy.spatial import cKDTree  # (here: half a second of importing for every command)

    # every (a, b) whose normals are within the angle of antiparallel, as arrays (a loop
    # over the tree's lists with a few small numpy calls per candidate was a second for
    # a large part's 23,000 candidates)
    near = cKDTree(-normals).sparse_distance_matrix(cKDTree(normals), chord, output_type="ndarray")
    ia, ib = near["i"].astype(np.int64), near["j"].astype(np.int64)
    keep = ib > ia
    ia, ib = ia[keep], ib[keep]
    na, nb = normals[ia], normals[ib]
    ca, cb = centroids[idx[ia]], centroids[idx[ib]]
    # B lies behind A (inside the part) and A behind B: the normals point apart
    sep_ab = offsets[ia] - np.einsum("ij,ij->i", na, cb)
    sep_ba = offsets[ib] - np.einsum("ij,ij->i", nb, ca)
    apart = (sep_ab > 0) & (sep_ba > 0)
    a, b = idx[ia][apart], idx[ib][apart]
    sep = 0.5 * (sep_ab[apart] + sep_ba[apart])
    # the angle between n_a and -n_b from the chord |n_a + n_b| (well conditioned near 0,
    # where arccos of a dot product within an ulp of -1 gives 1e-6 degrees for 0)
    chord_ab = np.linalg.norm(na[apart] + nb[apart], axis=1)
    angle = np.degrees(2.0 * np.arcsin(np.minimum(chord_ab / 2.0, 1.0)))
    order = np.lexsort((b, a))
    out = [FacePair(k, int(a[o]), int(b[o]), float(sep[o]), float(angle[o]))
           for k, o in enumerate(order.tolist())]
    return out
