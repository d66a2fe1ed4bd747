"""The pipeline as a library: part → faces → surfaces → pairs → placements → overlaps.

``analyse_part`` does everything that depends on the part alone (stored once and reused
for every gripper); ``compute_grasps`` does one gripper × settings × backend run.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from . import _meshkernel as _mk
from .clipping.base import ClippingBackend, has_patch_moments
from .clipping.clipper import region_intersection_area, union_rings
from .collision import PartSolid, collision_mask
from .contours import Frame, projections_apart, regions_for, simplify_ring
from .errors import GripdbError, InputError, WorkerLost
from .faces import PlanarFace, Surface, group_surfaces
from .frames import grasp_frames
from .geometry import Region, id_runs, signed_area
from .grippers import Gripper
from .limits import Limits
from .limits import current as current_limits
from .mesh import Part
from .pairs import FacePair, find_pairs
from .placement import count_placements, estimate_placements, orientations, pair_job, project_region
from .pool import fork_map
from .poses import topdown_angles
from .results import PairOutcome, PartGeometry, RunResult
from .security import patch_columns
from .settings import AnalysisSettings, RunSettings
from .tolerances import CONTACT_TOL_FLOOR_MM, DEFAULT, Tolerances, jaw_allowance

#: penetration (mm) up to which a body touching the part counts as free (grazing)
COLLISION_TOL = 1e-3


def analyse_part(part: Part, registry, settings: AnalysisSettings = AnalysisSettings(),
                 before_contours: Callable[[list[FacePair], dict[int, tuple], list[Frame]], None] | None = None,
                 ) -> PartGeometry:
    """Faces, surfaces, contours and pairs of ``part`` (settings already validated: see
    :meth:`gripdb.settings.IngestPlan.validate`).

    ``before_contours(pairs, bounds, frames)``, if given, is called once the face pairs are known
    and before any contour is extracted (the costly part), with each paired surface's 2-D
    bounding box in its own frame (``bounds[i] = (xmin, ymin, xmax, ymax)``): a run's
    placements can be estimated, and refused, from them."""
    t0 = time.perf_counter()
    tol = settings.tolerances
    extractor = registry.get("contours", settings.contours)
    if part.brep is not None:  # a STEP part: the B-rep's planar faces, no clustering
        faces = brep_faces(part)
        surfaces = group_surfaces(part, faces, tol)
        exact_surface_planes(part, faces, surfaces)
    else:
        faces = registry.get("clusterer", settings.clusterer).cluster(part, tol)
        surfaces = group_surfaces(part, faces, tol)
    eps = tol.plane_tol(part.diagonal)
    frames = Frame.many(np.array([s.normal for s in surfaces]).reshape(-1, 3),
                        np.array([s.offset for s in surfaces]))
    # each surface's corner centroid, all surfaces in one compiled pass
    verts = np.ascontiguousarray(part.vertices, dtype=np.float64)
    tri_vs = np.ascontiguousarray(part.faces, dtype=np.int64)
    centroids = _mk.corner_means(verts, tri_vs, *id_runs([faces[m].triangles for m in srf.faces]
                                                         for srf in surfaces))
    pairs = find_pairs(
        surfaces,
        centroids.reshape(-1, 3),
        angle_deg=settings.pair_angle_deg,
        min_area=settings.min_surface_area,
    )
    paired = sorted({p.a for p in pairs} | {p.b for p in pairs})
    tris_of = {i: np.concatenate([faces[f].triangles for f in surfaces[i].faces]) for i in paired}
    if before_contours is not None:  # (every paired surface's box in one compiled pass)
        boxes = _mk.frame_bounds(
            verts, tri_vs, *id_runs([tris_of[i]] for i in paired),
            *(np.array([getattr(frames[i], k) for i in paired]).reshape(-1, 3) for k in ("origin", "e1", "e2")))
        before_contours(pairs, {i: tuple(b) for i, b in zip(paired, boxes.tolist(), strict=True)}, frames)
    # contours only where a grasp can be: a surface in no pair never holds one (a curved
    # part's thousands of facets are mostly unpaired; they keep ``None``)
    regions: list[Region | None] = [None] * len(surfaces)
    if part.brep is None:  # every surface's contours at once (one batched simplification)
        got = regions_for(part.vertices, [part.faces[tris_of[i]] for i in paired],
                          [frames[i] for i in paired], eps, extractor)
        for i, region in zip(paired, got, strict=True):
            regions[i] = region
    else:  # the faces' wires, not the triangles' outline
        for i in paired:
            regions[i] = Region(rings=brep_rings(part, faces, surfaces[i], frames[i], eps),
                                triangles=frames[i].to_2d(part.vertices[part.faces[tris_of[i]]]))
    for i in paired:
        if len(surfaces[i].faces) > 1:
            regions[i].rings = union_rings(regions[i].rings)
    # a pair whose faces do not overlap when projected can hold no grasp
    kept = []
    apart = projections_apart([(p.a, p.b) for p in pairs], regions, frames)
    for p, far in zip(pairs, apart, strict=True):
        if far:  # (bounding boxes apart: no overlap, without clipping; a large part's
            continue  # thousands of parallel facets are mostly that)
        # the rings only: projecting a big face's triangles for each pair was the cost
        outline_b = Region(rings=regions[p.b].rings)
        if region_intersection_area(regions[p.a], project_region(outline_b, frames[p.b], frames[p.a])) > 0:
            p.index = len(kept)
            kept.append(p)
    return PartGeometry(faces, surfaces, frames, regions, kept, time.perf_counter() - t0)


def brep_faces(part: Part) -> list[PlanarFace]:
    """A STEP part's planar faces straight from its B-rep (``part.brep``): each one's exact
    plane and its triangles; ``index`` numbers them from 0, in B-rep order."""
    out = []
    for f in part.brep:
        tris = part.triangles[f.triangles]
        area = 0.5 * float(np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                          axis=1).sum())
        out.append(PlanarFace(len(out), np.asarray(f.triangles, dtype=np.int64),
                              np.asarray(f.normal, dtype=np.float64), float(f.offset), area))
    return out


def exact_surface_planes(part: Part, faces: list[PlanarFace], surfaces: list[Surface]) -> None:
    """A STEP part's surfaces take the exact plane of their largest B-rep face (not the
    mean of the triangles') and keep the B-rep face numbers they are made of."""
    for s in surfaces:
        big = max(s.faces, key=lambda k: faces[k].area)
        s.normal, s.offset = faces[big].normal, faces[big].offset
        s.brep_faces = sorted(part.brep[k].index for k in s.faces)


