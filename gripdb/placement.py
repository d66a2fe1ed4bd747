"""Where the jaws are laid: the paper's grid of placements on face A, which face pairs a
gripper can reach, and face B seen in face A's frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .clipping.fast import grid_in_region
from .contours import Frame
from .geometry import Later, Region, signed_area
from .pairs import FacePair
from .results import PartGeometry
from .settings import RunSettings


def project_region(region: Region, src: Frame, dst: Frame) -> Region:
    """A region of one plane projected orthogonally into another (antiparallel) plane's
    frame.  Seen from the other side, orientation flips: rings are reversed so outer rings
    stay counter-clockwise."""
    rings = [dst.to_2d(src.to_3d(r))[::-1].copy() for r in region.rings]
    same_facing = bool(rings) and sum(signed_area(r) for r in rings) < 0
    if same_facing:  # same-facing planes: undo the flip
        rings = [r[::-1].copy() for r in rings]
    # the triangles when first read (only the reference backends read them: projecting a
    # large face's were a second of a run)
    tris = Later(_project_triangles, region, src, dst, same_facing) if region.has_triangles else None
    return Region(rings=rings, triangles=tris)


def _project_triangles(region: Region, src: Frame, dst: Frame, same_facing: bool) -> np.ndarray:
    """:func:`project_region`'s triangles (each one's corners reversed, unless the planes
    face the same way)."""
    t = dst.to_2d(src.to_3d(region.triangles))
    return t if same_facing else t[:, ::-1].copy()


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
    nx, ny = grid_shape(region.bounds, distance)
    got = grid_in_region(region, distance, nx, ny, eps)
    if got is None:  # a checkout without the compiled kernel
        return region.contains(grid(region.bounds, distance, 1)[:, :2], eps)
    return got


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


def orientations(geom: PartGeometry, gripper):
    """(pair, reversed) combinations to evaluate: with alike fingers, finger A on face
    ``a`` covers every grasp; with different fingers, both ways round."""
    for p in geom.pairs:
        if not (gripper.opening_min <= p.separation <= gripper.opening_max):
            continue
        yield p, False
        if not gripper.symmetric:
            yield p, True


def count_placements(geom: PartGeometry, gripper, settings: RunSettings) -> int:
    """Grid points × rotations over every pair the run evaluates, before the "centre in
    face A" test: what :func:`grid` would allocate, counted without allocating it."""
    total = 0
    for pair, rev in orientations(geom, gripper):
        nx, ny = grid_shape(geom.regions[pair.b if rev else pair.a].bounds, settings.distance)
        total += nx * ny * settings.rotations
    return total


def estimate_placements(pairs: list[FacePair], bounds: dict[int, tuple], frames: list[Frame],
                        gripper, settings: RunSettings) -> int:
    """:func:`count_placements` before the contours exist: the same grid sizes from each
    paired surface's bounding box (``bounds[i]``, from its triangles: the outer ring's box),
    over the pairs within the gripper's opening whose boxes overlap when face B's is seen
    in face A's frame.  An upper bound of the exact count (a pair whose boxes overlap but
    whose faces do not is still counted)."""
    todo = []
    for p in pairs:
        if not (gripper.opening_min <= p.separation <= gripper.opening_max):
            continue
        todo.extend(((p.a, p.b),) if gripper.symmetric else ((p.a, p.b), (p.b, p.a)))
    if not todo:
        return 0
    ia, ib = np.array(todo, dtype=np.int64).T
    meet = _boxes_meet(np.array([bounds[i] for i in ia], dtype=np.float64).reshape(-1, 4),
                       np.array([bounds[i] for i in ib], dtype=np.float64).reshape(-1, 4),
                       [frames[i] for i in ib], [frames[i] for i in ia])
    total = 0
    for a, ok in zip(ia.tolist(), meet.tolist(), strict=True):
        if ok:
            nx, ny = grid_shape(bounds[a], settings.distance)
            total += nx * ny * settings.rotations
    return total


def _boxes_meet(box_a: np.ndarray, box_b: np.ndarray, frames_b: list[Frame],
                frames_a: list[Frame]) -> np.ndarray:
    """For each row: whether face B's box ``(xmin, ymin, xmax, ymax)`` (in its frame),
    projected into face A's frame, meets face A's box: when not, the faces cannot overlap
    (the pair is dropped by the analysis).  All rows at once (a large part has thousands
    of parallel facets: one small call each was most of the estimate's time)."""
    o_b, e1_b, e2_b = (np.array([getattr(f, k) for f in frames_b]).reshape(-1, 3) for k in ("origin", "e1", "e2"))
    o_a, e1_a, e2_a = (np.array([getattr(f, k) for f in frames_a]).reshape(-1, 3) for k in ("origin", "e1", "e2"))
    xs, ys = box_b[:, [0, 2, 2, 0]], box_b[:, [1, 1, 3, 3]]
    # Frame.to_3d then Frame.to_2d of B's four corners, every pair at once
    d = o_b[:, None] + xs[..., None] * e1_b[:, None] + ys[..., None] * e2_b[:, None] - o_a[:, None]
    u, v = np.einsum("pkj,pj->pk", d, e1_a), np.einsum("pkj,pj->pk", d, e2_a)
    return ((u.min(axis=1) < box_a[:, 2]) & (u.max(axis=1) > box_a[:, 0])
            & (v.min(axis=1) < box_a[:, 3]) & (v.max(axis=1) > box_a[:, 1]))


def potential_jobs(geom: PartGeometry, gripper, settings: RunSettings
                   ) -> list[tuple[Frame, np.ndarray, float, np.ndarray]]:
    """Every (pair, way round) ``gripper`` reaches that has potential placements, as
    ``(face A's frame, face B's normal, face B's offset, placements (k, 3))``: what the
    collision check and its benchmark take per pair."""
    out = []
    for pair, rev in orientations(geom, gripper):
        job = pair_job(geom, pair, rev, settings)
        if len(job.placements):
            fb = geom.frames[job.ib]
            out.append((geom.frames[job.ia], fb.normal, float(fb.normal @ fb.origin), job.placements))
    return out
