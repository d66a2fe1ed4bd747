"""The library API behind the CLI: ingest parts, query grasps, draw them.  A notebook calls
these the same way the command line does (the names are also at the package root:
``gripdb.ingest``, ``gripdb.query``, ``gripdb.open_store``)."""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np
import sqlalchemy as sa

from . import __version__
from .answers import ORDERS as ORDERS
from .answers import GraspStream as GraspStream
from .answers import _body_points as _body_points  # noqa: F401 (tests lay out body corners)
from .answers import _rl, iter_query, pose_from_row, query
from .body import GripperBody
from .collision import PartSolid
from .errors import GripdbError, InputError, NotFoundError, SettingsError
from .grippers import Gripper
from .limits import Limits
from .limits import current as current_limits
from .mesh import Part, check_path, file_hash, load_part, part_name, shown_path, stores_float32
from .pipeline import (
    analyse_part,
    body_collisions,
    compute_grasps,
    moments_backend,
    placement_check,
)
from .plugins import Registry, get_registry
from .pool import (
    cpus as cpus,  # the default jobs of an ingest; whether a large part's mass gets a thread
)
from .pool import fork_map
from .poses import down_in_part, stable_poses
from .records import Answer, Grasp, RunInfo
from .results import PartGeometry, RunResult
from .security import DEFAULT_ACCEL, density_of, mass_properties
from .settings import AnalysisSettings, IngestPlan, RunSettings
from .store import grippers as stored_grippers
from .store import reads, repo
from .store.db import Store
from .tolerances import default_contact_tol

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
    status: str = "computed"  # computed | already stored | made current | replaced
    #: the stored part version (content hash) and the run that holds its grasps
    part_hash: str | None = None
    run_id: int | None = None
    #: the version the name pointed at before ``replace`` moved it here
    replaced_version: str | None = None
    reused_analysis: bool = False
    #: seconds the reused analysis took when it was computed (what reuse saved)
    saved_seconds: float = 0.0
    #: stored candidates whose body meets nothing (None: the gripper has no body)
    reachable: int | None = None
    #: seconds the body's collision check took
    body_seconds: float = 0.0
    #: the contact tolerance (mm) the run's overlaps were judged with (None: a run stored
    #: before gripdb kept it, judged with the fixed 1e-6 percentage points)
    contact_tol: float | None = None
    warnings: list[str] = field(default_factory=list)
    #: a STEP part's chord tolerance (mm); None for a mesh file
    chord_tol: float | None = None


@dataclass
class _Prepared:
    """A plan checked against the registry and the store: the objects it names."""

    plan: IngestPlan
    gripper: Gripper
    backend: object
    registry: Registry
    #: the resource limits in force (read and checked once, before any part)
    limits: Limits
    #: the backend computing the candidates' contact patches (None: none can)
    moments: object = None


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
    return _Prepared(plan, grip, be, reg, limits, moments_backend(be, reg))


