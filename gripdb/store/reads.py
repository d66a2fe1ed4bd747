"""Every read the commands make: which runs answer a request, their grasps, what a record
needs to be laid out, listings and counts.  SQL lives here and in :mod:`.repo` (writes and
the reads an ingest makes), nowhere else.

:func:`answering_runs` is the one rule deciding which stored run answers for a part ×
gripper; ``query``, ``plot``, ``export``, ``export-scene`` all go through it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sqlalchemy as sa
from sqlalchemy.orm import Session, load_only

from .. import grasp_sql
from ..contours import Frame
from ..errors import NotFoundError
from ..filters import MinOverlap, OverlapThreshold
from ..grasp_sql import GRASP_COLUMNS
from ..tolerances import DEFAULT, ring_area
from . import lookup
from .lookup import Answering, Part
from .models import (
    AnalysisRow,
    GraspRow,
    GripperRow,
    PairRow,
    PartNameRow,
    PartRow,
    PoseRow,
    RunRow,
    SurfaceRow,
)

__all__ = ["Answering", "GRASP_COLUMNS", "answering_runs", "part_versions"]


#: executes SQL text in the session's transaction (lookup's rules run on it)
def _executor(s: Session):
    return lambda sql, params: [tuple(r) for r in s.execute(sa.text(sql), params)]


def part_versions(s: Session, part: str | None = None) -> list[tuple[str, Part]]:
    """:func:`.lookup.part_versions` in the session ``s``."""
    return lookup.part_versions(_executor(s), part)


def stored_under(s: Session, name: str) -> list[Part]:
    """Every part version first stored under ``name`` (current or replaced)."""
    return lookup.stored_under(_executor(s), name)


def versions_of(s: Session, part: str) -> list[PartRow]:
    """What ``runs --part`` and ``parts rm`` mean by ``part``: a hash prefix, that version;
    a name, the version it points at and every version stored under it (as rows of the
    session, which ``parts rm`` deletes)."""
    if is_hash_request(s, part):
        wanted = [p.id for _, p in part_versions(s, part)]
    else:
        wanted = {p.id for p in stored_under(s, part)}
        target = s.scalar(sa.select(PartNameRow.part_id).where(PartNameRow.name == part))
        if target is not None:
            wanted.add(target)
        if not wanted:
            part_versions(s, part)  # raises the not-found error
    return [s.get(PartRow, k) for k in sorted(wanted)]


def is_hash_request(s: Session, part: str) -> bool:
    """Whether ``part`` names a version by hash (it is no part name)."""
    return s.get(PartNameRow, part) is None and lookup.hash_like(part.lower())


def answering_runs(s: Session, part: str | None = None, gripper: str | None = None, *,
                   run: int | None = None, distance: float | None = None,
                   rotations: int | None = None) -> list[Answering]:
    """:func:`.lookup.answering_runs` (the one rule deciding which stored runs answer a
    request) in the session ``s``."""
    return lookup.answering_runs(_executor(s), part, gripper, run_id=run, distance=distance,
                                 rotations=rotations)


def check_percent(min_overlap: float) -> None:
    """An overlap threshold is a percentage."""
    lookup.check_percent(min_overlap)


def check_threshold(runs: list[Answering], min_overlap: float) -> None:
    """``min_overlap`` must be a percentage (:func:`check_percent`) and reach the storage
    floor of every run that answers (below it, grasps were never stored)."""
    check_percent(min_overlap)
    check_floor(runs, min_overlap)


def check_floor(runs: list[Answering], min_overlap: float) -> None:
    """``min_overlap`` reaches the storage floor of every run in ``runs``."""
    lookup.check_floor(runs, min_overlap, DEFAULT.overlap_eps)


def run_allowances(a: Answering) -> tuple[float, float]:
    """:func:`.lookup.run_allowances`: each finger's overlap allowance of a run."""
    return lookup.run_allowances(a)


