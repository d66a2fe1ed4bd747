"""The library API behind the CLI: ingest parts, query grasps, draw them.  A notebook calls
these the same way the command line does (the names are also at the package root:
``gripdb.ingest``, ``gripdb.query``, ``gripdb.open_store``)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np
import sqlalchemy as sa

from . import __version__
from .body import GripperBody
from .collision import PartSolid
from .errors import GripdbError, InputError, NotFoundError, SettingsError
from .frames import contacts, grasp_frames, quaternions
from .grippers import Gripper
from .limits import Limits
from .limits import current as current_limits
from .mesh import Part, check_path, file_hash, load_part, part_name, shown_path
from .pipeline import analyse_part, body_collisions, compute_grasps, placement_check
from .plugins import Registry, get_registry
from .pool import fork_map
from .poses import (
    PoseWarning,
    RestingPose,
    above_table,
    approach_angle_deg,
    down_in_part,
    pose_in_table,
    stable_poses,
)
from .results import PartGeometry, RunResult
from .settings import AnalysisSettings, IngestPlan, RunSettings
from .store import grippers as stored_grippers
from .store import reads, repo
from .store.db import Store

#: ``progress(done, total)``
Progress = Callable[[int, int], None]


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
    #: stored candidates whose body meets nothing (None: the gripper has no body)
    reachable: int | None = None
    #: seconds the body's collision check took
    body_seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)


@dataclass
class _Prepared:
    """A plan checked against the registry and the store: the objects it names."""

    plan: IngestPlan
    gripper: Gripper
    backend: object
    registry: Registry
    #: the resource limits in force (read and checked once, before any part)
    limits: Limits


def _plan(gripper: str | None, plan: IngestPlan | None, options: dict) -> IngestPlan:
    if plan is None:
        if gripper is None:
            raise SettingsError("a gripper name is needed", field="gripper")
        plan = IngestPlan(gripper=gripper, **options)
    elif gripper is not None or options:
        plan = replace(plan, **({"gripper": gripper} if gripper is not None else {}), **options)
    plan.validate()
    return plan


def prepare(store: Store, plan: IngestPlan, registry: Registry | None = None) -> _Prepared:
    """Resolve a validated plan's gripper and backend, before any part is read."""
    reg = registry or get_registry()
    limits = current_limits()  # a bad GRIPDB_MAX_* value is refused even for a no-op ingest
    grip = resolve_gripper(store, plan.gripper, reg)
    be = reg.get("backend", plan.backend)
    reason = be.unavailable_reason()
    if reason:
        raise SettingsError(f"backend {plan.backend!r} is unavailable: {reason}", field="backend")
    return _Prepared(plan, grip, be, reg, limits)


def ingest(store: Store, path: str, gripper: str | None = None, *, plan: IngestPlan | None = None,
           registry: Registry | None = None, progress: Progress | None = None,
           **options) -> IngestReport:
    """Compute and store the grasp set of one part for one gripper.

    Give the gripper's name (and any :class:`~gripdb.settings.IngestPlan` field as a
    keyword: ``run=RunSettings(distance=2)``, ``backend="vatti"``, ``units="m"``,
    ``force=True``, ``jobs=2``) or a whole ``plan``.  Stored faces, contours and pairs of the
    part are reused; the computation holds no database lock, and the result is written in
    one short transaction (all or nothing).  ``jobs`` > 1 spreads the part's face pairs over
    processes; ``progress(done, total)`` counts face pairs."""
    t0 = time.perf_counter()
    prep = prepare(store, _plan(gripper, plan, options), registry)
    got = _compute(store, prep, path, progress, prep.plan.jobs, t0)
    return got if isinstance(got, IngestReport) else _write(store, prep, got)