def brep_rings(part: Part, faces: list[PlanarFace], surface: Surface, frame: Frame,
               eps: float) -> list[np.ndarray]:
    """The wires of a STEP surface's B-rep faces in the surface's frame, under the
    non-zero rule: each face's outer wire counter-clockwise, its inner wires clockwise."""
    rings = []
    for k in surface.faces:
        for j, ring in enumerate(part.brep[k].rings):
            r = simplify_ring(frame.to_2d(ring), eps)
            a = signed_area(r) if len(r) >= 3 else 0.0
            if abs(a) <= eps * eps:
                continue
            rings.append(r if (a > 0) == (j == 0) else r[::-1])
    return rings
def placement_check(gripper: Gripper, settings: RunSettings, limits: Limits
                    ) -> Callable[[list[FacePair], dict[int, tuple], list[Frame]], None]:
    """A ``before_contours`` for :func:`analyse_part`: refuses a run whose placements,
    estimated from the paired surfaces' bounding boxes, exceed ``GRIPDB_MAX_PLACEMENTS``
    before the contours are extracted (:func:`compute_grasps` checks the exact count)."""

    def check(pairs: list[FacePair], bounds: dict[int, tuple], frames: list[Frame]) -> None:
        n = estimate_placements(pairs, bounds, frames, gripper, settings)
        if n > limits.max_placements:
            raise InputError(
                f"about {n:,} jaw placements (grid x rotations) exceed the limit of "
                f"{limits.max_placements:,}",
                hint="estimated from the faces' bounding boxes before the contours; use a larger "
                     "grid step or fewer rotations, or raise GRIPDB_MAX_PLACEMENTS")

    return check


