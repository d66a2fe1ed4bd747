"""Which stored runs answer a request, written once in SQL text over any executor: an
SQLAlchemy session (:mod:`.reads` wraps these) or a plain ``sqlite3`` connection (the
quick read path, :mod:`gripdb.quick`, which imports neither SQLAlchemy nor numpy).

The rows come back as small records (:class:`Part`, :class:`Run`, :class:`Gripper`) with
the columns' names and Python values (JSON decoded, times as ``datetime``), whichever
driver read them.  A part's mesh is not among them: :func:`.repo.part_mesh` reads it.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from ..errors import NotFoundError, SettingsError
from ..records import settings_text
from ..tolerances import jaw_allowance

#: ``run(sql, params)``: the rows of one statement as tuples (named ``:param`` style)
Executor = Callable[[str, dict], list]


def _json(v):
    return json.loads(v) if isinstance(v, (str, bytes)) else v


def _time(v):
    return dt.datetime.fromisoformat(v) if isinstance(v, str) else v


def _opt_float(v):
    return None if v is None else float(v)


class _Record:
    """A row as a record: each of ``FIELDS`` read from the column of its name, converted
    by its entry in ``CONVERT`` (JSON, times, floats).

    Plain classes, not dataclasses: making four dataclasses costs a quick query's start
    more than its select (their methods are compiled from source at import)."""

    FIELDS: tuple[str, ...] = ()
    CONVERT: dict = {}
    __slots__ = ()

    @classmethod
    def columns(cls, alias: str) -> str:
        return ", ".join(f"{alias}.{f}" for f in cls.FIELDS)

    @classmethod
    def from_row(cls, row) -> _Record:
        rec = object.__new__(cls)
        conv = cls.CONVERT
        for f, v in zip(cls.FIELDS, row, strict=True):
            object.__setattr__(rec, f, conv[f](v) if f in conv else v)
        return rec

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and all(getattr(self, f) == getattr(other, f) for f in self.FIELDS)

    def __hash__(self) -> int:
        return hash((type(self), self.id))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(" + ", ".join(f"{f}={getattr(self, f)!r}" for f in self.FIELDS) + ")"


class Part(_Record):
    """A part version's row (``parts``) without its mesh."""

    FIELDS = ("id", "content_hash", "units", "name", "source_path", "triangle_count", "bounds", "mass",
              "density", "material", "created_at")
    __slots__ = FIELDS
    CONVERT = {"bounds": _json, "mass": _json, "density": _opt_float, "created_at": _time}

    if TYPE_CHECKING:
        id: int
        content_hash: str
        units: str
        name: str
        source_path: str
        triangle_count: int
        bounds: list
        mass: dict | None
        density: float | None
        material: str | None
        created_at: dt.datetime


class Gripper(_Record):
    """A stored gripper's row (``grippers``)."""

    FIELDS = ("id", "name", "definition_hash", "jaw_a", "jaw_b", "opening_min", "opening_max", "source",
              "body", "pads_hash", "grip_force", "friction", "created_at")
    __slots__ = FIELDS
    CONVERT = {"jaw_a": _json, "jaw_b": _json, "body": _json, "grip_force": _opt_float,
               "friction": _opt_float, "created_at": _time}

    if TYPE_CHECKING:
        id: int
        name: str
        definition_hash: str
        jaw_a: list
        jaw_b: list | None
        opening_min: float
        opening_max: float
        source: str
        body: dict | None
        pads_hash: str | None
        grip_force: float | None
        friction: float | None
        created_at: dt.datetime


class Run(_Record):
    """A run's row (``runs``)."""

    FIELDS = ("id", "analysis_id", "gripper_id", "settings_hash", "settings", "backend", "code_version",
              "store_min_overlap", "pair_count", "potential", "suitable",
              "candidate_count", "seconds", "contact_tol", "created_at")
    __slots__ = FIELDS
    CONVERT = {"settings": _json, "store_min_overlap": float, "seconds": float,
               "contact_tol": _opt_float, "created_at": _time}

    if TYPE_CHECKING:
        id: int
        analysis_id: int
        gripper_id: int
        settings_hash: str
        settings: dict
        backend: str
        code_version: str
        store_min_overlap: float
        pair_count: int
        potential: int
        suitable: int
        candidate_count: int
        seconds: float
        contact_tol: float | None
        created_at: dt.datetime


class Answering:
    """A run that answers, with its part version and gripper, and the part's name as the
    request knows it (the name that points at the version, else the name it was stored
    under)."""

    __slots__ = ("run", "part", "gripper", "name")

    def __init__(self, run: Run, part: Part, gripper: Gripper, name: str = ""):
        self.run, self.part, self.gripper = run, part, gripper
        self.name = name or part.name


_HEX = set("0123456789abcdef")
#: the shortest content-hash prefix taken as a part version's id
MIN_HASH_PREFIX = 6

_PART = f"SELECT {Part.columns('p')} FROM parts p"


def hash_like(text: str) -> bool:
    """A content-hash prefix: at least :data:`MIN_HASH_PREFIX` lower-case hex digits."""
    return len(text) >= MIN_HASH_PREFIX and set(text) <= _HEX


