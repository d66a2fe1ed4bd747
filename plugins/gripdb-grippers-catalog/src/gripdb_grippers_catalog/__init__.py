"""A gripdb plugin: widely used parallel-jaw grippers with their published stroke.

Every figure was written down from the datasheet named in the gripper's ``source`` *as
recalled*, without the document at hand: check it against the current datasheet before
relying on it.  The stroke is taken as the opening range (fingers meeting at 0); the finger
pad is a typical pad of the standard fingertips, a rectangle in gripdb's (u, v) frame (u
across the finger, v from the palm toward the fingertip).  Real fingers, custom fingertips
and their mounting change both.

Each gripper also carries a body for gripdb's collision check (a box per finger behind its
pad and a palm box), sized from the same datasheet's outline drawing *as recalled*: finger
thickness outward of the pad, finger length from the pad's palm-side edge to the housing,
and the housing's depth.  Boxes are a simplification of the real shapes; where the real
finger is thinner the check is conservative, where it has a knuckle or a curved link it is
not -- give a mesh body for such fingers.
"""

from __future__ import annotations

from gripdb import hookimpl
from gripdb.body import GripperBody
from gripdb.grippers import Gripper, rectangle

CHECK = "figures as recalled from the named datasheet; check them against the current datasheet"

#: name -> (finger thickness, finger length, housing depth) in mm, from the datasheet's
#: outline drawing as recalled (see the module docstring)
BODIES = {
    "robotiq-2f-85": (14.0, 55.0, 75.0),
    "robotiq-2f-140": (14.0, 75.0, 75.0),
    "onrobot-rg2": (16.0, 75.0, 60.0),
    "franka-hand": (12.0, 45.0, 60.0),
}

#: name -> the grip force (N) for grasp security: the datasheet's maximum continuous grip
#: force as recalled (Robotiq 2F-85 20-235 N, 2F-140 10-125 N, OnRobot RG2 up to 40 N,
#: Franka Hand 70 N continuous / 140 N peak).  Pad friction is on no datasheet: gripdb's
#: default (0.3) applies; give your pads' value with a gripper of your own
GRIP_FORCE = {
    "robotiq-2f-85": 235.0,
    "robotiq-2f-140": 125.0,
    "onrobot-rg2": 40.0,
    "franka-hand": 70.0,
}

#: name, stroke (mm), pad width x length (mm), datasheet, what it is
CATALOG = [
    ("robotiq-2f-85", 85.0, (22.0, 38.0),
     "Robotiq 2F-85 & 2F-140 Instruction Manual / 2F-85 specifications, "
     "https://robotiq.com/products/2f85-140-adaptive-robot-gripper",
     "Robotiq 2F-85 adaptive gripper: stroke 85 mm; standard fingertip pad about 22 x 38 mm"),
    ("robotiq-2f-140", 140.0, (27.0, 48.0),
     "Robotiq 2F-85 & 2F-140 Instruction Manual / 2F-140 specifications, "
     "https://robotiq.com/products/2f85-140-adaptive-robot-gripper",
     "Robotiq 2F-140 adaptive gripper: stroke 140 mm; standard fingertip pad about 27 x 48 mm"),
    ("onrobot-rg2", 110.0, (14.0, 22.0),
     "OnRobot RG2 datasheet, https://onrobot.com/en/products/rg2-gripper",
     "OnRobot RG2: stroke 0-110 mm; fingertip about 14 x 22 mm"),
    ("franka-hand", 80.0, (18.0, 20.0),
     "Franka Emika Panda datasheet / Franka Hand product manual, https://franka.de",
     "Franka Hand: stroke 80 mm (2 x 40 mm); fingertip pad about 18 x 20 mm"),
]


def catalog() -> list[Gripper]:
    return [
        Gripper(
            name=name,
            jaw_a=rectangle(*pad),
            opening_min=0.0,
            opening_max=stroke,
            source=f"{datasheet} ({CHECK})",
            description=what,
            body=GripperBody(*BODIES[name]),
            grip_force=GRIP_FORCE[name],
        )
        for name, stroke, pad, datasheet, what in CATALOG
    ]


@hookimpl
def register_grippers(register):
    for g in catalog():
        register(g)
