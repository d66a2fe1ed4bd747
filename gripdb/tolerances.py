"""Every numerical tolerance gripdb uses, in one place (as trimesh's ``tol``).

A run stores the tolerances it used with its settings, so a changed default is a new run.
"""

from __future__ import annotations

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
    #: overlap comparisons accept this much floating-point shortfall (percentage points)
    overlap_eps: float = 1e-6

    def plane_tol(self, diagonal: float) -> float:
        return max(self.plane_rel * diagonal, self.plane_abs_min)


DEFAULT = Tolerances()