def ingest(store: Store, path: str, gripper: str | None = None, *, plan: IngestPlan | None = None,
           registry: Registry | None = None, progress: Progress | None = None,
           body: int | None = None, **options) -> IngestReport:
    """Compute and store the grasp set of one part for one gripper.

    Give the gripper's name (and any :class:`~gripdb.settings.IngestPlan` field as a
    keyword: ``run=RunSettings(distance=2)``, ``backend="vatti"``, ``units="m"``,
    ``force=True``, ``jobs=2``) or a whole ``plan``.  Stored faces, contours and pairs of the
    part are reused; the computation holds no database lock, and the result is written in
    one short transaction (all or nothing).  ``jobs`` > 1 spreads the part's face pairs over
    processes; ``progress(done, total)`` counts face pairs.

    A STEP file of several solids is several parts: ``body`` K (0-based) ingests solid K
    (``FILE/solid-K+1`` or its product name), ``merge=True`` the whole file as one part;
    :func:`ingest_many` ingests every solid."""
    t0 = time.perf_counter()
    prep = prepare(store, _plan(gripper, plan, options), registry)
    if body is None and not prep.plan.merge:
        bodies = _bodies(prep, path)
        if len(bodies) > 1:
            raise SettingsError(f"{path}: the file holds {len(bodies)} solids", field="body",
                                hint="ingest one (body=K), all of them (ingest_many), or merge=True")
    got = _compute(store, prep, path, progress, prep.plan.jobs, t0, body)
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

    A STEP file of several solids gives one part per solid (``k`` then counts parts, not
    paths), unless the plan's ``merge``.
    """
    prep = prepare(store, _plan(gripper, plan, options), registry)
    if prep.plan.name is not None and len(paths) > 1:
        raise SettingsError(f"one name for {len(paths)} files: a name is for one part", field="name")
    jobs = prep.plan.jobs
    items = [(path, b) for path in paths for b in _bodies(prep, path)]
    if jobs <= 1 or len(items) < 2:
        for k, (path, body) in enumerate(items):
            try:
                t0 = time.perf_counter()
                pairs = pair_progress(k, path) if pair_progress is not None else None
                got = _compute(store, prep, path, pairs, jobs, t0, body)
                yield k, path, (got if isinstance(got, IngestReport) else _write(store, prep, got))
            except GripdbError as exc:
                if exc.path is None:
                    exc.path = shown_path(path)
                yield k, path, exc
            if progress is not None:
                progress(k + 1, len(items))
        return
    for n_done, (k, got) in enumerate(fork_map(_compute_in_worker, range(len(items)), jobs,
                                               state=(store, prep, items), setup=_drop_connections)):
        path = items[k][0]
        if isinstance(got, (_Computed, _Repoint)):
            try:
                got = _write(store, prep, got)
            except GripdbError as exc:
                got = exc
        if isinstance(got, GripdbError) and got.path is None:
            got.path = shown_path(path)
        if progress is not None:
            progress(n_done + 1, len(items))
        yield k, path, got


def _bodies(prep: _Prepared, path: str) -> list[int | None]:
    """The parts a file gives: ``[None]`` (the whole file), or one solid index per solid of
    a STEP file that holds several (unless the plan merges them).  A file that cannot be
    read is one part: its ingest then says why."""
    try:
        loader = _loader_for(prep.registry, path)
    except GripdbError:
        return [None]
    if prep.plan.merge or not hasattr(loader, "bodies") or not os.path.isfile(path):
        return [None]
    try:
        n = len(loader.bodies(path, chord_tol=prep.plan.chord_tol))
    except GripdbError:
        return [None]
    return list(range(n)) if n > 1 else [None]


def _drop_connections(state) -> None:
    """In a forked part worker: the parent's pooled connections must not be used here."""
    store = state[0]
    store.engine.dispose(close=False)
    store.write_engine.dispose(close=False)


def _compute_in_worker(state, k: int):
    """One part in a worker: its computed result, a stored run's report, or the
    GripdbError it raised (returned, not raised, so it comes back whole)."""
    store, prep, items = state
    try:
        return _compute(store, prep, items[k][0], None, 1, time.perf_counter(), items[k][1])
    except GripdbError as exc:
        return exc


@dataclass(frozen=True)
class CatalogueItem:
    """One part x gripper of a catalogue ingest: the file and what its manifest row sets
    (``None``: the plan's own)."""

    path: str
    gripper: str | None = None
    name: str | None = None
    units: str | None = None
    #: the part's material, or its density in g/cm³ (grasp security)
    material: str | None = None
    density: float | None = None

    def plan(self, base: IngestPlan) -> IngestPlan:
        """``base`` with this row's gripper, name, units and material or density."""
        changes = {k: v for k, v in (("gripper", self.gripper), ("name", self.name), ("units", self.units))
                   if v is not None}
        if self.material is not None or self.density is not None:
            changes.update(material=self.material, density=self.density)
        return replace(base, **changes) if changes else base


#: a manifest's columns: ``path`` is required, the others may be left out or empty
MANIFEST_COLUMNS = ("path", "name", "units", "grippers", "material")


def read_manifest(path: str) -> list[CatalogueItem]:
    """The parts of a catalogue manifest: a CSV with a header naming ``path`` (relative
    to the manifest's folder, or absolute) and optionally ``name``, ``units``,
    ``grippers`` (``;``-separated: one item per gripper) and ``material`` (a name of
    :data:`gripdb.security.MATERIALS` or a density in g/cm³).  Any problem is an
    :class:`~gripdb.errors.InputError` naming the line."""
    import csv

    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.DictReader(fh))
            header = rows and list(rows[0]) or []
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"cannot read the manifest: {exc}", path=path) from None
    if not rows:
        raise InputError("the manifest has no parts", path=path,
                         hint="a CSV with a header: " + ",".join(MANIFEST_COLUMNS))
    unknown = [c for c in header if c not in MANIFEST_COLUMNS]
    if "path" not in header or unknown:
        raise InputError("the manifest's header must name path (and name, units, grippers, material)"
                         + (f"; unknown: {', '.join(map(str, unknown))}" if unknown else ""), path=path)
    folder = os.path.dirname(os.path.abspath(path))
    items, names = [], {}
    for line, row in enumerate(rows, start=2):
        file = (row.get("path") or "").strip()
        if not file or None in row:
            raise InputError(f"line {line}: " + ("no path" if not file else "more fields than columns"),
                             path=path)
        name = (row.get("name") or "").strip() or None
        if name is not None and names.setdefault(name, line) != line:
            raise InputError(f"line {line}: the name {name!r} is on line {names[name]} too", path=path)
        grippers = [g.strip() for g in (row.get("grippers") or "").split(";") if g.strip()] or [None]
        full = file if os.path.isabs(file) else os.path.join(folder, file)
        material, density = _manifest_material((row.get("material") or "").strip() or None, line, path)
        for g in grippers:
            items.append(CatalogueItem(full, g, name, (row.get("units") or "").strip() or None,
                                       material, density))
    return items


