"""The pipeline as a library: part → faces → surfaces → pairs → placements → overlaps.

``analyse_part`` does everything that depends on the part alone (stored once and reused
for every gripper); ``compute_grasps`` does one gripper × settings × backend run.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .clipping.base import ClippingBackend
from .clipping.vatti import region_intersection_area, union_rings
from .contours import Frame, region_for
from .errors import InputError, SettingsError
from .faces import PlanarFace, Surface, group_surfaces
from .geometry import Region, signed_area
from .grippers import Gripper
from .limits import Limits
from .limits import current as current_limits
from .mesh import Part
from .pairs import FacePair, find_pairs
from .tolerances import DEFAULT, Tolerances


@dataclass(frozen=True)
class AnalysisSettings:
    """What the part's faces, contours and pairs depend on."""

    clusterer: str = "plane"
    contours: str = "boundary"
    pair_angle_deg: float = 1.0
    min_surface_area: float = 1.0  # mm²: smaller surfaces are never paired
    tolerances: Tolerances = DEFAULT

    def validate(self) -> None:
        if not (0 <= self.pair_angle_deg < 90):
            raise SettingsError(f"pair angle must be in 0..90 degrees, got {self.pair_angle_deg}")
        if self.min_surface_area < 0:
            raise SettingsError("minimum surface area must be >= 0")

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def hash(self) -> str:
        return _hash(self.as_dict())


@dataclass(frozen=True)
class RunSettings:
    """The paper's Table 1 restrictions that shape the stored candidates."""

    distance: float = 5.0
    rotations: int = 6
    store_min_overlap: float = 50.0

    def validate(self) -> None:
        if not (self.distance > 0 and np.isfinite(self.distance)):
            raise SettingsError(f"--distance must be > 0, got {self.distance}")
        if self.rotations < 1:
            raise SettingsError(f"--rotations must be >= 1, got {self.rotations}")
        if not (0 <= self.store_min_overlap <= 100):
            raise SettingsError(
                f"--store-min-overlap must be within 0..100, got {self.store_min_overlap}"
            )

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def hash(self) -> str:
        return _hash(self.as_dict())


def _hash(d: dict) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class PartGeometry:
    """Everything about a part that no gripper changes."""

    faces: list[PlanarFace]
    surfaces: list[Surface]
    frames: list[Frame]
    #: each surface's rings in its frame; ``None`` for a surface in no candidate pair
    #: (never contoured: it cannot hold a grasp)
    regions: list[Region | None]
    pairs: list[FacePair]
    seconds: float = 0.0


def analyse_part(part: Part, registry, settings: AnalysisSettings = AnalysisSettings()) -> PartGeometry:
    t0 = time.perf_counter()
    settings.validate()
    tol = settings.tolerances
    clusterer = registry.get("clusterer", settings.clusterer)
    extractor = registry.get("contours", settings.contours)
    faces = clusterer.cluster(part, tol)
    surfaces = group_surfaces(part, faces, tol)
    eps = tol.plane_tol(part.diagonal)
    frames = Frame.many(np.array([s.normal for s in surfaces]).reshape(-1, 3),
                        np.array([s.offset for s in surfaces]))
    # each surface's corner centroid, all at once: triangle -> surface, then sums
    tri_surface = np.empty(len(part.faces), dtype=np.int64)
    for f in faces:
        tri_surface[f.triangles] = f.surface
    used_tris = np.concatenate([f.triangles for f in faces]) if faces else np.zeros(0, np.int64)
    corners = part.vertices[part.faces[used_tris]].sum(axis=1)
    n_s = len(surfaces)
    counts = 3.0 * np.bincount(tri_surface[used_tris], minlength=n_s)
    centroids = np.column_stack([
        np.bincount(tri_surface[used_tris], weights=corners[:, k], minlength=n_s) for k in range(3)
    ]) / np.maximum(counts, 1.0)[:, None]
    pairs = find_pairs(
        surfaces,
        centroids.reshape(-1, 3),
        angle_deg=settings.pair_angle_deg,
        min_area=settings.min_surface_area,
    )
    # contours only where a grasp can be: a surface in no pair never holds one (a curved
    # part's thousands of facets are mostly unpaired; they keep ``None``)
    regions: list[Region | None] = [None] * n_s
    for i in sorted({p.a for p in pairs} | {p.b for p in pairs}):
        s = surfaces[i]
        tri_ids = np.concatenate([faces[f].triangles for f in s.faces])
        region = region_for(part.vertices, part.faces[tri_ids], frames[i], eps, extractor)
        if len(s.faces) > 1:
            region.rings = union_rings(region.rings)
        regions[i] = region
    # a pair whose faces do not overlap when projected can hold no grasp
    kept = []
    for p in pairs:
        if region_intersection_area(regions[p.a], project_region(regions[p.b], frames[p.b], frames[p.a])) > 0:
            p.index = len(kept)
            kept.append(p)
    return PartGeometry(faces, surfaces, frames, regions, kept, time.perf_counter() - t0)