def overlap_threshold(runs: list[Answering], min_overlap: float, indexed: bool = True) -> OverlapThreshold:
    """The ``min-overlap`` filter's value for ``runs``: the threshold and their allowances
    (``indexed``: see :func:`gripdb.grasp_sql.threshold`)."""
    return OverlapThreshold(float(min_overlap), {a.run.id: run_allowances(a) for a in runs}, indexed)


def min_overlap_clause(runs: list[Answering], min_overlap: float):
    """The SQL clause keeping the grasps of ``runs`` whose overlaps reach ``min_overlap``
    within their run's allowances (the ``min-overlap`` filter's)."""
    return MinOverlap().sql(GraspRow, overlap_threshold(runs, min_overlap))


#: the dtype of each of :data:`GRASP_COLUMNS` (the others are float64)
_INT_COLUMNS = {"id": np.int64, "run": np.int64, "pair": np.int64, "reversed": bool,
                "collision": np.int64}


def _grasp_select(run_ids: list[int], where=()):
    # the select list is grasp_sql's (a patch column's NULL, not known, reads as NaN)
    return (sa.select(*map(sa.literal_column, grasp_sql.SELECT_COLUMNS)).select_from(GraspRow)
            .where(sa.text(grasp_sql.runs_in(run_ids)), *where))


def _best_first():
    return (sa.text(grasp_sql.BEST),)


def _as_columns(rows) -> dict[str, np.ndarray]:
    # tuples: numpy probing each Row for the array protocol is slow
    # (None, a NULL patch column, becomes NaN)
    rows = rows if isinstance(rows, list) and (not rows or type(rows[0]) is tuple) else list(map(tuple, rows))
    a = np.array(rows, dtype=np.float64).reshape(-1, len(GRASP_COLUMNS))
    return {k: a[:, i].astype(_INT_COLUMNS.get(k, np.float64)) for i, k in enumerate(GRASP_COLUMNS)}


def grasp_columns(s: Session, run_ids: list[int], where=()) -> dict[str, np.ndarray]:
    """The grasps of ``run_ids`` passing the SQL clauses ``where``, best first (the lower
    overlap, then run, pair and row order), as columns of :data:`GRASP_COLUMNS`."""
    # ``collision`` is -1 for grippers without a body (NULL in the table)
    return _as_columns(s.execute(_grasp_select(run_ids, where).order_by(*_best_first())).all())


def iter_grasp_columns(s: Session, run_ids: list[int], where=(), order_by=None,
                       limit: int | None = None, chunk: int = 10_000):
    """:func:`grasp_columns` in ``order_by`` (default best first) and at most ``limit``
    rows, as column dicts of up to ``chunk`` rows each, read from the database as they are
    used (a server-side cursor on PostgreSQL): memory stays bounded."""
    q = _grasp_select(run_ids, where).order_by(*(order_by or _best_first()))
    if limit is not None:
        q = q.limit(limit)
    for rows in _driver_rows(s, q, chunk):
        yield _as_columns(rows)


#: numbers a server-side cursor's name (several may be open in one transaction)
_CURSORS = itertools.count()


def _driver_rows(s: Session, q, chunk: int):
    """The rows of the select ``q``, ``chunk`` at a time, as the DB-API cursor gives them
    (a server-side cursor on PostgreSQL), in the session's transaction.

    The statement is SQLAlchemy's, compiled for the connection's dialect; only its result
    handling is skipped: a Row object per row (and, through a Session, the ORM's loading)
    cost more than the select and the arrays together on a large answer.  The columns read
    need no result processing (numbers; NULL becomes NaN in :func:`_as_columns`)."""
    conn = s.connection()
    compiled = q.compile(dialect=conn.dialect, compile_kwargs={"render_postcompile": True})
    params = compiled.construct_params()
    if compiled.positional:
        params = tuple(params[k] for k in compiled.positiontup)
    dbapi = conn.dialect.loaded_dbapi
    raw = conn.connection.driver_connection
    cur = None
    try:
        # PostgreSQL: a named (server-side) cursor streams, as stream_results would
        cur = (raw.cursor(name=f"gripdb_grasps_{next(_CURSORS)}") if conn.dialect.name == "postgresql"
               else raw.cursor())
        cur.execute(str(compiled), params)
        while rows := cur.fetchmany(chunk):
            yield rows
    except dbapi.Error as exc:  # as SQLAlchemy's, so the read turns it into one line
        raise sa.exc.DBAPIError.instance(str(compiled), params, exc, dbapi.Error) from exc
    finally:
        if cur is not None:
            try:
                cur.close()
            except dbapi.Error:  # its connection was closed first: nothing is left to end
                pass