def part_versions(run: Executor, part: str | None = None) -> list[tuple[str, Part]]:
    """``(name, version)`` of the part versions a request means: for a name, the version it
    points at (the current one); for a content-hash prefix (>= 6 hex digits), the versions
    with that content; for ``None``, every current version (each once, by its first name).

    Raises :class:`~gripdb.errors.NotFoundError` for an unknown name or hash and
    :class:`~gripdb.errors.SettingsError` for an ambiguous hash prefix."""
    named = f"SELECT pn.name, {Part.columns('p')} FROM part_names pn JOIN parts p ON pn.part_id = p.id"
    if part is None:
        seen, out = set(), []
        for row in run(named + " ORDER BY pn.name", {}):
            prow = Part.from_row(row[1:])
            if prow.id not in seen:
                seen.add(prow.id)
                out.append((row[0], prow))
        return out
    rows = run(named + " WHERE pn.name = :name", {"name": part})
    if rows:
        return [(part, Part.from_row(rows[0][1:]))]
    low = part.lower()
    if hash_like(low):
        # (hex digits only: no LIKE wildcard can be in the prefix)
        found = [Part.from_row(r) for r in run(_PART + " WHERE p.content_hash LIKE :pre ORDER BY p.id",
                                               {"pre": low + "%"})]
        hashes = {r.content_hash for r in found}
        if len(hashes) > 1:
            raise SettingsError(f"the hash prefix {part!r} matches {len(hashes)} part versions",
                                field="part", hint="give more digits")
        if found:
            return [(current_name(run, r), r) for r in found]
    old = stored_under(run, part)
    if old:
        raise NotFoundError(f"no part named {part!r} is current",
                            hint="versions stored under that name answer by their hash: "
                                 + ", ".join(p.content_hash[:12] for p in old))
    raise NotFoundError(f"no part named {part!r} is stored",
                        hint="'gripdb parts' lists the stored parts and their hashes")


def stored_under(run: Executor, name: str) -> list[Part]:
    """Every part version first stored under ``name`` (current or replaced)."""
    return [Part.from_row(r) for r in run(_PART + " WHERE p.name = :name ORDER BY p.id", {"name": name})]


def current_name(run: Executor, prow: Part) -> str:
    """The first name pointing at a part version, else the name it was stored under."""
    rows = run("SELECT name FROM part_names WHERE part_id = :pid ORDER BY name LIMIT 1", {"pid": prow.id})
    return rows[0][0] if rows else prow.name


def _matches(r: Run, distance: float | None, rotations: int | None) -> bool:
    st = r.settings or {}
    if distance is not None and not math.isclose(float(st.get("distance", math.nan)), distance,
                                                 rel_tol=1e-9, abs_tol=1e-12):
        return False
    return rotations is None or int(st.get("rotations", -1)) == rotations


_RUN_GRIPPER = (f"SELECT {Run.columns('r')}, {Gripper.columns('g')}, a.part_id FROM runs r "
                "JOIN analyses a ON r.analysis_id = a.id JOIN grippers g ON r.gripper_id = g.id")


def _run_gripper(row) -> tuple[Run, Gripper, int]:
    n = len(Run.FIELDS)
    m = n + len(Gripper.FIELDS)
    return Run.from_row(row[:n]), Gripper.from_row(row[n:m]), row[m]


def answering_runs(run: Executor, part: str | None = None, gripper: str | None = None, *,
                   run_id: int | None = None, distance: float | None = None,
                   rotations: int | None = None) -> list[Answering]:
    """The one rule deciding which stored runs answer a request; every command that reads
    grasps (``query``, ``export``, ``plot``, ``export-scene``, ``stats``) goes through it.

    ``part`` is a name (its current version) or a content-hash prefix (that version, also
    a replaced one); ``None`` means every current part.  ``gripper`` is a gripper name or
    ``None`` for all.  Of the runs of each part version × gripper name, optionally only
    those with grid step ``distance`` and ``rotations``, the newest answers.  ``run_id``
    picks one run instead (``part`` and ``gripper``, when given, must agree with it).

    Raises :class:`~gripdb.errors.NotFoundError` when none answers, naming what is missing.
    """
    if run_id is not None:
        return [_one_run(run, run_id, part, gripper)]
    versions = part_versions(run, part)
    by_id = {prow.id: (name, prow) for name, prow in versions}
    stored = []
    if by_id:
        sql = _RUN_GRIPPER + f" WHERE a.part_id IN ({', '.join(str(int(k)) for k in by_id)})"
        params = {}
        if gripper:
            sql += " AND g.name = :gripper"
            params["gripper"] = gripper
        stored = [_run_gripper(row) for row in run(sql + " ORDER BY r.id", params)]
    newest: dict[tuple[int, str], tuple[Run, Gripper]] = {}
    for r, g, part_id in stored:
        if _matches(r, distance, rotations):
            newest[(part_id, g.name)] = (r, g)  # ordered by id: the last is the newest
    if not newest:
        what = " and ".join(x for x in (part and f"part {part!r}", gripper and f"gripper {gripper!r}") if x)
        chosen = ", ".join(x for x in (distance is not None and f"distance {distance:g}",
                                       rotations is not None and f"rotations {rotations}") if x)
        if stored and chosen:
            have = "; ".join(sorted({settings_text(r.settings, r.backend) for r, _, _ in stored}))
            raise NotFoundError(f"no stored run for {what or 'any part'} with {chosen}",
                                hint=f"stored: {have}; 'gripdb runs' lists them")
        raise NotFoundError(f"no stored grasps for {what or 'any part'}",
                            hint="run 'gripdb ingest' first; 'gripdb runs' lists what is stored")
    out = [Answering(r, by_id[pid][1], g, by_id[pid][0]) for (pid, _), (r, g) in newest.items()]
    return sorted(out, key=lambda a: a.run.id)