def ingest_many(store: Store, paths: list[str], gripper: str | None = None, *,
                plan: IngestPlan | None = None, registry: Registry | None = None,
                progress: Progress | None = None,
                pair_progress: Callable[[int, str], Progress | None] | None = None,
                **options) -> Iterator[tuple[int, str, IngestReport | GripdbError]]:
    """Ingest several parts (the plan as for :func:`ingest`); yields
    ``(k, path, report or GripdbError)`` as each one ends.

    With ``jobs`` > 1 the parts are computed in that many forked processes, one part per
    process at a time (load, analysis and clipping: everything but the write), and each
    result is written here, in this process, as it arrives -- the database sees one writer
    per ingest and the same short transactions as one by one.  The stored grasps are the
    same as with ``jobs=1``.  One part, or ``jobs=1``: parts in turn, each one's face pairs
    spread over ``jobs`` processes (as ``ingest``), with ``pair_progress(k, path)`` giving
    that part's ``progress(done, total)`` in pairs.  ``progress(done, total)`` counts parts.
    Closing the generator early stops the workers.
    """
    prep = prepare(store, _plan(gripper, plan, options), registry)
    jobs = prep.plan.jobs
    if jobs <= 1 or len(paths) < 2:
        for k, path in enumerate(paths):
            try:
                t0 = time.perf_counter()
                pairs = pair_progress(k, path) if pair_progress is not None else None
                got = _compute(store, prep, path, pairs, jobs, t0)
                yield k, path, (got if isinstance(got, IngestReport) else _write(store, prep, got))
            except GripdbError as exc:
                if exc.path is None:
                    exc.path = shown_path(path)
                yield k, path, exc
            if progress is not None:
                progress(k + 1, len(paths))
        return
    for n_done, (k, got) in enumerate(fork_map(_compute_in_worker, range(len(paths)), jobs,
                                               state=(store, prep, paths), setup=_drop_connections)):
        path = paths[k]
        if isinstance(got, _Computed):
            try:
                got = _write(store, prep, got)
            except GripdbError as exc:
                got = exc
        if isinstance(got, GripdbError) and got.path is None:
            got.path = shown_path(path)
        if progress is not None:
            progress(n_done + 1, len(paths))
        yield k, path, got


def _drop_connections(state) -> None:
    """In a forked part worker: the parent's pooled connections must not be used here."""
    store = state[0]
    store.engine.dispose(close=False)
    store.write_engine.dispose(close=False)


def _compute_in_worker(state, k: int):
    """One part in a worker: its computed result, a stored run's report, or the
    GripdbError it raised (returned, not raised, so it comes back whole)."""
    store, prep, paths = state
    try:
        return _compute(store, prep, paths[k], None, 1, time.perf_counter())
    except GripdbError as exc:
        return exc


@dataclass
class _Computed:
    """One part's computation, ready to be written."""

    rep: IngestReport
    part: Part
    geom: PartGeometry
    result: RunResult
    #: resting poses to store with the analysis (None: stored already)
    poses: list | None
    t0: float
    #: when the computation ended (a write may wait for others: that is not its time)
    t_done: float = 0.0


def _compute(store: Store, prep: _Prepared, path: str, progress, jobs: int, t0: float):
    """Everything of an ingest but the write: a stored run's report (a no-op), or a
    :class:`_Computed`.  Reads the database, holds no lock.  The file is hashed once."""
    plan = prep.plan
    check_path(path, prep.limits)  # the path, its size and STL triangle count, before hashing
    loader = _loader_for(prep.registry, path)
    digest = _hash_file(path)
    if not plan.force:
        done = _stored_run(store, path, digest, prep)
        if done is not None:
            done.seconds = time.perf_counter() - t0
            return done
    part = load_part(path, loader=loader, units=plan.units, tol=plan.analysis.tolerances,
                     limits=prep.limits, content_hash=digest)
    rep = IngestReport(path=path, name=part.name, warnings=list(part.warnings))
    # read what is stored already; no lock is held while computing
    geom, poses, new_poses, shared = None, None, None, None
    grip = prep.gripper
    with store.read() as s:
        prow = repo.find_part(s, part.content_hash, part.units)
        arow = prow and repo.find_analysis(s, prow.id, plan.analysis)
        if arow:
            geom = repo.load_geometry(s, arow, prow)
            rep.reused_analysis = True
            rep.saved_seconds = arow.seconds
            poses = [pose_from_row(r) for r in reads.resting_poses(s, arow.id)] or None
            if grip.body is not None:
                shared = repo.shared_overlaps(s, arow.id, grip, plan.run, prep.backend.name)
                shared = shared and repo.run_candidates(s, shared)
    if geom is None:  # the placement limit is checked before the contours are made
        geom = analyse_part(part, prep.registry, plan.analysis,
                            before_contours=placement_check(grip, plan.run, prep.limits))
    if poses is None:  # a new analysis, or one stored before gripdb kept resting poses
        poses = new_poses = _resting_poses(part, rep)
    rep.faces, rep.surfaces, rep.pairs = len(geom.faces), len(geom.surfaces), len(geom.pairs)
    if not geom.pairs:
        rep.warnings.append("no parallel face pairs: nothing for a parallel-jaw gripper to hold")
    if shared is not None:  # the same pads on this part: only the body is new
        result = shared
    else:
        downs = (np.array([down_in_part(p) for p in poses]).reshape(-1, 3)
                 if grip.body is not None else None)
        result = compute_grasps(geom, grip, prep.backend, plan.run, tol=plan.analysis.tolerances,
                                progress=progress, jobs=jobs, downs=downs, limits=prep.limits)
    if grip.body is not None:
        t = time.perf_counter()
        mask = body_collisions(PartSolid.from_part(part), geom, grip, result.candidates)
        result.candidates["collision"] = mask
        rep.reachable = int((mask == 0).sum())
        rep.body_seconds = time.perf_counter() - t
    if geom.pairs and not result.pairs_used:
        seps = [p.separation for p in geom.pairs]
        rep.warnings.append(
            f"no face pair within the opening of gripper {grip.name!r} "
            f"({grip.opening_min:g}-{grip.opening_max:g} mm; the part's pairs are "
            f"{min(seps):.4g}-{max(seps):.4g} mm apart)")
    return _Computed(rep, part, geom, result, new_poses, t0, time.perf_counter())


