"""Face clustering: connected coplanar triangles → planar faces; coplanar faces → surfaces.

trimesh has ``Trimesh.facets``, but it leaves out single-triangle faces and groups by a
normal-angle test only; the paper needs every triangle of a face within a plane tolerance
and single-triangle faces too, so the grouping is done here (with scipy's connected
components doing the graph work).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .geometry import cross3, sort_keys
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
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    if not len(edges):
        return np.zeros((0, 2), dtype=np.int64)
    # the order of a lexsort by (first, second), from one int64 key: 3-5x faster
    n = int(edges.max()) + 1
    k, order = sort_keys(edges[:, 0] * np.int64(n) + edges[:, 1], n * n)
    o = owner[order]
    same = k[1:] == k[:-1]
    return np.stack([o[:-1][same], o[1:][same]], axis=1)


def _plane_fit(normals, areas, tris):
    n = (normals * areas[:, None]).sum(axis=0)
    n /= np.linalg.norm(n)
    d = float(np.mean(tris.reshape(-1, 3) @ n))
    return n, d


def _max3(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=1)`` of an ``(n, 3)`` array, column by column (the reduction over a
    length-3 axis is ~20x slower)."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _fit_flat(group, tris, normals, areas, ptol):
    """``_plane_fit`` of a group of triangles when every corner lies within ``ptol`` of
    the fitted plane (the test of :meth:`PlaneClusterer._split_if_curved`), else None."""
    corners = tris[group].reshape(-1, 3)
    n = (normals[group] * areas[group][:, None]).sum(axis=0)
    n /= np.linalg.norm(n)
    dist = corners @ n
    d = float(np.mean(dist))
    if len(group) == 1 or np.abs(dist - d).max() <= ptol:
        return n, d
    return None


#: triangle pairs checked at once by :meth:`PlaneClusterer.cluster` (bounds its temporaries)
_PAIR_BLOCK = 1 << 16


class PlaneClusterer:
    """The built-in clustering stage (``--clusterer plane``), a :class:`gripdb.stages.Clusterer`."""

    name = "plane"
    description = "connected triangles within a plane tolerance of each other (single triangles too)"

    def cluster(self, part: Part, tol: Tolerances = DEFAULT) -> list[PlanarFace]:
        tris = part.triangles
        normals, areas = triangle_normals(tris)
        ptol = tol.plane_tol(part.diagonal)
        cos_max = np.cos(np.radians(tol.coplanar_angle_deg))
        adj = part.edge_pairs
        if adj is None or len(adj) * 2 != 3 * len(part.faces):  # (not known, or stale)
            adj = edge_adjacency(part.faces)
        if len(adj):
            ok = np.empty(len(adj), dtype=bool)
            # each triangle's plane offset once (not once per pair it is in)
            offsets = np.einsum("ij,ij->i", normals, tris[:, 0])
            # in blocks of pairs, each pair's triangles and normals gathered once: a large
            # part's 3 M pairs' corners are 200 MB an array, and the peak memory was here
            for lo in range(0, len(adj), _PAIR_BLOCK):
                i, j = adj[lo:lo + _PAIR_BLOCK, 0], adj[lo:lo + _PAIR_BLOCK, 1]
                n_i, n_j, t_i, t_j = normals[i], normals[j], tris[i], tris[j]
                good = np.einsum("ij,ij->i", n_i, n_j) >= cos_max
                # every corner of one triangle within the tolerance of the other's plane
                d_i, d_j = offsets[i], offsets[j]
                dist_j = _max3(np.abs(np.einsum("ij,ikj->ik", n_i, t_j) - d_i[:, None]))
                dist_i = _max3(np.abs(np.einsum("ij,ikj->ik", n_j, t_i) - d_j[:, None]))
                ok[lo:lo + _PAIR_BLOCK] = good & (dist_i <= ptol) & (dist_j <= ptol)
            i, j = adj[ok, 0], adj[ok, 1]
        else:
            i = j = np.zeros(0, dtype=np.int64)
        n = len(tris)
        graph = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        ncomp, labels = connected_components(graph, directed=False)
        order = np.argsort(labels, kind="stable")
        splits = np.flatnonzero(np.diff(labels[order])) + 1
        groups = np.split(order, splits)

        faces: list[PlanarFace] = []
        for g in groups:
            fit = _fit_flat(g, tris, normals, areas, ptol)
            # (a group that fits one plane keeps that fit: the same numbers as fitting again)
            subs = [g] if fit else self._split_if_curved(g, tris, normals, areas, adj_pairs=(i, j), ptol=ptol)
            for sub in subs:
                nrm, off = fit or _plane_fit(normals[sub], areas[sub], tris[sub])
                faces.append(
                    PlanarFace(len(faces), np.sort(sub), nrm, off, float(areas[sub].sum()))
                )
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
        tri_ids = np.concatenate([faces[m].triangles for m in members])
        off = float(np.mean(verts[tri_vs[tri_ids]].reshape(-1, 3) @ nrm))
        surfaces.append(Surface(-1, sorted(members), nrm, off, float(ar.sum())))
    surfaces.sort(key=lambda s: (-s.area, s.faces[0]))
    for idx, s in enumerate(surfaces):
        s.index = idx
        for m in s.faces:
            faces[m].surface = idx
    return surfaces
