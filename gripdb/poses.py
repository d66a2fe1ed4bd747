"""Resting poses of a part on a table, and what they mean for a top-down grasp.

A part dropped onto a flat table comes to rest on a facet of its convex hull.  This module
finds those facets with the quasi-static model of Goldberg et al. ("Part pose statistics:
estimators and experiments", 1999), as trimesh's ``compute_stable_poses`` does:

- every hull facet is landed on first with a probability equal to the solid angle it
  subtends from the centre of mass (COM), over 4π (they sum to 1 over the hull);
- a facet is *stable* when the COM projects (along the facet's normal) inside it;
- the part rolls off an unstable facet about the boundary edge nearest to the COM's
  projection (among the edges the projection lies beyond, so every roll lowers the COM),
  onto the hull facet across that edge, and so on until a stable facet: the stable facets
  collect the probability of every facet that topples onto them.

Why our own code and not ``trimesh.poses.compute_stable_poses`` (which gives the same
probabilities, to 1e-11, on the samples, a box, wedges and a cylinder): (1) it needs
networkx, which is not a gripdb dependency; (2) its centre-of-mass sampling loop keeps
drawing until the COM is strictly inside the hull, so a COM on or outside it (an open
mesh's trimesh ``center_mass`` can be anywhere) never returns; (3) it works on the hull's
triangles and merges poses by rounding normals to 3 decimals, with Python loops over the
triangles (networkx graph).  Here hull triangles are merged into planar facets, the
toppling graph is acyclic by construction, the work is vectorized NumPy on scipy's Qhull
hull, and the result is the same, bit for bit, on every run.

Frames: a :class:`RestingPose` ``transform`` maps the part's frame to the table's: table
plane z = 0, up +z, the part above it touching it, the COM straight above the table
origin.  The grasp frame is that of :func:`gripdb.frames.grasp_frames` (approach along
+z of the grasp, ``z = -sinθ·e1 + cosθ·e2`` in face A's 2-D frame).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .errors import InputError, SettingsError
from .geometry import box, corner_sum, cross3, rows_change, unique_ids

#: neighbouring hull triangles whose normals differ by less than this (radians) are one
#: facet: Qhull leaves the triangles of a plane slightly apart when the input coordinates
#: are float32 (rotated CAD exports); the toppling model sends a split facet's
#: probability to the part of it under the COM anyway, so this only has to be small
COPLANAR_RAD = 1e-4
#: stable facets whose normals differ by less than this (radians) are one resting pose
SAME_POSE_RAD = 1e-3
#: the COM may lie this far beyond a facet's edge (× the hull's diagonal) for the facet
#: to still count as stable (rounding only; marginal poses are of measure zero)
_EDGE_EPS = 1e-9
#: a hull with a volume below this × diagonal³ is flat
_FLAT_REL = 1e-9


class PoseWarning(UserWarning):
    """Resting poses were computed, with an assumption the caller should know about."""


@dataclass(frozen=True, eq=False)
class RestingPose:
    """One way the part rests on a table.

    Attributes
    ----------
    index : int
        Rank: 0 is the most probable pose.
    probability : float
        Probability of coming to rest in this pose when dropped in a random orientation;
        the probabilities of the returned poses sum to 1.
    transform : (4, 4) float64
        Proper rigid transform from the part's frame to the table's frame (table z = 0,
        up +z): the part's lowest point is at z = 0 and its COM at x = y = 0.
    normal : (3,) float64
        Outward normal, in the part's frame, of the hull facet lying on the table
        (``transform`` turns it to (0, 0, -1)).
    center_mass : (3,) float64
        The centre of mass the poses were computed for, in the part's frame.
    com_source : str
        Where ``center_mass`` came from: ``"mesh"`` (the closed mesh's solid, uniform
        density), ``"hull"`` (the convex hull's solid: the mesh is open or has no volume;
        a :class:`PoseWarning` was issued) or ``"given"`` (the caller's ``center_mass``).
    """

    index: int
    probability: float
    transform: np.ndarray
    normal: np.ndarray
    center_mass: np.ndarray
    com_source: str

    def __post_init__(self):
        for name in ("transform", "normal", "center_mass"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def rotation(self) -> np.ndarray:
        """``(3, 3)`` rotation part of :attr:`transform`."""
        return self.transform[:3, :3]


# ---------------------------------------------------------------------------- stable poses


def stable_poses(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    center_mass: np.ndarray | None = None,
    sigma: float = 0.0,
    n_samples: int = 32,
    threshold: float = 1e-3,
    seed: int = 0,
    closed: bool | None = None,
    solid_centroid: np.ndarray | None = None,
    notes: list[str] | None = None,
) -> list[RestingPose]:
    """Stable resting poses of a part on a horizontal table, most probable first.

    Parameters
    ----------
    vertices : (n, 3) float
        Mesh vertices, in the part's frame (gripdb: millimetres).
    faces : (f, 3) int
        Vertex indices of the triangles.
    center_mass : (3,) float, optional
        The part's centre of mass.  By default the centroid of the solid the closed mesh
        bounds (uniform density).  For an open (not watertight or inconsistently wound)
        mesh the centroid of its convex hull's solid is used instead, with a
        :class:`PoseWarning`; the poses' ``com_source`` is then ``"hull"``.
    sigma : float
        Standard deviation (part units) of an uncertain centre of mass: when > 0, the
        probabilities are averaged over ``n_samples`` centres drawn from an isotropic
        normal distribution around ``center_mass`` (inside the hull only), with a fixed
        ``seed``, so the result is still deterministic.  0 (the default): no sampling.
    n_samples : int
        Number of sampled centres of mass when ``sigma > 0``.
    threshold : float
        Poses with a probability below this are dropped and the rest renormalized to sum
        to 1 (if every pose is below it, all are kept).
    seed : int
        Seed of the sampling when ``sigma > 0``.
    closed : bool, optional
        Whether the mesh is closed (every edge used twice, once each way round), when the
        caller knows it (:attr:`gripdb.mesh.Part.closed`); by default it is checked here.
    solid_centroid : (3,) float, optional
        The closed mesh's solid centroid, when the caller has it already (the centre of
        mass of :func:`gripdb.security.mass_properties`, which is ``None`` for a mesh
        enclosing no volume): the default centre of mass is then not integrated a second
        time.  Ignored for a mesh that is not closed; checked to lie strictly inside the
        convex hull, as the one computed here is.
    notes : list of str, optional
        Where what the poses had to assume (the hull's centroid for an open mesh) is
        appended instead of a :class:`PoseWarning`: a caller on a thread of its own needs
        it, as ``warnings.catch_warnings`` changes process-wide state.

    Returns
    -------
    list of RestingPose
        At least one pose; ``index`` is the rank, probabilities descending, summing to 1.
        Every pose rests on a facet of the convex hull (never on an edge or a vertex).

    Raises
    ------
    InputError
        The mesh is empty, has non-finite coordinates or bad indices, or is flat (its
        convex hull has no volume: it has no resting pose in this sense); a given
        ``center_mass`` outside the convex hull.
    SettingsError
        ``sigma``, ``n_samples`` or ``threshold`` out of range.
    """
    pts, tris, used = _check_mesh(vertices, faces)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise SettingsError(f"sigma must be a finite number >= 0, got {sigma!r}")
    if int(n_samples) < 1:
        raise SettingsError(f"n_samples must be at least 1, got {n_samples!r}")
    if not (0 <= threshold < 1):
        raise SettingsError(f"threshold must be in [0, 1), got {threshold!r}")

    hull = _Hull(pts[used])
    if center_mass is not None:
        com = np.asarray(center_mass, dtype=np.float64).reshape(-1)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise InputError("center_mass must be 3 finite coordinates")
        if not hull.strictly_inside(com[None])[0]:
            raise InputError(
                "center_mass lies outside the part's convex hull (or on it): "
                "a rigid part's centre of mass is always inside",
            )
        source = "given"
    else:
        com, source = _mesh_com(pts, tris, hull, closed, used, solid_centroid, notes)

    if sigma > 0:
        coms = _sample_coms(com, sigma, int(n_samples), hull, seed)
        prob = np.zeros(hull.n_facets)
        for c in coms:
            prob += hull.sink_probabilities(c)
        prob /= len(coms)
    else:
        prob = hull.sink_probabilities(com)

    stable = np.flatnonzero(prob > 0)
    stable, prob = _merge_same_poses(hull.facet_normal[stable], stable, prob[stable])
    total = prob.sum()
    prob = prob / total
    keep = prob >= threshold
    if keep.any():
        stable, prob = stable[keep], prob[keep]
        prob = prob / prob.sum()
    # most probable first; ties (symmetric parts) in the hull's own facet order
    order = np.lexsort((stable, -prob))
    out = []
    for rank, i in enumerate(order):
        normal = hull.facet_normal[stable[i]]
        out.append(
            RestingPose(
                index=rank,
                probability=float(prob[i]),
                transform=_table_transform(normal, com, hull.points),
                normal=normal,
                center_mass=com,
                com_source=source,
            )
        )
    return out


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points, triangles, ids of the points the triangles use)``, checked."""
    pts = np.asarray(vertices, dtype=np.float64)
    tris = np.asarray(faces)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"vertices must be an (n, 3) array, got shape {pts.shape}")
    if tris.size == 0:
        raise InputError("the mesh has no triangles, so it has no resting pose")
    if tris.ndim != 2 or tris.shape[1] != 3 or not np.issubdtype(tris.dtype, np.integer):
        raise InputError(f"faces must be an (f, 3) integer array, got shape {tris.shape}")
    tris = tris.astype(np.int64, copy=False)
    if tris.min() < 0 or tris.max() >= len(pts):
        raise InputError(f"faces index vertices outside 0 … {len(pts) - 1}")
    used = unique_ids(tris)
    if not np.all(np.isfinite(pts[used])):
        raise InputError("the mesh has non-finite vertex coordinates")
    return pts, tris, used


