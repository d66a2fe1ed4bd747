"""Build the sample meshes in ``samples/`` (deterministic; run from anywhere).

    python samples/make_samples.py

Writes, next to this script, binary STL files in millimetres:

* ``object_1.stl``  - block with a few through holes (most jaw placements fit);
* ``object_2.stl``  - perforated plate crowded with holes and slots (few fit);
* ``object_3.stl``  - non-convex plate with holes, its extrusion axis tilted, so that
  its grip faces are not axis-aligned (some fit);
* ``jaw_20x30.stl`` - the paper's finger pad, contact face 20 mm x 30 mm at z = 0
  facing -z, centred on the origin (u = x in [-10, 10], v = y in [-15, 15]).

The objects are in the spirit of the handling objects I-III of Section 4.1 of
``gripping-points-via-polygon-clipping`` (the paper gives no drawings to copy). See
``samples/README.md`` for dimensions and the intended grip pairs.

Only manifold3d (CSG) and trimesh (STL writer) are used; every output is watertight with
outward winding, and the same bytes come out on every run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from manifold3d import CrossSection, Manifold, OpType

HERE = Path(__file__).resolve().parent

#: Segments per full circle for every hole and slot end.
SEGMENTS = 32


# --------------------------------------------------------------------------- 2-D helpers


def rect(x0: float, y0: float, x1: float, y1: float) -> CrossSection:
    """Axis-aligned rectangle [x0, x1] x [y0, y1]."""
    return CrossSection.square((x1 - x0, y1 - y0)).translate((x0, y0))


def circle(x: float, y: float, d: float) -> CrossSection:
    """Circle of diameter ``d`` centred at (x, y), ``SEGMENTS`` sides."""
    return CrossSection.circle(d / 2.0, SEGMENTS).translate((x, y))


def slot(x0: float, y0: float, x1: float, y1: float, width: float) -> CrossSection:
    """Stadium slot ``width`` wide whose end-circle centres are (x0, y0) and (x1, y1)."""
    return CrossSection.batch_hull([circle(x0, y0, width), circle(x1, y1, width)])


def union(shapes: list[CrossSection]) -> CrossSection:
    """Union of several profiles in one boolean."""
    return CrossSection.batch_boolean(shapes, OpType.Add)


# --------------------------------------------------------------------------- objects


def object_1() -> Manifold:
    """Block 160 x 120 x 80 (x in [-80, 80], y in [-60, 60], z in [0, 80]) with three
    vertical through holes near three corners: D10 at (-70, -50) and (70, -50), D12 at
    (-70, 50).  The pattern is asymmetric, so a mirrored or turned face frame shows in
    where the grasps land."""
    block = Manifold.cube((160.0, 120.0, 80.0), center=True).translate((0.0, 0.0, 40.0))
    holes = [(-70.0, -50.0, 10.0), (70.0, -50.0, 10.0), (-70.0, 50.0, 12.0)]
    for x, y, d in holes:
        # 2 mm longer than the block on each side, so the cut is clean.
        drill = Manifold.cylinder(84.0, d / 2.0, circular_segments=SEGMENTS)
        block = block - drill.translate((x, y, -2.0))
    return block


def object_2() -> Manifold:
    """Perforated plate 120 x 80 x 10 (x in [-60, 60], y in [-40, 40], z in [0, 10]):
    D5 holes on a 20 mm grid at x, y in {-30, -10, 10, 30} except (-10, -10) and
    (10, 10), and two 10 mm wide slots along y at x = -45 and x = 45 (end centres at
    y = -25 and y = 25, so 60 mm long overall).  The jaw fits fully only around the two
    missing holes (and diagonally across both of them)."""
    cuts = [
        circle(x, y, 5.0)
        for x in (-30.0, -10.0, 10.0, 30.0)
        for y in (-30.0, -10.0, 10.0, 30.0)
        if (x, y) not in {(-10.0, -10.0), (10.0, 10.0)}
    ]
    cuts += [slot(x, -25.0, x, 25.0, 10.0) for x in (-45.0, 45.0)]
    profile = rect(-60.0, -40.0, 60.0, 40.0) - union(cuts)
    return Manifold.extrude(profile, 10.0)


#: Object 3's tilt: rotation about the x axis by atan2(3, 4) = 36.87 deg, written with
#: exact entries (0.8, 0.6) so that round profile coordinates stay round in 3-D.
TILT = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 0.8, -0.6, 0.0],
    [0.0, 0.6, 0.8, 0.0],
]


def object_3() -> Manifold:
    """Non-convex plate 15 mm thick, then tilted.

    Profile (in its own x, y): rectangle [-70, 70] x [-50, 50] with an off-centre notch
    [-10, 30] x [0, 50] open to +y (a U with a 60 mm and a 40 mm arm), D20 hole at
    (10, -25), D10 holes at (-40, 25), (50, 30), (-50, -30), (50, -30), (-25, -30), and an
    8 mm slot along x from (-50, 0) to (-30, 0).  Extruded 15 mm along z, then rotated
    about the x axis by ``TILT``: the big faces get outward normals (0, -0.6, 0.8) and
    (0, 0.6, -0.8)."""
    cuts = [
        circle(10.0, -25.0, 20.0),
        circle(-40.0, 25.0, 10.0),
        circle(50.0, 30.0, 10.0),
        circle(-50.0, -30.0, 10.0),
        circle(50.0, -30.0, 10.0),
        circle(-25.0, -30.0, 10.0),
        slot(-50.0, 0.0, -30.0, 0.0, 8.0),
    ]
    profile = rect(-70.0, -50.0, 70.0, 50.0) - rect(-10.0, 0.0, 30.0, 50.0) - union(cuts)
    return Manifold.extrude(profile, 15.0).transform(TILT)


def jaw_20x30() -> Manifold:
    """Finger pad 20 x 30 x 8: x in [-10, 10], y in [-15, 15], z in [0, 8].  The contact
    face is the one at z = 0, outward normal (0, 0, -1); jaw u = x, v = y."""
    return Manifold.cube((20.0, 30.0, 8.0), center=True).translate((0.0, 0.0, 4.0))


# --------------------------------------------------------------------------- output


def to_trimesh(solid: Manifold) -> trimesh.Trimesh:
    """Manifold -> trimesh, vertices rounded to 1e-6 mm so that output is stable."""
    mesh = solid.to_mesh64()
    verts = np.round(np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], 6) + 0.0
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    tm = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    if not (tm.is_watertight and tm.is_winding_consistent and tm.volume > 0):
        raise RuntimeError("mesh is not a closed, outward-wound solid")
    return tm


def main() -> None:
    for name, build in [
        ("object_1", object_1),
        ("object_2", object_2),
        ("object_3", object_3),
        ("jaw_20x30", jaw_20x30),
    ]:
        tm = to_trimesh(build())
        path = HERE / f"{name}.stl"
        path.write_bytes(trimesh.exchange.stl.export_stl(tm))
        print(f"{path.name}: {len(tm.faces)} triangles, bounds {tm.bounds.tolist()}")


if __name__ == "__main__":
    main()
