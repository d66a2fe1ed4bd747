"""Clipper helpers shared by the stages: integer scaling, region ∩ region, ring union.

pyclipper (Clipper 6, Vatti's algorithm) works on integers; these helpers scale a region's
coordinates onto about 2**40 units (exact far inside Clipper's 2**62 range).  The analysis
uses them to unite coplanar faces and to drop pairs whose faces do not overlap, the plots to
draw jaw ∩ face, and the ``vatti`` backend to clip.
"""

from __future__ import annotations

import numpy as np
import pyclipper

from ..geometry import Region

#: integer coordinates reach about 2**40: far inside Clipper's exact range (2**62), with
#: a resolution ~1e-12 of the region's extent
_SPAN = float(2**40)


def _scale(rings, extra: float = 0.0) -> float:
    """A power-of-two factor that maps coordinates up to the rings' reach (+ ``extra``,
    e.g. how far a placed jaw can stick out) onto about 2**40 integer units."""
    reach = max(float(np.abs(np.concatenate(rings)).max()), 1.0) + extra
    return 2.0 ** np.floor(np.log2(_SPAN / reach))


def clipper_scale(region: Region, jaw: np.ndarray) -> float:
    return _scale(region.rings, float(np.abs(jaw).max()) * 1.5)


def to_int_paths(rings, scale: float) -> list:
    return [np.round(np.asarray(r) * scale).astype(np.int64).tolist() for r in rings]


def region_intersection_area(a: Region, b: Region) -> float:
    """Area of ``a ∩ b`` (used to drop face pairs whose projections do not overlap)."""
    if not a.rings or not b.rings:
        return 0.0
    scale = _scale(a.rings + b.rings)
    pc = pyclipper.Pyclipper()
    pc.AddPaths(to_int_paths(a.rings, scale), pyclipper.PT_SUBJECT, True)
    pc.AddPaths(to_int_paths(b.rings, scale), pyclipper.PT_CLIP, True)
    sol = pc.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return sum(pyclipper.Area(p) for p in sol) / (scale * scale)


def union_rings(rings: list[np.ndarray]) -> list[np.ndarray]:
    """Rings whose winding number is 0 or 1 everywhere: the non-zero union of ``rings``.

    Coplanar faces of different bodies may overlap (an assembly exported as one mesh);
    their rings then cover some area twice, which every backend must read as once.
    """
    if not rings:
        return []
    scale = _scale(rings)
    pc = pyclipper.Pyclipper()
    pc.AddPaths(to_int_paths(rings, scale), pyclipper.PT_SUBJECT, True)
    sol = pc.Execute(pyclipper.CT_UNION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return [np.asarray(p, dtype=np.float64) / scale for p in sol if len(p) >= 3]
