"""The read side of the API: a query's grasps as a list (:func:`query`) or as a stream
(:func:`iter_query`).  A read imports only what it needs -- the store, numpy, the grasp
frame -- never the mesh, face, clipping or drawing code (no trimesh, scipy or
matplotlib), so ``gripdb query`` starts fast.  ``gripdb.api`` exports both functions.

When the database can do the whole selection (the threshold and collision test in
WHERE, ``order`` in ORDER BY, ``limit`` in LIMIT: no filter that needs every row and no
resting pose), rows are read ``chunk`` at a time and only those rows get poses.  Otherwise
the few columns the filters need are read for every candidate, the filters run, and poses
are laid out for the kept rows only, ``chunk`` at a time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sqlalchemy as sa

from . import grasp_sql
from .errors import NotFoundError, SettingsError
from .frames import contacts, dot3, grasp_frames, quaternions
from .loads import security_factors
from .pool import ComputeHere, beside_map, in_helper
from .quick import check_options, run_info
from .records import Answer, Grasp
from .security import (
    DEFAULT_ACCEL,
    in_pose,
    lever_arm,
    run_basis,
    worst_case,
)
from .store import reads
from .store.db import Store

if TYPE_CHECKING:  # imported where a resting pose is asked for: most queries have none
    from .body import GripperBody
    from .poses import RestingPose

ORDERS = grasp_sql.ORDERS

#: rows laid out (and records made) at a time by a stream
CHUNK = 5_000


def query(store: Store, part: str | None = None, gripper: str | None = None,
          min_overlap: float = 100.0, limit: int | None = None, filters: dict | None = None,
          registry=None, order: str = "best", include_colliding: bool = False,
          resting_pose: int | None = None, approach_cone: float | None = None, *,
          run: int | None = None, distance: float | None = None, rotations: int | None = None,
          units: str = "mm", min_security: float | None = None,
          accel: float = DEFAULT_ACCEL, grip_force: float | None = None,
          friction: float | None = None) -> Answer:
    """Grasps from the runs that answer (:func:`gripdb.store.reads.answering_runs`: the
    newest run of each part's current version × gripper, or the run ``run``, or the newest
    with grid step ``distance`` / ``rotations``), as :class:`~gripdb.records.Grasp` records
    (DESIGN.md's JSON record) in an :class:`~gripdb.records.Answer` that also says which
    runs answered.  ``part`` is a name or a content-hash prefix; lengths are in ``units``
    (``mm`` or ``m``).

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
    straight down.  :func:`iter_query` gives the same records as a stream.

    Every record has its grasp security (:mod:`gripdb.security`) for the part's weight
    times ``accel`` (g): with the load in its worst direction, or, with ``resting_pose``,
    with gravity as in that pose.  ``order="security"`` puts the most secure first (ties:
    the larger twist margin, then the better overlap); ``min_security`` keeps those at
    least that secure (grasps with no security never pass it); ``grip_force`` (N) and
    ``friction`` replace the gripper's for this query."""
    with iter_query(store, part, gripper, min_overlap, limit, filters, registry, order,
                    include_colliding, resting_pose, approach_cone, run=run, distance=distance,
                    rotations=rotations, units=units, min_security=min_security,
                    accel=accel, grip_force=grip_force, friction=friction) as stream:
        return Answer(list(stream), stream.runs, stream.units)


def iter_query(store: Store, part: str | None = None, gripper: str | None = None,
               min_overlap: float = 100.0, limit: int | None = None, filters: dict | None = None,
               registry=None, order: str = "best", include_colliding: bool = False,
               resting_pose: int | None = None, approach_cone: float | None = None, *,
               run: int | None = None, distance: float | None = None,
               rotations: int | None = None, units: str = "mm",
               min_security: float | None = None, accel: float = DEFAULT_ACCEL,
               grip_force: float | None = None, friction: float | None = None,
               chunk: int = CHUNK) -> GraspStream:
    """The grasps :func:`query` answers, as a :class:`GraspStream`: records in the same
    order, made ``chunk`` at a time, so memory stays bounded whatever the answer's size.
    The runs that answer are looked up (and every setting checked) here, before the first
    record; ``stream.runs`` and ``stream.units`` are known at once, ``stream.count`` costs
    one ``COUNT`` when the database does the whole selection.  The stream reads one
    snapshot of the database; use it as a context manager (or exhaust it) to end its read."""
    scale, accel, grip, min_security = check_options(order, min_overlap, units, limit, approach_cone,
                                                     resting_pose, accel, grip_force, friction,
                                                     min_security)
    if not (isinstance(chunk, int) and chunk > 0):
        raise SettingsError(f"the chunk must be a number of grasps > 0, got {chunk}", field="chunk")
    stack = ExitStack()
    s = stack.enter_context(store.read())
    try:
        runs = reads.answering_runs(s, part, gripper, run=run, distance=distance, rotations=rotations)
        reads.check_floor(runs, min_overlap)
        # the threshold is a filter too; filters that can say it in SQL (sql()) narrow the
        # rows read, through the (run_id, min_overlap) index; the others run on the rows
        where = [] if include_colliding else [reads.collision_free_only()]
        in_python = []
        threshold_at = None  # where the threshold's clause is in ``where``, and its filter's value
        # the threshold carries each run's overlap allowances (its contact tolerance)
        for f, value in _active_filters(registry, reads.overlap_threshold(runs, min_overlap), filters):
            clause = f.sql(reads.GraspRow, value)
            if clause is None:
                in_python.append((f, value))
            else:
                if getattr(f, "name", None) == "min-overlap":
                    threshold_at = (len(where), f, value)
                where.append(clause)
        bare = reads.runs_without_patches(s, [a.run.id for a in runs])
        basis = {a.run.id: run_basis(a.part, a.gripper, accel, resting_pose, *grip, no_patches=a.run.id in bare)
                 for a in runs}
        factors = security_factors(basis)
        if min_security is not None and resting_pose is None:
            where.append(sa.text(grasp_sql.min_security(factors, min_security)))
        # by security over one run, a small limit is read by walking the order's own index:
        # the select's threshold not looked up in the best-first one (the COUNT keeps it)
        select_where = where
        if (threshold_at is not None and not in_python and resting_pose is None
                and isinstance(threshold_at[2], reads.OverlapThreshold)
                and s.get_bind().dialect.name == "sqlite"
                and grasp_sql.walks_lever(order, [a.run.id for a in runs], factors, limit)):
            at, f, value = threshold_at  # (the value the filter got: a caller's may replace it)
            select_where = list(where)
            select_where[at] = f.sql(reads.GraspRow, dataclasses.replace(value, indexed=False))
        stream = GraspStream(stack, s, runs, units, scale, where, order, limit, chunk,
                             resting_pose, approach_cone, basis, min_security, select_where)
        if in_python or resting_pose is not None:
            stream._select(in_python)
        return stream
    except BaseException:
        stack.close()
        raise


def _active_filters(registry, min_overlap, filters: dict | None) -> list:
    """The filters a query applies, the threshold first.  Without a registry given, the
    threshold is gripdb's own ``min-overlap`` (no plugin may register that name again), so
    the plugins (and the clipping and mesh code they bring) load only for other filters."""
    given = {name: value for name, value in (filters or {}).items() if value is not None}
    if registry is None and given:
        from .plugins import get_registry

        registry = get_registry()
    if registry is None:
        from .filters import MinOverlap

        return [(MinOverlap(), min_overlap)]
    return [(registry.get("filter", name), value)
            for name, value in {"min-overlap": min_overlap, **given}.items()]


def _order_by(order: str, basis: dict | None = None, run_ids=None) -> list:
    """ORDER BY of each ``order`` (ties: best first): :func:`gripdb.grasp_sql.order_by`."""
    return [sa.text(grasp_sql.order_by(order, security_factors(basis), run_ids))]


class GraspStream:
    """A query's records in order (iterate it: :class:`~gripdb.records.Grasp`), with
    ``runs`` (the :class:`~gripdb.records.RunInfo` of the runs that answered) and ``units``
    known before the first record, and ``count``: how many it yields."""

    def __init__(self, stack: ExitStack, session, runs: list[reads.Answering], units: str,
                 scale: float, where: list, order: str, limit: int | None, chunk: int,
                 resting_pose: int | None, cone: float | None, basis: dict | None = None,
                 min_security: float | None = None, select_where: list | None = None):
        self._stack, self._s, self._answering = stack, session, runs
        self._basis = basis or {}
        self._min_security = min_security
        self.runs = [run_info(a, self._basis.get(a.run.id), scale) for a in runs]
        self.units, self._scale = units, scale
        self._where, self._order, self._limit, self._chunk = where, order, limit, chunk
        #: the ordered select's where (``where`` with another plan's threshold, or itself)
        self._select_where = where if select_where is None else select_where
        self._resting, self._cone = resting_pose, cone
        self._run_cache: dict[int, _RunLayout] = {}
        #: the runs a helper process has read (:meth:`_read_runs_of`)
        self._helper_runs: frozenset = frozenset()
        #: the selected rows' columns when numpy selected them (None: SQL does it all)
        self._cols: dict[str, np.ndarray] | None = None
        self._count: int | None = None
        self._started = False

    # -- selection ---------------------------------------------------------------------

    def _select(self, in_python: list) -> None:
        """Read the candidates' columns, run the filters SQL cannot, order, and (with a
        resting pose) keep the rows above the table; then cut to ``limit``.  Ordered by
        security (no resting pose), the filters see the rows most secure first, so that
        ``max-points`` and the like keep the most secure (with a resting pose, the security
        is known only after the layout: they see them best first)."""
        cols = reads.grasp_columns(self._s, self._run_ids(), self._where)
        if self._order == "security" and self._resting is None:
            sec, twist = self._worst_keys(cols)
            order = _by_security(sec, twist)
            cols = {k: v[order] for k, v in cols.items()}
        keep = np.ones(len(cols["id"]), dtype=bool)
        for f, value in in_python:
            if not keep.any():
                break
            sub = {k: v[keep] for k, v in cols.items()}
            mask = f.apply(sub, value)
            idx = np.flatnonzero(keep)
            keep[idx[~mask]] = False
        sel = np.flatnonzero(keep)
        if self._order == "pair":
            sel = sel[np.lexsort((cols["angle_deg"][sel], cols["y"][sel], cols["x"][sel],
                                  cols["reversed"][sel], cols["pair"][sel], cols["run"][sel]))]
        elif self._order == "width":
            sel = sel[np.argsort(cols["width"][sel], kind="stable")]
        cols = {k: v[sel] for k, v in cols.items()}
        if self._resting is not None:
            # which rows keep the gripper above the table (and their security in the pose):
            # laid out chunk by chunk, the poses dropped again (they are laid out once more
            # for the rows returned)
            n = len(cols["id"])
            ok = np.zeros(n, dtype=bool)
            sec, twist = np.full(n, np.nan), np.full(n, np.nan)
            by_security = self._order == "security" or self._min_security is not None
            for lo in range(0, n, self._chunk):
                part = {k: v[lo:lo + self._chunk] for k, v in cols.items()}
                _, _, ok_part, sec_part = self._layout(part)
                ok[lo:lo + self._chunk] = ok_part
                sec[lo:lo + self._chunk] = sec_part["security"]
                twist[lo:lo + self._chunk] = sec_part["twist"]
                if self._limit is not None and ok.sum() >= self._limit and not by_security:
                    break
            if self._min_security is not None:
                ok &= sec >= self._min_security  # NaN (no security) never passes
            idx = np.flatnonzero(ok)
            if self._order == "security":
                idx = idx[_by_security(sec[idx], twist[idx])]
            cols = {k: v[idx] for k, v in cols.items()}
        if self._limit is not None:
            cols = {k: v[:self._limit] for k, v in cols.items()}
        self._cols = cols
        self._count = len(cols["id"])

    def _run_ids(self) -> list[int]:
        return [a.run.id for a in self._answering]

    def _worst_keys(self, cols: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """The worst-case security and twist security of rows as SQL orders them
        (:func:`gripdb.grasp_sql.security`: ``k·min(2, L)`` and ``k·L``, not capped), NaN where unknown."""
        sec, twist = np.full(len(cols["id"]), np.nan), np.full(len(cols["id"]), np.nan)
        if len(self._answering) == 1:
            # one run: SQL orders by the lever itself (the same order as k·min(2, L), then
            # k·L, but for products that round alike: grasp_sql.order_by)
            if grasp_sql.by_lever(self._run_ids(), security_factors(self._basis)):
                sec[:] = twist[:] = cols["twist_lever"]
            return sec, twist
        for rid, b in self._basis.items():
            rows = np.flatnonzero(cols["run"] == rid)
            if "k" in b and len(rows):
                lever = cols["twist_lever"][rows]
                sec[rows] = b["k"] * np.minimum(lever, 2.0)
                twist[rows] = b["k"] * lever
        return sec, twist

    @property
    def count(self) -> int:
        """How many records the stream yields (one ``COUNT`` on the index when SQL does
        the whole selection)."""
        if self._count is None:
            n = reads.count_grasps(self._s, self._run_ids(), self._where)
            self._count = n if self._limit is None else min(n, self._limit)
        return self._count

    # -- records -----------------------------------------------------------------------

    def chunks(self) -> Iterator[list[Grasp]]:
        """The records, a list of up to ``chunk`` at a time."""
        for block in self.dict_chunks():
            yield [Grasp(**d) for d in block]

    def dict_chunks(self, arrays: bool = False) -> Iterator[list[dict]]:
        """The records as their JSON dicts (:meth:`Grasp.to_dict
        <gripdb.records.Grasp.to_dict>`), a list of up to ``chunk`` at a time: what the
        command line writes, without making the record objects.  ``arrays``: ``pose``,
        ``position``, ``contact_a``, ``contact_b`` and ``pose_table`` as numpy rows (the same
        rounded values) for a JSON writer that takes them, skipping the lists."""
        return self._formatted(lambda layout: _records(layout, self._scale, self.units, arrays))

    def json_chunks(self) -> Iterator[list[bytes]]:
        """The records' JSON (what ``orjson.dumps`` makes of :meth:`dict_chunks`'s dicts,
        byte for byte), one newline-terminated line each, a list of up to ``chunk`` at a
        time, made without the dicts."""
        return self._formatted(lambda layout: _json_lines(layout, self._scale, self.units))

    def json_blocks(self, beside: bool = False) -> Iterator[tuple[bytes, int]]:
        """:meth:`json_chunks`'s lines joined, a block at a time, with how many they are:
        the JSON and JSONL writers' input.  ``beside``: a large answer's blocks (from the
        third on) are laid out and made partly by a forked process beside this one while
        this one reads the next (:func:`gripdb.pool.beside_map`; it reads the runs it needs
        first, and a block of a run it lacks is made here); the caller's choice (the
        command line's), as forking is the caller's to allow."""
        def make(layout) -> tuple[bytes, int]:
            lines = _json_lines(layout, self._scale, self.units)
            return b"".join(lines), len(lines)

        return self._formatted(make, beside)

    def _formatted(self, make, beside: bool = False) -> Iterator[list]:
        """``make(layout)`` of each block of rows, in order (``beside``: :meth:`json_blocks`)."""
        if self._started:
            raise RuntimeError("a grasp stream is read once")
        self._started = True
        blocks = ()
        try:
            if self._cols is not None:
                blocks = ({k: v[lo:lo + self._chunk] for k, v in self._cols.items()}
                          for lo in range(0, len(self._cols["id"]), self._chunk))
            elif self._limit is not None and len(self._answering) > 1 and self._order == "best" \
                    and self._limit <= self._chunk:
                blocks = [self._best_of_each_run()]
            else:
                blocks = reads.iter_grasp_columns(self._s, self._run_ids(), self._select_where,
                                                  _order_by(self._order, self._basis, self._run_ids()),
                                                  self._limit, self._chunk)
            blocks_ = (cols for cols in blocks if len(cols["id"]))
            if beside:
                yield from beside_map(_made, blocks_, state=(self, make), before_fork=self._read_runs_of,
                                      fits=self._helper_has)
            else:
                for cols in blocks_:
                    yield make(self._layout(cols))
        except BaseException as exc:
            if hasattr(blocks, "close"):
                blocks.close()  # its cursor ends before the read does
            # the read's own context sees the error (a corrupt page: its one-line StoreError)
            if not self._stack.__exit__(type(exc), exc, exc.__traceback__):
                raise
        else:
            self.close()

    def _best_of_each_run(self) -> dict[str, np.ndarray]:
        """The best ``limit`` rows of several runs: each run's best ``limit`` on the index,
        merged -- not every run's rows sorted together."""
        parts = [next(reads.iter_grasp_columns(self._s, [rid], self._where, _order_by("best"),
                                               self._limit, self._chunk), None)
                 for rid in self._run_ids()]
        parts = [p for p in parts if p is not None]
        if not parts:
            return {k: np.zeros(0) for k in reads.GRASP_COLUMNS}
        cols = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        order = np.lexsort((cols["id"], cols["pair"], cols["run"], -cols["min_overlap"]))[:self._limit]
        return {k: v[order] for k, v in cols.items()}

    def __iter__(self) -> Iterator[Grasp]:
        for block in self.chunks():
            yield from block

    def close(self) -> None:
        """End the stream's read of the database."""
        self._stack.close()

    def __enter__(self) -> GraspStream:
        return self

    def __exit__(self, *exc) -> None:
        # the read's own context sees the error: a corrupt page becomes its one-line StoreError
        self._stack.__exit__(*exc)

    # -- layout ------------------------------------------------------------------------

    #: a helper process is given what laying out every answering run needs when they are
    #: at most this many, else that of the runs of its first block only
    HELPER_RUNS = 64

    def _read_runs_of(self, cols: dict[str, np.ndarray]) -> None:
        """What laying out the rows ``cols`` (and, for at most :attr:`HELPER_RUNS` runs,
        every answering run's) reads from the database, read now: just before a helper
        process is forked, which may not read."""
        rids = self._run_ids()
        if len(rids) > self.HELPER_RUNS:
            rids = sorted(set(cols["run"].tolist()))
        for rid in rids:
            self._run(rid)
        self._helper_runs = frozenset(self._run_cache)

    def _helper_has(self, cols: dict[str, np.ndarray]) -> bool:
        """Whether the helper read every run of the rows ``cols`` (else they are laid out here)."""
        return set(cols["run"].tolist()) <= self._helper_runs

    def _run(self, rid: int) -> _RunLayout:
        got = self._run_cache.get(rid)
        if got is None:
            if in_helper():
                raise ComputeHere(f"run {rid} is not read")  # (no database in the helper)
            a = next(a for a in self._answering if a.run.id == rid)
            rest = body = None
            if self._resting is not None:
                poses = reads.resting_poses(self._s, a.run.analysis_id)
                if self._resting >= len(poses):
                    raise NotFoundError(f"part {a.name!r} has {len(poses)} resting poses, "
                                        f"no pose {self._resting}",
                                        hint=f"'gripdb poses {a.name}' lists them")
                rest = pose_from_row(poses[self._resting])
                from .body import GripperBody

                body = None if a.gripper.body is None else GripperBody.from_definition(a.gripper.body)
            got = self._run_cache[rid] = _RunLayout(a, reads.run_geometry(self._s, a, frames_only=True),
                                                       rest, body)
        return got

    def _layout(self, g: dict[str, np.ndarray]) -> tuple[dict, list[_Group], np.ndarray, dict]:
        """Poses and contacts of the rows ``g``, by group; with a resting pose, which rows
        keep the gripper above the table (and within the approach cone); each row's
        security (``security``, ``slip``, ``twist``, ``com_distance``; NaN where unknown)."""
        keep = np.ones(len(g["id"]), dtype=bool)
        sec = {k: np.full(len(g["id"]), np.nan) for k in ("security", "slip", "twist", "com_distance")}
        groups: list[_Group] = []
        runs = g["run"]
        # (a set, not np.unique: that imports numpy.ma, a tenth of a small query's start)
        for rid in sorted(set(runs.tolist())):
            r = self._run(rid)
            a, geo, rest = r.answering, r.geometry, r.rest
            idxs = np.flatnonzero(runs == rid)
            # (pair, way round) as one number: np.unique of rows (axis=0) sorts far slower
            keys = g["pair"][idxs] * 2 + g["reversed"][idxs].astype(np.int64)
            uniq, inverse = np.unique(keys, return_inverse=True)
            inverse = inverse.ravel()
            for n, code in enumerate(uniq.tolist()):
                sub = idxs[inverse == n]
                key = (code // 2, code % 2)
                fa, fb = geo.faces(int(key[0]), bool(key[1]))
                fra, frb = r.frame(fa), r.frame(fb)
                off_a, off_b = float(dot3(fra.normal, fra.origin)), float(dot3(frb.normal, frb.origin))
                placements = np.column_stack([g["x"][sub], g["y"][sub], np.radians(g["angle_deg"][sub])])
                fr = grasp_frames(fra, frb.normal, off_b, placements)
                ca = contacts(fr, geo.jaw_a, fra.normal, off_a)
                cb = contacts(fr, geo.jaw_b, frb.normal, off_b)
                table = None
                if rest is not None:
                    from .poses import above_table, approach_angle_deg, pose_in_table

                    pts = np.concatenate([ca, cb, _body_points(r.body, geo, fr, a.gripper.opening_max)],
                                         axis=1)
                    ok = above_table(pts, rest, tol=1e-6 * max(1.0, float(np.abs(pts).max())))
                    table = pose_in_table(fr["pose"], rest)
                    if self._cone is not None:
                        ok &= approach_angle_deg(table[:, :3, 2], np.array([0.0, 0.0, -1.0])) <= self._cone + 1e-9
                    keep[sub] &= ok
                self._security(sub, g, r, fr, sec)
                base = {"run_id": rid, "part": a.name, "part_hash": a.part.content_hash,
                        "gripper": a.gripper.name, "pair": int(key[0]), "face_a": int(fa), "face_b": int(fb),
                        "brep_faces_a": geo.surfaces[fa].brep_faces, "brep_faces_b": geo.surfaces[fb].brep_faces}
                groups.append(_Group(sub, base, fr, ca, cb, table, geo.jaw_area_a, geo.jaw_area_b))
        return g, groups, keep, sec

    def _security(self, rows: np.ndarray, g: dict, r: _RunLayout, fr: dict, out: dict) -> None:
        """The security of ``rows`` (one run and pair, laid out as ``fr``) into ``out``."""
        b = self._basis.get(r.answering.run.id) or {}
        if "k" not in b:
            return
        com = np.asarray(b["center_mass"], dtype=np.float64)
        out["com_distance"][rows] = lever_arm(com, fr["origin"], fr["y"])
        if r.rest is None:
            got = worst_case(b["k"], g["twist_lever"][rows])
        else:
            got = in_pose(b["k"], r.rest.normal, com, fr["origin"], fr["y"],
                          g["patch_r_a"][rows] + g["patch_r_b"][rows])
        for k, v in got.items():
            out[k][rows] = v


def _by_security(security: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """The order of rows given best first, most secure first (ties: the larger twist
    security), rows without security last; stable, so ties keep their order."""
    s = np.where(np.isnan(security), -np.inf, security)
    t = np.where(np.isnan(twist), -np.inf, twist)
    return np.lexsort((np.arange(len(s)), -t, -s))


def _made(state: tuple, cols: dict) -> list:
    """A block of rows laid out and made (the helper of :meth:`GraspStream._formatted`)."""
    stream, make = state
    return make(stream._layout(cols))


@dataclass
class _RunLayout:
    """What laying out one run's rows needs, read once per stream."""

    answering: reads.Answering
    geometry: reads.RunGeometry
    rest: RestingPose | None
    body: GripperBody | None

    def __post_init__(self):
        self._frames: dict = {}

    def frame(self, surface: int):
        got = self._frames.get(surface)
        if got is None:
            got = self._frames[surface] = self.geometry.frame(surface)
        return got


@dataclass
class _Group:
    """Records of one (run, pair, way round), laid out together."""

    rows: np.ndarray
    base: dict
    frames: dict
    contact_a: np.ndarray
    contact_b: np.ndarray
    table: np.ndarray | None
    jaw_area_a: float = 0.0
    jaw_area_b: float = 0.0


def _body_points(body: GripperBody | None, geo, fr: dict, opening_max: float) -> np.ndarray:
    """The corners of the body's volumes (fingers' sweeps from pre-grasp, palm) of each
    grasp in the part's frame: ``(k, p, 3)`` (``p = 0`` without a body)."""
    if body is None:
        return np.zeros((len(fr["width"]), 0, 3))
    return np.concatenate(body.placed_corners(geo.jaw_a, geo.jaw_b, fr["pose"], fr["width"],
                                              opening_max), axis=1)


def _kept_groups(groups: list[_Group], keep: np.ndarray):
    """Each group with kept rows, as ``(group, take, rows, frames, quaternions)``: which of
    its rows are kept, their indices, their frames and their poses' quaternions (what
    :func:`_records` and :func:`_json_lines` both lay out)."""
    for grp in groups:
        take = keep[grp.rows]
        if take.any():
            fr = {k: v[take] for k, v in grp.frames.items()}
            yield grp, take, grp.rows[take], fr, quaternions(fr["pose"][:, :3, :3])


def _records(layout, scale: float = 1.0, units: str = "mm", arrays: bool = False) -> list[dict]:
    """The records (JSON dicts) of the kept rows, in their order; lengths times ``scale``
    (mm to the output ``units``); ``arrays``: the long fields as rows of rounded arrays."""
    big = _ra if arrays else _rl
    g, groups, keep, sec = layout
    order = np.flatnonzero(keep)
    out_index: dict[int, dict] = {}
    for grp, take, sub, fr, quat in _kept_groups(groups, keep):
        poses = _scaled_poses(fr["pose"], scale)
        # round and convert whole arrays at once: building records is the hot part
        pose, origin, width, qs = big(poses), big(fr["origin"] * scale), _rl(fr["width"] * scale), _rl(quat)
        ca_l, cb_l = big(grp.contact_a[take] * scale), big(grp.contact_b[take] * scale)
        xs, ys, angs = _rl(g["x"][sub] * scale), _rl(g["y"][sub] * scale), _rl(g["angle_deg"][sub])
        oas, obs = _rl(g["overlap_a"][sub]), _rl(g["overlap_b"][sub])
        coll, ids = g["collision"][sub].tolist(), g["id"][sub].tolist()
        table = None if grp.table is None else big(_scaled_poses(grp.table[take], scale))
        security = {k: _nl(v[sub]) for k, v in sec.items()}
        security["com_distance"] = _nl(sec["com_distance"][sub] * scale)
        pa = _patches(g, sub, "a", grp.jaw_area_a, scale)
        pb = _patches(g, sub, "b", grp.jaw_area_b, scale)
        for j, i in enumerate(sub.tolist()):
            q = qs[j]
            d = {"grasp_id": ids[j], **grp.base, "x": xs[j], "y": ys[j], "angle_deg": angs[j],
                 "overlap_a": oas[j], "overlap_b": obs[j], "width": width[j],
                 "pose": pose[j], "position": origin[j],
                 "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                 "contact_a": ca_l[j], "contact_b": cb_l[j],
                 "collision_free": None if coll[j] < 0 else coll[j] == 0,
                 "security": security["security"][j], "security_slip": security["slip"][j],
                 "security_twist": security["twist"][j], "com_distance": security["com_distance"][j],
                 "patch_a": pa[j], "patch_b": pb[j], "units": units}
            if table is not None:
                d["pose_table"] = table[j]
            out_index[i] = d
    return [out_index[i] for i in order.tolist()]


def _json_lines(layout, scale: float = 1.0, units: str = "mm") -> list[bytes]:
    """The records :func:`_records` makes, as their JSON (orjson's bytes, one line each,
    newline-terminated), in their order, without making the dicts.

    Hand-written because one dict per record and one orjson call on it took most of a large
    answer's time: here each field's numbers go through orjson in one call for the whole
    group (so their text is orjson's, byte for byte; NaN is ``null`` as None is), are cut
    into one piece per row, and each line is its row's pieces put into the group's
    template (the keys and the group's constant fields) -- no Python code runs per row.
    tests/test_answers.py checks the lines against the dicts' JSON."""
    import orjson

    g, groups, keep, sec = layout
    out = np.empty(int(keep.sum()), dtype=object)
    place = np.cumsum(keep) - 1  # a kept row's place in the answer
    for grp, take, sub, fr, quat in _kept_groups(groups, keep):
        quat = _ra(quat)
        fields = [g["id"][sub], _ra(g["x"][sub] * scale), _ra(g["y"][sub] * scale),
                  _ra(g["angle_deg"][sub]), _ra(g["overlap_a"][sub]), _ra(g["overlap_b"][sub]),
                  _ra(fr["width"] * scale), _ra(_scaled_poses(fr["pose"], scale)),
                  _ra(fr["origin"] * scale), *quat.T, _ra(grp.contact_a[take] * scale),
                  _ra(grp.contact_b[take] * scale)]
        pieces = [_pieces(f) for f in fields]
        pieces.append([_COLLISION.get(c, b"false") for c in g["collision"][sub].tolist()])
        pieces += [_pieces(_fl(sec[key][sub])) for key in ("security", "slip", "twist")]
        pieces.append(_pieces(_fl(sec["com_distance"][sub] * scale)))
        pieces.append(_patch_json(g, sub, "a", grp.jaw_area_a, scale))
        pieces.append(_patch_json(g, sub, "b", grp.jaw_area_b, scale))
        if grp.table is not None:
            pieces.append(_pieces(_ra(_scaled_poses(grp.table[take], scale))))
        # (a % in a name or the units is the template's %%)
        head = (b'{"grasp_id":%b,' + orjson.dumps(grp.base)[1:-1].replace(b"%", b"%%")
                + b',"x":%b,"y":%b,"angle_deg":%b,"overlap_a":%b,"overlap_b":%b,"width":%b,'
                + b'"pose":[[%b]],"position":[%b],"orientation":{"x":%b,"y":%b,"z":%b,"w":%b},'
                + b'"contact_a":[[%b]],"contact_b":[[%b]],"collision_free":%b,"security":%b,'
                + b'"security_slip":%b,"security_twist":%b,"com_distance":%b,"patch_a":%b,'
                + b'"patch_b":%b,"units":' + orjson.dumps(units).replace(b"%", b"%%")
                + (b',"pose_table":[[%b]]' if grp.table is not None else b"") + b"}\n")
        out[place[sub]] = list(map(head.__mod__, zip(*pieces, strict=True)))
    return out.tolist()


#: collision_free's JSON of a stored collision code (NULL, read as -1: no body)
_COLLISION = {-1: b"null", 0: b"true"}


def _pieces(a: np.ndarray) -> list[bytes]:
    """Each row's JSON of an array ``(k,)``, ``(k, n)`` or ``(k, m, n)``, as orjson writes
    it (NaN as ``null``) without its outer brackets (a row's ``[[`` and ``]]`` are the
    template's): one orjson call for all the rows."""
    import orjson

    if not len(a):
        return []
    text = orjson.dumps(np.ascontiguousarray(a), option=orjson.OPT_SERIALIZE_NUMPY)
    cut = a.ndim  # [..] around the rows, and [..] or [[..]] around each row's numbers
    return text[cut:-cut].split((b"]" * (cut - 1)) + b"," + (b"[" * (cut - 1)))


def _patch_json(g: dict, rows: np.ndarray, side: str, jaw_area: float, scale: float) -> list[bytes]:
    """The JSON of :func:`_patches`'s dicts (``null`` where not stored)."""
    r = g[f"patch_r_{side}"][rows]
    pieces = [_pieces(_ra(g[f"overlap_{side}"][rows] / 100.0 * jaw_area * scale ** 2)),
              _pieces(_ra(g[f"patch_cu_{side}"][rows] * scale)), _pieces(_ra(g[f"patch_cv_{side}"][rows] * scale)),
              _pieces(_fl(g[f"patch_j_{side}"][rows] * scale ** 4)), _pieces(_ra(r * scale))]
    tmpl = b'{"area":%b,"centroid":[%b,%b],"polar_moment":%b,"mean_radius":%b}'
    got = list(map(tmpl.__mod__, zip(*pieces, strict=True)))
    known = np.isfinite(g[f"patch_j_{side}"][rows])
    if not known.all():
        got = [t if k else b"null" for t, k in zip(got, known.tolist(), strict=True)]
    return got


def _fl(a: np.ndarray) -> np.ndarray:
    """:func:`_nl`'s values as an array (not rounded; NaN, written as ``null``, stays)."""
    a = np.asarray(a, dtype=np.float64) + 0.0
    a[~np.isfinite(a)] = np.nan  # orjson writes NaN and infinities as null, as _nl's None
    return a


def _patches(g: dict, rows: np.ndarray, side: str, jaw_area: float, scale: float) -> list:
    """The ``patch_a``/``patch_b`` dicts of ``rows`` (None where not stored), in the
    output units: the area from the overlap (percent of the jaw's area)."""
    r = g[f"patch_r_{side}"][rows]
    area = _rl(g[f"overlap_{side}"][rows] / 100.0 * jaw_area * scale ** 2)
    cu, cv = _nl(_ra(g[f"patch_cu_{side}"][rows] * scale)), _nl(_ra(g[f"patch_cv_{side}"][rows] * scale))
    j, rr = _nl(g[f"patch_j_{side}"][rows] * scale ** 4), _nl(_ra(r * scale))
    known = np.isfinite(g[f"patch_j_{side}"][rows]).tolist()
    return [{"area": area[n], "centroid": [cu[n], cv[n]], "polar_moment": j[n], "mean_radius": rr[n]}
            if known[n] else None for n in range(len(known))]


def _nl(a: np.ndarray) -> list:
    """Values as a list, NaN as None; not rounded to decimals as lengths are (a polar
    moment in m⁴ is 1e-8)."""
    a = np.asarray(a, dtype=np.float64) + 0.0
    ok = np.isfinite(a)
    if ok.all():
        return a.tolist()
    return [v if k else None for v, k in zip(a.tolist(), ok.tolist(), strict=True)]


def _scaled_poses(poses: np.ndarray, scale: float) -> np.ndarray:
    """4 × 4 poses with their translations times ``scale``."""
    if scale == 1.0:
        return poses
    out = np.array(poses, dtype=np.float64, copy=True)
    out[..., :3, 3] *= scale
    return out


def _ra(a: np.ndarray) -> np.ndarray:
    """An array rounded to 9 decimals (nanometres; drops float noise and -0.0)."""
    return np.round(np.asarray(a, dtype=np.float64), 9) + 0.0


def _rl(a: np.ndarray) -> list:
    """:func:`_ra` as lists."""
    return _ra(a).tolist()


def pose_from_row(row) -> RestingPose:
    from .poses import RestingPose

    t = np.asarray(row.transform, dtype=np.float64)
    down = np.linalg.inv(t)[:3, :3] @ np.array([0.0, 0.0, -1.0])
    # the stored pose keeps its transform; the centre of mass it was computed for is not kept
    return RestingPose(index=row.idx, probability=row.probability, transform=t,
                       normal=down, center_mass=np.full(3, np.nan), com_source=row.com_source)
