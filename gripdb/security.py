"""Grasp security: will the grip hold the part?

A quasi-static check of each grasp against the part's weight times an acceleration factor
(docs/design.md, "Grasp security", has the formulas and their assumptions):

- **slip** along the faces: the two pads' friction ``2 μ F`` against the load ``m·a``;
- **twist** about the closing axis: the pads' torsional friction ``μ F (r̄_A + r̄_B)``
  (``r̄``: a contact patch's mean distance to the closing axis, uniform pressure — the
  soft-finger model) against ``m·a·d``, ``d`` the distance from the centre of mass to the
  closing axis;
- ``security`` = the smaller of the two capacity / load ratios (≥ 1 holds).

Worst case over the direction of gravity (the load can point anywhere in the faces'
plane), or with gravity fixed in a resting pose's orientation.  ``F`` and ``μ`` are the
gripper's (:attr:`gripdb.grippers.Gripper.grip_force`, ``friction``), ``m`` the part's mass
(its closed mesh's volume times a density), ``a`` a multiple of g.

Everything a security depends on but the patch is a per-run constant, so the database keeps
per grasp only the patches' geometry and the *twist lever* ``L = (r̄_A + r̄_B) / d``; with
``k = μF / (m·a)``, ``slip = 2k``, ``twist = k·L`` and ``security = k·min(2, L)``: ordering
by security is ordering by ``L``, which SQL does on the stored column, and a new density,
grip force or acceleration needs no recomputation.

This module imports numpy only (the read path uses it); mass properties are computed with
trimesh, imported when they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SettingsError
from .geometry import box, corner_sum, cross3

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


#: triangles integrated at a time by :func:`mass_properties`: trimesh's integrals make a
#: dozen (n, 3) temporaries, 1.1 GB at once for a 2M-triangle part; in blocks they stay small
MASS_BLOCK = 200_000


def mass_properties(vertices: np.ndarray, faces: np.ndarray, closed: bool,
                    block: int = MASS_BLOCK) -> MassProperties | None:
    """Volume, centre of mass and inertia of a closed mesh (the exact divergence-theorem
    integrals); ``None`` for an open mesh or one enclosing no volume: no mass-based measure
    is invented for it.

    trimesh's ``triangles.mass_properties`` integrates ``block`` triangles at a time, about
    the vertices' box centre (no cancellation far from the origin): its volumes and
    second moments add up; the first moments (which it does not return about a given
    point) are the one-line sum ``Σ det(a, b, c) (a + b + c) / 24``, and the inertia is
    moved to the centre of mass by the parallel-axis theorem."""
    if not closed or not len(faces):
        return None
    from trimesh.triangles import mass_properties as _tri_mass

    pts = np.asarray(vertices, dtype=np.float64)
    lo, hi = box(pts)
    ref = 0.5 * (lo + hi)
    pts = pts - ref
    faces = np.asarray(faces)
    volume, first, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
    for lo in range(0, len(faces), block):
        tris = pts[faces[lo:lo + block]]
        # the edges' cross products trimesh's own ``triangles.cross`` takes (t1 - t0, t2 - t1),
        # by cross3 (the same numbers, without np.cross's copies)
        crosses = cross3(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1])
        props = _tri_mass(tris, crosses=crosses, density=1.0, center_mass=np.zeros(3))
        volume += float(props["volume"])
        inertia += np.asarray(props["inertia"], dtype=np.float64)
        det = np.einsum("ij,ij->i", tris[:, 0], cross3(tris[:, 1], tris[:, 2]))
        first += (det[:, None] * corner_sum(tris)).sum(axis=0) / 24.0
    if not (volume > 0 and np.isfinite(first).all() and np.isfinite(inertia).all()):
        return None
    c = first / volume  # from the box centre
    inertia -= volume * (float(c @ c) * np.eye(3) - np.outer(c, c))
    com = ref + c
    return MassProperties(volume, tuple(com.tolist()), tuple(tuple(r) for r in inertia.tolist()))


def lever_arm(center_mass: np.ndarray, origins: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Distance (mm) from the centre of mass to each closing axis (the line through
    ``origins`` (k, 3) along the unit ``axes`` (k, 3))."""
    r = np.asarray(center_mass, dtype=np.float64)[None, :] - origins
    along = np.einsum("ij,ij->i", r, axes)
    return np.linalg.norm(r - along[:, None] * axes, axis=1)


