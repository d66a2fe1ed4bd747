"""Shared test geometries and hypothesis strategies (regions with holes, jaws, placements).

Coordinates are often snapped to a coarse grid and angles to multiples of 90°, so that
degenerate coincidences (collinear edges, vertices on edges, jaw equal to a hole) are
frequent rather than rare.
"""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import strategies as st

from gripdb.geometry import Region, orient, place

RECT_JAW = np.array([[-10, -15], [10, -15], [10, 15], [-10, 15]], float)
L_JAW = np.array([[-10, -15], [10, -15], [10, -5], [0, -5], [0, 15], [-10, 15]], float)


def region_from_shapely(geom) -> Region:
    polys = getattr(geom, "geoms", [geom])
    rings = []
    for p in polys:
        if p.is_empty:
            continue
        rings.append(orient(np.asarray(p.exterior.coords)[:-1], ccw=True))
        rings.extend(orient(np.asarray(h.coords)[:-1], ccw=False) for h in p.interiors)
    # the triangles backend works on the face's own triangles: a constrained Delaunay
    # triangulation stands in for the mesh's
    tris = [np.asarray(t.exterior.coords)[:3] for t in shapely.constrained_delaunay_triangles(geom).geoms]
    return Region(rings=rings, triangles=np.array(tris).reshape(-1, 3, 2))


def shapely_of(region: Region):
    """Oracle polygon of a region (non-zero rule: union of outers minus union of holes)."""
    outers = [shapely.Polygon(r) for r in region.rings if _sa(r) > 0]
    holes = [shapely.Polygon(r) for r in region.rings if _sa(r) < 0]
    return shapely.union_all(outers).difference(shapely.union_all(holes))


def _sa(r):
    x, y = r[:, 0], r[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def oracle_areas(region: Region, jaw, placements) -> np.ndarray:
    poly = shapely_of(region)
    jaws = [shapely.Polygon(place(jaw, p)) for p in placements]
    return shapely.area(shapely.intersection(poly, np.array(jaws, dtype=object)))


@st.composite
def regions(draw, snap: float = 5.0):
    """A concave polygon with holes: a union of grid rectangles minus smaller ones."""
    n = draw(st.integers(1, 4))
    parts = []
    for _ in range(n):
        x0 = draw(st.integers(-8, 6)) * snap
        y0 = draw(st.integers(-8, 6)) * snap
        w = draw(st.integers(2, 10)) * snap
        h = draw(st.integers(2, 10)) * snap
        parts.append(shapely.box(x0, y0, x0 + w, y0 + h))
    shape = shapely.union_all(parts)
    for _ in range(draw(st.integers(0, 4))):
        cx = draw(st.integers(-8, 8)) * snap
        cy = draw(st.integers(-8, 8)) * snap
        kind = draw(st.sampled_from(["box", "tri", "circle"]))
        if kind == "box":
            hole = shapely.box(cx, cy, cx + draw(st.integers(1, 4)) * snap, cy + draw(st.integers(1, 4)) * snap)
        elif kind == "tri":
            hole = shapely.Polygon([(cx, cy), (cx + 3 * snap, cy), (cx, cy + 2 * snap)])
        else:
            hole = shapely.Point(cx, cy).buffer(draw(st.integers(1, 3)) * snap / 2, quad_segs=4)
        shape = shape.difference(hole)
    shape = shapely.make_valid(shape)
    polys = [g for g in getattr(shape, "geoms", [shape]) if isinstance(g, shapely.Polygon) and g.area > 1]
    return region_from_shapely(shapely.MultiPolygon(polys) if polys else shapely.box(0, 0, 30, 30))


@st.composite
def placements(draw, k_max: int = 12, snap: float = 5.0):
    k = draw(st.integers(1, k_max))
    rows = []
    for _ in range(k):
        if draw(st.booleans()):
            x = draw(st.integers(-12, 12)) * snap
            y = draw(st.integers(-12, 12)) * snap
            a = draw(st.sampled_from([0.0, 0.5, 1.0, 1.5])) * np.pi
        else:
            x = draw(st.floats(-60, 60))
            y = draw(st.floats(-60, 60))
            a = draw(st.floats(0, 2 * np.pi))
        rows.append((x, y, a))
    return np.array(rows, float)