def topdown_placements(frame_a: Frame, grid_placements: np.ndarray, settings: RunSettings,
                       downs: np.ndarray | None) -> np.ndarray:
    """The extra placements of a pair for a part resting on a table: at every grid centre
    in face A, the angle whose approach points straight down in each resting pose
    (``downs`` ``(p, 3)``: the table's down direction in the part's frame), where that angle
    is not one of the grid's.  ``(k, 3)``; none when face A is level in every pose."""
    if downs is None or not len(downs) or not len(grid_placements):
        return np.zeros((0, 3))
    grid_angles = 2 * np.pi * np.arange(settings.rotations) / settings.rotations
    extra = []
    for down in downs:
        theta = topdown_angles(frame_a, down)
        if theta is None:
            continue
        gap = np.abs((grid_angles - theta + np.pi) % (2 * np.pi) - np.pi)
        if gap.min() > 1e-9 and all(abs(theta - t) > 1e-9 for t in extra):
            extra.append(theta)
    if not extra:
        return np.zeros((0, 3))
    centres = grid_placements[:: settings.rotations, :2]
    return np.column_stack([np.repeat(centres, len(extra), axis=0),
                            np.tile(np.asarray(extra), len(centres))])


def evaluate_pair(geom: PartGeometry, pair: FacePair, rev: bool, jaw_a: np.ndarray,
                  jaw_b: np.ndarray, backend: ClippingBackend, settings: RunSettings,
                  suitable_overlap: float, allowance: tuple[float, float],
                  downs: np.ndarray | None = None, moments: ClippingBackend | None = None,
                  center_mass: np.ndarray | None = None) -> PairOutcome:
    """Clip every potential placement of one pair: overlap on face A, then — where A
    reaches the storage floor — on face B at the same placement (the paper's counterpart).

    ``allowance`` is each finger's shortfall in percentage points that still reaches a
    threshold (:func:`gripdb.tolerances.jaw_allowance`): an overlap within it of the
    suitable threshold or the storage floor counts as reaching it; the overlaps kept are
    the exact ones.

    With ``downs`` (resting poses' down directions), the top-down placements of
    :func:`topdown_placements` are clipped too and kept as candidates; the paper's
    potential and suitable counts stay those of the grid.

    ``moments`` (a backend with ``patch_moments``) adds the kept candidates' contact patches
    and, with the part's ``center_mass``, their twist levers (:func:`gripdb.security.patch_columns`)."""
    job = pair_job(geom, pair, rev, settings)
    n_pot = len(job.placements)
    if n_pot == 0:
        return PairOutcome(pair.index, rev, 0, 0, 0, 0.0, None)
    extra = topdown_placements(geom.frames[job.ia], job.placements, settings, downs)
    placements = np.concatenate([job.placements, extra]) if len(extra) else job.placements
    n_all = len(placements)
    allow_a, allow_b = allowance
    floor_a = settings.store_min_overlap - allow_a
    floor_b = settings.store_min_overlap - allow_b
    t = time.perf_counter()
    area_a, area_b = signed_area(jaw_a), signed_area(jaw_b)
    ov_a = np.clip(100.0 * backend.overlap_areas(job.region_a, jaw_a, placements) / area_a, 0, 100)
    sel = np.flatnonzero(ov_a >= floor_a)
    ov_b = np.zeros(n_all)
    if len(sel):
        ov_b[sel] = np.clip(
            100.0 * backend.overlap_areas(job.region_b, jaw_b, placements[sel]) / area_b, 0, 100
        )
    clip_t = time.perf_counter() - t
    keep = (ov_a >= floor_a) & (ov_b >= floor_b)
    n_suit = int(((ov_a[:n_pot] >= suitable_overlap - allow_a)
                  & (ov_b[:n_pot] >= suitable_overlap - allow_b)).sum())
    cols = None
    if keep.any():
        kp = placements[keep]
        fb = geom.frames[job.ib]
        fr = grasp_frames(geom.frames[job.ia], fb.normal, float(fb.normal @ fb.origin), kp)
        k = int(keep.sum())
        cols = {
            "pair": np.full(k, pair.index), "reversed": np.full(k, rev),
            "x": kp[:, 0], "y": kp[:, 1], "angle": kp[:, 2],
            "overlap_a": ov_a[keep], "overlap_b": ov_b[keep], "width": fr["width"],
        }
        if moments is not None:
            cols.update(patch_columns(moments.patch_moments(job.region_a, jaw_a, kp),
                                      moments.patch_moments(job.region_b, jaw_b, kp),
                                      fr["origin"], fr["y"], center_mass))
    return PairOutcome(pair.index, rev, n_pot, n_suit, n_all + len(sel), clip_t, cols)