def _manifest_material(text: str | None, line: int, path: str) -> tuple[str | None, float | None]:
    """A manifest's ``material`` cell: a material name, or a number (a density)."""
    if text is None:
        return None, None
    try:
        value = float(text)
    except ValueError:
        material, density = text, None
    else:
        material, density = None, value
    try:
        density_of(material, density)
    except SettingsError as exc:
        raise InputError(f"line {line}: {exc.message}", path=path, hint=exc.hint) from None
    return material, density


def expand_inputs(args: list[str], registry: Registry | None = None) -> tuple[list[str], list[InputError]]:
    """Files from command-line inputs, and the inputs that gave none: a folder gives its
    files with a known extension (sorted, not recursing), a pattern with ``*``, ``?`` or
    ``[`` that is no file gives its matches (sorted); anything else stays as it is (its
    ingest says what is wrong).  A folder with no part file or a pattern matching nothing
    is an :class:`~gripdb.errors.InputError` of its own, so a batch goes on without it."""
    import glob

    reg = registry or get_registry()
    known = {e for x in reg.all("loader") for e in x.obj.extensions}
    out: list[str] = []
    empty: list[InputError] = []
    for arg in args:
        if os.path.isdir(arg):
            found = sorted(os.path.join(arg, f) for f in os.listdir(arg)
                           if os.path.splitext(f)[1].lower() in known and os.path.isfile(os.path.join(arg, f)))
            if not found:
                empty.append(InputError("no part files in the folder", path=shown_path(arg),
                                        hint="known: " + " ".join(sorted(known))))
            out.extend(found)
        elif not os.path.exists(arg) and any(c in arg for c in "*?["):
            found = sorted(p for p in glob.glob(arg) if os.path.isfile(p))
            if not found:
                empty.append(InputError("no file matches the pattern", path=shown_path(arg)))
            out.extend(found)
        else:
            out.append(arg)
    return out, empty


#: ``mapper(url, [(plan, path), ...])`` yields ``(k, computed part or GripdbError)`` as each
#: part ends, computed elsewhere (:func:`gripdb.cluster.dask_mapper`)
Mapper = Callable[[str, list], Iterator[tuple[int, object]]]


def ingest_catalogue(store: Store, items: list[CatalogueItem], plan: IngestPlan, *,
                     registry: Registry | None = None, mapper: Mapper | None = None,
                     progress: Progress | None = None
                     ) -> Iterator[tuple[int, CatalogueItem, IngestReport | GripdbError]]:
    """Ingest a catalogue: each item (a file, with its own gripper, name, units) as
    :func:`ingest_many` ingests a part, yielding ``(k, item, report or GripdbError)`` as
    each one ends.  Every item's plan and gripper are checked before any part is read.

    Parts are computed one by one here, in ``plan.jobs`` forked processes, or by
    ``mapper`` (e.g. on a Dask cluster); either way only this process writes, one short
    transaction per part, so a part is stored whole or not at all, and once: a re-run finds
    what is stored and skips it (resumable).  ``progress(done, total)`` counts parts."""
    preps: dict[tuple, _Prepared] = {}
    plans = []
    for it in items:
        p = it.plan(plan)
        p.validate()
        key = (p.gripper, p.backend)
        if key not in preps:
            preps[key] = prepare(store, p, registry)
        plans.append(p)
    per_item = [replace(preps[(p.gripper, p.backend)], plan=p) for p in plans]
    n = len(items)
    if mapper is not None:
        outcomes = mapper(store.url, [(p, it.path) for p, it in zip(plans, items, strict=True)])
    elif plan.jobs > 1 and n > 1:
        outcomes = fork_map(_compute_item, range(n), plan.jobs, state=(store, per_item, items),
                            setup=_drop_connections)
    else:
        outcomes = ((k, _compute_item((store, per_item, items), k)) for k in range(n))
    try:
        for done, (k, got) in enumerate(outcomes, start=1):
            if isinstance(got, (_Computed, _Repoint)):
                now = time.perf_counter()  # another process's clock: keep its durations only
                got.t0, got.t_done = now - (got.t_done - got.t0), now
                try:
                    got = _write(store, per_item[k], got)
                except GripdbError as exc:
                    got = exc
            if isinstance(got, GripdbError) and got.path is None:
                got.path = items[k].path
            if progress is not None:
                progress(done, n)
            yield k, items[k], got
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()


