"""A small query's quick path: ``gripdb query`` answered from a SQLite file with the
standard library alone (``sqlite3``, ``math``), no SQLAlchemy and no numpy.

Why it exists: importing numpy takes 0.1-0.2 s and SQLAlchemy 0.3 s on a 2-core machine,
while the select a ``--limit 5`` query needs takes under a millisecond on any database
size; a robot cell's program asking for its next grasps waits for the imports, not for
the data.  So a query the database can answer whole -- no plugin filter, no resting pose,
at most :data:`QUICK_MAX` grasps -- is run here, through the same rules as every read:
:mod:`gripdb.store.lookup` decides which runs answer, :mod:`gripdb.grasp_sql` gives the
threshold, collision test, security and order as SQL, :mod:`gripdb.loads` the security
basis.  What is written here is the grasp frame of DESIGN.md for a few rows in plain
Python: :mod:`gripdb.frames` and :mod:`gripdb.answers` lay out many rows with numpy,
and ``tests/test_quick.py`` holds the two to the same records.

:func:`answer` returns ``None`` when the query is not one for this path (another
database, a filter or a resting pose, a larger answer): :mod:`gripdb.answers` answers it.
"""

from __future__ import annotations

import math
import sqlite3

from . import grasp_sql
from .errors import SettingsError
from .grasp_sql import ORDERS
from .loads import (
    DEFAULT_ACCEL,
    MAX_ACCEL,
    SECURITY_CAP,
    check_grip,
    check_positive,
    run_basis,
    security_factors,
)
from .records import Answer, RunInfo, output_scale
from .store import lookup
from .store.probe import (
    _check_sqlite_file,
    _foreign,
    _probe_sqlite,
    _schema_state,
    _sqlite_connect,
    busy_timeout_ms,
    operational_error,
    sqlite_path,
)
from .tolerances import DEFAULT, ring_area

#: the most grasps a query answers on the quick path (more: numpy lays them out faster)
QUICK_MAX = 500


def check_options(order: str, min_overlap: float, units: str, limit, approach_cone, resting_pose,
                  accel, grip_force, friction, min_security):
    """A query's settings checked, as every read path checks them: ``(scale, accel,
    (grip_force, friction), min_security)``; a one-line SettingsError otherwise."""
    if order not in ORDERS:
        raise SettingsError(f"unknown order {order!r}", field="order",
                            hint="use one of " + ", ".join(ORDERS))
    lookup.check_percent(min_overlap)  # before the runs are looked up: a usage error first
    scale = output_scale(units)
    if limit is not None and not (isinstance(limit, int) and limit >= 0):
        raise SettingsError(f"the limit must be a number of grasps >= 0, got {limit}", field="limit")
    if approach_cone is not None:
        if resting_pose is None:
            raise SettingsError("an approach cone needs a resting pose (straight down in which pose?)",
                                field="approach_cone")
        if not (0 <= approach_cone <= 180):
            raise SettingsError(f"the approach cone must be within 0..180 degrees, got {approach_cone}",
                                field="approach_cone")
    if resting_pose is not None and resting_pose < 0:
        raise SettingsError(f"a resting pose index is >= 0, got {resting_pose}", field="resting_pose")
    accel = check_positive(accel, "the acceleration factor", MAX_ACCEL, " g", "accel")
    grip = check_grip(grip_force, friction)
    if min_security is not None:
        min_security = check_positive(min_security, "the minimum security", SECURITY_CAP, "",
                                      "min_security", zero=True)
    return scale, accel, grip, min_security


def run_info(a: lookup.Answering, basis: dict | None = None, scale: float = 1.0) -> RunInfo:
    """The :class:`~gripdb.records.RunInfo` of a run that answered, with its security basis
    (``k`` left out; the centre of mass in the answer's units)."""
    sec = None
    if basis is not None:
        sec = {k: v for k, v in basis.items() if k != "k"}
        if "center_mass" in sec:
            sec["center_mass"] = [_r(v * scale) for v in sec["center_mass"]]
    return RunInfo(run_id=a.run.id, part=a.name, part_hash=a.part.content_hash,
                   part_units=a.part.units, gripper=a.gripper.name, settings=a.run.settings,
                   backend=a.run.backend, created_at=a.run.created_at.isoformat(), security=sec)