def project_region(region: Region, src: Frame, dst: Frame) -> Region:
    """A region of one plane projected orthogonally into another (antiparallel) plane's
    frame.  Seen from the other side, orientation flips: rings are reversed so outer rings
    stay counter-clockwise."""
    rings = [dst.to_2d(src.to_3d(r))[::-1].copy() for r in region.rings]
    tris = None
    if region.triangles is not None:
        t = dst.to_2d(src.to_3d(region.triangles))
        tris = t[:, ::-1].copy()
    if rings and sum(signed_area(r) for r in rings) < 0:  # same-facing planes: undo the flip
        rings = [r[::-1].copy() for r in rings]
        tris = None if tris is None else tris[:, ::-1].copy()
    return Region(rings=rings, triangles=tris)


def grid_shape(bounds, distance: float) -> tuple[int, int]:
    """Grid points along x and y from the bbox minimum, step ``distance``, up to the max."""
    xmin, ymin, xmax, ymax = bounds
    return (int(np.floor((xmax - xmin) / distance + 1e-9)) + 1,
            int(np.floor((ymax - ymin) / distance + 1e-9)) + 1)


def grid(bounds, distance: float, rotations: int) -> np.ndarray:
    """The paper's grid: from the contour's bbox minimum, step ``distance``, and
    ``rotations`` angles every 360°/rotations.  Returns ``(n, 3)`` placements."""
    xmin, ymin, xmax, ymax = bounds
    nx, ny = grid_shape(bounds, distance)
    xs = xmin + distance * np.arange(nx)
    ys = ymin + distance * np.arange(ny)
    angles = 2 * np.pi * np.arange(rotations) / rotations
    gx, gy, ga = np.meshgrid(xs, ys, angles, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel(), ga.ravel()])


def grid_inside(region: Region, distance: float, eps: float = 1e-9) -> np.ndarray:
    """``region.contains`` for the points of :func:`grid` over the region's own bounds
    (one per centre, in grid order), computed by the compiled kernel row by row: the same
    answers, in time proportional to the edges' rows plus the points, not their product."""
    from .clipping.fast import _kernel, ring_arrays

    xmin, ymin, xmax, ymax = region.bounds
    nx, ny = grid_shape(region.bounds, distance)
    kernel = _kernel()
    if kernel is None:  # a checkout without the compiled kernel
        centres = grid(region.bounds, distance, 1)
        return region.contains(centres[:, :2], eps)
    pts, sizes = ring_arrays(region)
    out = np.zeros(nx * ny, dtype=np.uint8)
    if len(sizes):
        tol = eps * max(xmax - xmin, ymax - ymin, 1.0)
        kernel.grid_in_region(pts, sizes, float(xmin), float(ymin), float(distance), nx, ny, tol, out)
    return out.astype(bool)


@dataclass
class PairJob:
    """One (pair, which face finger A is on) of a run: both regions in finger A's face
    frame and the potential placements (grid points in face A × rotations)."""

    pair: FacePair
    reversed: bool
    ia: int
    ib: int
    region_a: Region
    region_b: Region
    placements: np.ndarray