def _compute_item(state, k: int):
    store, preps, items = state
    try:
        got = _compute(store, preps[k], items[k].path, None, 1, time.perf_counter())
    except GripdbError as exc:
        return exc
    if isinstance(got, _Repoint | _Computed):
        got.t_done = time.perf_counter()
    return got


def compute_for(store: Store, prep: _Prepared, path: str):
    """One part's computation (what a catalogue worker runs): a :class:`_Computed` or
    ``_Repoint`` to write, a stored run's report, or the GripdbError it raised."""
    return _compute_item((store, [prep], [CatalogueItem(path)]), 0)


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
    #: the part's mass properties, stored form (gripdb.security.MassProperties.as_dict)
    mass: dict | None = None
    #: the part's stored mesh (gripdb.store.repo.mesh_blob), made for a part not stored yet
    blob: bytes | None = None


def _compute(store: Store, prep: _Prepared, path: str, progress, jobs: int, t0: float,
             body: int | None = None):
    """Everything of an ingest but the write: a stored run's report (a no-op), or a
    :class:`_Computed`.  Reads the database, holds no lock.  The file is hashed once.
    ``body``: one solid of a STEP file (0-based)."""
    plan = prep.plan
    check_path(path, prep.limits)  # the path, its size and STL triangle count, before hashing
    loader = _loader_for(prep.registry, path)
    digest = _hash_file(path)
    # a STEP part's identity (solid, chord tolerance, declared units) is known once read
    step = hasattr(loader, "bodies")
    name = plan.name or part_name(path)
    if digest is not None and not step:
        done = _known(store, prep, path, digest, plan.units or "mm", name, t0)
        if done is not None:
            return done
    part = load_part(path, loader=loader, units=plan.units, tol=plan.analysis.tolerances,
                     limits=prep.limits, content_hash=digest, body=body,
                     chord_tol=plan.chord_tol if step else None)
    if step:
        # a solid of an assembly is FILE/solid-K (or its product name): --name renames FILE
        name = (plan.name + part.name[len(part_name(path)):] if plan.name and body is not None
                else plan.name or part.name)
        done = _known(store, prep, path, part.content_hash, part.units, name, t0)
        if done is not None:
            return done
    part.name = name
    rep = IngestReport(path=path, name=part.name, warnings=list(part.warnings),
                       chord_tol=part.chord_tol)
    # read what is stored already; no lock is held while computing
    geom, poses, new_poses, shared = None, None, None, None
    grip = prep.gripper
    with store.read() as s:
        prow = repo.find_part(s, part.content_hash, part.units)
        new_part = prow is None
        arow = prow and repo.find_analysis(s, prow.id, plan.analysis)
        if arow:
            geom = repo.load_geometry(s, arow, prow)
            rep.reused_analysis = True
            rep.saved_seconds = arow.seconds
            poses = [pose_from_row(r) for r in reads.resting_poses(s, arow.id)] or None
            if grip.body is not None:
                shared = repo.shared_overlaps(s, arow.id, grip, plan.run, prep.backend.name)
                shared = shared and repo.run_candidates(s, shared)
    # the mass properties, (for a new analysis, or one stored before gripdb kept resting
    # poses) the resting poses and (for a new part) its compressed mesh need only the
    # mesh: on a thread beside the analysis
    side = _MassAndPoses(part, poses is None, blob=new_part)
    # (the thread, for a new analysis, goes on beside the grasps: the compressed mesh is
    # needed only by the write, the mass and poses by the grasps)
    with side.beside(start=geom is None):
        if geom is None:  # the placement limit is checked before the contours are made
            geom = analyse_part(part, prep.registry, plan.analysis,
                                before_contours=placement_check(grip, plan.run, prep.limits))
        mass, notes = side.result()
        if mass is None:
            rep.warnings.append("the mesh is not closed: no mass or centre of mass, so its grasps "
                                "get no security")
        rep.warnings.extend(notes)
        if poses is None:
            poses = new_poses = side.poses
        rep.faces, rep.surfaces, rep.pairs = len(geom.faces), len(geom.surfaces), len(geom.pairs)
        if not geom.pairs:
            rep.warnings.append("no parallel face pairs: nothing for a parallel-jaw gripper to hold")
        if shared is not None:  # the same pads on this part: only the body is new
            result = shared
        else:
            downs = (np.array([down_in_part(p) for p in poses]).reshape(-1, 3)
                     if grip.body is not None else None)
            result = compute_grasps(geom, grip, prep.backend, plan.run, tol=plan.analysis.tolerances,
                                    progress=progress, jobs=jobs, downs=downs, limits=prep.limits,
                                    contact_tol=part_contact_tol(part), moments=prep.moments,
                                    center_mass=None if mass is None else np.array(mass.center_mass),
                                    before_fork=side.join)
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
    return _Computed(rep, part, geom, result, new_poses, t0, time.perf_counter(),
                     mass={"closed": False} if mass is None else mass.as_dict(), blob=side.blob())


