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

The per-run numbers (materials, defaults, checks, ``run_basis``) live in :mod:`gripdb.loads`,
which imports nothing (a query's quick path uses them); this module adds the per-grasp
arrays with numpy, and mass properties with trimesh, imported when they are computed.
"""

from __future__ import annotations

import numpy as np

from . import _meshkernel as _mk
from .geometry import box
from .loads import (  # the numbers security rests on, importable without numpy
    DEFAULT_ACCEL,
    DEFAULT_FRICTION,
    DEFAULT_GRIP_FORCE,
    DEFAULT_MATERIAL,
    G0,
    MATERIALS,
    MAX_ACCEL,
    MAX_DENSITY,
    MAX_FRICTION,
    MAX_GRIP_FORCE,
    MIN_LEVER_ARM,
    SECURITY_CAP,
    MassProperties,
    check_grip,
    check_positive,
    density_of,
    load_factor,
    run_basis,
)

__all__ = [
    "DEFAULT_ACCEL", "DEFAULT_FRICTION", "DEFAULT_GRIP_FORCE", "DEFAULT_MATERIAL", "G0",
    "MATERIALS", "MAX_ACCEL", "MAX_DENSITY", "MAX_FRICTION", "MAX_GRIP_FORCE",
    "MIN_LEVER_ARM", "MassProperties", "SECURITY_CAP", "check_grip", "check_positive",
    "density_of", "load_factor", "run_basis", "mass_properties", "lever_arm", "twist_lever",
    "worst_case", "in_pose", "patch_columns"
]


def mass_properties(vertices: np.ndarray, faces: np.ndarray, closed: bool,
                    block: int | None = None) -> MassProperties | None:
    """Volume, centre of mass and inertia of a closed mesh (the exact divergence-theorem
    integrals); ``None`` for an open mesh or one enclosing no volume: no mass-based measure
    is invented for it.

    The integrals trimesh's ``triangles.mass_properties`` takes (Eberly's polyhedral mass
    properties), compiled into one pass (:func:`gripdb._meshkernel.volume_integrals`):
    trimesh's form made a dozen ``(n, 3)`` temporaries (1.1 GB at once for a 2M-triangle
    part, 1-3 s in blocks) and importing trimesh is half a second of an STL ingest.  They
    are taken about the vertices' box centre (no cancellation far from the origin), then
    the inertia is moved to the centre of mass by the parallel-axis theorem.  Checked
    against trimesh's own values in the tests.  ``block`` is ignored (the triangles
    integrated at a time before 0.2; kept for callers that pass it)."""
    if not closed or not len(faces):
        return None
    pts = np.ascontiguousarray(vertices, dtype=np.float64)
    lo, hi = box(pts)
    ref = 0.5 * (lo + hi)
    i = _mk.volume_integrals(pts, np.ascontiguousarray(faces, dtype=np.int64), *ref.tolist())
    volume, first = float(i[0]), i[1:4]
    # the inertia about the box centre (trimesh's, with the centre of mass there)
    inertia = np.array([[i[5] + i[6], -i[7], -i[9]],
                        [-i[7], i[4] + i[6], -i[8]],
                        [-i[9], -i[8], i[4] + i[5]]])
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
    axes = np.asarray(axes, dtype=np.float64)
    # written out term by term (not einsum and norm, whose summation order is theirs): a
    # query's quick path (gripdb.quick) computes the same sums in plain Python, bit for bit
    along = r[:, 0] * axes[:, 0] + r[:, 1] * axes[:, 1] + r[:, 2] * axes[:, 2]
    d = r - along[:, None] * axes
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


def twist_lever(mean_radius_a: np.ndarray, mean_radius_b: np.ndarray, arm: np.ndarray) -> np.ndarray:
    """``L = (r̄_A + r̄_B) / max(d, MIN_LEVER_ARM)``: the twist capacity over the twist load,
    per ``μF / (m·a)``."""
    return (np.asarray(mean_radius_a) + np.asarray(mean_radius_b)) / np.maximum(arm, MIN_LEVER_ARM)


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
