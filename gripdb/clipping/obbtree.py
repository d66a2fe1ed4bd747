"""The paper's 3-D OBBTree reference (VTK), kept for the benchmark only -- it is NOT exact.

The paper (reference/gripping-points-via-polygon-clipping.md, §1, §4.1, Fig. 1, Table 2)
first used "a 3D collision detection based on a Oriented Bounding Box Tree (OBBTree) from the
vtk library" to find the jaw ∩ face contact and dropped it: fast (~0.036 ms per position) but
right in only ~30 % of the positions -- fine for simple shapes, "unsatisfying or no output at
all for concave shapes containing holes".  It stays in Table 2 as a reference for speed.  This
backend re-creates that method with VTK's own OBB-tree collision filter so ``gripdb bench``
can put it beside the clipping backends.

What it computes
----------------
1. The face is its own mesh, ``region.triangles``, laid at ``z = 0`` as a ``vtkPolyData``
   (shifted by its bounding-box centre, because VTK writes contact points in float32).
2. The jaw becomes a 3-D finger *pad* (as ``samples/jaw_20x30.stl`` is): the jaw polygon
   triangulated (manifold3d's ear clipper) as the caps just below and above the face, plus two triangles
   per side wall.  The pad is placed by handing VTK the placement as a 4×4 matrix
   (``SetMatrix(1, …)``): the gripper is moved, the meshes are not rebuilt.
3. ``vtkCollisionDetectionFilter`` (all contacts) builds one ``vtkOBBTree`` per input and
   runs ``vtkOBBTree::IntersectWithOBBTree``: OBB–OBB overlap tests down both trees, then a
   triangle–triangle test on the cells of overlapping leaves.  Its outputs are the contacting
   cell pairs and, per pair, one *contact line* (two points).  Here the lines are where the
   pad's side walls cut the face triangles: pieces of the jaw's outline lying on the face.
4. The contact lines are joined end to end into polylines -- what ``vtkCleanPolyData`` +
   ``vtkStripper`` do, done here in numpy because that is faster than the two extra VTK
   filters and gives the same chains -- and every polyline is closed by the straight chord
   from its last point back to its first.  The result is the sum of the absolute shoelace
   areas of those closed polylines.
5. No contact lines ("no output") gives **0.0**, never NaN: that is what the 3-D method
   reports, whether the jaw is off the face or covers all of it.

Why it deviates from the exact area
-----------------------------------
The contact lines only see the jaw's outline, never the face's outline inside the jaw, so:

* exact (up to float32 contact points) when the jaw lies wholly on the face -- a closed loop,
  the jaw itself -- and when the face boundary inside the jaw is one straight segment (the
  chord is that segment);
* wrong when a face corner, a curved edge or a concave notch lies inside the jaw (the chord
  cuts across it), when a hole lies wholly inside the jaw (no line sees it: it is not
  subtracted), when the jaw covers the whole face (no lines: 0.0), and when several chains
  have to be connected to each other rather than closed one by one;
* wrong where VTK itself drops contact lines: ``IntersectPolygonWithPolygon`` keeps only the
  first two intersection points of a cell pair and may return the same point twice, so on
  long sliver triangles (fans to a hole) pieces of the outline go missing, and the chains
  fall apart into collinear pieces of area 0.

Why not the coplanar setup (a flat jaw on the face)?  It was tried: for coplanar triangles
VTK's test only reports a contact when at least two edges of the face triangle hit the jaw
triangle's bounding box and two edges properly cross, so a jaw lying inside the face gives no
output at all; its contact lines are chords inside triangle pairs that do not chain into an
outline.  It was right on 0 / 2.5 / 15 % of the benchmark's positions on samples/object_1..3
(mostly positions whose exact area is 0), against 88 / 7 / 22 % for the pad.
``vtkIntersectionPolyDataFilter`` / ``vtkBooleanOperationPolyDataFilter`` (also OBB-tree
based) need closed surfaces and drop coplanar triangle pairs as well, so the collision filter
with a pad is the closest one gets to "the 3D intersection detection from the OBBTree vtk
method" with a planar face.
"""

from __future__ import annotations

import numpy as np

from ..geometry import Region, signed_area
from .base import ClippingBackend