def part_contact_tol(part: Part) -> float:
    """The contact tolerance (mm) ``part`` gets by default: float32 rounding of its
    largest coordinate for a binary STL, at least 1 µm
    (:func:`gripdb.tolerances.default_contact_tol`)."""
    return default_contact_tol(float(np.abs(part.vertices).max()), stores_float32(part.path))


def _known(store: Store, prep: _Prepared, path: str, digest: str, units: str, name: str, t0: float):
    """Before any work, in one read: a name points at one version, so a different file
    under it is refused (:func:`gripdb.store.repo.check_name`); a run stored for this very
    version and settings is the report (or, when the name must be pointed here, a
    :class:`_Repoint`)."""
    plan = prep.plan
    with store.read() as s:
        repoint = repo.check_name(repo.name_target(s, name), name, digest, units, plan.replace)
        done = None if plan.force else _stored_run(s, path, digest, prep, units, name)
        restate = done is not None and repo.material_changes(repo.find_part(s, digest, units), plan)
    if done is None:
        return None
    done.seconds = time.perf_counter() - t0
    return _Repoint(done, name, digest, units, t0) if repoint or restate else done


@dataclass
class _Repoint:
    """A stored run of this very file whose name must be pointed at it (a new name for a
    stored version, or ``replace`` making it current again): only that is written."""

    rep: IngestReport
    name: str
    digest: str
    units: str
    t0: float
    t_done: float = 0.0


class _MassAndPoses:
    """A part's mass properties, if ``poses`` its resting poses and if ``blob`` its
    stored mesh (compressed), computed on a thread of their own while :meth:`beside` is
    entered (a large part's analysis and grasps: numpy, zlib and the compiled kernels let
    the GIL go in their loops, so the two share the machine's cores), else when asked for.
    The mass and poses come first (:meth:`result` waits for them only), the mesh last
    (:meth:`blob`).  The poses use the mass's centre of mass; what they had to assume is a
    note (no ``warnings.catch_warnings``: it is process-wide state)."""

    #: triangles below which a thread costs more than it saves
    THREAD_MIN = 100_000

    def __init__(self, part: Part, poses: bool, blob: bool = False):
        self.part, self.want_poses, self.want_blob = part, poses, blob
        self.mass, self.poses, self.notes = None, [], []
        self._blob: bytes | None = None
        self._ready = threading.Event()  # the mass and the poses are made (or failed)
        self._done = False
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def _run(self) -> None:
        try:
            # scipy.spatial (the poses' hull, the surfaces' and pairs' k-d trees): imported
            # here first, on the thread, it overlaps the compiled clustering (half a
            # second of importing that the analysis would wait for next)
            import scipy.spatial  # noqa: F401

            part = self.part
            self.mass = mass_properties(part.vertices, part.faces, part.closed)
            if self.want_poses:
                try:
                    # (numpy's error state is this thread's own: the poses' degenerate
                    # cases are tested, not warned about, as when they were caught here)
                    with np.errstate(all="ignore"):
                        self.poses = stable_poses(
                            part.vertices, part.faces, closed=part.closed, notes=self.notes,
                            solid_centroid=None if self.mass is None else self.mass.center_mass)
                except GripdbError as exc:  # a flat part has none
                    self.notes.append(f"no resting poses: {exc.message}")
            self._ready.set()
            if self.want_blob:
                self._blob = repo.mesh_blob(part)
        except BaseException as exc:  # raised again on the caller's thread
            self._error = exc
        finally:
            self._ready.set()
            self._done = True

    @contextlib.contextmanager
    def beside(self, start: bool = True):
        """The work on a thread while the block runs (for a large part on more than one
        CPU, if ``start``); waited for when the block ends, unless Ctrl-C ends it."""
        if start and len(self.part.faces) >= self.THREAD_MIN and cpus() > 1:
            self._thread = threading.Thread(target=self._run, name="gripdb-mass", daemon=True)
            self._thread.start()
        try:
            yield self
        except KeyboardInterrupt:
            self._thread = None  # (a daemon: not waited for, the process is ending)
            raise
        finally:
            self.join()

    def join(self) -> None:
        """Wait for the thread's work, if any is going on (before a fork: no thread may be
        running while the process is copied)."""
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def _check(self) -> None:
        if not self._done and self._thread is None:
            self._run()
        if self._error is not None:
            raise self._error

    def result(self):
        """``(mass, notes)``; the poses are :attr:`poses`."""
        if self._thread is not None:
            self._ready.wait()
        self._check()
        return self.mass, self.notes

    def blob(self) -> bytes | None:
        """The compressed mesh (if asked for): waits for the thread."""
        self.join()
        self._check()
        return self._blob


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
            if isinstance(c, _Repoint):
                return _write_name(store, prep, c)
            return _write_run(store, prep, c, t0)
        except sa.exc.IntegrityError:
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


