"""The per-run numbers of grasp security (:mod:`gripdb.security` has the model): materials
and their densities, the defaults, the checks of a user's values, the part's mass
properties as stored, and a run's basis ``k = μF/(m·a)``.  Plain Python (no numpy), so a
query's quick path (:mod:`gripdb.quick`) can use them; :mod:`gripdb.security` re-exports
all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import SettingsError

#: standard gravity, m/s²
G0 = 9.80665

#: densities in g/cm³ of common part materials: typical room-temperature values as listed
#: in engineering handbooks (e.g. the ASM Handbook's property tables and MatWeb's
#: typical-value sheets); grades vary by a few percent
MATERIALS: dict[str, tuple[float, str]] = {
    "aluminium": (2.70, "aluminium alloys (6061: 2.70)"),
    "steel": (7.85, "carbon and low-alloy steel"),
    "stainless": (8.00, "stainless steel (304: 8.00)"),
    "cast-iron": (7.20, "grey cast iron"),
    "brass": (8.50, "brass (CuZn37)"),
    "copper": (8.96, "pure copper"),
    "titanium": (4.43, "titanium Ti-6Al-4V"),
    "abs": (1.05, "ABS plastic"),
    "pla": (1.24, "PLA (3-D printing, solid)"),
    "nylon": (1.14, "polyamide PA6"),
    "pom": (1.41, "acetal / POM"),
    "polycarbonate": (1.20, "polycarbonate"),
    "wood": (0.70, "hardwood, dry (oak 0.6-0.9)"),
}
MATERIALS["aluminum"] = MATERIALS["aluminium"]

#: the material assumed when an ingest names none: steel, heavier than every common
#: structural material but stainless, brass and copper (8.0-9.0 g/cm³), so an unknown
#: part is judged low rather than high (name those materials: they weigh more)
DEFAULT_MATERIAL = "steel"
#: the acceleration factor of a query: the part's weight times 2 for robot motion
DEFAULT_ACCEL = 2.0
#: the grip force (N) and pad friction of a gripper that states none (a moderate
#: electric gripper; aluminium or hard plastic pads on a machined part)
DEFAULT_GRIP_FORCE = 100.0
DEFAULT_FRICTION = 0.3
#: the distance (mm) below which the centre of mass counts as on the closing axis: the
#: twist lever is ``(r̄_A + r̄_B) / max(d, this)``, so it stays finite
MIN_LEVER_ARM = 1e-3
#: security ratios are reported up to this: above it the load on that mode is nil (the
#: centre of mass on the closing axis, gravity along it in a resting pose)
SECURITY_CAP = 1e6

#: densities and forces a user may give, checked at the edge
MAX_DENSITY = 25.0  # g/cm³ (osmium is 22.6)
MAX_GRIP_FORCE = 1e5  # N
MAX_FRICTION = 5.0
MAX_ACCEL = 100.0  # g


def check_positive(value, what: str, upper: float, unit: str, field: str,
                   zero: bool = False) -> float:
    """``value`` as a finite float within ``(0, upper]`` (``[0, upper]`` with ``zero``),
    else a one-line SettingsError."""
    if isinstance(value, bool):  # float(True) is 1.0: a TOML `true` is no force
        raise SettingsError(f"{what} must be a number, got {value!r}", field=field)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SettingsError(f"{what} must be a number, got {value!r}", field=field) from None
    if not (math.isfinite(v) and (0 <= v if zero else 0 < v) and v <= upper):
        raise SettingsError(f"{what} must be {'>=' if zero else '>'} 0 and at most {upper:g}{unit}, "
                            f"got {value!r}", field=field)
    return v


def density_of(material: str | None = None, density: float | None = None) -> tuple[float, str | None]:
    """``(density in g/cm³, material name or None)`` from what an ingest was given: a
    density, or a material looked up in :data:`MATERIALS` (not both)."""
    if density is not None and material is not None:
        raise SettingsError("give a density or a material, not both", field="density")
    if density is not None:
        return check_positive(density, "the density", MAX_DENSITY, " g/cm³", "density"), material
    if material is None:
        return MATERIALS[DEFAULT_MATERIAL][0], None
    key = str(material).strip().lower()
    if key not in MATERIALS:
        raise SettingsError(f"unknown material {material!r}", field="material",
                            hint="use one of " + ", ".join(sorted(k for k in MATERIALS if k != "aluminum"))
                            + ", or --density G_PER_CM3")
    return MATERIALS[key][0], key


@dataclass(frozen=True)
class MassProperties:
    """A closed part's mass properties per unit density, in mm: ``volume`` (mm³),
    ``center_mass`` (3,) and ``inertia`` (3 × 3, about the centre of mass, mm⁵ — times a
    density in kg/mm³ it is kg·mm²)."""

    volume: float
    center_mass: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]

    def as_dict(self) -> dict:
        return {"closed": True, "volume": self.volume, "center_mass": list(self.center_mass),
                "inertia": [list(r) for r in self.inertia]}

    @classmethod
    def from_dict(cls, d: dict | None) -> MassProperties | None:
        """The stored form (:meth:`as_dict`); ``None`` for an open part or none stored."""
        if not d or not d.get("closed"):
            return None
        return cls(float(d["volume"]), tuple(float(v) for v in d["center_mass"]),
                   tuple(tuple(float(v) for v in r) for r in d["inertia"]))

    def mass_kg(self, density: float) -> float:
        """The mass at ``density`` g/cm³ (1 g/cm³ = 1e-6 kg/mm³)."""
        return self.volume * density * 1e-6


def load_factor(mass_kg: float, grip_force: float, friction: float, accel: float) -> float:
    """``k = μF / (m·a·g0)``: the slip security is ``2k``, the twist security ``k·L``."""
    return friction * grip_force / (mass_kg * accel * G0)


def run_basis(part, gripper, accel: float, resting_pose: int | None = None,
              grip_force: float | None = None, friction: float | None = None,
              no_patches: bool = False) -> dict:
    """What a run's grasp security rests on (``RunInfo.security``), from its part
    version's row (``mass``, ``density``, ``material``) and its gripper's (``grip_force``,
    ``friction``; ``grip_force``/``friction`` given here replace them), with ``k`` =
    μF/(m·a) (:func:`load_factor`); or ``{"reason": ...}``, also when the run's grasps
    have no contact patches (``no_patches``: stored before gripdb kept them)."""
    if no_patches:
        return {"reason": "the run's grasps were stored before gripdb kept contact patches: "
                          "ingest the part again with --force"}
    mass = MassProperties.from_dict(part.mass)
    if mass is None:
        why = ("the part's mesh is not closed: it has no mass or centre of mass"
               if part.mass else "the part was stored before gripdb computed mass properties: "
               "ingest it again with --force")
        return {"reason": why}
    if part.density is None:
        density, material = MATERIALS[DEFAULT_MATERIAL][0], DEFAULT_MATERIAL + " (default)"
    else:
        density, material = part.density, part.material
    force = grip_force if grip_force is not None else (
        DEFAULT_GRIP_FORCE if gripper.grip_force is None else gripper.grip_force)
    mu = friction if friction is not None else (DEFAULT_FRICTION if gripper.friction is None else gripper.friction)
    m = mass.mass_kg(density)
    return {"mass_kg": m, "density": density, "material": material,
            "center_mass": list(mass.center_mass), "grip_force": force, "friction": mu,
            "accel": accel, "resting_pose": resting_pose, "k": load_factor(m, force, mu, accel)}


def check_grip(grip_force, friction) -> tuple[float | None, float | None]:
    """A query's grip force and friction overrides, checked (None: the gripper's)."""
    return (None if grip_force is None else check_positive(grip_force, "the grip force", MAX_GRIP_FORCE, " N",
                                                           "grip_force"),
            None if friction is None else check_positive(friction, "the friction coefficient", MAX_FRICTION, "",
                                                         "friction"))


def security_factors(basis: dict[int, dict] | None) -> dict[int, float]:
    """Each run's security factor ``k`` from its :func:`run_basis` (runs without security
    left out): what the SQL of a security order or minimum takes."""
    return {rid: b["k"] for rid, b in (basis or {}).items() if "k" in b}