INSTALL_HINT = "needs VTK: pip install -e '.[reference]'"
#: the pad reaches this far below / above the face, in jaw sizes.  Unequal on purpose: a wall
#: triangle's diagonal crosses z = 0 at below / (below + above) of the jaw edge (here 0.124);
#: at 1/2 it would cross where the edge meets the face's boundary whenever the jaw is centred
#: on a straight boundary (grid placements often are), VTK then finds that point twice and
#: drops the contact line.
PAD_BELOW = 0.0371
PAD_ABOVE = 0.2629


def _vtk():
    """The VTK classes used here, imported on first use (gripdb works without VTK)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkCommonMath import vtkMatrix4x4
    from vtkmodules.vtkFiltersModeling import vtkCollisionDetectionFilter

    return {
        "numpy_to_vtk": numpy_to_vtk, "numpy_to_vtkIdTypeArray": numpy_to_vtkIdTypeArray,
        "vtk_to_numpy": vtk_to_numpy, "vtkPoints": vtkPoints, "vtkCellArray": vtkCellArray,
        "vtkPolyData": vtkPolyData, "vtkMatrix4x4": vtkMatrix4x4,
        "vtkCollisionDetectionFilter": vtkCollisionDetectionFilter,
    }


def _polydata(v, points: np.ndarray, triangles: np.ndarray):
    """``vtkPolyData`` of triangles: ``points`` (n, 3), ``triangles`` (t, 3) indices."""
    pts = v["vtkPoints"]()
    pts.SetDataTypeToDouble()
    pts.SetData(v["numpy_to_vtk"](np.ascontiguousarray(points, dtype=np.float64), deep=True))
    t = len(triangles)
    offsets = np.arange(0, 3 * t + 1, 3, dtype=np.int64)
    conn = np.ascontiguousarray(triangles, dtype=np.int64).ravel()
    cells = v["vtkCellArray"]()
    cells.SetData(v["numpy_to_vtkIdTypeArray"](offsets, deep=True),
                  v["numpy_to_vtkIdTypeArray"](conn, deep=True))
    pd = v["vtkPolyData"]()
    pd.SetPoints(pts)
    pd.SetPolys(cells)
    return pd


def _face_triangles(region: Region) -> np.ndarray:
    """The face's own mesh triangles ``(t, 3, 2)``; the rings triangulated if it has none."""
    if region.triangles is not None and len(region.triangles):
        return np.asarray(region.triangles, dtype=np.float64).reshape(-1, 3, 2)
    if not region.rings:
        return np.zeros((0, 3, 2))
    import manifold3d as m3d

    rings = [np.asarray(r, dtype=np.float64) for r in region.rings]
    pts = np.concatenate(rings)
    idx = np.asarray(m3d.triangulate(rings)).reshape(-1, 3)
    return pts[idx]


def _pad(jaw: np.ndarray, below: float, above: float) -> tuple[np.ndarray, np.ndarray]:
    """The jaw as a closed prism ``-below <= z <= above``: points (2m, 3), triangles (t, 3)."""
    import manifold3d as m3d

    jaw = np.asarray(jaw, dtype=np.float64)
    m = len(jaw)
    cap = np.asarray(m3d.triangulate([jaw])).reshape(-1, 3)
    pts = np.concatenate([np.c_[jaw, np.full(m, -below)], np.c_[jaw, np.full(m, above)]])
    i = np.arange(m)
    j = (i + 1) % m
    walls = np.concatenate([np.stack([i, j, j + m], 1), np.stack([i, j + m, i + m], 1)])
    return pts, np.concatenate([cap[:, ::-1], cap + m, walls])


def _chain_area(segments: np.ndarray, tol: float) -> float:
    """Join segments ``(n, 2, 2)`` at shared end points (within ``tol``) into polylines,
    close each by its chord and sum the absolute shoelace areas."""
    from scipy.spatial import cKDTree

    pts = segments.reshape(-1, 2)
    if len(pts) == 0:
        return 0.0
    # merge end points closer than tol (VTK's contact points are float32): label = smallest
    # index of the cluster, propagated over the close pairs
    label = np.arange(len(pts))
    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    while len(pairs):
        lo = np.minimum(label[pairs[:, 0]], label[pairs[:, 1]])
        if (label[pairs[:, 0]] == lo).all() and (label[pairs[:, 1]] == lo).all():
            break
        np.minimum.at(label, pairs[:, 0], lo)
        np.minimum.at(label, pairs[:, 1], lo)
    edges = label.reshape(-1, 2)
    edges = edges[edges[:, 0] != edges[:, 1]]
    adj: dict[int, set[int]] = {}
    for a, b in edges.tolist():
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    total = 0.0
    # open chains from their ends first, then the closed loops left over
    for start in sorted(adj, key=lambda n: len(adj[n]) % 2 == 0):
        while adj[start]:
            chain = [start]
            cur = start
            while adj[cur]:
                nxt = adj[cur].pop()
                adj[nxt].discard(cur)
                chain.append(nxt)
                cur = nxt
            if len(chain) >= 3:
                total += abs(signed_area(pts[chain]))
    return total