def _write_name(store: Store, prep: _Prepared, c: _Repoint) -> IngestReport:
    rep = c.rep
    with store.write() as s:
        prow = repo.find_part(s, c.digest, c.units)
        before = repo.name_target(s, c.name)
        if repo.point_name(s, c.name, prow, prep.plan.replace) and before is not None:
            rep.status, rep.replaced_version = "made current", before.content_hash
        _set_material(prow, prep.plan, rep)
    rep.seconds = time.perf_counter() - c.t0
    return rep


def _write_run(store: Store, prep: _Prepared, c: _Computed, t0: float) -> IngestReport:
    rep, plan, result = c.rep, prep.plan, c.result
    with store.write() as s:
        prow = repo.find_part(s, c.part.content_hash, c.part.units)
        new = prow is None
        if new:
            prow = repo.add_part(s, c.part, c.mass, c.blob)
        if prow.mass is None:  # a part stored before gripdb computed mass properties
            prow.mass = c.mass
        _set_material(prow, plan, rep)
        before = repo.name_target(s, c.part.name)
        if repo.point_name(s, c.part.name, prow, plan.replace) and before is not None:
            rep.replaced_version = before.content_hash
            if new and plan.density is None and plan.material is None and before.density is not None:
                # a new version of the part is of the same material unless told otherwise
                prow.density, prow.material = before.density, before.material
                rep.warnings.append(f"density {before.density:g} g/cm³"
                                    + (f" ({before.material})" if before.material else "")
                                    + f" kept from version {before.content_hash[:12]}")
        rep.part_hash = prow.content_hash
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
            rep.contact_tol = existing.contact_tol
            rep.run_id = existing.id
            rep.seconds = time.perf_counter() - t0
            return rep
        if existing is not None:
            s.delete(existing)
            s.flush()
            rep.status = "replaced"
        rep.run_id = repo.add_run(s, arow.id, grow.id, plan.run, prep.backend.name, __version__, result).id
        rep.pairs = len(result.pairs_used)
        rep.potential, rep.suitable = result.potential, result.suitable
        rep.stored = len(result.candidates["x"])
        rep.clip_seconds, rep.clipped = result.clip_seconds, result.clipped
        rep.contact_tol = result.contact_tol
        if "collision" in result.candidates:
            rep.reachable = int((result.candidates["collision"] == 0).sum())
    rep.seconds = time.perf_counter() - t0
    return rep


def _set_material(prow, plan: IngestPlan, rep: IngestReport) -> None:
    """The part version takes the density or material the plan gives (a note when it
    changes a stored one); without either it keeps what it has."""
    if not repo.material_changes(prow, plan):
        return
    density, material = density_of(plan.material, plan.density)
    if prow.density is not None:
        rep.warnings.append(f"density changed from {prow.density:g} to {density:g} g/cm³"
                            + (f" ({material})" if material else ""))
    prow.density, prow.material = density, material


def resolve_gripper(store: Store | None, name: str, registry: Registry | None = None) -> Gripper:
    """The gripper called ``name``: built-in or from a plugin (the registry), else one a
    user added to the database (``gripdb gripper add``)."""
    return stored_grippers.resolve(store, name, registry or get_registry())


