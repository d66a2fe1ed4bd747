"""The SQL of a query's grasp selection, as text: which rows of the ``grasps`` table pass
the threshold and the collision test, their security, their order.  One definition for
both read paths: :mod:`gripdb.store.reads` wraps these in ``sqlalchemy.text`` (beside a
plugin filter's own clauses), :mod:`gripdb.quick` runs them on ``sqlite3`` directly.

The numbers in a clause (thresholds, allowances, run ids, security factors) are written
into its text by :func:`num` and :func:`ids`, which accept only finite floats and
integers: nothing a user typed reaches SQL but a number, and ``repr`` of a float reads
back as the same float, so the text says exactly what a bound parameter would.
"""

from __future__ import annotations

import math

from .records import PATCH_FIELDS

#: the grasp columns a query reads, in this order (``collision`` NULL, no body, reads -1)
GRASP_COLUMNS = ("id", "run", "pair", "reversed", "x", "y", "angle_deg", "overlap_a",
                 "overlap_b", "min_overlap", "width", "collision", *PATCH_FIELDS)

#: the select list of :data:`GRASP_COLUMNS`, one expression each
SELECT_COLUMNS = ("id", "run_id", "pair_idx", "reversed", "x", "y", "angle_deg", "overlap_a",
                  "overlap_b", "min_overlap", "width", "COALESCE(collision, -1)", *PATCH_FIELDS)
SELECT_LIST = ", ".join(SELECT_COLUMNS)

#: a query's orders (``best``: the lower overlap first, then run, pair and row)
ORDERS = ("best", "pair", "width", "security")
BEST = "min_overlap DESC, run_id, pair_idx, id"

#: the index a run's grasps are read from by security (:func:`order_by`): (run_id,
#: twist_lever), walked backwards; migration 0010
LEVER_INDEX = "ix_grasps_run_lever"

#: the typed NULL of a security no run has (PostgreSQL refuses a bare ``ORDER BY NULL``)
NULL_FLOAT = "CAST(NULL AS FLOAT)"

#: a grasp whose body meets nothing (and every grasp of a gripper without a body)
COLLISION_FREE = "(collision IS NULL OR collision = 0)"


def num(value) -> str:
    """A finite number as SQL text that reads back as the same float."""
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {value!r}")
    return repr(v)


def ids(values) -> str:
    """Whole numbers (run ids) as a SQL list's inside: ``1, 2, 3``."""
    return ", ".join(str(int(v)) for v in values)


def runs_in(run_ids) -> str:
    """The rows of the runs ``run_ids`` (none: no row)."""
    run_ids = list(run_ids)
    return f"run_id IN ({ids(run_ids)})" if run_ids else "1 = 0"


def threshold(percent: float, allowances: dict[int, tuple[float, float]], eps: float,
              indexed: bool = True) -> str:
    """Both overlaps reach ``percent`` within their finger's allowance (percentage points)
    of the row's run (``allowances``: run id → (finger A, finger B)); rows of other runs,
    and every row when none is given, with ``eps`` on the lower overlap.

    One bound on ``min_overlap`` for all runs (the largest allowance's) keeps the
    (run_id, min_overlap) index in use; each finger's own bound is a ``CASE`` on the run
    (runs with the same allowances share a branch), one expression whatever the number of
    runs: a chain of one ``OR`` per run would pass SQLite's expression depth of 1000.
    The bounds are computed here, so every database compares with the same floats.

    ``indexed`` False writes that bound ``+min_overlap``: the same test, which SQLite
    does not look up in an index, so that a query ordered by security walks
    :data:`LEVER_INDEX` in its order (see :func:`order_by`) instead of reading every row
    above the threshold and sorting them (0.3 ms against 250 ms for the best 5 of the
    plate's 231,896; ``python bench/query_speed.py --latency``)."""
    t = float(percent)
    low_col = "min_overlap" if indexed else "+min_overlap"
    if not allowances:
        return f"{low_col} >= {num(t - eps)}"
    by_allowance: dict[tuple[float, float], list[int]] = {}
    for run, (a, b) in allowances.items():
        by_allowance.setdefault((float(a), float(b)), []).append(run)
    low = max(eps, *(max(a, b) for a, b in by_allowance))

    def bound(finger: int) -> str:
        whens = " ".join(f"WHEN run_id IN ({ids(runs)}) THEN {num(t - allow[finger])}"
                         for allow, runs in by_allowance.items())
        return f"(CASE {whens} ELSE {num(t - eps)} END)"

    # (a run not listed: both overlaps >= t - eps, that is its lower overlap, min_overlap)
    return (f"({low_col} >= {num(t - low)} AND overlap_a >= {bound(0)} "
            f"AND overlap_b >= {bound(1)})")