class _Hull:
    """The convex hull as planar facets, with what the toppling model needs."""

    def __init__(self, points: np.ndarray):
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import ConvexHull, QhullError

        lo, hi = box(points)
        self.diagonal = float(np.linalg.norm(hi - lo))
        flat = InputError(
            "the part is flat (its convex hull has no volume), so it has no resting pose",
        )
        if len(points) < 4 or self.diagonal == 0:
            raise flat
        try:
            hull = ConvexHull(points)
        except QhullError as exc:
            raise flat from exc
        if hull.volume <= _FLAT_REL * self.diagonal**3:
            raise flat
        self.points = hull.points[hull.vertices]
        # simplices renumbered onto self.points
        remap = np.full(len(hull.points), -1, dtype=np.int64)
        remap[hull.vertices] = np.arange(len(hull.vertices))
        simp = remap[hull.simplices]
        tri_n = hull.equations[:, :3]
        m = len(simp)
        corners = self.points[simp]  # (m, 3, 3)
        area = 0.5 * np.linalg.norm(
            np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
        )

        # facets: connected groups of neighbouring, (nearly) coplanar triangles
        owner = np.repeat(np.arange(m), 3)
        other = hull.neighbors.reshape(-1)
        same = np.einsum("ij,ij->i", tri_n[owner], tri_n[other]) > np.cos(COPLANAR_RAD)
        graph = coo_matrix((np.ones(same.sum()), (owner[same], other[same])), shape=(m, m))
        n_facets, label = connected_components(graph, directed=False)
        self.n_facets = int(n_facets)
        self.tri_facet = label
        self.tri_corners = corners
        normal = np.zeros((n_facets, 3))
        np.add.at(normal, label, tri_n * area[:, None])
        self.facet_normal = normal / np.linalg.norm(normal, axis=1, keepdims=True)
        # supporting plane of each facet: n·x = offset at its outermost vertex
        corner_h = np.einsum("mkj,mj->mk", corners, self.facet_normal[label])
        self.facet_offset = np.full(n_facets, -np.inf)
        np.maximum.at(self.facet_offset, label, corner_h.max(axis=1))
        self.equations = hull.equations

        # boundary edges of each facet: triangle edges whose neighbour is in another facet;
        # scipy's neighbors[i, k] lies across the edge opposite vertex k
        k = np.tile(np.arange(3), m)
        boundary = label[owner] != label[other]
        i, k = owner[boundary], k[boundary]
        a = corners[i, (k + 1) % 3]
        b = corners[i, (k + 2) % 3]
        w = corners[i, k]
        fac = label[i]
        out = np.cross(b - a, self.facet_normal[fac])
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        out *= np.where(np.einsum("ij,ij->i", w - a, out) > 0, -1.0, 1.0)[:, None]
        self.edge_facet = fac
        self.edge_a, self.edge_b, self.edge_out = a, b, out
        self.edge_across = label[other[boundary]]

    def centroid(self) -> np.ndarray:
        """Centroid of the hull's solid (uniform density): cones from an inner point."""
        ref = self.points.mean(axis=0)
        v = self.tri_corners - ref
        vol = np.abs(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])))
        return ref + (vol[:, None] * v.sum(axis=1)).sum(axis=0) / (4.0 * vol.sum())

    def strictly_inside(self, points: np.ndarray) -> np.ndarray:
        """``(q,)`` bool: each point is inside the hull, off its boundary."""
        eps = _EDGE_EPS * self.diagonal
        dist = points @ self.equations[:, :3].T + self.equations[:, 3]
        return np.all(dist < -eps, axis=1)

    def sink_probabilities(self, com: np.ndarray) -> np.ndarray:
        """``(n_facets,)`` probability of coming to rest on each facet (0 if unstable)."""
        # first contact: solid angle of each hull triangle seen from the COM
        v = self.tri_corners - com
        la = np.linalg.norm(v, axis=2)
        a, b, c = v[:, 0], v[:, 1], v[:, 2]
        triple = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
        den = (
            la[:, 0] * la[:, 1] * la[:, 2]
            + np.einsum("ij,ij->i", a, b) * la[:, 2]
            + np.einsum("ij,ij->i", a, c) * la[:, 1]
            + np.einsum("ij,ij->i", b, c) * la[:, 0]
        )
        omega = 2.0 * np.arctan2(triple, den)
        first = np.bincount(self.tri_facet, weights=omega, minlength=self.n_facets)
        first /= first.sum()

        # projection of the COM onto each facet's plane, and where it lies for each edge
        height = self.facet_offset - self.facet_normal @ com  # > 0 inside
        proj = com + height[:, None] * self.facet_normal
        p = proj[self.edge_facet]
        beyond = np.einsum("ij,ij->i", p - self.edge_a, self.edge_out)
        worst = np.full(self.n_facets, -np.inf)
        np.maximum.at(worst, self.edge_facet, beyond)
        stable = worst <= _EDGE_EPS * self.diagonal

        # an unstable facet rolls about the boundary edge nearest to the projection among
        # those it lies beyond (so the roll lowers the COM; when the nearest point is a
        # corner whose two edges it lies beyond, the one it lies farthest beyond)
        ab = self.edge_b - self.edge_a
        t = np.clip(np.einsum("ij,ij->i", p - self.edge_a, ab) / np.einsum("ij,ij->i", ab, ab),
                    0.0, 1.0)
        dist = np.linalg.norm(p - self.edge_a - t[:, None] * ab, axis=1)
        dist[beyond <= 0] = np.inf
        order = np.lexsort((-beyond, dist, self.edge_facet))
        fac_sorted = self.edge_facet[order]
        head = np.ones(len(order), dtype=bool)
        head[1:] = fac_sorted[1:] != fac_sorted[:-1]
        nxt = np.arange(self.n_facets)
        nxt[fac_sorted[head]] = self.edge_across[order[head]]
        nxt[stable] = np.flatnonzero(stable)
        # each roll lowers the COM (exactly so in exact arithmetic); a roll that does not,
        # by rounding, ends there: the graph has no cycles
        nxt = np.where(height[nxt] < height, nxt, np.arange(self.n_facets))
        for _ in range(64):  # pointer jumping: log2(facets) rounds
            jumped = nxt[nxt]
            if np.array_equal(jumped, nxt):
                break
            nxt = jumped
        return np.bincount(nxt, weights=first, minlength=self.n_facets)