class QuickAnswer(Answer):
    """The records (JSON dicts) of a quick query, with ``runs``, ``units`` and ``count``,
    and the chunks :func:`gripdb.cli.output.write_grasps` writes."""

    @property
    def count(self) -> int:
        return len(self)

    def to_dict(self) -> dict:
        return {"count": len(self), "units": self.units, "runs": [r.to_dict() for r in self.runs],
                "grasps": list(self)}

    def dict_chunks(self):
        if self:  # no block at all for no grasps, as a stream gives none
            yield list(self)

    def json_chunks(self):
        import orjson

        if self:
            yield [orjson.dumps(d) + b"\n" for d in self]

    def json_blocks(self, beside: bool = False):
        """:meth:`json_chunks` joined, with its length (a few records: made here)."""
        for lines in self.json_chunks():
            yield b"".join(lines), len(lines)


def answer(db: str | None, part: str | None = None, gripper: str | None = None,
           min_overlap: float = 100.0, limit: int | None = None, filters: dict | None = None,
           order: str = "best", include_colliding: bool = False, resting_pose: int | None = None,
           approach_cone: float | None = None, *, run: int | None = None,
           distance: float | None = None, rotations: int | None = None, units: str = "mm",
           min_security: float | None = None, accel: float = DEFAULT_ACCEL,
           grip_force: float | None = None, friction: float | None = None) -> QuickAnswer | None:
    """:func:`gripdb.answers.query`'s answer from the SQLite file ``db`` (a ``--db``
    value), as a :class:`QuickAnswer` of JSON dicts; ``None`` when this path does not
    answer it (then :func:`gripdb.answers.query` does: the same records)."""
    if any(v is not None for v in (filters or {}).values()) or resting_pose is not None \
            or approach_cone is not None or (limit is not None and limit > QUICK_MAX):
        return None
    path = sqlite_path(db)
    if path is None:
        return None
    # the file first, then the settings: the order the full path finds them in
    if not _check_sqlite_file(path):
        return None  # no database yet: the full path reads it as empty
    where = path
    tables, version = _probe_sqlite(path, True, where)
    _foreign(tables, version, where, False, True)
    _schema_state(version, where, True)
    scale, accel, grip, min_security = check_options(order, min_overlap, units, limit, approach_cone,
                                                     resting_pose, accel, grip_force, friction,
                                                     min_security)
    try:
        con = _sqlite_connect(path, True, busy_timeout_ms() / 1000)
    except sqlite3.Error as exc:
        raise operational_error(exc, where) from None
    try:
        con.isolation_level = None
        con.execute("BEGIN")  # one snapshot for every statement
        got = _answer(con, part, gripper, min_overlap, limit, order, include_colliding, run, distance,
                      rotations, units, scale, min_security, accel, grip)
        con.execute("COMMIT")
        return got
    except sqlite3.Error as exc:
        raise operational_error(exc, where) from None
    finally:
        con.close()


