"""Every numerical tolerance gripdb uses, in one place (as trimesh's ``tol``).

A run stores the tolerances it used with its settings, so a changed default is a new run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    #: a triangle belongs to a planar face when its vertices lie within this distance of
    #: the face's plane, as a fraction of the part's bounding-box diagonal
    plane_rel: float = 1e-5
    #: absolute floor of the plane tolerance, in mm (for tiny parts)
    plane_abs_min: float = 1e-7
    #: neighbouring triangles whose normals differ by more than this are never one face;
    #: the plane-distance test decides the rest (degrees)
    coplanar_angle_deg: float = 0.5
    #: triangles with an area below this fraction of diagonal² are degenerate and dropped
    degenerate_area_rel: float = 1e-12
    #: overlap comparisons of runs stored before the contact tolerance (``runs.contact_tol``
    #: NULL) accept this much floating-point shortfall (percentage points)
    overlap_eps: float = 1e-6

    def plane_tol(self, diagonal: float) -> float:
        return max(self.plane_rel * diagonal, self.plane_abs_min)


DEFAULT = Tolerances()


#: the least contact tolerance (mm): 1 µm, what "flush" means for any input
CONTACT_TOL_FLOOR_MM = 1e-3

#: relative spacing of float32 numbers (one unit in the last place at 1.0)
FLOAT32_ULP_REL = 2.0**-23


def default_contact_tol(max_abs_coord: float, float32: bool) -> float:
    """The contact tolerance (mm) a part gets by default: how far a face's edge may sit
    from where it was meant to be and still count as full contact.

    For coordinates stored as float32 (binary STL) that is one unit in the last place of
    the largest coordinate, ``max|coord| × 2⁻²³`` (in mm, as stored in the file, after
    the units' scaling): rounding moves an edge by at most half of it.  Never below
    :data:`CONTACT_TOL_FLOOR_MM` (float64 and ASCII inputs get the floor)."""
    tol = CONTACT_TOL_FLOOR_MM
    if float32:
        tol = max(tol, float(max_abs_coord) * FLOAT32_ULP_REL)
    return tol


def overlap_allowance(contact_tol: float | None, perimeter: float, area: float) -> float:
    """The overlap shortfall (percentage points of the jaw's area) that still counts as
    reaching a threshold: the area lost when every edge of a jaw of ``perimeter`` and
    ``area`` is ``contact_tol`` mm short, ``100 × tol × perimeter / area``.
    ``None`` (a run stored before gripdb kept the tolerance): the fixed ``overlap_eps``."""
    if contact_tol is None:
        return DEFAULT.overlap_eps
    return 100.0 * float(contact_tol) * float(perimeter) / float(area)


def ring_area(ring) -> float:
    """The signed (shoelace) area of a jaw polygon ``(m, 2)``, positive counter-clockwise.

    Plain Python (``math.fsum``), not numpy: a jaw has a few hundred vertices at most, and
    a query's quick path (:mod:`gripdb.quick`) needs it without importing numpy; both read
    paths take a patch's area from it (gripdb.store.reads.RunGeometry)."""
    pts = [(float(p[0]), float(p[1])) for p in ring]
    nxt = pts[1:] + pts[:1]
    return 0.5 * math.fsum(ax * by - bx * ay for (ax, ay), (bx, by) in zip(pts, nxt, strict=True))


def jaw_allowance(contact_tol: float | None, jaw) -> float:
    """:func:`overlap_allowance` of one jaw polygon ``(m, 2)`` (its perimeter and
    :func:`ring_area`), in plain Python as that is."""
    ring = [(float(p[0]), float(p[1])) for p in jaw]
    nxt = ring[1:] + ring[:1]
    perimeter = math.fsum(math.sqrt((bx - ax) ** 2 + (by - ay) ** 2) for (ax, ay), (bx, by) in zip(ring, nxt, strict=True))
    return overlap_allowance(contact_tol, perimeter, abs(ring_area(ring)))
