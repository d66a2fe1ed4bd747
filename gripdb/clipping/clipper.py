"""Clipper helpers shared by the stages: integer scaling, region ∩ region, ring union.

pyclipper (Clipper 6, Vatti's algorithm) works on integers; these helpers scale a region's
coordinates onto about 2**40 units (exact far inside Clipper's 2**62 range).  The analysis
uses them to unite coplanar faces and to drop pairs whose faces do not overlap, the plots to
draw jaw ∩ face, and the ``vatti`` backend to clip (:func:`jaw_intersections`, whose
solutions give both its areas and its contact-patch rings).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pyclipper

from ..geometry import Region, place_many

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


def jaw_intersections(region: Region, jaw: np.ndarray,
                      placements: np.ndarray) -> Iterator[tuple[list, float]]:
    """Clipper's solution of ``region ∩ placed jaw`` at each placement in turn.

    Yields ``(paths, scale)``: the integer paths (outer rings of positive orientation,
    holes negative, as Clipper returns them for the non-zero rule) and the factor that
    maps them back (``coordinate = integer / scale``).  Nothing when there are no
    placements or no rings.

    Exactness: the region and the placed jaw are rounded onto the integer grid of
    :func:`clipper_scale` (a step of about ``2**-40`` × the reach of region and jaw, i.e.
    ~1e-12 relative), and Clipper rounds each intersection point to that grid; within it
    the clipping is exact.  A ring's vertices are therefore within about one grid step of
    the true ones: an area or a moment is off by at most ~ (grid step) × (patch
    perimeter) × (patch reach)**degree, about 1e-12 relative to the patch size -- far
    below the 1e-6 of a jaw's area that the tests ask of every exact backend.
    """
    placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
    if len(placements) == 0 or not region.rings:
        return
    scale = clipper_scale(region, jaw)
    subject = to_int_paths(region.rings, scale)
    jaws = np.round(place_many(jaw, placements) * scale).astype(np.int64)
    pc = pyclipper.Pyclipper()
    for k in range(len(placements)):
        pc.Clear()
        pc.AddPaths(subject, pyclipper.PT_SUBJECT, True)
        pc.AddPath(jaws[k].tolist(), pyclipper.PT_CLIP, True)
        yield pc.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO), scale


def jaw_intersection_rings(region: Region, jaw: np.ndarray,
                           placements: np.ndarray) -> Iterator[list[np.ndarray]]:
    """The rings of ``region ∩ placed jaw`` at each placement (float, region frame,
    non-zero rule, outer rings counter-clockwise); see :func:`jaw_intersections` for how
    exact they are."""
    placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
    if len(placements) == 0 or not region.rings:
        yield from ([] for _ in range(len(placements)))
        return
    for sol, scale in jaw_intersections(region, jaw, placements):
        yield [np.asarray(p, dtype=np.float64) / scale for p in sol if len(p) >= 3]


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