def _mesh_com(pts: np.ndarray, tris: np.ndarray, hull: _Hull,
              closed: bool | None = None, used: np.ndarray | None = None,
              known: np.ndarray | None = None,
              notes: list[str] | None = None) -> tuple[np.ndarray, str]:
    """The closed mesh's solid centroid, or the hull's (with a warning) when it has none;
    ``closed``: whether the mesh is closed, if known (else :func:`_closed` tells);
    ``used``: the ids of the points ``tris`` uses, if known; ``known``: the solid
    centroid, if known (a 2 M-triangle part's integral is a second of work); ``notes``:
    where the warning goes instead, if given."""
    why = None
    if not (_closed(pts, tris) if closed is None else closed):
        why = "the mesh is not watertight (or not consistently wound)"
    else:
        com = (np.asarray(known, dtype=np.float64).reshape(3) if known is not None
               else _solid_centroid(pts, tris, hull.diagonal, used))
        if com is None:
            why = "the mesh encloses no volume"
        elif not hull.strictly_inside(com[None])[0]:
            why = "the mesh's centroid lies outside its convex hull"
        else:
            return com, "mesh"
    com = hull.centroid()
    note = f"{why}: resting poses use the centroid of its convex hull as the centre of mass"
    if notes is not None:
        notes.append(note)
    else:
        warnings.warn(note, PoseWarning, stacklevel=3)
    return com, "hull"


