"""manifold3d's ``CrossSection`` (Clipper2 inside) as a clipping backend.

Works on manifold3d 3.x and 4.x.  3.x takes a fill rule with the contours
(``CrossSection(contours, FillRule.NonZero)``); 4.0 dropped ``FillRule`` and always fills by
the Positive rule.  A :class:`~gripdb.geometry.Region` has outer rings counter-clockwise and
holes clockwise, rings not crossing, so every point's winding number is 0 or 1 and the
Positive and non-zero rules fill the same set: both versions give the same areas.

The same ``CrossSection`` intersections give the areas and the contact-patch rings
(``to_polygons``: outer rings counter-clockwise, holes clockwise, double precision; the
tests hold them to the same bound as every exact backend).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..geometry import Region, place_many
from .base import ClippingBackend


def cross_section(m3d, rings: list[np.ndarray]):
    """A ``CrossSection`` of ``rings`` under the non-zero rule, on manifold3d 3.x or 4.x."""
    fill = getattr(m3d, "FillRule", None)
    if fill is not None:  # manifold3d < 4: the rule is named
        return m3d.CrossSection(rings, fill.NonZero)
    return m3d.CrossSection(rings)  # manifold3d >= 4: Positive, the same for our regions


class ManifoldBackend(ClippingBackend):
    name = "manifold"
    description = "manifold3d CrossSection intersection (Clipper2), one call per placement"
    requires = ("manifold3d",)

    def _intersections(self, region: Region, jaw: np.ndarray, placements: np.ndarray):
        """``region ∩ placed jaw`` as a ``CrossSection``, at each placement in turn (none
        when there are no rings)."""
        import manifold3d as m3d

        if len(placements) == 0 or not region.rings:
            return
        cs = region.cache.get("manifold")
        if cs is None:
            cs = cross_section(m3d, [np.asarray(r) for r in region.rings])
            region.cache["manifold"] = cs
        for poly in place_many(jaw, placements):
            yield cs ^ cross_section(m3d, [poly])

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        for k, inter in enumerate(self._intersections(region, jaw, placements)):
            out[k] = inter.area()
        return out

    def _patch_rings(self, region: Region, jaw: np.ndarray,
                     placements: np.ndarray) -> Iterator[list[np.ndarray]]:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        if len(placements) == 0 or not region.rings:
            yield from ([] for _ in range(len(placements)))
            return
        for inter in self._intersections(region, jaw, placements):
            yield [np.asarray(p, dtype=np.float64) for p in inter.to_polygons() if len(p) >= 3]