def _resting_poses(part: Part, rep: IngestReport) -> list:
    """The part's resting poses; what they had to assume becomes a warning of the report,
    and a part with none (a flat one) gets a warning and no poses."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PoseWarning)
        try:
            poses = stable_poses(part.vertices, part.faces)
        except GripdbError as exc:
            rep.warnings.append(f"no resting poses: {exc.message}")
            return []
    rep.warnings.extend(str(w.message) for w in caught if issubclass(w.category, PoseWarning))
    return poses


def pose_from_row(row) -> RestingPose:
    t = np.asarray(row.transform, dtype=np.float64)
    down = np.linalg.inv(t)[:3, :3] @ np.array([0.0, 0.0, -1.0])
    # the stored pose keeps its transform; the centre of mass it was computed for is not kept
    return RestingPose(index=row.idx, probability=row.probability, transform=t,
                       normal=down, center_mass=np.full(3, np.nan), com_source=row.com_source)


def _hash_file(path: str) -> str | None:
    """The file's content hash, or None when it cannot be read (load_part then says why)."""
    if not os.path.isfile(path):
        return None
    try:
        return file_hash(path)
    except OSError:
        return None


def _write(store: Store, prep: _Prepared, c: _Computed) -> IngestReport:
    """One short write transaction (BEGIN IMMEDIATE on SQLite): part, analysis, run,
    grasps.  On PostgreSQL two writers may insert the same new part or gripper at once:
    the loser's transaction rolls back whole, and it tries again, finding the winner's rows."""
    t0 = c.t0 + (time.perf_counter() - c.t_done)  # not counting a wait for the writer
    for attempt in range(3):
        try:
            return _write_run(store, prep, c, t0)
        except sa.exc.IntegrityError:
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


def _write_run(store: Store, prep: _Prepared, c: _Computed, t0: float) -> IngestReport:
    rep, plan, result = c.rep, prep.plan, c.result
    with store.write() as s:
        prow = repo.find_part(s, c.part.content_hash, c.part.units) or repo.add_part(s, c.part)
        arow = (repo.find_analysis(s, prow.id, plan.analysis)
                or repo.add_analysis(s, prow.id, plan.analysis, c.geom))
        if c.poses and not reads.resting_poses(s, arow.id):
            repo.add_poses(s, arow.id, c.poses)
        grow = repo.gripper_row(s, prep.gripper)
        existing = repo.find_run(s, arow.id, grow.id, plan.run, prep.backend.name)
        if existing is not None and not plan.force:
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
        repo.add_run(s, arow.id, grow.id, plan.run, prep.backend.name, __version__, result)
        rep.pairs = len(result.pairs_used)
        rep.potential, rep.suitable = result.potential, result.suitable
        rep.stored = len(result.candidates["x"])
        rep.clip_seconds, rep.clipped = result.clip_seconds, result.clipped
        if "collision" in result.candidates:
            rep.reachable = int((result.candidates["collision"] == 0).sum())
    rep.seconds = time.perf_counter() - t0
    return rep