def _evaluate_in_worker(w: dict, k: int) -> PairOutcome:
    pair, rev = w["todo"][k]
    return evaluate_pair(w["geom"], pair, rev, w["jaw_a"], w["jaw_b"], w["backend"],
                         w["settings"], w["suitable"], w["allowance"], w["downs"],
                         w["moments"], w["center_mass"])


def compute_grasps(
    geom: PartGeometry,
    gripper: Gripper,
    backend: ClippingBackend,
    settings: RunSettings = RunSettings(),
    suitable_overlap: float = 100.0,
    tol: Tolerances = DEFAULT,
    progress=None,
    limits: Limits | None = None,
    jobs: int = 1,
    parallel_min: int = 20_000,
    downs: np.ndarray | None = None,
    contact_tol: float | None = None,
    moments: ClippingBackend | None = None,
    center_mass: np.ndarray | None = None,
    before_fork: Callable[[], None] | None = None,
) -> RunResult:
    """Evaluate every placement of ``gripper`` on every fitting pair; keep candidates with
    both overlaps ≥ the storage floor.

    ``jobs`` > 1 spreads the face pairs over that many forked processes when the grid has
    at least ``parallel_min`` placements (below that, starting processes costs more than it
    saves); the result is the same as with one (pairs are put back in their order).
    ``progress``, if given, is called as ``progress(done, total)`` in face pairs.  ``downs``
    adds each pair's top-down placements (:func:`topdown_placements`).

    ``contact_tol`` (mm) is how far an edge may be from the jaw's and still count as full
    contact: ``settings.contact_tol`` when given, else this (what the input's precision
    allows, :func:`gripdb.tolerances.default_contact_tol`), else the 1 µm floor.  The
    result keeps the tolerance used (``contact_tol``).

    ``moments``: the backend whose ``patch_moments`` gives the candidates' contact patches
    (:func:`moments_backend`; None: none stored); ``center_mass`` (mm, the part's frame)
    their twist levers (None for an open part).  ``before_fork``, if given, is called
    before processes are forked (the caller's threads are finished there)."""
    limits = limits or current_limits()
    n_placements = count_placements(geom, gripper, settings)
    if n_placements > limits.max_placements:
        raise InputError(
            f"{n_placements:,} jaw placements (grid x rotations) exceed the limit of "
            f"{limits.max_placements:,}",
            hint="use a larger grid step or fewer rotations, or raise GRIPDB_MAX_PLACEMENTS",
        )
    t0 = time.perf_counter()
    jaw_a, jaw_b = gripper.jaw_a, gripper.finger_b
    if settings.contact_tol is not None:
        contact_tol = settings.contact_tol
    elif contact_tol is None:
        contact_tol = CONTACT_TOL_FLOOR_MM
    allowance = (jaw_allowance(contact_tol, jaw_a), jaw_allowance(contact_tol, jaw_b))
    todo = list(orientations(geom, gripper))
    outcomes: list[PairOutcome] = []
    if jobs > 1 and len(todo) > 1 and n_placements >= parallel_min:
        work = dict(geom=geom, todo=todo, jaw_a=jaw_a, jaw_b=jaw_b, backend=backend,
                    settings=settings, suitable=suitable_overlap, allowance=allowance, downs=downs,
                    moments=moments, center_mass=center_mass)
        # largest pairs first; put back in their order afterwards
        sizes = [geom.surfaces[p.b if rev else p.a].area for p, rev in todo]
        order = sorted(range(len(todo)), key=lambda k: -sizes[k])
        got: dict[int, PairOutcome] = {}
        if before_fork is not None:
            before_fork()
        for k, outcome in fork_map(_evaluate_in_worker, order, jobs, state=work):
            if isinstance(outcome, WorkerLost):  # a pair's worker died twice: the part fails
                raise outcome
            got[k] = outcome
            if progress is not None:
                progress(len(got), len(todo))
        outcomes = [got[k] for k in range(len(todo))]
    else:
        for n_done, (pair, rev) in enumerate(todo):
            if progress is not None:
                progress(n_done, len(todo))
            outcomes.append(evaluate_pair(geom, pair, rev, jaw_a, jaw_b, backend, settings,
                                          suitable_overlap, allowance, downs, moments, center_mass))
    if progress is not None:
        progress(len(todo), len(todo))
    res = RunResult.gather(outcomes)
    res.contact_tol = float(contact_tol)
    res.seconds = time.perf_counter() - t0
    return res


