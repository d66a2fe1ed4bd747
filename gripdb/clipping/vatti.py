"""The paper's method: Vatti clipping through pyclipper (Clipper 6), one placement a call."""

from __future__ import annotations

import numpy as np
import pyclipper

from ..geometry import Region, place_many
from .base import ClippingBackend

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


class VattiBackend(ClippingBackend):
    name = "vatti"
    requires = ("pyclipper",)
    description = "Vatti clipping (pyclipper), one library call per placement (the paper's method)"

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        if len(placements) == 0 or not region.rings:
            return out
        scale = clipper_scale(region, jaw)
        subject = to_int_paths(region.rings, scale)
        jaws = np.round(place_many(jaw, placements) * scale).astype(np.int64)
        inv = 1.0 / (scale * scale)
        pc = pyclipper.Pyclipper()
        for k in range(len(placements)):
            pc.Clear()
            pc.AddPaths(subject, pyclipper.PT_SUBJECT, True)
            pc.AddPath(jaws[k].tolist(), pyclipper.PT_CLIP, True)
            sol = pc.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
            out[k] = sum(pyclipper.Area(p) for p in sol) * inv
        return out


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