def runs_without_patches(s: Session, run_ids: list[int]) -> set[int]:
    """:func:`.lookup.runs_without_patches` in the session ``s``."""
    return lookup.runs_without_patches(_executor(s), run_ids)


def count_grasps(s: Session, run_ids: list[int], where=()) -> int:
    """How many grasps of ``run_ids`` pass ``where`` (one COUNT, on the run index)."""
    return int(s.scalar(sa.select(sa.func.count()).select_from(GraspRow)
                        .where(sa.text(grasp_sql.runs_in(run_ids)), *where)))


def collision_free_only():
    """The SQL clause keeping grasps whose body meets nothing (and every grasp of a gripper
    without a body)."""
    return sa.text(grasp_sql.COLLISION_FREE)


def part_mesh(s: Session, part_id: int) -> bytes:
    """A part version's stored mesh (:func:`.repo.mesh_from_blob` reads it)."""
    return s.scalar(sa.select(PartRow.mesh).where(PartRow.id == part_id))


def resting_poses(s: Session, analysis_id: int) -> list[PoseRow]:
    """An analysis's resting poses, most probable first."""
    return list(s.scalars(sa.select(PoseRow).where(PoseRow.analysis_id == analysis_id)
                          .order_by(PoseRow.idx)))


def part_poses(s: Session, part: str) -> tuple[PartRow, list[PoseRow]]:
    """The resting poses of ``part`` (a name or hash, :func:`part_versions`): those of its
    newest analysis with poses."""
    prow = part_versions(s, part)[-1][1]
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

    @property
    def jaw_area_a(self) -> float:
        return ring_area(self.jaw_a)

    @property
    def jaw_area_b(self) -> float:
        return ring_area(self.jaw_b)


def run_geometry(s: Session, a: Answering, frames_only: bool = False) -> RunGeometry:
    """A run's :class:`RunGeometry`; ``frames_only``: its surfaces with their frames and
    B-rep faces read, the rest (their faces and rings, the bulk of a large part's rows) only
    if asked for -- what laying out records needs."""
    aid = a.run.analysis_id
    pairs = {p.idx: p for p in s.scalars(sa.select(PairRow).where(PairRow.analysis_id == aid))}
    used = {i for p in pairs.values() for i in (p.surface_a, p.surface_b)}
    q = sa.select(SurfaceRow).where(SurfaceRow.analysis_id == aid, SurfaceRow.idx.in_(used))
    if frames_only:
        q = q.options(load_only(SurfaceRow.idx, SurfaceRow.frame, SurfaceRow.brep_faces))
    surfaces = {r.idx: r for r in s.scalars(q)}
    jaw_a = np.asarray(a.gripper.jaw_a, dtype=np.float64)
    jaw_b = jaw_a if a.gripper.jaw_b is None else np.asarray(a.gripper.jaw_b, dtype=np.float64)
    return RunGeometry(pairs, surfaces, jaw_a, jaw_b)


def run_record(run: RunRow, gripper: str, part: PartRow, name: str) -> dict:
    """A run as ``gripdb runs`` and ``gripdb parts`` list it."""
    return {
        "run": run.id, "part": name, "part_hash": part.content_hash, "part_units": part.units,
        "gripper": gripper, "backend": run.backend, "settings": run.settings,
        "pairs": run.pair_count, "potential": run.potential, "suitable": run.suitable,
        "stored": run.candidate_count, "contact_tol": run.contact_tol, "seconds": round(run.seconds, 3),
        "code_version": run.code_version, "created_at": run.created_at.isoformat(),
    }