def resolve_gripper(store: Store | None, name: str, registry: Registry | None = None) -> Gripper:
    """The gripper called ``name``: built-in or from a plugin (the registry), else one a
    user added to the database (``gripdb gripper add``)."""
    return stored_grippers.resolve(store, name, registry or get_registry())


def _stored_run(store: Store, path: str, digest: str | None, prep: _Prepared) -> IngestReport | None:
    """The report of a run stored before for this very file and settings, read without
    loading the mesh (a re-ingest is a no-op), or None."""
    if digest is None:
        return None
    plan = prep.plan
    with store.read() as s:
        prow = repo.find_part(s, digest, plan.units)
        arow = prow and repo.find_analysis(s, prow.id, plan.analysis)
        grow = arow and repo.find_gripper_by_hash(s, prep.gripper.definition_hash)
        existing = grow and repo.find_run(s, arow.id, grow.id, plan.run, prep.backend.name)
        if not existing:
            return None
        return IngestReport(
            path=path, name=part_name(path), faces=arow.face_count,
            surfaces=repo.surface_count(s, arow.id), pairs=existing.pair_count,
            potential=existing.potential, suitable=existing.suitable,
            stored=existing.candidate_count, status="already stored", reused_analysis=True,
        )


def _loader_for(reg: Registry, path: str):
    ext = "." + path.rsplit(".", 1)[-1].lower() if "." in path else ""
    for entry in reg.all("loader"):
        if ext in getattr(entry.obj, "extensions", ()):
            return entry.obj
    known = sorted({e for x in reg.all("loader") for e in x.obj.extensions})
    raise InputError(f"no loader for {ext or 'files without extension'}", path=path,
                     hint="known: " + " ".join(known))


ORDERS = ("best", "pair", "width")


def query(
    store: Store,
    part: str | None = None,
    gripper: str | None = None,
    min_overlap: float = 100.0,
    limit: int | None = None,
    filters: dict | None = None,
    registry: Registry | None = None,
    order: str = "best",
    include_colliding: bool = False,
    resting_pose: int | None = None,
    approach_cone: float | None = None,
) -> list[dict]:
    """Grasps from the runs that answer (:func:`gripdb.store.reads.answering_runs`) as
    DESIGN.md's JSON records.

    Filters see the candidates best first (both overlaps, then the lower one); ``order``
    then sorts what they kept: ``best``, ``pair`` (pair, centre, angle) or ``width``
    (narrowest opening first), before ``limit``.  No geometry is recomputed beyond laying
    out poses.

    For a gripper with a body only collision-free grasps answer, unless
    ``include_colliding``; every record says ``collision_free`` (``None`` for a gripper
    without a body).  ``resting_pose`` K keeps the grasps whose body (fingers at pre-grasp,
    their sweep, palm; the pads for a gripper without a body) stays above the table with
    the part in its pose K, and adds ``pose_table`` (the grasp pose in the table's frame);
    ``approach_cone`` then keeps those whose approach is within that many degrees of
    straight down."""
    reg = registry or get_registry()
    if order not in ORDERS:
        raise SettingsError(f"unknown order {order!r}", field="order",
                            hint="use one of " + ", ".join(ORDERS))
    reads.check_percent(min_overlap)  # before the runs are looked up: a usage error first
    if approach_cone is not None:
        if resting_pose is None:
            raise SettingsError("an approach cone needs a resting pose (straight down in which pose?)",
                                field="approach_cone")
        if not (0 <= approach_cone <= 180):
            raise SettingsError(f"the approach cone must be within 0..180 degrees, got {approach_cone}",
                                field="approach_cone")
    if resting_pose is not None and resting_pose < 0:
        raise SettingsError(f"a resting pose index is >= 0, got {resting_pose}", field="resting_pose")
    with store.read() as s:
        runs = reads.answering_runs(s, part, gripper)
        reads.check_floor(runs, min_overlap)
        # the threshold is a filter too; filters that can say it in SQL (sql()) narrow the
        # rows read, through the (run_id, min_overlap) index; the others run on the rows
        active = [(reg.get("filter", name), value)
                  for name, value in {"min-overlap": min_overlap, **(filters or {})}.items()
                  if value is not None]
        where = [] if include_colliding else [reads.collision_free_only()]
        in_python = []
        for f, value in active:
            clause = f.sql(reads.GraspRow, value)
            if clause is None:
                in_python.append((f, value))
            else:
                where.append(clause)
        cols = reads.grasp_columns(s, [a.run.id for a in runs], where)
        if not len(cols["id"]):
            return []
        keep = np.ones(len(cols["id"]), dtype=bool)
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
        if limit is not None and resting_pose is None:
            sel = sel[:limit]
        layout = _layout(s, runs, {k: v[sel] for k, v in cols.items()}, resting_pose, approach_cone)
    return _records(layout, limit)