def _answer(con, part, gripper, min_overlap, limit, order, include_colliding, run, distance, rotations,
            units, scale, min_security, accel, grip) -> QuickAnswer | None:
    def ex(sql, params):
        return con.execute(sql, params).fetchall()

    runs = lookup.answering_runs(ex, part, gripper, run_id=run, distance=distance, rotations=rotations)
    lookup.check_floor(runs, min_overlap, DEFAULT.overlap_eps)
    bare = lookup.runs_without_patches(ex, [a.run.id for a in runs])
    basis = {a.run.id: run_basis(a.part, a.gripper, accel, None, *grip, no_patches=a.run.id in bare)
             for a in runs}
    factors = security_factors(basis)
    n = QUICK_MAX + 1 if limit is None else limit
    # (by security over one run, the order's own index is walked: grasp_sql.walks_lever)
    walk = grasp_sql.walks_lever(order, [a.run.id for a in runs], factors, limit)
    where = [grasp_sql.threshold(min_overlap, {a.run.id: lookup.run_allowances(a) for a in runs},
                                 DEFAULT.overlap_eps, indexed=not walk)]
    if not include_colliding:
        where.append(grasp_sql.COLLISION_FREE)
    if min_security is not None:
        where.append(grasp_sql.min_security(factors, min_security))
    if n == 0:
        rows = []
    elif order == "best" and len(runs) > 1:
        # each run's best n on its index, merged (not every run's rows sorted together)
        rows = [r for a in runs for r in _rows(ex, [a.run.id], where, grasp_sql.BEST, n)]
        rows.sort(key=lambda r: (-r[9], r[1], r[2], r[0]))
        rows = rows[:n]
    else:
        run_ids = [a.run.id for a in runs]
        rows = _rows(ex, run_ids, where, grasp_sql.order_by(order, factors, run_ids), n)
    if limit is None and len(rows) > QUICK_MAX:
        return None
    wanted: dict[int, set[int]] = {}  # run → the pairs its rows are on
    for row in rows:
        wanted.setdefault(row[1], set()).add(row[2])
    layouts = {a.run.id: _Layout(ex, a, basis[a.run.id], wanted[a.run.id]) for a in runs if a.run.id in wanted}
    records = [layouts[row[1]].record(row, scale, units) for row in rows]
    return QuickAnswer(records, [run_info(a, basis[a.run.id], scale) for a in runs], units)


def _rows(ex, run_ids, where, order_by: str, n: int) -> list[tuple]:
    sql = (f"SELECT {grasp_sql.SELECT_LIST} FROM grasps WHERE {grasp_sql.runs_in(run_ids)} AND "
           + " AND ".join(where) + f" ORDER BY {order_by} LIMIT {int(n)}")
    return ex(sql, {})


# -- the grasp frame of a few rows, in plain Python (gripdb.frames has it for many) -------

def _r(v: float) -> float:
    """``v`` rounded to 9 decimals as numpy's ``round`` does it (times 1e9, rounded half
    to even, divided), without ``-0.0``: the records' rounding (gripdb.answers._ra)."""
    return round(v * 1e9) / 1e9 + 0.0


def _rn(v: float | None) -> float | None:
    """:func:`_r`, ``None`` for a value that is not a finite number."""
    return _r(v) if _finite(v) else None


def _nf(v: float | None) -> float | None:
    """``v`` unrounded, ``None`` for a value that is not a finite number."""
    return float(v) + 0.0 if _finite(v) else None


def _finite(v) -> bool:
    return v is not None and math.isfinite(v)


def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _quaternion(x, y, z) -> list[float]:
    """The unit quaternion ``(x, y, z, w)``, ``w >= 0``, of the rotation with columns
    ``x``, ``y``, ``z`` (Markley's method, as gripdb.frames.quaternions computes it)."""
    m = ((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))
    decision = [m[0][0], m[1][1], m[2][2], m[0][0] + m[1][1] + m[2][2]]
    choice = decision.index(max(decision))
    q = [0.0, 0.0, 0.0, 0.0]
    if choice < 3:
        i = choice
        j, k = (i + 1) % 3, (i + 2) % 3
        q[i] = 1 - decision[3] + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    else:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + decision[3]]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q = [v / norm for v in q]
    return [-v for v in q] if q[3] < 0 else q