def security(factors: dict[int, float]) -> tuple[str, str]:
    """The worst-case security and twist security of a row: its run's factor ``k``
    (``factors``: run id → k; gripdb.security) times ``min(2, twist_lever)`` and times
    ``twist_lever``; NULL without either."""
    if not factors:
        return NULL_FLOAT, NULL_FLOAT
    k = "(CASE run_id " + " ".join(f"WHEN {int(r)} THEN {num(v)}" for r, v in factors.items()) + " ELSE NULL END)"
    # (a NULL lever stays NULL: ``twist_lever < 2`` is NULL then, and CASE would take its ELSE)
    capped = "(CASE WHEN twist_lever IS NULL THEN NULL WHEN twist_lever < 2.0 THEN twist_lever ELSE 2.0 END)"
    return f"({k} * {capped})", f"({k} * twist_lever)"


def min_security(factors: dict[int, float], value: float) -> str:
    """Rows whose worst-case security (:func:`security`) is at least ``value`` (a row
    without security never passes)."""
    return f"{security(factors)[0]} >= {num(value)}"


#: the largest LIMIT read by walking :data:`LEVER_INDEX` (:func:`walks_lever`): a walk
#: reads rows until ``limit`` of them pass, so a threshold few rows reach makes it read
#: most of the run; past this, the range of the best-first index and a sort are the
#: safer plan
LEVER_WALK_MAX = 1000


def by_lever(run_ids, factors: dict[int, float] | None) -> bool:
    """Whether the security order of the runs ``run_ids`` is the order of the twist lever
    itself: one run, of factor ``k`` > 0 (:func:`order_by`)."""
    run_ids = list(run_ids)
    if len(run_ids) != 1:
        return False
    k = (factors or {}).get(int(run_ids[0]))
    return k is not None and k > 0


def walks_lever(order: str, run_ids, factors: dict[int, float] | None, limit: int | None) -> bool:
    """Whether a SQLite select in ``order`` over the runs ``run_ids`` with at most
    ``limit`` rows is read by walking :data:`LEVER_INDEX` (by security, one run that has a
    security factor, a limit of at most :data:`LEVER_WALK_MAX`): its threshold is then
    written with ``indexed=False`` (:func:`threshold`).  Not for a ``COUNT`` (which wants
    the threshold's range) nor on PostgreSQL, whose planner cannot use an index for
    ``+min_overlap`` either and chooses its own plan."""
    return (order == "security" and limit is not None and limit <= LEVER_WALK_MAX
            and by_lever(run_ids, factors))


def order_by(order: str, factors: dict[int, float] | None = None, run_ids=None) -> str:
    """ORDER BY of each of :data:`ORDERS` (ties: best first).

    By security, over one run (``run_ids``) of factor ``k`` > 0: ``k·min(2, L)`` descending,
    then ``k·L``, is the order of the twist lever ``L`` itself, descending (NULL last), so
    the ORDER BY is ``twist_lever DESC`` and SQLite reads it from :data:`LEVER_INDEX`
    (a run without a factor has no security: best first).  Over several runs, the
    factors differ: the products themselves, by a ``CASE`` on the run."""
    if order == "security":
        run_ids = None if run_ids is None else list(run_ids)
        if run_ids is not None and len(run_ids) == 1:
            return f"twist_lever DESC NULLS LAST, {BEST}" if by_lever(run_ids, factors) else BEST
        sec, twist = security(factors or {})
        return f"{sec} DESC NULLS LAST, {twist} DESC NULLS LAST, {BEST}"
    if order == "width":
        return f"width, {BEST}"
    if order == "pair":
        return f"run_id, pair_idx, reversed, x, y, angle_deg, {BEST}"
    return BEST