def candidate_jobs(geom: PartGeometry, candidates: dict[str, np.ndarray]
                   ) -> list[tuple[np.ndarray, Frame, np.ndarray, float, np.ndarray]]:
    """A run's candidates by (pair, way round): ``(rows, face A's frame, face B's normal,
    face B's offset, placements (k, 3))``, what :func:`gripdb.collision.collision_mask`
    takes per pair."""
    if not len(candidates["x"]):
        return []
    keys = np.column_stack([candidates["pair"].astype(np.int64), candidates["reversed"].astype(np.int64)])
    pairs = {p.index: p for p in geom.pairs}
    out = []
    for key in np.unique(keys, axis=0):
        rows = np.flatnonzero((keys == key).all(axis=1))
        pair = pairs[int(key[0])]
        ia, ib = (pair.b, pair.a) if key[1] else (pair.a, pair.b)
        fb = geom.frames[ib]
        pl = np.column_stack([candidates["x"][rows], candidates["y"][rows], candidates["angle"][rows]])
        out.append((rows, geom.frames[ia], fb.normal, float(fb.normal @ fb.origin), pl))
    return out


def body_collisions(solid: PartSolid, geom: PartGeometry, gripper: Gripper,
                    candidates: dict[str, np.ndarray], tol: float = COLLISION_TOL) -> np.ndarray:
    """For a gripper with a body: which volumes of the body meet the part at each
    candidate (0 free; bits 1 finger A, 2 finger B, 4 palm; see :mod:`gripdb.collision`),
    one batch per (pair, way round)."""
    out = np.zeros(len(candidates["x"]), dtype=np.int64)
    for rows, frame_a, normal_b, offset_b, pl in candidate_jobs(geom, candidates):
        out[rows] = collision_mask(solid, frame_a, normal_b, offset_b, pl, gripper.jaw_a,
                                   gripper.finger_b, gripper.body, gripper.opening_max, tol=tol)
    return out


#: the built-in exact backends that compute a run's contact patches when its own cannot,
#: in order of preference (fast first: the same exact patches, in one compiled pass)
MOMENTS_FALLBACK = ("fast", "vatti", "manifold")


def moments_backend(backend, registry):
    """The backend that computes a run's contact patches: the run's own when it can
    (:func:`has_patch_moments`), else the first usable of :data:`MOMENTS_FALLBACK` (exact:
    the same patches), else None (no patches stored; the run's grasps then have no
    security)."""
    if has_patch_moments(backend):
        return backend
    for name in MOMENTS_FALLBACK:
        try:
            other = registry.get("backend", name)
        except GripdbError:  # not registered in this registry
            continue
        if other.unavailable_reason() is None and has_patch_moments(other):
            return other
    return None
