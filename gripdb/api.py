"""The library API behind the CLI: ingest parts, query grasps.  A notebook calls these the
same way the command line does."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import sqlalchemy as sa

from . import __version__
from .errors import GripdbError, NotFoundError, SettingsError
from .frames import contacts, grasp_frames, quaternions
from .mesh import load_part
from .pipeline import AnalysisSettings, RunSettings, analyse_part, compute_grasps
from .plugins import Registry, get_registry
from .store import repo
from .store.db import Store
from .store.models import AnalysisRow, GraspRow, GripperRow, PartRow, RunRow, SurfaceRow
from .tolerances import DEFAULT


@dataclass
class IngestReport:
    path: str
    name: str
    faces: int = 0
    surfaces: int = 0
    pairs: int = 0
    potential: int = 0
    suitable: int = 0
    stored: int = 0
    seconds: float = 0.0
    clip_seconds: float = 0.0
    clipped: int = 0
    status: str = "computed"  # computed | already stored | replaced
    reused_analysis: bool = False
    #: seconds the reused analysis took when it was computed (what reuse saved)
    saved_seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)


def ingest(
    store: Store,
    path: str,
    gripper: str,
    run: RunSettings = RunSettings(),
    analysis: AnalysisSettings = AnalysisSettings(),
    backend: str = "fast",
    units: str = "mm",
    force: bool = False,
    registry: Registry | None = None,
    progress=None,
    jobs: int = 1,
) -> IngestReport:
    """Compute and store the grasp set of one part for one gripper.

    Stored faces, contours and pairs of the part are reused; the computation holds no
    database lock, and the result is written in one short transaction (all or nothing).
    ``jobs`` > 1 spreads a large part's face pairs over processes."""
    t0 = time.perf_counter()
    reg = registry or get_registry()
    grip, be = _check(store, gripper, backend, run, analysis, reg)
    got = _compute(store, path, grip, be, run, analysis, units, force, reg, progress, jobs, t0)
    return got if isinstance(got, IngestReport) else _write(store, got, force)


def ingest_many(
    store: Store,
    paths: list[str],
    gripper: str,
    run: RunSettings = RunSettings(),
    analysis: AnalysisSettings = AnalysisSettings(),
    backend: str = "fast",
    units: str = "mm",
    force: bool = False,
    registry: Registry | None = None,
    jobs: int = 1,
    progress=None,
    pair_progress=None,
):
    """Ingest several parts; yields ``(k, path, report or GripdbError)`` as each one ends.

    With ``jobs`` > 1 the parts are computed in that many forked processes, one part per
    process at a time (load, analysis and clipping: everything but the write), and each
    result is written here, in this process, as it arrives -- the database sees one writer
    per ingest and the same short transactions as one by one.  The stored grasps are the
    same as with ``jobs=1``.  One part, or ``jobs=1``: parts in turn, each one's face pairs
    spread over ``jobs`` processes (as ``ingest``), with ``pair_progress(k, path)`` giving
    that part's ``progress(done, total)`` in pairs.  ``progress(done, total)`` counts parts.
    Closing the generator early stops the workers.
    """
    reg = registry or get_registry()
    grip, be = _check(store, gripper, backend, run, analysis, reg)
    args = (grip, be, run, analysis, units, force, reg)
    if jobs <= 1 or len(paths) < 2:
        for k, path in enumerate(paths):
            try:
                t0 = time.perf_counter()
                pairs = pair_progress(k, path) if pair_progress is not None else None
                got = _compute(store, path, *args, pairs, jobs, t0)
                yield k, path, (got if isinstance(got, IngestReport) else _write(store, got, force))
            except GripdbError as exc:
                yield k, path, exc
            if progress is not None:
                progress(k + 1, len(paths))
        return
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed

    _PARTS.update(store=store, args=args)
    ex = ProcessPoolExecutor(max_workers=min(jobs, len(paths)), mp_context=mp.get_context("fork"),
                             initializer=_part_worker_init, initargs=(os.getpid(),))
    try:
        futures = {ex.submit(_compute_in_worker, path): (k, path) for k, path in enumerate(paths)}
        for n_done, f in enumerate(as_completed(futures)):
            k, path = futures[f]
            got = f.result()
            if isinstance(got, _Computed):
                try:
                    got = _write(store, got, force)
                except GripdbError as exc:
                    got = exc
            if isinstance(got, GripdbError) and got.path is None:
                got.path = path
            if progress is not None:
                progress(n_done + 1, len(paths))
            yield k, path, got
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
        _PARTS.clear()


