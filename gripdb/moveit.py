"""Grasps as ROS 2 ``moveit_msgs/msg/Grasp`` messages (plain dicts in the messages' field
layout, metres and seconds), for ``gripdb export --format moveit``.

``grasp_pose`` is the pose of the end-effector's parent link (the flange) in the part's
frame, as MoveIt wants it: the grasp frame composed with the inverse of the gripper's TCP
(the grasp frame in the flange frame).  The approach is the grasp frame's +z; both
``GripperTranslation`` directions are given in the flange frame, so they hold wherever the
part lies.  Finger postures come from the opening through a linear joint map.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .errors import SettingsError
from .frames import quaternions

#: the field layout of the messages written (ROS 2), checked by the tests
GRASP_FIELDS = ("id", "pre_grasp_posture", "grasp_posture", "grasp_pose", "grasp_quality",
                "pre_grasp_approach", "post_grasp_retreat", "post_place_retreat",
                "max_contact_force", "allowed_touch_objects")

#: how long the fingers take to reach a posture (JointTrajectoryPoint.time_from_start)
POSTURE_SECONDS = 0.5


def frame_name(text: str) -> str:
    """A ROS frame name from a part or gripper name: letters, digits and ``_`` only."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", text).strip("_") or "part"
    return name if not name[0].isdigit() else "_" + name


@dataclass(frozen=True)
class JointMap:
    """Finger joint targets from the opening: each joint in ``names`` goes to
    ``scale × opening + offset`` (opening in metres; a parallel gripper whose two fingers
    each travel half the opening has ``scale = 0.5``)."""

    names: tuple[str, ...]
    scale: float = 0.5
    offset: float = 0.0

    def __post_init__(self):
        if not self.names or any(not n or not n.isprintable() for n in self.names):
            raise SettingsError("the finger joints need names", field="joints")
        if not (np.isfinite(self.scale) and np.isfinite(self.offset)):
            raise SettingsError("the joint map's scale and offset must be finite", field="joint_scale")

    def positions(self, opening_m: float) -> list[float]:
        return [float(self.scale * opening_m + self.offset)] * len(self.names)


@dataclass(frozen=True)
class Motion:
    """An approach or retreat: desired and minimum distances in metres."""

    desired: float
    minimum: float

    def __post_init__(self):
        if not (0 <= self.minimum <= self.desired and np.isfinite(self.desired)):
            raise SettingsError(f"a motion needs 0 <= minimum <= desired distance, got {self.minimum:g} "
                                f"and {self.desired:g} m", field="approach")


def _duration(seconds: float) -> dict:
    sec = int(seconds)
    return {"sec": sec, "nanosec": int(round((seconds - sec) * 1e9))}


def _header(frame_id: str) -> dict:
    return {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}


def _posture(joints: JointMap, opening_m: float) -> dict:
    """A ``trajectory_msgs/msg/JointTrajectory`` with one point."""
    return {
        "header": _header(""),
        "joint_names": list(joints.names),
        "points": [{"positions": joints.positions(opening_m), "velocities": [], "accelerations": [],
                    "effort": [], "time_from_start": _duration(POSTURE_SECONDS)}],
    }


def _translation(frame_id: str, direction: np.ndarray, motion: Motion) -> dict:
    """A ``moveit_msgs/msg/GripperTranslation``."""
    x, y, z = (float(v) + 0.0 for v in np.round(direction, 12))
    return {"direction": {"header": _header(frame_id), "vector": {"x": x, "y": y, "z": z}},
            "desired_distance": float(motion.desired), "min_distance": float(motion.minimum)}


def grasp_messages(grasps, tcp: np.ndarray, part_frame: str, flange_frame: str, joints: JointMap,
                   pre_opening_mm: float, approach: Motion, retreat: Motion) -> list[dict]:
    """``moveit_msgs/msg/Grasp`` dicts for query records ``grasps`` (lengths in mm).

    ``tcp`` is the grasp frame in the flange frame (4 × 4, mm); ``pre_opening_mm`` the
    opening before closing (the gripper's widest, usually); ``grasp_quality`` is the lower
    of the two overlaps as a fraction."""
    tcp = np.asarray(tcp, dtype=np.float64)
    flange_in_grasp = np.linalg.inv(tcp)
    approach_dir = tcp[:3, :3] @ np.array([0.0, 0.0, 1.0])  # the grasp's +z, in the flange frame
    out = []
    if not len(grasps):
        return out
    poses = np.array([np.asarray(g["pose"], dtype=np.float64) for g in grasps]) @ flange_in_grasp
    quats = quaternions(poses[:, :3, :3])
    for g, pose, q in zip(grasps, poses, quats, strict=True):
        if g.get("units", "mm") != "mm":
            raise SettingsError("MoveIt messages are made from records in mm", field="units")
        p = np.round(pose[:3, 3] * 1e-3, 12) + 0.0
        qx, qy, qz, qw = (float(v) + 0.0 for v in np.round(q, 12))
        out.append({
            "id": f"{g['part']}/run-{g['run_id']}/grasp-{g['grasp_id']}",
            "pre_grasp_posture": _posture(joints, pre_opening_mm * 1e-3),
            "grasp_posture": _posture(joints, float(g["width"]) * 1e-3),
            "grasp_pose": {"header": _header(part_frame),
                           "pose": {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}},
            "grasp_quality": round(min(float(g["overlap_a"]), float(g["overlap_b"])) / 100.0, 9),
            "pre_grasp_approach": _translation(flange_frame, approach_dir, approach),
            "post_grasp_retreat": _translation(flange_frame, -approach_dir, retreat),
            "post_place_retreat": _translation(flange_frame, -approach_dir, retreat),
            "max_contact_force": 0.0,  # <= 0: MoveIt does not limit it
            "allowed_touch_objects": [part_frame],
        })
    return out


def to_yaml(messages: list[dict], comment: str = "") -> str:
    """The messages as a YAML list (PyYAML), under ``comment`` lines."""
    import yaml

    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.safe_dump(messages, sort_keys=False, default_flow_style=False, width=100)