def _stored_run(s, path: str, digest: str, prep: _Prepared, units: str, name: str) -> IngestReport | None:
    """The report of a run stored before for this very file and settings, read (in the
    session ``s``) without loading the mesh (a re-ingest is a no-op), or None."""
    plan = prep.plan
    prow = repo.find_part(s, digest, units)
    arow = prow and repo.find_analysis(s, prow.id, plan.analysis)
    grow = arow and repo.find_gripper_by_hash(s, prep.gripper.definition_hash)
    existing = grow and repo.find_run(s, arow.id, grow.id, plan.run, prep.backend.name)
    if not existing:
        return None
    return IngestReport(
        path=path, name=name, part_hash=digest, run_id=existing.id, faces=arow.face_count,
        surfaces=repo.surface_count(s, arow.id), pairs=existing.pair_count,
        potential=existing.potential, suitable=existing.suitable,
        stored=existing.candidate_count, status="already stored", reused_analysis=True,
        contact_tol=existing.contact_tol,
    )


def _loader_for(reg: Registry, path: str):
    ext = "." + path.rsplit(".", 1)[-1].lower() if "." in path else ""
    for entry in reg.all("loader"):
        if ext in getattr(entry.obj, "extensions", ()):
            return entry.obj
    known = sorted({e for x in reg.all("loader") for e in x.obj.extensions})
    raise InputError(f"no loader for {ext or 'files without extension'}", path=path,
                     hint="known: " + " ".join(known))


# --- listings, pictures and scenes -----------------------------------------------------


def list_parts(store: Store) -> list[dict]:
    """Each stored part once, with its runs under it."""
    with store.read() as s:
        return reads.list_parts(s)


def list_runs(store: Store, part: str | None = None) -> list[dict]:
    """Every stored run (of ``part``: a name, all versions stored under it, or a hash), with
    its part version, gripper, settings and counts; ``answers`` marks the runs that answer
    a query by default (:func:`gripdb.store.reads.answering_runs`)."""
    with store.read() as s:
        return reads.list_runs(s, part)


def remove_part(store: Store, part: str, cascade: bool = False) -> dict:
    """Delete a part: a name (every version stored under it) or a content-hash prefix (that
    version).  Its analyses go with it; its runs and grasps only with ``cascade`` (without,
    a part with runs is refused).  Returns what was deleted."""
    with store.write() as s:
        rows = reads.versions_of(s, part)
        runs, grasps = repo.delete_parts(s, rows, cascade, part)
        return {"part": part, "versions": [r.content_hash for r in rows], "runs": runs, "grasps": grasps}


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
    """Every registered stage, its plugin, and whether it works here (and why not); then a
    row of kind ``plugin`` for each plugin that failed to load or register."""
    from .plugins import KINDS

    reg = registry or get_registry()
    out = []
    for kind in KINDS:
        for e in reg.all(kind):
            reason = e.obj.unavailable_reason() if hasattr(e.obj, "unavailable_reason") else None
            out.append({"kind": kind, "name": e.name, "plugin": e.plugin,
                        "available": reason is None, "reason": reason,
                        "description": getattr(e.obj, "description", "")
                        + (f" (replaces {e.replaced}'s)" if e.replaced else "")})
    for plugin, why in reg.problems:  # plugins left out, and why (the other stages work)
        out.append({"kind": "plugin", "name": plugin, "plugin": plugin, "available": False,
                    "reason": why, "description": why})
    return out


EXPORT_FORMATS = ("json", "csv", "moveit")


@dataclass(frozen=True)
class MoveItOptions:
    """What a MoveIt export needs beyond the grasps (lengths in mm): the frame names, the
    finger joints and their linear map (joint = ``joint_scale`` × opening in m +
    ``joint_offset``; default: two joints, each half the opening), the opening before
    closing (default: the gripper's widest), the approach and retreat distances."""

    part_frame: str | None = None
    flange_frame: str = "flange"
    joints: tuple[str, ...] | None = None
    joint_scale: float = 0.5
    joint_offset: float = 0.0
    pre_opening: float | None = None
    approach: float = 100.0
    min_approach: float | None = None
    retreat: float = 100.0
    min_retreat: float | None = None


def export_grasps(store: Store, part: str, gripper: str, fmt: str = "json", *, min_overlap: float = 100.0,
                  units: str = "mm", include_colliding: bool = False, select: dict | None = None,
                  moveit: MoveItOptions | None = None, limit: int | None = None,
                  order: str = "best", min_security: float | None = None,
                  accel: float = DEFAULT_ACCEL, grip_force: float | None = None,
                  friction: float | None = None) -> tuple[str, Answer]:
    """A part's grasps for one gripper as the text of an export: ``json`` (the query's
    JSON), ``csv`` (the query's CSV) or ``moveit`` (a YAML list of ROS 2
    ``moveit_msgs/msg/Grasp``, in metres whatever ``units``, :mod:`gripdb.moveit`)."""
    from .records import grasps_csv

    if fmt not in EXPORT_FORMATS:
        raise SettingsError(f"unknown export format {fmt!r}", field="format",
                            hint="use one of " + ", ".join(EXPORT_FORMATS))
    answer = query(store, part=part, gripper=gripper, min_overlap=min_overlap, limit=limit, order=order,
                   include_colliding=include_colliding, units="mm" if fmt == "moveit" else units,
                   min_security=min_security, accel=accel, grip_force=grip_force, friction=friction,
                   **(select or {}))
    if fmt == "json":
        import json

        return json.dumps(answer.to_dict(), indent=2) + "\n", answer
    if fmt == "csv":
        return grasps_csv(answer), answer
    return _moveit_yaml(store, answer, moveit or MoveItOptions()), answer