def _closed(pts: np.ndarray, tris: np.ndarray) -> bool:
    """Every edge is used by exactly two triangles, once in each direction (vertices that
    coincide exactly count as one)."""
    f = _same_points(pts)[tris]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    if len(f) == 0:
        return False
    n = np.int64(f.max() + 1)
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    key = np.sort(a * n + b)
    if np.any(key[1:] == key[:-1]):
        return False
    rev = b * n + a
    pos = np.searchsorted(key, rev)
    return bool(np.all((pos < len(key)) & (key[np.minimum(pos, len(key) - 1)] == rev)))


def _same_points(pts: np.ndarray) -> np.ndarray:
    """One id per distinct point of ``(n, 3)`` ``pts`` (exactly equal points share it):
    ``np.unique(pts, axis=0, return_inverse=True)[1]`` up to the numbering, by a sort of
    one 64-bit key per point (a row unique of a million points took seconds)."""
    pts = np.ascontiguousarray(pts, dtype=np.float64) + 0.0  # -0.0 and 0.0 are one point
    bits = pts.view(np.int64)
    with np.errstate(over="ignore"):
        h = bits[:, 0] * np.int64(-7046029254386353131) + bits[:, 1] * np.int64(1000000007) + bits[:, 2]
    order = np.argsort(h, kind="stable")
    srt = pts[order]
    new = np.ones(len(pts), dtype=bool)
    new[1:] = rows_change(srt)
    hs = h[order]
    if (new[1:] & (hs[1:] == hs[:-1])).any():  # two different points with one key
        return np.unique(pts, axis=0, return_inverse=True)[1].reshape(-1)
    ids = np.empty(len(pts), dtype=np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids


def _solid_centroid(pts: np.ndarray, tris: np.ndarray, diagonal: float,
                    used: np.ndarray | None = None) -> np.ndarray | None:
    """Centroid of the solid bounded by the triangles ``tris`` (indices into ``pts``,
    either winding); ``used``: the ids of the points they use, if known."""
    used_pts = pts[unique_ids(tris) if used is None else used]
    lo, hi = box(used_pts)
    ref = 0.5 * (lo + hi)
    # the corners' offsets from ref, subtracted per point before they are gathered per
    # corner (the same numbers; a large part's corners are 6x its points), gathered
    # _CENTROID_BLOCK triangles at a time (all at once they were the peak memory); the
    # sums are over the whole arrays, as before
    rel = pts - ref
    n = len(tris)
    det, moment = np.empty(n), np.empty((n, 3))
    for lo in range(0, n, _CENTROID_BLOCK):
        v = rel[tris[lo:lo + _CENTROID_BLOCK]]
        d = np.einsum("ij,ij->i", v[:, 0], cross3(v[:, 1], v[:, 2]))
        det[lo:lo + _CENTROID_BLOCK] = d
        np.multiply(d[:, None], corner_sum(v), out=moment[lo:lo + _CENTROID_BLOCK])
    vol6 = det.sum()
    if not abs(vol6) > 6 * _FLAT_REL * diagonal**3:
        return None
    return ref + moment.sum(axis=0) / (4.0 * vol6)


#: triangles gathered at a time by :func:`_solid_centroid`
_CENTROID_BLOCK = 200_000


def _sample_coms(com, sigma, n, hull: _Hull, seed) -> np.ndarray:
    rng = np.random.default_rng(seed)
    got: list[np.ndarray] = []
    count = 0
    for _ in range(100):
        draw = rng.normal(com, sigma, size=(n, 3))
        ok = draw[hull.strictly_inside(draw)]
        got.append(ok)
        count += len(ok)
        if count >= n:
            break
    if count < n:
        raise SettingsError(
            f"sigma={sigma:g} puts almost every sampled centre of mass outside the part",
            hint="use a smaller sigma",
        )
    return np.concatenate(got)[:n]


def _merge_same_poses(normals, facets, prob) -> tuple[np.ndarray, np.ndarray]:
    """Stable facets with (nearly) the same normal are one pose: the most probable one
    stands for all, with their probabilities summed."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    order = np.lexsort((facets, -prob))
    normals, facets, prob = normals[order], facets[order], prob[order]
    s = len(facets)
    pairs = cKDTree(normals).query_pairs(2 * np.sin(SAME_POSE_RAD / 2), output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(s, s))
    _, group = connected_components(graph, directed=False)
    first = np.full(group.max() + 1, s)
    np.minimum.at(first, group, np.arange(s))  # the most probable member of each group
    total = np.bincount(group, weights=prob)
    keep = np.sort(first)
    return facets[keep], total[group[keep]]


def _table_transform(normal: np.ndarray, com: np.ndarray, hull_points: np.ndarray) -> np.ndarray:
    """Rigid transform turning ``normal`` to (0, 0, -1) (the smallest rotation that does,
    or that one after a half turn about x for upward normals, which keeps it well
    conditioned), with the lowest hull point at z = 0 and the COM above the origin."""
    n = normal / np.linalg.norm(normal)
    flip = np.eye(3)
    if n[2] > 0:
        flip = np.diag([1.0, -1.0, -1.0])
        n = flip @ n
    target = np.array([0.0, 0.0, -1.0])
    v = np.cross(n, target)
    c = float(n @ target)  # >= 0 here
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    rot = (np.eye(3) + vx + vx @ vx / (1.0 + c)) @ flip
    out = np.eye(4)
    out[:3, :3] = rot
    com_t = rot @ com
    out[:3, 3] = (-com_t[0], -com_t[1], -(hull_points @ rot[2]).min())
    return out


# ------------------------------------------------------------------ using a resting pose


def down_in_part(pose: RestingPose) -> np.ndarray:
    """The table's down direction (0, 0, -1), in the part's frame: ``(3,)`` unit vector."""
    return -np.array(pose.transform[2, :3])


def topdown_angles(frame_a, down: np.ndarray, *, tol_deg: float = 1.0) -> float | None:
    """Placement angle θ of face A's grasps whose approach points most nearly straight down.

    A grasp at angle θ on the pair approaches along ``z = -sinθ·e1 + cosθ·e2``
    (:func:`gripdb.frames.grasp_frames`); the θ returned makes ``z`` the direction of
    ``down`` projected onto face A's plane, the in-plane direction closest to ``down``.

    Parameters
    ----------
    frame_a : gripdb.contours.Frame
        Face A's 2-D frame (``e1``, ``e2``, ``normal``, orthonormal).
    down : (3,) float
        Down direction in the part's frame (e.g. :func:`down_in_part`); any length.
    tol_deg : float
        Face A counts as horizontal when ``down`` is within this angle of its normal (or of
        the opposite direction).

    Returns
    -------
    float or None
        θ in [0, 2π) (radians), or None when face A's plane is horizontal in this pose:
        ``|down · normal| > cos(tol_deg)`` and no in-plane approach points down.
    """
    d = np.asarray(down, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    if abs(float(d @ np.asarray(frame_a.normal, dtype=np.float64))) > np.cos(np.radians(tol_deg)):
        return None
    a, b = float(d @ frame_a.e1), float(d @ frame_a.e2)
    theta = float(np.arctan2(-a, b)) % (2 * np.pi)
    return 0.0 if theta >= 2 * np.pi else theta


def approach_angle_deg(z_axes: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Angle (degrees) between each grasp's approach direction and ``down``.

    Parameters
    ----------
    z_axes : (k, 3) float
        Approach directions (the grasp frames' z axes), any length.
    down : (3,) float
        Down direction in the same frame, any length.

    Returns
    -------
    (k,) float
        0 for a grasp coming straight down, 90 for a horizontal one, 180 from below.
    """
    z = np.asarray(z_axes, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(down, dtype=np.float64).reshape(3)
    d = d / np.linalg.norm(d)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(z, d), axis=1), z @ d))


def above_table(points_part: np.ndarray, pose: RestingPose, tol: float = 1e-6) -> np.ndarray:
    """Whether all points of each grasp are on or above the table in ``pose``.

    Parameters
    ----------
    points_part : (k, p, 3) float
        ``p`` points per grasp (e.g. the 8 corners of each gripper body box), in the
        part's frame.
    pose : RestingPose
        The pose the part rests in.
    tol : float
        Points down to ``-tol`` below the table plane (part units) count as on it.

    Returns
    -------
    (k,) bool
    """
    pts = np.asarray(points_part, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise InputError(f"points_part must be a (k, p, 3) array, got shape {pts.shape}")
    z = pts @ pose.transform[2, :3] + pose.transform[2, 3]
    return np.all(z >= -tol, axis=1)


def pose_in_table(poses: np.ndarray, pose: RestingPose) -> np.ndarray:
    """Grasp poses ``(k, 4, 4)`` in the part's frame → ``(k, 4, 4)`` in the table's."""
    return np.matmul(pose.transform, np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4))