def pair_job(geom: PartGeometry, pair: FacePair, rev: bool, settings: RunSettings) -> PairJob:
    ia, ib = (pair.b, pair.a) if rev else (pair.a, pair.b)
    region_a = geom.regions[ia]
    region_b = project_region(geom.regions[ib], geom.frames[ib], geom.frames[ia])
    placements = grid(region_a.bounds, settings.distance, settings.rotations)
    # the rotations of a grid point are consecutive rows: test each point once
    inside = grid_inside(region_a, settings.distance)
    placements = placements[np.repeat(inside, settings.rotations)]
    return PairJob(pair, rev, ia, ib, region_a, region_b, placements)


CANDIDATE_FIELDS = ("pair", "reversed", "x", "y", "angle", "overlap_a", "overlap_b", "width")


@dataclass
class RunResult:
    candidates: dict[str, np.ndarray]
    pairs_used: list[int]
    potential: int = 0
    suitable: int = 0
    clip_seconds: float = 0.0
    seconds: float = 0.0
    clipped: int = 0
    per_pair: list[dict] = field(default_factory=list)


def orientations(geom: PartGeometry, gripper: Gripper):
    """(pair, reversed) combinations to evaluate: with alike fingers, finger A on face
    ``a`` covers every grasp; with different fingers, both ways round."""
    for p in geom.pairs:
        if not (gripper.opening_min <= p.separation <= gripper.opening_max):
            continue
        yield p, False
        if not gripper.symmetric:
            yield p, True


def count_placements(geom: PartGeometry, gripper: Gripper, settings: RunSettings) -> int:
    """Grid points × rotations over every pair the run evaluates, before the "centre in
    face A" test: what :func:`grid` would allocate, counted without allocating it."""
    total = 0
    for pair, rev in orientations(geom, gripper):
        nx, ny = grid_shape(geom.regions[pair.b if rev else pair.a].bounds, settings.distance)
        total += nx * ny * settings.rotations
    return total


@dataclass
class PairOutcome:
    """What one (pair, orientation) gave: counts, timing and its candidates' columns."""

    pair: int
    reversed: bool
    potential: int
    suitable: int
    clipped: int
    clip_seconds: float
    columns: dict[str, np.ndarray] | None


def evaluate_pair(geom: PartGeometry, pair: FacePair, rev: bool, jaw_a: np.ndarray,
                  jaw_b: np.ndarray, backend: ClippingBackend, settings: RunSettings,
                  suitable_overlap: float, tol: Tolerances) -> PairOutcome:
    """Clip every potential placement of one pair: overlap on face A, then — where A
    reaches the storage floor — on face B at the same placement (the paper's counterpart)."""
    from .frames import grasp_frames

    job = pair_job(geom, pair, rev, settings)
    placements = job.placements
    n_pot = len(placements)
    if n_pot == 0:
        return PairOutcome(pair.index, rev, 0, 0, 0, 0.0, None)
    floor = settings.store_min_overlap - tol.overlap_eps
    t = time.perf_counter()
    area_a, area_b = signed_area(jaw_a), signed_area(jaw_b)
    ov_a = np.clip(100.0 * backend.overlap_areas(job.region_a, jaw_a, placements) / area_a, 0, 100)
    sel = np.flatnonzero(ov_a >= floor)
    ov_b = np.zeros(n_pot)
    if len(sel):
        ov_b[sel] = np.clip(
            100.0 * backend.overlap_areas(job.region_b, jaw_b, placements[sel]) / area_b, 0, 100
        )
    clip_t = time.perf_counter() - t
    keep = (ov_a >= floor) & (ov_b >= floor)
    full = suitable_overlap - tol.overlap_eps
    n_suit = int(((ov_a >= full) & (ov_b >= full)).sum())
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
    return PairOutcome(pair.index, rev, n_pot, n_suit, n_pot + len(sel), clip_t, cols)


# the geometry a forked worker reads (set by compute_grasps before it submits work)
_WORK: dict = {}


