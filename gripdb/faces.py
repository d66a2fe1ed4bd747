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
from .geometry import cross3, id_runs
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
                # (the area summed as numpy sums it: faces of one area are ordered as before;
                # a lone triangle's is its own, without a numpy call: most of a finely
                # tessellated part's groups are lone triangles)
                area = float(areas[grp].sum()) if len(grp) > 1 else float(areas[grp[0]])
                faces.append(PlanarFace(len(faces), grp, fit_n[g], float(fit_d[g]), area))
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
    face_areas = np.array([f.area for f in faces], dtype=np.float64)
    order = np.argsort(-face_areas, kind="stable")  # largest first; ties by face number
    normals = np.array([faces[k].normal for k in order], dtype=np.float64).reshape(-1, 3)
    offsets = np.array([faces[k].offset for k in order], dtype=np.float64)
    # near-coplanar candidates through a k-d tree over (normal, scaled offset): the offset
    # is scaled so that the plane tolerance weighs like the angle tolerance
    pts = np.column_stack([normals, offsets * (chord / max(2 * ptol, 1e-300))])
    cand_pairs = cKDTree(pts).query_pairs(chord * np.sqrt(2), output_type="ndarray")
    nbrs: dict[int, list[int]] = {}
    for a, b in cand_pairs.tolist():
        nbrs.setdefault(min(a, b), []).append(max(a, b))
    # greedy, largest face first; only faces with a candidate can gather others (a few
    # hundred of the counter plate's 55,369 faces: a loop over every face was most of
    # this function's time), every other face not gathered is a surface of its own
    assigned = np.zeros(len(order), dtype=bool)
    groups: list[list[int]] = []
    for i in sorted(nbrs):
        if assigned[i]:
            continue
        n_i, d_i = normals[i], offsets[i]
        members = [i]
        for c in sorted(nbrs[i]):
            if assigned[c] or normals[c] @ n_i < cos_max:
                continue
            corners = verts[tri_vs[faces[order[c]].triangles]].reshape(-1, 3)
            if np.abs(corners @ n_i - d_i).max() <= ptol:
                members.append(c)
        if len(members) > 1:
            assigned[members] = True
            groups.append([int(order[m]) for m in members])
    # the surfaces' normals and areas: each group of several faces as before, then the
    # faces alone on their plane all at once (area-weighted normal, renormalised)
    alone = order[~assigned]
    n_s = len(groups) + len(alone)
    s_normal = np.empty((n_s, 3))
    s_area = np.empty(n_s)
    for g, members in enumerate(groups):
        ar = np.array([faces[m].area for m in members])
        nrm = (np.array([faces[m].normal for m in members]) * ar[:, None]).sum(axis=0)
        s_normal[g] = nrm / np.linalg.norm(nrm)
        s_area[g] = ar.sum()
    # (+ 0.0: a sum turns a -0.0 component into +0.0, as the sum over one face did before)
    weighted = normals[~assigned] * face_areas[alone][:, None] + 0.0
    s_normal[len(groups):] = weighted / np.linalg.norm(weighted, axis=1)[:, None]
    s_area[len(groups):] = face_areas[alone]
    groups += [[k] for k in alone.tolist()]
    # each surface's offset: the mean height of its corners along its normal, all surfaces
    # in one compiled pass (gathering each one's corners was most of this function's time;
    # the heights summed in the members' greedy order, as before)
    s_offset = _mk.mean_heights(np.ascontiguousarray(verts, dtype=np.float64),
                                np.ascontiguousarray(tri_vs, dtype=np.int64),
                                *id_runs([faces[m].triangles for m in members] for members in groups), s_normal)
    # largest first, ties by the smallest face number
    rank = np.lexsort((np.fromiter(map(min, groups), dtype=np.int64, count=len(groups)), -s_area))
    surfaces = []
    s_offset, s_area = s_offset.tolist(), s_area.tolist()
    for idx, g in enumerate(rank.tolist()):
        members = groups[g] if len(groups[g]) == 1 else sorted(groups[g])
        surfaces.append(Surface(idx, members, s_normal[g], s_offset[g], s_area[g]))
        for m in members:
            faces[m].surface = idx
    return surfaces
