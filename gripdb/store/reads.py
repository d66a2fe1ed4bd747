"""Every read the commands make: which runs answer a request, their grasps, what a record
needs to be laid out, listings and counts.  SQL lives here and in :mod:`.repo` (writes and
the reads an ingest makes), nowhere else.

:func:`answering_runs` is the one rule deciding which stored run answers for a part ×
gripper; ``query``, ``plot``, ``export``, ``export-scene`` all go through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sqlalchemy as sa
from sqlalchemy.orm import Session

from ..contours import Frame
from ..errors import NotFoundError, SettingsError
from ..filters import MinOverlap, OverlapThreshold
from ..tolerances import DEFAULT, jaw_allowance
from .models import AnalysisRow, GraspRow, GripperRow, PairRow, PartRow, PoseRow, RunRow, SurfaceRow


@dataclass
class Answering:
    """A run that answers, with its part and gripper rows."""

    run: RunRow
    part: PartRow
    gripper: GripperRow


def answering_runs(s: Session, part: str | None = None, gripper: str | None = None) -> list[Answering]:
    """The runs that answer a request for ``part`` × ``gripper`` (either may be ``None``
    for all): the newest stored run of each part name × gripper name.

    Raises :class:`~gripdb.errors.NotFoundError` when none does, naming what is missing.
    """
    q = (
        sa.select(sa.func.max(RunRow.id))
        .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
        .join(PartRow, AnalysisRow.part_id == PartRow.id)
        .join(GripperRow, RunRow.gripper_id == GripperRow.id)
        .group_by(PartRow.name, GripperRow.name)
    )
    if part:
        q = q.where(PartRow.name == part)
    if gripper:
        q = q.where(GripperRow.name == gripper)
    ids = list(s.scalars(q))
    if not ids:
        what = " and ".join(x for x in (part and f"part {part!r}", gripper and f"gripper {gripper!r}") if x)
        known = part and s.scalar(sa.select(PartRow.id).where(PartRow.name == part).limit(1))
        if part and known is None:
            raise NotFoundError(f"no stored grasps for {what}: no part of that name is stored",
                                hint="run 'gripdb ingest' first; 'gripdb parts' lists what is stored")
        raise NotFoundError(f"no stored grasps for {what or 'any part'}",
                            hint="run 'gripdb ingest' first; 'gripdb parts' lists what is stored")
    rows = s.execute(
        sa.select(RunRow, PartRow, GripperRow)
        .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
        .join(PartRow, AnalysisRow.part_id == PartRow.id)
        .join(GripperRow, RunRow.gripper_id == GripperRow.id)
        .where(RunRow.id.in_(ids))
        .order_by(RunRow.id)
    ).all()
    return [Answering(r, p, g) for r, p, g in rows]


def check_percent(min_overlap: float) -> None:
    """An overlap threshold is a percentage."""
    if not (0 <= min_overlap <= 100):
        raise SettingsError(f"the overlap threshold must be within 0..100 %, got {min_overlap}",
                            field="min_overlap")


def check_threshold(runs: list[Answering], min_overlap: float) -> None:
    """``min_overlap`` must be a percentage (:func:`check_percent`) and reach the storage
    floor of every run that answers (below it, grasps were never stored)."""
    check_percent(min_overlap)
    check_floor(runs, min_overlap)


def check_floor(runs: list[Answering], min_overlap: float) -> None:
    """``min_overlap`` reaches the storage floor of every run in ``runs``."""
    for a in runs:
        floor = a.run.store_min_overlap
        # two thresholds compared (the allowance applies to both alike): only the user's
        # float noise is forgiven
        if min_overlap < floor - DEFAULT.overlap_eps:
            raise SettingsError(
                f"the overlap threshold {min_overlap:g} is below the storage floor {floor:g} "
                f"of the stored run {a.run.id}", field="min_overlap",
                hint="re-ingest with a lower storage floor, forced")


def run_allowances(a: Answering) -> tuple[float, float]:
    """Each finger's overlap allowance (percentage points) of a run: its contact tolerance
    times the jaw's perimeter over its area (the fixed ``overlap_eps`` for a run stored
    before the tolerance was kept)."""
    jaw_a = np.asarray(a.gripper.jaw_a, dtype=np.float64)
    jaw_b = jaw_a if a.gripper.jaw_b is None else np.asarray(a.gripper.jaw_b, dtype=np.float64)
    return jaw_allowance(a.run.contact_tol, jaw_a), jaw_allowance(a.run.contact_tol, jaw_b)


def overlap_threshold(runs: list[Answering], min_overlap: float) -> OverlapThreshold:
    """The ``min-overlap`` filter's value for ``runs``: the threshold and their allowances."""
    return OverlapThreshold(float(min_overlap), {a.run.id: run_allowances(a) for a in runs})