@dataclass
class _Group:
    """Records of one (run, pair, way round), laid out together."""

    rows: np.ndarray
    base: dict
    frames: dict
    contact_a: np.ndarray
    contact_b: np.ndarray
    table: np.ndarray | None


def _layout(s, runs: list[reads.Answering], g: dict[str, np.ndarray], resting_pose: int | None,
            cone: float | None) -> tuple[dict, list[_Group], np.ndarray]:
    """Poses and contacts of the rows ``g``, by group; with a resting pose, which rows keep
    the gripper above the table (and within the approach cone)."""
    keep = np.ones(len(g["id"]), dtype=bool)
    groups: list[_Group] = []
    by_run: dict[int, list[int]] = {}
    for i, rid in enumerate(g["run"].tolist()):
        by_run.setdefault(rid, []).append(i)
    answering = {a.run.id: a for a in runs}
    for rid, idxs in by_run.items():
        a = answering[rid]
        geo = reads.run_geometry(s, a)
        rest = body = None
        if resting_pose is not None:
            poses = reads.resting_poses(s, a.run.analysis_id)
            if resting_pose >= len(poses):
                raise NotFoundError(f"part {a.part.name!r} has {len(poses)} resting poses, "
                                    f"no pose {resting_pose}", hint=f"'gripdb poses {a.part.name}' lists them")
            rest = pose_from_row(poses[resting_pose])
            body = None if a.gripper.body is None else GripperBody.from_definition(a.gripper.body)
        idxs = np.asarray(idxs)
        keys = np.column_stack([g["pair"][idxs], g["reversed"][idxs].astype(int)])
        for key in np.unique(keys, axis=0):
            sub = idxs[(keys == key).all(axis=1)]
            fa, fb = geo.faces(int(key[0]), bool(key[1]))
            fra, frb = geo.frame(fa), geo.frame(fb)
            off_a, off_b = float(fra.normal @ fra.origin), float(frb.normal @ frb.origin)
            placements = np.column_stack([g["x"][sub], g["y"][sub], np.radians(g["angle_deg"][sub])])
            fr = grasp_frames(fra, frb.normal, off_b, placements)
            ca = contacts(fr, geo.jaw_a, fra.normal, off_a)
            cb = contacts(fr, geo.jaw_b, frb.normal, off_b)
            table = None
            if rest is not None:
                pts = np.concatenate([ca, cb, _body_points(body, geo, fr, a.gripper.opening_max)], axis=1)
                ok = above_table(pts, rest, tol=1e-6 * max(1.0, float(np.abs(pts).max())))
                table = pose_in_table(fr["pose"], rest)
                if cone is not None:
                    ok &= approach_angle_deg(table[:, :3, 2], np.array([0.0, 0.0, -1.0])) <= cone + 1e-9
                keep[sub] &= ok
            base = {"part": a.part.name, "gripper": a.gripper.name, "pair": int(key[0]),
                    "face_a": int(fa), "face_b": int(fb)}
            groups.append(_Group(sub, base, fr, ca, cb, table))
    return g, groups, keep


def _body_points(body: GripperBody | None, geo, fr: dict, opening_max: float) -> np.ndarray:
    """The corners of the body's volumes (fingers' sweeps from pre-grasp, palm) of each
    grasp in the part's frame: ``(k, p, 3)`` (``p = 0`` without a body)."""
    if body is None:
        return np.zeros((len(fr["width"]), 0, 3))
    return np.concatenate(body.placed_corners(geo.jaw_a, geo.jaw_b, fr["pose"], fr["width"],
                                              opening_max), axis=1)