class _Layout:
    """One run's surfaces, jaws and security basis: what its rows' records need."""

    def __init__(self, ex, a: lookup.Answering, basis: dict, pairs: set[int]):
        self.a, self.basis = a, basis
        self.pairs, self.surfaces = lookup.surfaces(ex, a.run.analysis_id, pairs)
        g = a.gripper
        self.jaw_a = [(float(u), float(v)) for u, v in g.jaw_a]
        self.jaw_b = self.jaw_a if g.jaw_b is None else [(float(u), float(v)) for u, v in g.jaw_b]
        self.area_a, self.area_b = ring_area(self.jaw_a), ring_area(self.jaw_b)

    def record(self, row: tuple, scale: float, units: str) -> dict:
        (gid, rid, pair, rev, x, y, angle, oa, ob, _mo, _w, coll, cu_a, cv_a, j_a, r_a,
         cu_b, cv_b, j_b, r_b, lever) = row
        a = self.a
        sa_, sb_ = self.pairs[pair]
        fa, fb = (sb_, sa_) if rev else (sa_, sb_)
        (frame_a, brep_a), (frame_b, brep_b) = self.surfaces[fa], self.surfaces[fb]
        o, e1, e2, na = frame_a["origin"], frame_a["e1"], frame_a["e2"], frame_a["normal"]
        nb = frame_b["normal"]
        off_a, off_b = _dot(na, o), _dot(nb, frame_b["origin"])
        t = math.radians(angle)
        c, s = math.cos(t), math.sin(t)
        xax = [c * e1[i] + s * e2[i] for i in range(3)]
        zax = [-s * e1[i] + c * e2[i] for i in range(3)]
        yax = [-na[i] for i in range(3)]
        on_a = [o[i] + x * e1[i] + y * e2[i] for i in range(3)]
        width = (off_b - _dot(on_a, nb)) / _dot(yax, nb)
        origin = [on_a[i] + 0.5 * width * yax[i] for i in range(3)]

        def contact(jaw, normal, offset):
            out = []
            for u, v in jaw:
                q = [on_a[i] + u * xax[i] + v * zax[i] for i in range(3)]
                k = (offset - _dot(q, normal)) / _dot(yax, normal)
                out.append([_r((q[i] + k * yax[i]) * scale) for i in range(3)])
            return out

        pose = [[_r(xax[i]), _r(yax[i]), _r(zax[i]), _r(origin[i] * scale)] for i in range(3)]
        pose.append([0.0, 0.0, 0.0, 1.0])
        q = [_r(v) for v in _quaternion(xax, yax, zax)]
        sec = slip = twist = com = None
        if "k" in self.basis:
            k = self.basis["k"]
            # (gripdb.security.lever_arm's sums, term by term)
            r = [self.basis["center_mass"][i] - origin[i] for i in range(3)]
            along = _dot(r, yax)
            d = [r[i] - along * yax[i] for i in range(3)]
            com = math.sqrt(_dot(d, d)) * scale
            slip = min(2.0 * k, SECURITY_CAP)
            if _finite(lever):
                twist = min(k * lever, SECURITY_CAP)
                sec = min(slip, twist)
        return {"grasp_id": gid, "run_id": rid, "part": a.name, "part_hash": a.part.content_hash,
                "gripper": a.gripper.name, "pair": pair, "face_a": fa, "face_b": fb,
                "brep_faces_a": brep_a, "brep_faces_b": brep_b, "x": _r(x * scale), "y": _r(y * scale),
                "angle_deg": _r(angle), "overlap_a": _r(oa), "overlap_b": _r(ob), "width": _r(width * scale),
                "pose": pose, "position": [_r(v * scale) for v in origin],
                "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]},
                "contact_a": contact(self.jaw_a, na, off_a), "contact_b": contact(self.jaw_b, nb, off_b),
                "collision_free": None if coll < 0 else coll == 0,
                "security": _nf(sec), "security_slip": _nf(slip), "security_twist": _nf(twist),
                "com_distance": _nf(com),
                "patch_a": _patch(oa, self.area_a, cu_a, cv_a, j_a, r_a, scale),
                "patch_b": _patch(ob, self.area_b, cu_b, cv_b, j_b, r_b, scale), "units": units}


def _patch(overlap, jaw_area, cu, cv, j, r, scale) -> dict | None:
    """A finger's contact patch in the output units (None where not stored)."""
    if not _finite(j):
        return None
    return {"area": _r(overlap / 100.0 * jaw_area * scale ** 2), "centroid": [_rn(_x(cu, scale)), _rn(_x(cv, scale))],
            "polar_moment": _nf(j * scale ** 4), "mean_radius": _rn(_x(r, scale))}


def _x(v, scale):
    return None if v is None else v * scale
