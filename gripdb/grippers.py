"""Gripper models: a jaw polygon per finger and an opening range."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field

import numpy as np

from .errors import SettingsError
from .geometry import orient, signed_area


@dataclass
class Gripper:
    """A parallel-jaw gripper.

    ``jaw_a`` and ``jaw_b`` are the fingers' contact polygons in the (u, v) frame of
    DESIGN.md (u across the finger, v from the palm toward the fingertip), both seen looking
    along the closing direction of finger A.  ``jaw_b=None`` means both fingers alike.
    """

    name: str
    jaw_a: np.ndarray
    jaw_b: np.ndarray | None = None
    opening_min: float = 0.0
    opening_max: float = 200.0
    source: str = "builtin"
    description: str = ""
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.jaw_a = _check_jaw(self.name, self.jaw_a)
        if self.jaw_b is not None:
            self.jaw_b = _check_jaw(self.name, self.jaw_b)
            if self.jaw_b.shape == self.jaw_a.shape and np.allclose(self.jaw_b, self.jaw_a):
                self.jaw_b = None
        if not (0 <= self.opening_min <= self.opening_max):
            raise SettingsError(
                f"gripper {self.name!r}: opening must satisfy 0 <= min <= max, "
                f"got {self.opening_min}..{self.opening_max}"
            )

    @property
    def finger_b(self) -> np.ndarray:
        return self.jaw_a if self.jaw_b is None else self.jaw_b

    @property
    def symmetric(self) -> bool:
        return self.jaw_b is None

    def definition(self) -> dict:
        return {
            "jaw_a": np.round(self.jaw_a, 9).tolist(),
            "jaw_b": None if self.jaw_b is None else np.round(self.jaw_b, 9).tolist(),
            "opening_min": float(self.opening_min),
            "opening_max": float(self.opening_max),
        }

    @property
    def definition_hash(self) -> str:
        blob = json.dumps(self.definition(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()


def _check_jaw(name: str, jaw) -> np.ndarray:
    arr = np.asarray(jaw, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.isfinite(arr).all():
        raise SettingsError(f"gripper {name!r}: a jaw polygon needs at least 3 finite (u, v) points")
    if abs(signed_area(arr)) <= 1e-12:
        raise SettingsError(f"gripper {name!r}: jaw polygon has no area")
    return orient(arr, ccw=True)


def rectangle(width: float, height: float) -> np.ndarray:
    """A ``width × height`` jaw centred on the origin (u across, v along the finger)."""
    w, h = width / 2, height / 2
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=np.float64)


def builtin_grippers() -> list[Gripper]:
    return [
        Gripper(
            name="jaw-20x30",
            jaw_a=rectangle(20.0, 30.0),
            opening_min=0.0,
            opening_max=200.0,
            source="builtin: the paper's 20 mm x 30 mm jaw (samples/jaw_20x30.stl)",
            description="the paper's rectangular 20 x 30 mm jaw, both fingers alike, opening 0-200 mm",
        )
    ]
