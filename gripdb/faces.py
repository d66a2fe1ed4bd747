"""Face clustering: connected coplanar triangles → planar faces; coplanar faces → surfaces.

trimesh has ``Trimesh.facets``, but it leaves out single-triangle faces and groups by a
normal-angle test only; the paper needs every triangle of a face within a plane tolerance
and single-triangle faces too, so the grouping is done here (the loops over a large part's
millions of triangles compiled: :mod:`gripdb._meshkernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _meshkernel as _mk
from .geometry import cross3
from .mesh import Part
from .tolerances import DEFAULT, Tolerances


@dataclass
class PlanarFace:
    """One planar face: connected coplanar triangles.

    ``normal`` is the unit outward normal; the plane is ``normal · p = offset``.
    """

    index: int
    triangles: np.ndarray  # (t,) int64 triangle ids into Part.faces
    normal: np.ndarray  # (3,)
    offset: float
    area: float
    surface: int = -1


@dataclass
class Surface:
    """A gripping surface: the planar faces that share one plane and one outward normal."""

    index: int
    faces: list[int]
    normal: np.ndarray
    offset: float
    area: float
    #: the B-rep face numbers (a STEP part's, 1-based) the surface is made of; None for a
    #: part read from a mesh file
    brep_faces: list[int] | None = None


def triangle_normals(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(n, 3)`` and areas ``(n,)`` of triangles ``(n, 3, 3)``."""
    cross = cross3(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    norm = np.linalg.norm(cross, axis=1)
    safe = np.where(norm > 0, norm, 1.0)
    return cross / safe[:, None], 0.5 * norm


def edge_adjacency(faces: np.ndarray) -> np.ndarray:
    """Pairs ``(p, 2)`` of triangles sharing an edge (by vertex index).

    On a non-manifold edge, the triangles around it are chained in sorted order.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if not len(faces):
        return np.zeros((0, 2), dtype=np.int64)
    # the directed edges in the order of a stable sort by (min, max) vertex, and where each
    # edge's run starts: one compiled counting sort (gripdb._meshkernel.edge_runs)
    order, bounds = _mk.edge_runs(faces, int(faces.max()) + 1)
    o = order // 3
    same = np.ones(max(len(o) - 1, 0), dtype=bool)
    same[bounds[1:-1] - 1] = False  # (each run's last edge and the next run's first)
    return np.stack([o[:-1][same], o[1:][same]], axis=1)


def _plane_fit(normals, areas, tris):
    n = (normals * areas[:, None]).sum(axis=0)
    n /= np.linalg.norm(n)
    d = float(np.mean(tris.reshape(-1, 3) @ n))
    return n, d


class PlaneClusterer:
    """The built-in clustering stage (``--clusterer plane``), a :class:`gripdb.stages.Clusterer`."""

    name = "plane"
    description = "connected triangles within a plane tolerance of each other (single triangles too)"

    def cluster(self, part: Part, tol: Tolerances = DEFAULT) -> list[PlanarFace]:
        verts = np.ascontiguousarray(part.vertices, dtype=np.float64)
        tri_vs = np.ascontiguousarray(part.faces, dtype=np.int64)
        # (compiled, as triangle_normals computes them: the corners of 2 M triangles
        # gathered into one array were 144 MB and a tenth of the clustering's time)
        normals, areas = _mk.triangle_normals(verts, tri_vs)
        ptol = tol.plane_tol(part.diagonal)
        cos_max = np.cos(np.radians(tol.coplanar_angle_deg))
        adj = part.edge_pairs
        if adj is None or len(adj) * 2 != 3 * len(part.faces):  # (not known, or stale)
            adj = edge_adjacency(tri_vs)
        # the neighbours that are coplanar, then their connected groups: compiled, one pass
        # each (in numpy, in blocks of pairs, gathering each pair's corners and normals,
        # then scipy's connected components, were most of a large part's clustering)
        adj = np.ascontiguousarray(adj, dtype=np.int64).reshape(-1, 2)
        links = adj[_mk.coplanar_pairs(verts, tri_vs, normals, adj, float(cos_max), float(ptol))]
        i, j = links[:, 0], links[:, 1]
        n_groups, labels = _mk.components(len(tri_vs), links)
        order, bounds = _mk.group_order(labels, n_groups)
        # every group's plane, area and flatness in one compiled pass (a numpy fit per
        # group gathered each one's corners: a third of a large part's clustering)
        fit_n, fit_d, _, flat = _mk.plane_fits(verts, tri_vs, normals, areas, order, bounds,
                                                   float(ptol))
        tris = None  # every triangle's corners: only if some group is curved

        faces: list[PlanarFace] = []
        for g in range(n_groups):
            grp = order[bounds[g]:bounds[g + 1]]  # (increasing)
            if flat[g]:
                # (the area summed as numpy sums it: faces of one area are ordered as before)
                faces.append(PlanarFace(len(faces), grp, fit_n[g], float(fit_d[g]), float(areas[grp].sum())))
                continue
            if tris is None:
                tris = part.triangles
            for sub in self._split_if_curved(grp, tris, normals, areas, adj_pairs=(i, j), ptol=ptol):
                nrm, off = _plane_fit(normals[sub], areas[sub], tris[sub])
                faces.append(PlanarFace(len(faces), np.sort(sub), nrm, off, float(areas[sub].sum())))
        # largest first, so face numbers are stable and meaningful
        faces.sort(key=lambda f: (-f.area, int(f.triangles[0])))
        for k, f in enumerate(faces):
            f.index = k
        return faces

    @staticmethod
    def _split_if_curved(group, tris, normals, areas, adj_pairs, ptol):
        """A chain of nearly coplanar triangles can drift (a finely tessellated cylinder):
        when the group does not fit one plane, grow faces from the largest triangle against
        that triangle's own plane instead."""
        if len(group) == 1:
            return [group]
        n, d = _plane_fit(normals[group], areas[group], tris[group])
        if np.abs(tris[group].reshape(-1, 3) @ n - d).max() <= ptol:
            return [group]
        members = set(group.tolist())
        nbrs: dict[int, list[int]] = {t: [] for t in members}
        for a, b in zip(*adj_pairs, strict=True):
            a, b = int(a), int(b)
            if a in members:
                nbrs[a].append(b)
                nbrs[b].append(a)
        left = set(members)
        out = []
        for seed in sorted(members, key=lambda t: -areas[t]):
            if seed not in left:
                continue
            sn, sd = normals[seed], float(normals[seed] @ tris[seed, 0])
            face, stack = [seed], [seed]
            left.discard(seed)
            while stack:
                t = stack.pop()
                for u in nbrs[t]:
                    if u in left and np.abs(tris[u] @ sn - sd).max() <= ptol:
                        left.discard(u)
                        face.append(u)
                        stack.append(u)
            out.append(np.array(face, dtype=np.int64))
        return out


#: alias kept for plugins written against 0.1
Clusterer = PlaneClusterer


def group_surfaces(
    part: Part, faces: list[PlanarFace], tol: Tolerances = DEFAULT
) -> list[Surface]:
    """Faces in one plane with one outward normal form a surface (a jaw bridging a slot
    touches both sides).  Sets ``face.surface``; surfaces are numbered largest first.

    Greedy, largest face first: a face joins the surface of a larger face when its normal is
    within the coplanar angle and all its corners lie within the plane tolerance of that
    face's plane.
    """
    from scipy.spatial import cKDTree

    if not faces:
        return []
    ptol = tol.plane_tol(part.diagonal)
    cos_max = np.cos(np.radians(tol.coplanar_angle_deg))
    chord = 2 * np.sin(np.radians(tol.coplanar_angle_deg) / 2)
    verts, tri_vs = part.vertices, part.faces  # (corners gathered per face: not all of them)
    order = sorted(range(len(faces)), key=lambda k: -faces[k].area)
    normals = np.array([faces[k].normal for k in order])
    offsets = np.array([faces[k].offset for k in order])
    # near-coplanar candidates through a k-d tree over (normal, scaled offset): the offset
    # is scaled so that the plane tolerance weighs like the angle tolerance
    pts = np.column_stack([normals, offsets * (chord / max(2 * ptol, 1e-300))])
    cand_pairs = cKDTree(pts).query_pairs(chord * np.sqrt(2), output_type="ndarray")
    nbrs: dict[int, list[int]] = {}
    for a, b in cand_pairs:
        lo, hi = (a, b) if a < b else (b, a)
        nbrs.setdefault(int(lo), []).append(int(hi))
    assigned = np.full(len(order), -1)
    groups: list[list[int]] = []
    for i in range(len(order)):
        if assigned[i] >= 0:
            continue
        n_i, d_i = normals[i], offsets[i]
        members = [i]
        for c in sorted(nbrs.get(i, ())):
            if assigned[c] >= 0 or normals[c] @ n_i < cos_max:
                continue
            corners = verts[tri_vs[faces[order[c]].triangles]].reshape(-1, 3)
            if np.abs(corners @ n_i - d_i).max() <= ptol:
                members.append(c)
        assigned[members] = len(groups)
        groups.append([order[m] for m in members])
    surfaces = []
    for members in groups:
        ar = np.array([faces[m].area for m in members])
        nrm = (np.array([faces[m].normal for m in members]) * ar[:, None]).sum(axis=0)
        nrm /= np.linalg.norm(nrm)
        surfaces.append(Surface(-1, sorted(members), nrm, 0.0, float(ar.sum())))
    # each surface's offset: the mean height of its corners along its normal, all surfaces
    # in one compiled pass (gathering each one's corners was most of this function's time)
    tri_ids = [faces[m].triangles for members in groups for m in members]
    sizes = [sum(len(faces[m].triangles) for m in members) for members in groups]
    offsets = _mk.mean_heights(np.ascontiguousarray(verts, dtype=np.float64),
                               np.ascontiguousarray(tri_vs, dtype=np.int64),
                               np.concatenate(tri_ids).astype(np.int64, copy=False),
                               np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                               np.array([s.normal for s in surfaces]).reshape(-1, 3))
    for s, off in zip(surfaces, offsets.tolist(), strict=True):
        s.offset = off
    surfaces.sort(key=lambda s: (-s.area, s.faces[0]))
    for idx, s in enumerate(surfaces):
        s.index = idx
        for m in s.faces:
            faces[m].surface = idx
    return surfaces
