"""manifold3d's ``CrossSection`` (Clipper2 inside) as a clipping backend."""

from __future__ import annotations

import numpy as np

from ..geometry import Region, place_many
from .base import ClippingBackend


class ManifoldBackend(ClippingBackend):
    name = "manifold"
    description = "manifold3d CrossSection intersection (Clipper2), one call per placement"

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        import manifold3d as m3d

        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        if len(placements) == 0 or not region.rings:
            return out
        # the region's rings follow the non-zero rule explicitly (holes wind clockwise);
        # CrossSection's default fill rule (Positive) would give the same answer here, but
        # the rule is the contract, so it is named
        cs = region.cache.get("manifold")
        if cs is None:
            cs = m3d.CrossSection([np.asarray(r) for r in region.rings], m3d.FillRule.NonZero)
            region.cache["manifold"] = cs
        for k, poly in enumerate(place_many(jaw, placements)):
            out[k] = (cs ^ m3d.CrossSection([poly], m3d.FillRule.NonZero)).area()
        return out
