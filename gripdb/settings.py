"""What a run is computed with: the part's analysis settings, the paper's Table 1 run
settings, and the frozen :class:`IngestPlan` that carries both through an ingest.

Settings are checked once, where the library is entered (:meth:`IngestPlan.validate`, called
by :func:`gripdb.api.ingest`); the errors speak of settings, not of command-line flags:
each :class:`~gripdb.errors.SettingsError` names its ``field``, and the CLI maps fields to
its flags (``distance`` → ``--distance``).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

from .errors import SettingsError
from .security import density_of
from .tolerances import DEFAULT, Tolerances

#: length units a mesh file may be in, and their size in mm
UNITS = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "inch": 25.4, "ft": 304.8, "um": 1e-3}


def unit_scale(units: str) -> float:
    """Millimetres per unit; :class:`~gripdb.errors.SettingsError` for unknown units."""
    try:
        return UNITS[units]
    except (KeyError, TypeError):
        raise SettingsError(f"unknown units {units!r}", field="units",
                            hint="use one of " + ", ".join(UNITS)) from None


def settings_hash(d: dict) -> str:
    """The 16-hex-digit hash the database keys settings by."""
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


class _Keyed:
    """Settings the database keys by: their fields as a dict, and its hash."""

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def hash(self) -> str:
        return settings_hash(self.as_dict())


@dataclass(frozen=True)
class AnalysisSettings(_Keyed):
    """What the part's faces, contours and pairs depend on."""

    clusterer: str = "plane"
    contours: str = "boundary"
    pair_angle_deg: float = 1.0
    min_surface_area: float = 1.0  # mm²: smaller surfaces are never paired
    tolerances: Tolerances = DEFAULT

    def validate(self) -> None:
        if not (0 <= self.pair_angle_deg < 90):
            raise SettingsError(f"the pair angle must be in 0..90 degrees, got {self.pair_angle_deg}",
                                field="pair_angle_deg")
        if not self.min_surface_area >= 0:
            raise SettingsError("the minimum surface area must be >= 0", field="min_surface_area")


@dataclass(frozen=True)
class RunSettings(_Keyed):
    """The paper's Table 1 restrictions that shape the stored candidates."""

    distance: float = 5.0
    rotations: int = 6
    store_min_overlap: float = 50.0
    #: the contact tolerance in mm (:func:`gripdb.tolerances.default_contact_tol`): how far
    #: an edge may be from the jaw's and still count as full contact.  ``None``: derived
    #: from the input file (float32 rounding of a binary STL, at least 1 µm)
    contact_tol: float | None = None

    def as_dict(self) -> dict:
        # the derived default is left out, so runs stored before the option keep their
        # hash (a re-ingest with defaults finds them); a tolerance given is another run
        d = asdict(self)
        if d["contact_tol"] is None:
            del d["contact_tol"]
        return d

    def validate(self) -> None:
        if self.contact_tol is not None and not (
                isinstance(self.contact_tol, (int, float)) and math.isfinite(self.contact_tol)
                and self.contact_tol > 0):
            raise SettingsError(f"the contact tolerance must be a length > 0 mm, got {self.contact_tol}",
                                field="contact_tol")
        if not (self.distance > 0 and math.isfinite(self.distance)):
            raise SettingsError(f"the grid step must be > 0, got {self.distance}", field="distance")
        if self.rotations < 1:
            raise SettingsError(f"the rotations per grid point must be >= 1, got {self.rotations}",
                                field="rotations")
        if not (0 <= self.store_min_overlap <= 100):
            raise SettingsError(
                f"the storage floor must be within 0..100 %, got {self.store_min_overlap}",
                field="store_min_overlap")


@dataclass(frozen=True)
class IngestPlan:
    """Everything an ingest is asked to do but the files: one value, validated once.

    ``gripper`` and ``backend`` are names (resolved by :func:`gripdb.api.ingest`);
    ``jobs`` > 1 spreads several parts, or one part's face pairs, over processes.
    ``chord_tol`` and ``merge`` are about STEP files (:mod:`gripdb.step`).
    """

    gripper: str
    backend: str = "fast"
    run: RunSettings = field(default_factory=RunSettings)
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    #: None: the units the file declares (STEP), mm for a mesh file
    units: str | None = None
    force: bool = False
    jobs: int = 1
    #: the part's name (one file only); default: the file name without its extension
    name: str | None = None
    #: a file whose content differs from the version its name points at becomes current
    replace: bool = False
    #: STEP: the chord tolerance (mm) of curved edges and of the mesh
    chord_tol: float = 0.01
    #: STEP: one part for the whole file, not one per solid
    merge: bool = False
    #: the part's density in g/cm³, or a material of :data:`gripdb.security.MATERIALS`
    #: (for grasp security); None: keep what is stored (the default material if nothing)
    density: float | None = None
    material: str | None = None

    def validate(self) -> None:
        """Raise :class:`~gripdb.errors.SettingsError` (naming its field) for anything off."""
        if not isinstance(self.gripper, str) or not self.gripper:
            raise SettingsError("a gripper name is needed", field="gripper")
        self.run.validate()
        self.analysis.validate()
        if self.name is not None and not (isinstance(self.name, str) and self.name.strip()
                                          and len(self.name) <= 255 and self.name.isprintable()):
            raise SettingsError(f"a part name is 1 to 255 printable characters, got {self.name!r}",
                                field="name")
        if self.units is not None:
            unit_scale(self.units)
        if not (isinstance(self.chord_tol, (int, float)) and 0 < self.chord_tol <= 10
                and math.isfinite(self.chord_tol)):
            raise SettingsError(f"the chord tolerance must be within (0, 10] mm, got {self.chord_tol}",
                                field="chord_tol")
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise SettingsError(f"the number of processes must be >= 1, got {self.jobs}", field="jobs")
        if self.density is not None or self.material is not None:
            density_of(self.material, self.density)
