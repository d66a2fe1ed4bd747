"""The paper's method: Vatti clipping through pyclipper (Clipper 6), one placement a call.

The integer scaling, the clipping loop and the region-level helpers it shares with other
stages live in :mod:`gripdb.clipping.clipper`; the same Clipper solutions give the areas and
the contact-patch rings (moments exact up to Clipper's integer grid, ~1e-12 relative: see
:func:`~gripdb.clipping.clipper.jaw_intersections`)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pyclipper

from ..geometry import Region
from .base import ClippingBackend
from .clipper import jaw_intersection_rings, jaw_intersections


class VattiBackend(ClippingBackend):
    name = "vatti"
    requires = ("pyclipper",)
    description = "Vatti clipping (pyclipper), one library call per placement (the paper's method)"

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        area = pyclipper.Area
        for k, (sol, scale) in enumerate(jaw_intersections(region, jaw, placements)):
            out[k] = sum(area(p) for p in sol) / (scale * scale)
        return out

    def _patch_rings(self, region: Region, jaw: np.ndarray,
                     placements: np.ndarray) -> Iterator[list[np.ndarray]]:
        return jaw_intersection_rings(region, jaw, placements)