def _worker_init(parent: int) -> None:
    """A worker dies with the process that started it (on Linux): a killed ingest must not
    leave workers behind holding its output pipes."""
    import os
    import signal

    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their queue closes
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _evaluate_in_worker(k: int) -> PairOutcome:
    w = _WORK
    pair, rev = w["todo"][k]
    return evaluate_pair(w["geom"], pair, rev, w["jaw_a"], w["jaw_b"], w["backend"],
                         w["settings"], w["suitable"], w["tol"])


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
) -> RunResult:
    """Evaluate every placement of ``gripper`` on every fitting pair; keep candidates with
    both overlaps ≥ the storage floor.

    ``jobs`` > 1 spreads the face pairs over that many forked processes when the grid has
    at least ``parallel_min`` placements (below that, starting processes costs more than it
    saves); the result is the same as with one (pairs are put back in their order).  ``progress``, if given, is called
    as ``progress(done, total)`` in face pairs."""
    settings.validate()
    limits = limits or current_limits()
    n_placements = count_placements(geom, gripper, settings)
    if n_placements > limits.max_placements:
        raise InputError(
            f"{n_placements:,} jaw placements (grid x rotations) exceed the limit of "
            f"{limits.max_placements:,}",
            hint="raise --distance, lower --rotations, or raise GRIPDB_MAX_PLACEMENTS",
        )
    if jobs < 1:
        raise SettingsError(f"--jobs must be >= 1, got {jobs}")
    t0 = time.perf_counter()
    reason = backend.unavailable_reason()
    if reason:
        raise SettingsError(f"backend {backend.name!r} is unavailable: {reason}")
    jaw_a, jaw_b = gripper.jaw_a, gripper.finger_b
    todo = list(orientations(geom, gripper))
    outcomes: list[PairOutcome] = []
    if jobs > 1 and len(todo) > 1 and n_placements >= parallel_min:
        outcomes = _parallel(geom, todo, jaw_a, jaw_b, backend, settings, suitable_overlap, tol,
                             min(jobs, len(todo)), progress)
    else:
        for n_done, (pair, rev) in enumerate(todo):
            if progress is not None:
                progress(n_done, len(todo))
            outcomes.append(evaluate_pair(geom, pair, rev, jaw_a, jaw_b, backend, settings,
                                          suitable_overlap, tol))
    if progress is not None:
        progress(len(todo), len(todo))
    res = RunResult(candidates={}, pairs_used=[])
    cols: dict[str, list] = {k: [] for k in CANDIDATE_FIELDS}
    for o in outcomes:
        if o.pair not in res.pairs_used:
            res.pairs_used.append(o.pair)
        res.potential += o.potential
        res.suitable += o.suitable
        res.clipped += o.clipped
        res.clip_seconds += o.clip_seconds
        res.per_pair.append({"pair": o.pair, "reversed": o.reversed, "potential": o.potential,
                             "suitable": o.suitable})
        if o.columns is not None:
            for k in CANDIDATE_FIELDS:
                cols[k].append(o.columns[k])
    res.candidates = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in cols.items()}
    res.seconds = time.perf_counter() - t0
    return res


def _parallel(geom, todo, jaw_a, jaw_b, backend, settings, suitable, tol, jobs, progress):
    """Face pairs over forked worker processes: the geometry is inherited, not pickled;
    only each pair's outcome comes back.  Largest pairs are submitted first."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    _WORK.update(geom=geom, todo=todo, jaw_a=jaw_a, jaw_b=jaw_b, backend=backend,
                 settings=settings, suitable=suitable, tol=tol)
    try:
        sizes = [geom.surfaces[p.b if rev else p.a].area for p, rev in todo]
        order = sorted(range(len(todo)), key=lambda k: -sizes[k])
        out: list[PairOutcome | None] = [None] * len(todo)
        import os

        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork"),
                                 initializer=_worker_init, initargs=(os.getpid(),)) as ex:
            futures = {ex.submit(_evaluate_in_worker, k): k for k in order}
            from concurrent.futures import as_completed

            for n_done, f in enumerate(as_completed(futures)):
                out[futures[f]] = f.result()
                if progress is not None:
                    progress(n_done + 1, len(todo))
        return out
    finally:
        _WORK.clear()