def _one_run(run: Executor, run_id: int, part: str | None, gripper: str | None) -> Answering:
    rows = run(_RUN_GRIPPER + " WHERE r.id = :rid", {"rid": int(run_id)})
    if not rows:
        raise NotFoundError(f"no run {run_id} is stored", hint="'gripdb runs' lists them")
    r, g, part_id = _run_gripper(rows[0])
    prow = Part.from_row(run(_PART + " WHERE p.id = :pid", {"pid": part_id})[0])
    if part is not None and prow.id not in {v.id for _, v in part_versions(run, part)}:
        raise SettingsError(f"run {run_id} is of part {current_name(run, prow)!r} "
                            f"({prow.content_hash[:12]}), not {part!r}", field="run")
    if gripper is not None and g.name != gripper:
        raise SettingsError(f"run {run_id} is of gripper {g.name!r}, not {gripper!r}", field="run")
    return Answering(r, prow, g, current_name(run, prow))


def runs_without_patches(run: Executor, run_ids: list[int]) -> set[int]:
    """Which of ``run_ids`` hold grasps but no contact patches (stored before migration
    0009): one statement, one EXISTS per run on the run's index."""
    if not run_ids:
        return set()
    return {r[0] for r in run(
        f"SELECT r.id FROM runs r WHERE r.id IN ({', '.join(str(int(k)) for k in run_ids)}) "
        "AND r.candidate_count > 0 AND NOT EXISTS (SELECT 1 FROM grasps g WHERE g.run_id = r.id "
        "AND g.patch_j_a IS NOT NULL)", {})}


def run_allowances(a: Answering) -> tuple[float, float]:
    """Each finger's overlap allowance (percentage points) of a run: its contact tolerance
    times the jaw's perimeter over its area (the fixed ``overlap_eps`` for a run stored
    before the tolerance was kept)."""
    jaw_b = a.gripper.jaw_a if a.gripper.jaw_b is None else a.gripper.jaw_b
    return jaw_allowance(a.run.contact_tol, a.gripper.jaw_a), jaw_allowance(a.run.contact_tol, jaw_b)


def check_percent(min_overlap: float) -> None:
    """An overlap threshold is a percentage."""
    if not (0 <= min_overlap <= 100):
        raise SettingsError(f"the overlap threshold must be within 0..100 %, got {min_overlap}",
                            field="min_overlap")


def check_floor(runs: list[Answering], min_overlap: float, eps: float) -> None:
    """``min_overlap`` reaches the storage floor of every run in ``runs`` (only the user's
    float noise, ``eps``, is forgiven: the allowance applies to both thresholds alike)."""
    for a in runs:
        floor = a.run.store_min_overlap
        if min_overlap < floor - eps:
            raise SettingsError(
                f"the overlap threshold {min_overlap:g} is below the storage floor {floor:g} "
                f"of the stored run {a.run.id}", field="min_overlap",
                hint="re-ingest with a lower storage floor, forced")


def surfaces(run: Executor, analysis_id: int, pair_ids=None) -> tuple[dict[int, tuple[int, int]],
                                                                  dict[int, tuple[dict, list | None]]]:
    """What laying out an analysis's grasps needs: each pair's surfaces ``{pair: (a, b)}``
    and each surface in a pair's frame and B-rep faces ``{surface: (frame, brep_faces)}``;
    of the pairs ``pair_ids`` only, when given (a few grasps need a few of a large part's
    hundreds of surfaces)."""
    sql = "SELECT idx, surface_a, surface_b FROM pairs WHERE analysis_id = :aid"
    if pair_ids is not None:
        sql += f" AND idx IN ({', '.join(str(int(i)) for i in sorted(set(pair_ids))) or 'NULL'})"
    pairs = {int(i): (int(a), int(b)) for i, a, b in run(sql, {"aid": int(analysis_id)})}
    used = sorted({i for p in pairs.values() for i in p})
    out = {}
    if used:
        for idx, frame, brep in run("SELECT idx, frame, brep_faces FROM surfaces WHERE analysis_id = :aid "
                                    f"AND idx IN ({', '.join(map(str, used))})", {"aid": int(analysis_id)}):
            out[int(idx)] = (_json(frame), _json(brep))
    return pairs, out