# what a forked part worker reads (set by ingest_many before it submits work)
_PARTS: dict = {}


def _part_worker_init(parent: int) -> None:
    from .pipeline import _worker_init

    _worker_init(parent)
    # the parent's pooled database connections must not be used from a child
    store = _PARTS["store"]
    store.engine.dispose(close=False)
    store.write_engine.dispose(close=False)


def _compute_in_worker(path: str):
    """One part in a worker: its computed result, a stored run's report, or the
    GripdbError it raised (returned, not raised, so it comes back whole)."""
    t0 = time.perf_counter()
    try:
        return _compute(_PARTS["store"], path, *_PARTS["args"], None, 1, t0)
    except GripdbError as exc:
        return exc


@dataclass
class _Computed:
    """One part's computation, ready to be written."""

    rep: IngestReport
    part: object
    geom: object
    grip: object
    run: RunSettings
    analysis: AnalysisSettings
    be: object
    result: object
    t0: float
    #: when the computation ended (a write may wait for others: that is not its time)
    t_done: float = 0.0


def _check(store, gripper, backend, run, analysis, reg):
    """Settings, gripper and backend, checked before any part is read."""
    run.validate()
    analysis.validate()
    grip = resolve_gripper(store, gripper, reg)
    be = reg.get("backend", backend)
    reason = be.unavailable_reason()
    if reason:
        raise SettingsError(f"backend {backend!r} is unavailable: {reason}")
    return grip, be


def _compute(store, path, grip, be, run, analysis, units, force, reg, progress, jobs, t0):
    """Everything of an ingest but the write: a stored run's report (a no-op), or a
    :class:`_Computed`.  Reads the database, holds no lock."""
    loader = _loader_for(reg, path)
    if not force:
        done = _stored_run(store, path, units, analysis, grip, run, be.name)
        if done is not None:
            done.seconds = time.perf_counter() - t0
            return done
    part = load_part(path, loader=loader, units=units, tol=analysis.tolerances)
    rep = IngestReport(path=path, name=part.name, warnings=list(part.warnings))
    # read what is stored already; no lock is held while computing
    geom = None
    with store.read() as s:
        prow = repo.find_part(s, part.content_hash, part.units)
        arow = prow and repo.find_analysis(s, prow.id, analysis)
        if arow:
            geom = repo.load_geometry(s, arow, prow)
            rep.reused_analysis = True
            rep.saved_seconds = arow.seconds
    if geom is None:
        geom = analyse_part(part, reg, analysis)
    rep.faces, rep.surfaces, rep.pairs = len(geom.faces), len(geom.surfaces), len(geom.pairs)
    if not geom.pairs:
        rep.warnings.append("no parallel face pairs: nothing for a parallel-jaw gripper to hold")
    result = compute_grasps(geom, grip, be, run, tol=analysis.tolerances, progress=progress, jobs=jobs)
    if geom.pairs and not result.pairs_used:
        seps = [p.separation for p in geom.pairs]
        rep.warnings.append(
            f"no face pair within the opening of gripper {grip.name!r} "
            f"({grip.opening_min:g}-{grip.opening_max:g} mm; the part's pairs are "
            f"{min(seps):.4g}-{max(seps):.4g} mm apart)")
    return _Computed(rep, part, geom, grip, run, analysis, be, result, t0, time.perf_counter())