def min_overlap_clause(runs: list[Answering], min_overlap: float):
    """The SQL clause keeping the grasps of ``runs`` whose overlaps reach ``min_overlap``
    within their run's allowances (the ``min-overlap`` filter's)."""
    return MinOverlap().sql(GraspRow, overlap_threshold(runs, min_overlap))


#: the grasp columns a query reads, in this order
GRASP_COLUMNS = ("id", "run", "pair", "reversed", "x", "y", "angle_deg", "overlap_a",
                 "overlap_b", "min_overlap", "width", "collision")


def grasp_columns(s: Session, run_ids: list[int], where=()) -> dict[str, np.ndarray]:
    """The grasps of ``run_ids`` passing the SQL clauses ``where``, best first (the lower
    overlap, then run, pair and row order), as columns of :data:`GRASP_COLUMNS`."""
    g = GraspRow
    rows = s.execute(
        sa.select(g.id, g.run_id, g.pair_idx, g.reversed, g.x, g.y, g.angle_deg, g.overlap_a,
                  g.overlap_b, g.min_overlap, g.width, sa.func.coalesce(g.collision, -1))
        .where(g.run_id.in_(run_ids), *where)
        .order_by(g.min_overlap.desc(), g.run_id, g.pair_idx, g.id)
    ).all()
    # ``collision`` is -1 for grippers without a body (NULL in the table)
    return {k: np.array([r[i] for r in rows]) for i, k in enumerate(GRASP_COLUMNS)}


def collision_free_only():
    """The SQL clause keeping grasps whose body meets nothing (and every grasp of a gripper
    without a body)."""
    return sa.or_(GraspRow.collision.is_(None), GraspRow.collision == 0)


def resting_poses(s: Session, analysis_id: int) -> list[PoseRow]:
    """An analysis's resting poses, most probable first."""
    return list(s.scalars(sa.select(PoseRow).where(PoseRow.analysis_id == analysis_id)
                          .order_by(PoseRow.idx)))


def part_poses(s: Session, part: str) -> tuple[PartRow, list[PoseRow]]:
    """The resting poses of the part called ``part`` (its newest analysis with poses)."""
    prow = s.scalar(sa.select(PartRow).where(PartRow.name == part).order_by(PartRow.id.desc()).limit(1))
    if prow is None:
        raise NotFoundError(f"unknown part {part!r}",
                            hint="run 'gripdb ingest' first; 'gripdb parts' lists what is stored")
    aids = list(s.scalars(sa.select(AnalysisRow.id).where(AnalysisRow.part_id == prow.id)
                          .order_by(AnalysisRow.id.desc())))
    for aid in aids:
        poses = resting_poses(s, aid)
        if poses:
            return prow, poses
    raise NotFoundError(f"no resting poses stored for part {part!r}",
                        hint="ingest it again with this gripdb (poses are kept since 0.2)")


@dataclass
class RunGeometry:
    """What laying out a run's grasps needs: its face pairs and their surfaces' frames and
    rings, and the gripper's jaws."""

    pairs: dict[int, PairRow]
    surfaces: dict[int, SurfaceRow]
    jaw_a: np.ndarray
    jaw_b: np.ndarray

    def faces(self, pair: int, reversed_: bool) -> tuple[int, int]:
        """Surface indices (face A, face B) of a pair, finger A on ``b`` when reversed."""
        p = self.pairs[pair]
        return (p.surface_b, p.surface_a) if reversed_ else (p.surface_a, p.surface_b)

    def frame(self, surface: int) -> Frame:
        return Frame.from_dict(self.surfaces[surface].frame)


