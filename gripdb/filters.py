"""Query-time restriction filters (the paper's Table 1), applied to stored candidates.

A filter takes the candidate grasps of one query as columns (numpy arrays keyed by name,
sorted best first) and returns a boolean mask of those to keep.  No geometry is redone.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import sqlalchemy as sa

from . import grasp_sql
from .tolerances import DEFAULT


class Filter(ABC):
    """Base class: ``name`` (also the query option's name) and :meth:`apply`.

    It has the surface of the :class:`gripdb.stages.Filter` protocol, with a :meth:`sql`
    that says nothing; a plugin's filter may subclass it or just have that surface."""

    name = ""
    description = ""

    @abstractmethod
    def apply(self, grasps: dict[str, np.ndarray], value) -> np.ndarray:
        """Boolean mask of the rows of ``grasps`` (sorted best first) to keep."""

    def sql(self, table, value):
        """The same test as a SQLAlchemy clause on the grasps table, or ``None`` when it
        cannot be said row by row in SQL (then :meth:`apply` runs on the rows read)."""
        return None


@dataclass(frozen=True)
class OverlapThreshold:
    """The ``min-overlap`` filter's value as a query gives it: the threshold in percent
    and, per run id, each finger's allowance in percentage points (finger A, finger B;
    :func:`gripdb.tolerances.jaw_allowance` of the run's contact tolerance).  Runs not
    listed, and a plain number given as the value, get the fixed ``overlap_eps``.
    ``float()`` of it is the threshold."""

    percent: float
    allowances: dict[int, tuple[float, float]] = field(default_factory=dict)
    #: False: the SQL's bound on ``min_overlap`` is not looked up in an index (a query
    #: ordered by security over one run walks another: gripdb.grasp_sql.threshold)
    indexed: bool = True

    def __float__(self) -> float:
        return float(self.percent)
def _count(value, field: str) -> int:
    """A filter's count: a whole number >= 1 (what reaches the library unchecked)."""
    from .errors import SettingsError

    try:
        n = int(value)
    except (TypeError, ValueError, OverflowError):
        raise SettingsError(f"must be a whole number >= 1, got {value!r}", field=field) from None
    if n != value or n < 1:
        raise SettingsError(f"must be a whole number >= 1, got {value!r}", field=field)
    return n


def _length(value, field: str) -> float:
    """A filter's distance in mm: finite and > 0."""
    import math

    from .errors import SettingsError

    try:
        d = float(value)
    except (TypeError, ValueError):
        raise SettingsError(f"must be a finite number > 0, got {value!r}", field=field) from None
    if not (math.isfinite(d) and d > 0):
        raise SettingsError(f"must be a finite number > 0, got {value!r}", field=field)
    return d


class MinOverlap(Filter):
    """Both overlaps reach the threshold, each within its finger's allowance."""

    name = "min-overlap"
    description = "overlap on both faces at least P percent of the jaw (within the contact tolerance)"

    def apply(self, grasps, value):
        t = float(value)
        if not isinstance(value, OverlapThreshold) or not value.allowances:
            return grasps["min_overlap"] >= t - DEFAULT.overlap_eps
        allow_a = np.full(len(grasps["min_overlap"]), DEFAULT.overlap_eps)
        allow_b = allow_a.copy()
        for run, (a, b) in value.allowances.items():
            rows = grasps["run"] == run
            allow_a[rows], allow_b[rows] = a, b
        return (grasps["overlap_a"] >= t - allow_a) & (grasps["overlap_b"] >= t - allow_b)

    def sql(self, table, value):
        # the text both read paths use (gripdb.grasp_sql), on the grasps table
        known = isinstance(value, OverlapThreshold)
        return sa.text(grasp_sql.threshold(float(value), value.allowances if known else {},
                                           DEFAULT.overlap_eps, indexed=value.indexed if known else True))


def _per_group(keys: np.ndarray) -> list[np.ndarray]:
    if len(keys) == 0:
        return []
    order = np.argsort(keys, kind="stable")
    cuts = np.flatnonzero(np.diff(keys[order])) + 1
    return np.split(order, cuts)


class RotationsPerPoint(Filter):
    name = "rotations-per-point"
    description = "at most N grasps (the best) at one grasp centre"

    def apply(self, grasps, value):
        value = _count(value, "rotations_per_point")
        keep = np.zeros(len(grasps["id"]), dtype=bool)
        key = _point_keys(grasps)
        for idx in _per_group(key):
            keep[idx[: int(value)]] = True  # rows come best first; argsort is stable
        return keep


class MaxPointsPerPair(Filter):
    name = "max-points"
    description = "at most N grasps (the best) per face pair"

    def apply(self, grasps, value):
        value = _count(value, "max_points")
        keep = np.zeros(len(grasps["id"]), dtype=bool)
        pair_key = _pair_keys(grasps)
        for idx in _per_group(pair_key):
            keep[idx[: int(value)]] = True
        return keep


class Spacing(Filter):
    name = "spacing"
    description = "no two kept grasps of one pair with centres closer than D"

    def apply(self, grasps, value):
        from scipy.spatial import cKDTree

        d = _length(value, "spacing")
        keep = np.zeros(len(grasps["id"]), dtype=bool)
        pair_key = _pair_keys(grasps)
        xy = np.column_stack([grasps["x"], grasps["y"]])
        for idx in _per_group(pair_key):
            # greedy, best first; same-centre grasps (other angles) stay together
            tree = cKDTree(xy[idx])
            blocked = np.zeros(len(idx), dtype=bool)
            centre_taken: dict[tuple, bool] = {}
            for k in range(len(idx)):
                c = tuple(np.round(xy[idx[k]], 9))
                if blocked[k] and c not in centre_taken:
                    continue
                keep[idx[k]] = True
                if c not in centre_taken:
                    centre_taken[c] = True
                    for j in tree.query_ball_point(xy[idx[k]], d - 1e-9):
                        blocked[j] = True
        return keep


def _pair_keys(grasps) -> np.ndarray:
    """One integer per (run, pair, which face finger A is on)."""
    return grasps["run"] * 1_000_003 + grasps["pair"] * 2 + grasps["reversed"]


def _point_keys(grasps) -> np.ndarray:
    q = np.round(np.column_stack([grasps["x"], grasps["y"]]) * 1e6).astype(np.int64)
    base = _pair_keys(grasps)
    _, key = np.unique(np.column_stack([base, q]), axis=0, return_inverse=True)
    return key.ravel()


BUILTIN_FILTERS = (MinOverlap(), Spacing(), RotationsPerPoint(), MaxPointsPerPair())