def _write(store, c: _Computed, force: bool) -> IngestReport:
    """One short write transaction (BEGIN IMMEDIATE on SQLite): part, analysis, run,
    grasps.  On PostgreSQL two writers may insert the same new part or gripper at once:
    the loser's transaction rolls back whole, and it tries again, finding the winner's rows."""
    t0 = c.t0 + (time.perf_counter() - c.t_done)  # not counting a wait for the writer
    for attempt in range(3):
        try:
            return _write_run(store, c.rep, c.part, c.analysis, c.geom, c.grip, c.run, c.be,
                              c.result, force, t0)
        except sa.exc.IntegrityError:
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


def _write_run(store, rep, part, analysis, geom, grip, run, be, result, force, t0) -> IngestReport:
    with store.write() as s:
        prow = repo.find_part(s, part.content_hash, part.units) or repo.add_part(s, part)
        arow = repo.find_analysis(s, prow.id, analysis) or repo.add_analysis(s, prow.id, analysis, geom)
        grow = repo.gripper_row(s, grip)
        existing = repo.find_run(s, arow.id, grow.id, run, be.name)
        if existing is not None and not force:
            # another process stored the same run while this one computed
            rep.status = "already stored"
            rep.pairs, rep.potential, rep.suitable = existing.pair_count, existing.potential, existing.suitable
            rep.stored = existing.candidate_count
            rep.seconds = time.perf_counter() - t0
            return rep
        if existing is not None:
            s.delete(existing)
            s.flush()
            rep.status = "replaced"
        repo.add_run(s, arow.id, grow.id, run, be.name, __version__, result)
        rep.pairs = len(result.pairs_used)
        rep.potential, rep.suitable = result.potential, result.suitable
        rep.stored = len(result.candidates["x"])
        rep.clip_seconds, rep.clipped = result.clip_seconds, result.clipped
    rep.seconds = time.perf_counter() - t0
    return rep


def resolve_gripper(store: Store | None, name: str, registry: Registry | None = None):
    """The gripper called ``name``: built-in or from a plugin (the registry), else one a
    user added to the database (``gripdb gripper add``)."""
    from .grippers import resolve

    return resolve(store, name, registry or get_registry())


def _stored_run(store, path, units, analysis, grip, run, backend) -> IngestReport | None:
    """The report of a run stored before for this very file and settings, read without
    loading the mesh (a re-ingest is a no-op), or None."""
    import os

    from .mesh import file_hash, part_name

    if not os.path.isfile(path):
        return None
    with store.read() as s:
        prow = repo.find_part(s, file_hash(path), units)
        arow = prow and repo.find_analysis(s, prow.id, analysis)
        grow = arow and s.scalar(sa.select(GripperRow).where(GripperRow.definition_hash == grip.definition_hash))
        existing = grow and repo.find_run(s, arow.id, grow.id, run, backend)
        if not existing:
            return None
        surfaces = s.scalar(sa.select(sa.func.count()).select_from(SurfaceRow).where(SurfaceRow.analysis_id == arow.id))
        return IngestReport(
            path=path, name=part_name(path), faces=arow.face_count, surfaces=surfaces,
            pairs=existing.pair_count, potential=existing.potential, suitable=existing.suitable,
            stored=existing.candidate_count, status="already stored", reused_analysis=True,
        )


def _loader_for(reg: Registry, path: str):
    ext = "." + path.rsplit(".", 1)[-1].lower() if "." in path else ""
    for entry in reg.all("loader"):
        if ext in getattr(entry.obj, "extensions", ()):
            return entry.obj
    from .errors import InputError

    known = sorted({e for x in reg.all("loader") for e in x.obj.extensions})
    raise InputError(f"no loader for {ext or 'files without extension'}", path=path,
                     hint="known: " + " ".join(known))


ORDERS = ("best", "pair", "width")

GRASP_COLUMNS = ("id", "run", "pair", "reversed", "x", "y", "angle_deg", "overlap_a",
                 "overlap_b", "min_overlap", "width")