def _moveit_yaml(store: Store, answer: Answer, o: MoveItOptions) -> str:
    from . import moveit

    run = answer.runs[0]
    with store.read() as s:
        a = reads.answering_runs(s, run=run.run_id)[0]
        grow = a.gripper
        jaw_a = np.asarray(grow.jaw_a, dtype=np.float64)
        jaw_b = jaw_a if grow.jaw_b is None else np.asarray(grow.jaw_b, dtype=np.float64)
        tcp = (GripperBody.from_definition(grow.body).tcp_matrix(jaw_a, jaw_b) if grow.body is not None
               else np.eye(4))
        opening_max = float(grow.opening_max)
    part_frame = o.part_frame or moveit.frame_name(run.part)
    g = moveit.frame_name(run.gripper)
    joints = moveit.JointMap(o.joints or (f"{g}_finger_a_joint", f"{g}_finger_b_joint"),
                             o.joint_scale, o.joint_offset)

    def motion(desired: float, minimum: float | None):
        return moveit.Motion(desired * 1e-3, (desired / 2 if minimum is None else minimum) * 1e-3)

    msgs = moveit.grasp_messages(answer, tcp, part_frame, o.flange_frame, joints,
                                 opening_max if o.pre_opening is None else o.pre_opening,
                                 motion(o.approach, o.min_approach), motion(o.retreat, o.min_retreat))
    head = (f"moveit_msgs/msg/Grasp list from gripdb {__version__}: {len(msgs)} grasps, metres\n"
            f"{run.describe()}\npart {run.part} hash {run.part_hash}; frame {part_frame!r} is the part's "
            f"frame, {o.flange_frame!r} the end-effector's parent link\n"
            + ("TCP: the gripper body's" if grow.body is not None
               else "TCP: none given (the gripper has no body): grasp_pose is the grasp frame"))
    return moveit.to_yaml(msgs, head)


def plot(store: Store, part: str, gripper: str, out: str, **options):
    """Draw a part's stored grasps for one gripper (:func:`gripdb.viz.plot_grasps`)."""
    from .viz import plot_grasps

    return plot_grasps(store, part, gripper, out, **options)


def export_scene(store: Store, part: str, gripper: str, out: str, top: int = 20,
                 min_overlap: float = 100.0, body: bool = False,
                 include_colliding: bool = False, select: dict | None = None) -> list:
    """The part and its ``top`` best grasps as a 3-D scene in metres
    (:func:`gripdb.viz.export_scene`), the grasps :func:`query` answers (collision-free
    ones only for a gripper with a body, unless ``include_colliding``; ``select``: ``run``,
    ``distance``, ``rotations`` as for a query); ``body`` draws the gripper's body at each.
    No grasp at the threshold: :class:`~gripdb.errors.NotFoundError`, as for a plot."""
    from .viz import export_scene as write_scene

    if top < 0:
        raise SettingsError(f"the number of grasps to draw must be >= 0, got {top}", field="top")
    grasps = (query(store, part=part, gripper=gripper, min_overlap=min_overlap, limit=top,
                    include_colliding=include_colliding, **(select or {})) if top else [])
    if top and not grasps:
        raise NotFoundError(f"no grasps of part {part!r} with gripper {gripper!r} at {min_overlap:g} % overlap"
                            + ("" if include_colliding else " (collision-free)"),
                            hint="try a lower overlap threshold" + ("" if include_colliding else
                                                                    " or --include-colliding"))
    return write_scene(store, part, gripper, out, grasps, min_overlap, body=body, select=select)


__all__ = ["IngestReport", "IngestPlan", "RunSettings", "AnalysisSettings", "ingest", "ingest_many",
           "query", "iter_query", "GraspStream", "resolve_gripper", "list_parts", "list_runs", "remove_part", "stats", "list_stages",
           "plot", "export_scene", "export_grasps", "Grasp", "Answer", "RunInfo"]
