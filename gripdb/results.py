"""The values the pipeline produces and the store keeps: a part's geometry (everything no
gripper changes) and a run's result.  Plain data, so the store and the pipeline can both
hold them without importing each other."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contours import Frame
from .faces import PlanarFace, Surface
from .geometry import Region
from .pairs import FacePair
from .records import PATCH_FIELDS

#: the columns of a run's candidates, one entry per stored grasp
CANDIDATE_FIELDS = ("pair", "reversed", "x", "y", "angle", "overlap_a", "overlap_b", "width")


@dataclass
class PartGeometry:
    """Everything about a part that no gripper changes."""

    faces: list[PlanarFace]
    surfaces: list[Surface]
    frames: list[Frame]
    #: each surface's rings in its frame; ``None`` for a surface in no candidate pair
    #: (never contoured: it cannot hold a grasp)
    regions: list[Region | None]
    pairs: list[FacePair]
    seconds: float = 0.0


@dataclass
class PairOutcome:
    """What one (pair, orientation) gave: counts, timing and its candidates' columns."""

    pair: int
    reversed: bool
    potential: int
    suitable: int
    clipped: int
    clip_seconds: float
    columns: dict[str, np.ndarray] | None


@dataclass
class RunResult:
    """One gripper × settings × backend run over a part: its candidates (columns of
    :data:`CANDIDATE_FIELDS`) and the paper's counts."""

    candidates: dict[str, np.ndarray]
    pairs_used: list[int]
    potential: int = 0
    suitable: int = 0
    clip_seconds: float = 0.0
    seconds: float = 0.0
    clipped: int = 0
    per_pair: list[dict] = field(default_factory=list)
    #: the contact tolerance (mm) the overlaps were judged with (None: a run stored before
    #: gripdb kept it, judged with the fixed ``Tolerances.overlap_eps``)
    contact_tol: float | None = None

    @classmethod
    def gather(cls, outcomes: list[PairOutcome]) -> RunResult:
        """The run's result from its pairs' outcomes, in their order."""
        res = cls(candidates={}, pairs_used=[])
        cols: dict[str, list] = {k: [] for k in CANDIDATE_FIELDS + PATCH_FIELDS}
        for o in outcomes:
            if o.pair not in res.pairs_used:
                res.pairs_used.append(o.pair)
            res.potential += o.potential
            res.suitable += o.suitable
            res.clipped += o.clipped
            res.clip_seconds += o.clip_seconds
            res.per_pair.append({"pair": o.pair, "reversed": o.reversed, "potential": o.potential,
                                 "suitable": o.suitable})
            if o.columns is not None:
                n = len(o.columns["x"])
                for k in CANDIDATE_FIELDS:
                    cols[k].append(o.columns[k])
                for k in PATCH_FIELDS:
                    cols[k].append(o.columns.get(k, np.full(n, np.nan)))
        res.candidates = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in cols.items()}
        return res