def _names(s: Session) -> dict[int, list[str]]:
    """Part version id → the names pointing at it."""
    out: dict[int, list[str]] = {}
    for name, pid in s.execute(sa.select(PartNameRow.name, PartNameRow.part_id).order_by(PartNameRow.name)):
        out.setdefault(pid, []).append(name)
    return out


def list_runs(s: Session, part: str | None = None) -> list[dict]:
    """Every stored run (of ``part``'s versions, current and replaced, when given: a name
    means every version stored under it), oldest first; ``answers`` says whether the run
    is the one that answers for its part × gripper by default (:func:`answering_runs`)."""
    names = _names(s)
    q = (sa.select(RunRow, PartRow, GripperRow.name)
         .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
         .join(PartRow, AnalysisRow.part_id == PartRow.id)
         .join(GripperRow, RunRow.gripper_id == GripperRow.id)
         .order_by(RunRow.id))
    if part is not None:
        q = q.where(PartRow.id.in_([p.id for p in versions_of(s, part)]))
    default = set()
    try:
        default = {a.run.id for a in answering_runs(s)}
    except NotFoundError:
        pass
    out = []
    for run, prow, gname in s.execute(q).all():
        rec = run_record(run, gname, prow, (names.get(prow.id) or [prow.name])[0])
        rec["current_version"] = prow.id in names
        rec["answers"] = run.id in default
        out.append(rec)
    return out


def list_parts(s: Session) -> list[dict]:
    """Each stored part version once (current ones first, by name), with the names pointing
    at it and its runs (gripper, settings, backend, counts) under it."""
    names = _names(s)
    runs: dict[int, list[dict]] = {}
    q = (
        sa.select(RunRow, PartRow, GripperRow.name)
        .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
        .join(PartRow, AnalysisRow.part_id == PartRow.id)
        .join(GripperRow, RunRow.gripper_id == GripperRow.id)
        .order_by(RunRow.id)
    )
    for run, prow, gname in s.execute(q).all():
        runs.setdefault(prow.id, []).append(run_record(run, gname, prow, prow.name))
    rows = [
        {"name": (names.get(p.id) or [p.name])[0], "names": names.get(p.id, []),
         "current": p.id in names, "content_hash": p.content_hash, "units": p.units,
         "triangles": p.triangle_count, "source_path": p.source_path,
         "created_at": p.created_at.isoformat(), "runs": runs.get(p.id, [])}
        for p in s.scalars(sa.select(PartRow).order_by(PartRow.name, PartRow.id))
    ]
    return sorted(rows, key=lambda r: (not r["current"], r["name"]))


def counts(s: Session) -> dict:
    """Per part × gripper (current versions): the run that answers, its grasps and how many
    runs are stored for that part's versions; and the totals."""
    try:
        answering = answering_runs(s)
    except NotFoundError:
        answering = []
    names = {a.part.id: a.name for a in answering}
    stored: dict[tuple[str, str], int] = {}
    q = (sa.select(PartRow.id, PartRow.name, GripperRow.name)
         .select_from(RunRow)
         .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
         .join(PartRow, AnalysisRow.part_id == PartRow.id)
         .join(GripperRow, RunRow.gripper_id == GripperRow.id))
    for pid, pname, gname in s.execute(q).all():
        key = (names.get(pid, pname), gname)
        stored[key] = stored.get(key, 0) + 1
    rows = [{"part": a.name, "gripper": a.gripper.name, "run": a.run.id, "part_hash": a.part.content_hash,
             "grasps": a.run.candidate_count, "runs": stored.get((a.name, a.gripper.name), 0)}
            for a in sorted(answering, key=lambda a: (a.name, a.gripper.name))]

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