def run_geometry(s: Session, a: Answering) -> RunGeometry:
    aid = a.run.analysis_id
    pairs = {p.idx: p for p in s.scalars(sa.select(PairRow).where(PairRow.analysis_id == aid))}
    used = {i for p in pairs.values() for i in (p.surface_a, p.surface_b)}
    surfaces = {r.idx: r for r in s.scalars(
        sa.select(SurfaceRow).where(SurfaceRow.analysis_id == aid, SurfaceRow.idx.in_(used)))}
    jaw_a = np.asarray(a.gripper.jaw_a, dtype=np.float64)
    jaw_b = jaw_a if a.gripper.jaw_b is None else np.asarray(a.gripper.jaw_b, dtype=np.float64)
    return RunGeometry(pairs, surfaces, jaw_a, jaw_b)


def list_parts(s: Session) -> list[dict]:
    """Each stored part once, with its runs (gripper, settings, backend, counts) under it."""
    runs: dict[int, list[dict]] = {}
    q = (
        sa.select(AnalysisRow.part_id, RunRow, GripperRow.name)
        .join(RunRow, RunRow.analysis_id == AnalysisRow.id)
        .join(GripperRow, RunRow.gripper_id == GripperRow.id)
        .order_by(RunRow.id)
    )
    for part_id, run, gname in s.execute(q).all():
        runs.setdefault(part_id, []).append({
            "run": run.id, "gripper": gname, "backend": run.backend,
            "settings": run.settings, "pairs": run.pair_count, "potential": run.potential,
            "suitable": run.suitable, "stored": run.candidate_count,
            "contact_tol": run.contact_tol, "seconds": round(run.seconds, 3), "created_at": run.created_at.isoformat(),
        })
    return [
        {"name": p.name, "content_hash": p.content_hash, "units": p.units,
         "triangles": p.triangle_count, "source_path": p.source_path,
         "runs": runs.get(p.id, [])}
        for p in s.scalars(sa.select(PartRow).order_by(PartRow.name, PartRow.id))
    ]


def counts(s: Session) -> dict:
    """Runs and grasps per part × gripper, and the totals."""
    q = (
        sa.select(PartRow.name, GripperRow.name, sa.func.count(sa.distinct(RunRow.id)),
                  sa.func.count(GraspRow.id))
        .select_from(RunRow)
        .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
        .join(PartRow, AnalysisRow.part_id == PartRow.id)
        .join(GripperRow, RunRow.gripper_id == GripperRow.id)
        .outerjoin(GraspRow, GraspRow.run_id == RunRow.id)
        .group_by(PartRow.name, GripperRow.name)
        .order_by(PartRow.name, GripperRow.name)
    )
    rows = [{"part": p, "gripper": g, "runs": int(r), "grasps": int(n)} for p, g, r, n in s.execute(q).all()]

    def total(table) -> int:
        return int(s.scalar(sa.select(sa.func.count()).select_from(table)))

    totals = {"parts": total(PartRow), "grippers": total(GripperRow), "runs": total(RunRow),
              "grasps": total(GraspRow)}
    return {"by_part_gripper": rows, "totals": totals}


def storage_bytes(store) -> int | None:
    """The database's size on disk (SQLite: the file and its journals; PostgreSQL: the
    database), or None when it cannot be told."""
    import os

    from sqlalchemy.engine import make_url

    url = make_url(store.url)
    if url.get_backend_name() == "sqlite":
        if not (url.database and os.path.exists(url.database)):
            return None
        return sum(os.path.getsize(url.database + ext) for ext in ("", "-wal", "-shm")
                   if os.path.exists(url.database + ext))
    if url.get_backend_name() == "postgresql":
        with store.engine.connect() as conn:
            return int(conn.exec_driver_sql("SELECT pg_database_size(current_database())").scalar())
    return None