def query(
    store: Store,
    part: str | None = None,
    gripper: str | None = None,
    min_overlap: float = 100.0,
    limit: int | None = None,
    filters: dict | None = None,
    registry: Registry | None = None,
    order: str = "best",
) -> list[dict]:
    """Grasps from the newest run of each part × gripper as DESIGN.md's JSON records.

    Filters see the candidates best first (both overlaps, then the lower one); ``order``
    then sorts what they kept: ``best``, ``pair`` (pair, centre, angle) or ``width``
    (narrowest opening first), before ``limit``.  No geometry is recomputed beyond laying
    out poses."""
    reg = registry or get_registry()
    if order not in ORDERS:
        raise SettingsError(f"unknown order {order!r}", hint="use one of " + ", ".join(ORDERS))
    if not (0 <= min_overlap <= 100):
        raise SettingsError(f"--min-overlap must be within 0..100, got {min_overlap}")
    with store.read() as s:
        newest = (
            sa.select(sa.func.max(RunRow.id).label("id"))
            .join(AnalysisRow, RunRow.analysis_id == AnalysisRow.id)
            .join(PartRow, AnalysisRow.part_id == PartRow.id)
            .join(GripperRow, RunRow.gripper_id == GripperRow.id)
            .group_by(AnalysisRow.part_id, RunRow.gripper_id)
        )
        if part:
            newest = newest.where(PartRow.name == part)
        if gripper:
            newest = newest.where(GripperRow.name == gripper)
        run_ids = list(s.scalars(newest))
        if not run_ids:
            what = " and ".join(x for x in (part and f"part {part!r}", gripper and f"gripper {gripper!r}") if x)
            raise NotFoundError(f"no stored grasps for {what or 'any part'}",
                                hint="run 'gripdb ingest' first; 'gripdb parts' lists what is stored")
        runs = {
            r.id: r
            for r in s.scalars(sa.select(RunRow).where(RunRow.id.in_(run_ids)))
        }
        for r in runs.values():
            if min_overlap < r.store_min_overlap - DEFAULT.overlap_eps:
                raise SettingsError(
                    f"--min-overlap {min_overlap:g} is below the storage floor "
                    f"{r.store_min_overlap:g} of the stored run {r.id}",
                    hint="re-ingest with a lower --store-min-overlap and --force",
                )
        # the threshold is a filter too; filters that can say it in SQL (sql()) narrow the
        # rows read, through the (run_id, min_overlap) index; the others run on the rows
        active = [(reg.get("filter", name), value)
                  for name, value in {"min-overlap": min_overlap, **(filters or {})}.items()
                  if value is not None]
        where = [GraspRow.run_id.in_(run_ids)]
        in_python = []
        for f, value in active:
            clause = f.sql(GraspRow, value)
            if clause is None:
                in_python.append((f, value))
            else:
                where.append(clause)
        rows = s.execute(
            sa.select(GraspRow.id, GraspRow.run_id, GraspRow.pair_idx, GraspRow.reversed,
                      GraspRow.x, GraspRow.y, GraspRow.angle_deg, GraspRow.overlap_a,
                      GraspRow.overlap_b, GraspRow.min_overlap, GraspRow.width)
            .where(*where)
            .order_by(GraspRow.min_overlap.desc(), GraspRow.run_id, GraspRow.pair_idx, GraspRow.id)
        ).all()
        cols = {k: np.array([r[i] for r in rows]) for i, k in enumerate(GRASP_COLUMNS)}
        if not rows:
            return []
        keep = np.ones(len(rows), dtype=bool)
        for f, value in in_python:
            sub = {k: v[keep] for k, v in cols.items()}
            mask = f.apply(sub, value)
            idx = np.flatnonzero(keep)
            keep[idx[~mask]] = False
        sel = np.flatnonzero(keep)
        if order == "pair":
            sel = sel[np.lexsort((cols["angle_deg"][sel], cols["y"][sel], cols["x"][sel],
                                  cols["reversed"][sel], cols["pair"][sel], cols["run"][sel]))]
        elif order == "width":
            sel = sel[np.argsort(cols["width"][sel], kind="stable")]
        if limit is not None:
            sel = sel[:limit]
        return _records(s, runs, {k: v[sel] for k, v in cols.items()})


