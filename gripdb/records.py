"""The records a query answers with: :class:`Grasp` (one grasp, DESIGN's JSON record),
:class:`RunInfo` (a run that answered) and :class:`Answer` (the grasps, best first, with the
runs that gave them).  Lengths are in the answer's ``units`` (``mm`` or ``m``).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields

from .errors import SettingsError

#: the contact patches' columns of a run's candidates (gripdb.security): centroid (u, v),
#: polar second moment and mean radius about the closing axis on finger A's face and on
#: finger B's, and the twist lever; NaN where not known (no moments, or an open part)
PATCH_FIELDS = ("patch_cu_a", "patch_cv_a", "patch_j_a", "patch_r_a",
                "patch_cu_b", "patch_cv_b", "patch_j_b", "patch_r_b", "twist_lever")

#: output length units and their size in mm: CAD is mm, ROS is m
OUTPUT_UNITS = {"mm": 1.0, "m": 1000.0}


def output_scale(units: str) -> float:
    """The factor taking mm to ``units`` (``mm`` or ``m``)."""
    try:
        return 1.0 / OUTPUT_UNITS[units]
    except (KeyError, TypeError):
        raise SettingsError(f"unknown output units {units!r}", field="units",
                            hint="use " + " or ".join(OUTPUT_UNITS)) from None


@dataclass(frozen=True, slots=True)
class Grasp(Mapping):
    """One grasp as DESIGN.md's JSON record.

    ``grasp_id`` is the stored row's id (stable across queries and exports of its run),
    ``run_id`` the run it belongs to, ``part_hash`` the part version's content hash.
    ``x``, ``y`` are the grasp centre in face A's 2-D frame; ``pose`` the 4 × 4 grasp frame
    in the part's frame (y = finger A's closing direction, z = approach, origin midway
    between the faces); ``position`` and ``orientation`` (x, y, z, w) the same pose;
    ``contact_a``/``contact_b`` the jaw polygons on the faces (3-D, part frame).
    ``brep_faces_a``/``brep_faces_b`` are the STEP B-rep face numbers of the two surfaces
    (None for a part read from a mesh).  ``collision_free`` is None for a gripper without a body; ``pose_table`` (the pose in
    the table's frame) is set only when a query asked for a resting pose.

    A record also reads like the JSON dict (``g["x"]``, ``dict(g)``); :meth:`to_dict` is
    the dict itself.
    """

    grasp_id: int
    run_id: int
    part: str
    part_hash: str
    gripper: str
    pair: int
    face_a: int
    face_b: int
    brep_faces_a: list | None
    brep_faces_b: list | None
    x: float
    y: float
    angle_deg: float
    overlap_a: float
    overlap_b: float
    width: float
    pose: list
    position: list
    orientation: dict
    contact_a: list
    contact_b: list
    collision_free: bool | None
    #: grasp security (gripdb.security): the smaller of the slip and twist capacity/load
    #: ratios (>= 1 holds), each of them, and the distance (in ``units``) from the part's
    #: centre of mass to the closing axis; None for an open part or a grasp stored before
    #: gripdb kept contact patches
    security: float | None = None
    security_slip: float | None = None
    security_twist: float | None = None
    com_distance: float | None = None
    #: the contact patch on finger A's face and on finger B's: ``area``, ``centroid``
    #: ``[u, v]`` (along the grasp frame's x and z from the closing axis), ``polar_moment``
    #: (second moment about the closing axis) and ``mean_radius`` (mean distance to it)
    patch_a: dict | None = None
    patch_b: dict | None = None
    units: str = "mm"
    pose_table: list | None = None

    def to_dict(self) -> dict:
        """The JSON record (``pose_table`` only when set)."""
        return {k: getattr(self, k) for k in self}

    def __getitem__(self, key: str):
        if key in _FIELDS and not (key == "pose_table" and self.pose_table is None):
            return getattr(self, key)
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(_FIELDS if self.pose_table is not None else _FIELDS[:-1])

    def __len__(self) -> int:
        return len(_FIELDS) - (self.pose_table is None)


_FIELDS = tuple(f.name for f in fields(Grasp))
assert _FIELDS[-1] == "pose_table"  # __iter__ leaves it out when unset


def settings_text(settings: dict | None, backend: str) -> str:
    """``distance 5 mm, rotations 6, fast``: what tells a run from its siblings."""
    st = settings or {}
    d = st.get("distance")
    return (f"distance {'?' if d is None else format(d, 'g')} mm, rotations {st.get('rotations', '?')}, "
            f"{backend}")


@dataclass(frozen=True)
class RunInfo:
    """A run that answered a query: which part version, gripper and settings."""

    run_id: int
    part: str
    part_hash: str
    part_units: str
    gripper: str
    settings: dict
    backend: str
    created_at: str
    #: what the run's grasp security rests on: ``mass_kg``, ``density`` (g/cm³),
    #: ``material``, ``center_mass`` (part frame, the answer's units), ``grip_force`` (N),
    #: ``friction``, ``accel`` (g) and ``resting_pose``; or ``{"reason": ...}`` when the run
    #: has none (an open part, grasps stored before gripdb kept contact patches)
    security: dict | None = None

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "part": self.part, "part_hash": self.part_hash,
                "part_units": self.part_units, "gripper": self.gripper,
                "settings": self.settings, "backend": self.backend, "created_at": self.created_at,
                "security": self.security}

    def describe(self) -> str:
        return (f"run {self.run_id}: part {self.part} ({self.part_hash[:12]}) with {self.gripper}, "
                + settings_text(self.settings, self.backend))


class Answer(list):
    """The grasps a query answers (:class:`Grasp`, best first, a list) and ``runs``: the
    :class:`RunInfo` of every run that answered, and the ``units`` of their lengths."""

    def __init__(self, grasps=(), runs: list[RunInfo] | None = None, units: str = "mm"):
        super().__init__(grasps)
        self.runs = list(runs or [])
        self.units = units

    def to_dict(self) -> dict:
        """The query's JSON document: ``count``, ``units``, ``runs`` and ``grasps``."""
        return {"count": len(self), "units": self.units,
                "runs": [r.to_dict() for r in self.runs], "grasps": [g.to_dict() for g in self]}


#: the CSV columns of a grasp record
CSV_COLUMNS = ["grasp_id", "run_id", "part", "part_hash", "gripper", "pair", "face_a", "face_b", "x", "y",
               "angle_deg", "overlap_a", "overlap_b", "width", "px", "py", "pz", "qx", "qy", "qz", "qw",
               "collision_free", "security", "security_slip", "security_twist", "com_distance",
               "patch_area_a", "patch_mean_radius_a", "patch_area_b", "patch_mean_radius_b", "units"]


def _patch_csv(patch: dict | None) -> tuple:
    return ("", "") if patch is None else (patch["area"], "" if patch["mean_radius"] is None
                                           else patch["mean_radius"])


def grasps_csv(grasps) -> str:
    """Grasp records as CSV (:data:`CSV_COLUMNS`: the pose as position and quaternion)."""
    return "".join(text for text, _ in csv_chunks([grasps]))


def csv_chunks(blocks) -> Iterator[tuple[str, int]]:
    """CSV text of record blocks (an iterable of lists of grasps), one ``(text, rows)`` a
    block, the header first: how a streamed answer is written."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for block in blocks:
        n = 0
        for g in block:
            px, py, pz = g["position"]
            o = g["orientation"]
            w.writerow([g["grasp_id"], g["run_id"], g["part"], g["part_hash"], g["gripper"], g["pair"],
                        g["face_a"], g["face_b"], g["x"], g["y"], g["angle_deg"], g["overlap_a"],
                        g["overlap_b"], g["width"], px, py, pz, o["x"], o["y"], o["z"], o["w"],
                        "" if g.get("collision_free") is None else str(g["collision_free"]).lower(),
                        *("" if g.get(k) is None else g[k]
                          for k in ("security", "security_slip", "security_twist", "com_distance")),
                        *_patch_csv(g.get("patch_a")), *_patch_csv(g.get("patch_b")),
                        g["units"]])
            n += 1
        yield buf.getvalue(), n
        buf.seek(0)
        buf.truncate()
    if buf.tell():
        yield buf.getvalue(), 0