def _records(layout, limit: int | None) -> list[dict]:
    g, groups, keep = layout
    order = np.flatnonzero(keep)
    if limit is not None:
        order = order[:limit]
    wanted = np.zeros(len(keep), dtype=bool)
    wanted[order] = True
    out_index: dict[int, dict] = {}
    for grp in groups:
        take = wanted[grp.rows]
        if not take.any():
            continue
        sub = grp.rows[take]
        fr = {k: v[take] for k, v in grp.frames.items()}
        quat = quaternions(fr["pose"][:, :3, :3])
        # round and convert whole arrays at once: building records is the hot part
        pose, origin, width, qs = _rl(fr["pose"]), _rl(fr["origin"]), _rl(fr["width"]), _rl(quat)
        ca_l, cb_l = _rl(grp.contact_a[take]), _rl(grp.contact_b[take])
        xs, ys, angs = _rl(g["x"][sub]), _rl(g["y"][sub]), _rl(g["angle_deg"][sub])
        oas, obs = _rl(g["overlap_a"][sub]), _rl(g["overlap_b"][sub])
        coll = g["collision"][sub].tolist()
        table = None if grp.table is None else _rl(grp.table[take])
        for j, i in enumerate(sub.tolist()):
            q = qs[j]
            rec = {
                **grp.base, "x": xs[j], "y": ys[j], "angle_deg": angs[j],
                "overlap_a": oas[j], "overlap_b": obs[j], "width": width[j],
                "pose": pose[j], "position": origin[j],
                "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                "contact_a": ca_l[j], "contact_b": cb_l[j],
                "collision_free": None if coll[j] < 0 else coll[j] == 0,
            }
            if table is not None:
                rec["pose_table"] = table[j]
            out_index[i] = rec
    return [out_index[i] for i in order.tolist()]


def _rl(a: np.ndarray) -> list:
    """An array rounded to 9 decimals (nanometres; drops float noise and -0.0), as lists."""
    return (np.round(np.asarray(a, dtype=np.float64), 9) + 0.0).tolist()


# --- listings, pictures and scenes -----------------------------------------------------


def list_parts(store: Store) -> list[dict]:
    """Each stored part once, with its runs under it."""
    with store.read() as s:
        return reads.list_parts(s)


def stats(store: Store) -> dict:
    """Counts per part and gripper, and the storage size."""
    with store.read() as s:
        out = reads.counts(s)
    out["storage_bytes"] = reads.storage_bytes(store)
    return out


def poses(store: Store, part: str) -> list[dict]:
    """The resting poses stored for ``part``: ``index``, ``probability``, ``transform``
    (4 × 4, part frame → table frame) and ``down`` (the table's down in the part's frame)."""
    with store.read() as s:
        _prow, rows = reads.part_poses(s, part)
        out = []
        for r in rows:
            p = pose_from_row(r)
            out.append({"index": p.index, "probability": p.probability,
                        "transform": _rl(p.transform), "down": _rl(down_in_part(p))})
        return out


def list_stages(registry: Registry | None = None) -> list[dict]:
    """Every registered stage, its plugin, and whether it works here (and why not)."""
    from .plugins import KINDS

    reg = registry or get_registry()
    out = []
    for kind in KINDS:
        for e in reg.all(kind):
            reason = e.obj.unavailable_reason() if hasattr(e.obj, "unavailable_reason") else None
            out.append({"kind": kind, "name": e.name, "plugin": e.plugin,
                        "available": reason is None, "reason": reason,
                        "description": getattr(e.obj, "description", "")})
    return out


def plot(store: Store, part: str, gripper: str, out: str, **options):
    """Draw a part's stored grasps for one gripper (:func:`gripdb.viz.plot_grasps`)."""
    from .viz import plot_grasps

    return plot_grasps(store, part, gripper, out, **options)


def export_scene(store: Store, part: str, gripper: str, out: str, top: int = 20,
                 min_overlap: float = 100.0, body: bool = False,
                 include_colliding: bool = False) -> list[dict]:
    """The part and its ``top`` best grasps as a 3-D scene (:func:`gripdb.viz.export_scene`),
    the grasps those :func:`query` answers (collision-free ones only for a gripper with a
    body, unless ``include_colliding``); ``body`` draws the gripper's body at each."""
    from .viz import export_scene as write_scene

    if top < 0:
        raise SettingsError(f"the number of grasps to draw must be >= 0, got {top}", field="top")
    grasps = (query(store, part=part, gripper=gripper, min_overlap=min_overlap, limit=top,
                    include_colliding=include_colliding) if top else [])
    return write_scene(store, part, gripper, out, grasps, min_overlap, body=body)


__all__ = ["IngestReport", "IngestPlan", "RunSettings", "AnalysisSettings", "ingest", "ingest_many",
           "query", "resolve_gripper", "list_parts", "stats", "list_stages", "plot", "export_scene"]