def _records(s, runs, g) -> list[dict]:
    out_index: dict[int, dict] = {}
    by_run: dict[int, list[int]] = {}
    for i, rid in enumerate(g["run"].tolist()):
        by_run.setdefault(rid, []).append(i)
    for rid, idxs in by_run.items():
        run = runs[rid]
        analysis = s.get(AnalysisRow, run.analysis_id)
        prow = s.get(PartRow, analysis.part_id)
        grow = s.get(GripperRow, run.gripper_id)
        pairs = {p.idx: p for p in s.scalars(sa.select(repo.PairRow).where(repo.PairRow.analysis_id == analysis.id))}
        surf_cache: dict[int, SurfaceRow] = {}

        def surface(i, _aid=analysis.id, _cache=surf_cache):
            if i not in _cache:
                _cache[i] = s.scalar(sa.select(SurfaceRow).where(SurfaceRow.analysis_id == _aid, SurfaceRow.idx == i))
            return _cache[i]

        jaw_a = np.asarray(grow.jaw_a)
        jaw_b = jaw_a if grow.jaw_b is None else np.asarray(grow.jaw_b)
        idxs = np.asarray(idxs)
        keys = np.column_stack([g["pair"][idxs], g["reversed"][idxs].astype(int)])
        for key in np.unique(keys, axis=0):
            sub = idxs[(keys == key).all(axis=1)]
            pair = pairs[int(key[0])]
            fa, fb = (pair.surface_b, pair.surface_a) if key[1] else (pair.surface_a, pair.surface_b)
            from .contours import Frame

            fra = Frame.from_dict(surface(fa).frame)
            frb = Frame.from_dict(surface(fb).frame)
            off_a, off_b = float(fra.normal @ fra.origin), float(frb.normal @ frb.origin)
            placements = np.column_stack([g["x"][sub], g["y"][sub], np.radians(g["angle_deg"][sub])])
            fr = grasp_frames(fra, frb.normal, off_b, placements)
            ca = contacts(fr, jaw_a, fra.normal, off_a)
            cb = contacts(fr, jaw_b, frb.normal, off_b)
            quat = quaternions(fr["pose"][:, :3, :3])
            # round and convert whole arrays at once: building records is the hot part
            pose = _rl(fr["pose"])
            origin = _rl(fr["origin"])
            width = _rl(fr["width"])
            qs = _rl(quat)
            ca_l, cb_l = _rl(ca), _rl(cb)
            xs, ys, angs = _rl(g["x"][sub]), _rl(g["y"][sub]), _rl(g["angle_deg"][sub])
            oas, obs = _rl(g["overlap_a"][sub]), _rl(g["overlap_b"][sub])
            base = {"part": prow.name, "gripper": grow.name, "pair": int(key[0]),
                    "face_a": int(fa), "face_b": int(fb)}
            for j, i in enumerate(sub.tolist()):
                q = qs[j]
                out_index[i] = {
                    **base, "x": xs[j], "y": ys[j], "angle_deg": angs[j],
                    "overlap_a": oas[j], "overlap_b": obs[j], "width": width[j],
                    "pose": pose[j], "position": origin[j],
                    "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                    "contact_a": ca_l[j], "contact_b": cb_l[j],
                }
    return [out_index[i] for i in range(len(g["id"]))]


def _rl(a: np.ndarray) -> list:
    """An array rounded to 9 decimals (nanometres; drops float noise and -0.0), as lists."""
    return (np.round(np.asarray(a, dtype=np.float64), 9) + 0.0).tolist()