def twist_lever(mean_radius_a: np.ndarray, mean_radius_b: np.ndarray, arm: np.ndarray) -> np.ndarray:
    """``L = (r̄_A + r̄_B) / max(d, MIN_LEVER_ARM)``: the twist capacity over the twist load,
    per ``μF / (m·a)``."""
    return (np.asarray(mean_radius_a) + np.asarray(mean_radius_b)) / np.maximum(arm, MIN_LEVER_ARM)


def load_factor(mass_kg: float, grip_force: float, friction: float, accel: float) -> float:
    """``k = μF / (m·a·g0)``: the slip security is ``2k``, the twist security ``k·L``."""
    return friction * grip_force / (mass_kg * accel * G0)


def worst_case(k: float, lever: np.ndarray) -> dict[str, np.ndarray]:
    """Security with the load in its worst direction: ``slip = 2k``, ``twist = k·L``,
    ``security`` the smaller; capped at :data:`SECURITY_CAP`."""
    lever = np.asarray(lever, dtype=np.float64)
    slip = np.full(lever.shape, 2.0 * k)
    twist = k * lever
    return _capped(slip, twist)


def in_pose(k: float, down: np.ndarray, center_mass: np.ndarray, origins: np.ndarray,
            axes: np.ndarray, radius_sum: np.ndarray) -> dict[str, np.ndarray]:
    """Security with gravity fixed along ``down`` (a unit vector in the part's frame: a
    resting pose's): the load's share along the faces, ``|g − (g·n)n|``, against slip, its
    torque about the closing axis, ``|n · (r × g)|``, against twist."""
    g = np.asarray(down, dtype=np.float64)
    g = g / np.linalg.norm(g)
    along = axes @ g
    tangential = np.linalg.norm(g[None, :] - along[:, None] * axes, axis=1)
    r = np.asarray(center_mass, dtype=np.float64)[None, :] - origins
    torque = np.abs(np.einsum("ij,ij->i", axes, np.cross(r, g[None, :])))
    with np.errstate(divide="ignore"):
        slip = np.where(tangential > 1e-12, 2.0 * k / np.maximum(tangential, 1e-300), np.inf)
        twist = np.where(torque > MIN_LEVER_ARM, k * radius_sum / np.maximum(torque, 1e-300), np.inf)
    twist = np.where(np.isnan(radius_sum), np.nan, twist)  # no patches: no twist security
    return _capped(slip, twist)


def _capped(slip: np.ndarray, twist: np.ndarray) -> dict[str, np.ndarray]:
    slip = np.minimum(slip, SECURITY_CAP)
    twist = np.minimum(twist, SECURITY_CAP)
    return {"security": np.minimum(slip, twist), "slip": slip, "twist": twist}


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


def patch_columns(moments_a: np.ndarray, moments_b: np.ndarray, origins: np.ndarray,
                  axes: np.ndarray, center_mass: np.ndarray | None) -> dict[str, np.ndarray]:
    """The stored patch columns (:data:`gripdb.results.PATCH_FIELDS`) of candidates from
    their patches' moments on finger A's face and finger B's (``(k, 7)``, the layout of
    :data:`gripdb.moments.MOMENT_FIELDS`, about the closing axis in the jaw frame) and
    their closing axes (``origins``, unit ``axes`` (k, 3)); ``twist_lever`` is NaN without a
    centre of mass.  A patch of zero area has NaN centroid and radius."""
    out = {}
    for side, m in (("a", moments_a), ("b", moments_b)):
        m = np.asarray(m, dtype=np.float64).reshape(-1, 7)
        area = m[:, 0]
        ok = area > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            out[f"patch_cu_{side}"] = np.where(ok, m[:, 1] / area, np.nan)
            out[f"patch_cv_{side}"] = np.where(ok, m[:, 2] / area, np.nan)
            out[f"patch_r_{side}"] = np.where(ok, m[:, 6] / area, np.nan)
        out[f"patch_j_{side}"] = m[:, 3] + m[:, 4]
    if center_mass is None:
        out["twist_lever"] = np.full(len(origins), np.nan)
    else:
        out["twist_lever"] = twist_lever(out["patch_r_a"], out["patch_r_b"],
                                         lever_arm(center_mass, origins, axes))
    return out