class ObbTreeBackend(ClippingBackend):
    """VTK ``vtkCollisionDetectionFilter`` (two ``vtkOBBTree``) between the face mesh and a
    jaw pad; the area of the contact lines chained and closed.  See the module docstring.

    It gives no contact-patch moments: its closed contact lines are not the patch, so it
    keeps the base class's :meth:`~gripdb.clipping.base.ClippingBackend.patch_moments`,
    which raises :class:`~gripdb.clipping.base.MomentsUnavailable`
    (:func:`~gripdb.clipping.base.has_patch_moments` is False); a run with this backend
    takes its moments from the ``fast`` backend."""

    name = "obbtree"
    description = ("the paper's 3-D OBBTree reference (VTK collision filter, contact lines "
                   "closed to polygons); not exact, for the benchmark only")
    exact = False
    slow = True

    requires = ("vtk", "manifold3d")

    def missing(self) -> str | None:
        try:
            _vtk()
        except ImportError:
            return INSTALL_HINT
        return None

    def overlap_areas(self, region: Region, jaw: np.ndarray, placements: np.ndarray) -> np.ndarray:
        placements = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(placements))
        tris = _face_triangles(region)
        if len(tris) == 0 or len(placements) == 0:
            return out
        v = _vtk()
        jaw = np.asarray(jaw, dtype=np.float64)
        lo, hi = tris.reshape(-1, 2).min(axis=0), tris.reshape(-1, 2).max(axis=0)
        centre = 0.5 * (lo + hi)
        jaw_size = float(np.ptp(jaw, axis=0).max())
        scale = max(float((hi - lo).max()), jaw_size, 1.0)
        face_pts = np.zeros((3 * len(tris), 3))
        face_pts[:, :2] = tris.reshape(-1, 2) - centre
        face = _polydata(v, face_pts, np.arange(3 * len(tris)).reshape(-1, 3))
        size = max(jaw_size, 1e-9)
        pad = _polydata(v, *_pad(jaw, PAD_BELOW * size, PAD_ABOVE * size))

        filt = v["vtkCollisionDetectionFilter"]()
        filt.SetInputData(0, face)
        filt.SetInputData(1, pad)
        m_face, m_jaw = v["vtkMatrix4x4"](), v["vtkMatrix4x4"]()
        filt.SetMatrix(0, m_face)
        filt.SetMatrix(1, m_jaw)
        filt.SetCollisionModeToAllContacts()
        filt.GenerateScalarsOff()
        to_np = v["vtk_to_numpy"]
        tol = 1e-6 * scale  # merge distance for contact-line end points (float32 output)
        for k, (x, y, a) in enumerate(placements):
            c, s = np.cos(a), np.sin(a)
            m_jaw.SetElement(0, 0, c)
            m_jaw.SetElement(0, 1, -s)
            m_jaw.SetElement(1, 0, s)
            m_jaw.SetElement(1, 1, c)
            m_jaw.SetElement(0, 3, x - centre[0])
            m_jaw.SetElement(1, 3, y - centre[1])
            m_jaw.Modified()
            filt.Update()
            contacts = filt.GetContactsOutput()
            lines = contacts.GetLines()
            if contacts.GetNumberOfPoints() == 0 or lines is None or lines.GetNumberOfCells() == 0:
                continue  # no output: 0.0
            pts = to_np(contacts.GetPoints().GetData()).astype(np.float64)[:, :2]
            seg = to_np(lines.GetConnectivityArray()).reshape(-1, 2)
            out[k] = _chain_area(pts[seg], tol)
        return out
