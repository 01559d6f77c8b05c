"""The WALK-MAN-like humanoid: one parameter table (this module) generates ``urdf/walkman.urdf``.

Regenerate the committed URDF with ``python -m robot_description.humanoid`` (a test checks the
committed file equals the generated text).

Model (metres, kilograms, radians, N·m, rad/s):

* Root link ``pelvis`` (floating base: PyBullet ``useFixedBase=False``, Pinocchio
  ``pin.JointModelFreeFlyer()``). At q = 0 every link frame is parallel to the pelvis frame:
  x forward, y left, z up; legs straight down, arms hanging with the palms facing the body.
* 30 revolute body joints (``BODY_JOINTS``): legs 2×6 (hip yaw z, hip roll x, hip pitch y,
  knee y, ankle pitch y, ankle roll x), waist 2 (roll x, yaw z), neck 2 (yaw z, pitch y), arms 2×7
  (shoulder pitch y, shoulder roll x, shoulder yaw z, elbow y, forearm yaw z, wrist pitch y,
  wrist roll x). Positive pitch tilts a link's -z end backwards, so knee > 0 bends the knee and a
  negative shoulder pitch or elbow angle brings the arm forward.
* SoftHand-like hands: four fingers per hand (thumb, index, middle, ring), two phalanges each, so
  8 revolute finger joints per hand (``HAND_JOINTS``). The three fingers stand side by side on
  the palm's distal edge; the thumb stands opposite them on the palm's wrist end and flexes in
  the same plane the other way, so a closing hand wraps an object held against the palm from
  both ends of the palm (fingers on its far side, thumb on its near side: opposing contacts) as
  well as pressing it into the palm. They are driven together by one synergy
  value s ∈ [0, 1]: ``q_j = s · closed_j`` with ``closed_j`` = ``SYNERGY_CLOSED`` (the joint's
  upper limit; the lower limit 0 is the open hand). See :func:`hand_synergy`. Controllers that
  plan with the body only lock the finger joints (Pinocchio ``buildReducedModel`` with
  ``HAND_JOINTS`` at their current values); the URDF keeps them as real joints so PyBullet
  simulates finger contacts.
* Thigh 0.356, shank 0.400, ankle to sole 0.1435; standing height ``HEIGHT`` ≈ 1.91; total mass
  ``TOTAL_MASS`` ≈ 115 kg.
* Collision = visual geometry: boxes, cylinders, spheres only; soles are flat boxes.

Named frames (fixed links, ``FRAMES``):

* ``left_sole`` / ``right_sole``: centre of the sole's bottom face, axes = foot axes
  (x forward, z up out of the floor).
* ``left_grasp`` / ``right_grasp``: palm centre on the palm surface. z = approach direction, out
  of the palm (the normal a grasped object's centre lies along); x = along the fingers (wrist to
  fingertips); y = z × x = the fingers' flexion axis, so a cylinder held in a power grasp has its
  axis along y. (At q = 0 the left hand's y points forward, the right hand's backward.)
* ``head_camera_optical``: the RGB-D camera, ROS optical convention (z forward along the view, x
  right in the image, y down in the image).
* ``torso``: the torso body link (the waist yaw output); ``pelvis``: the floating-base link.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_description.urdf_gen import Joint, Link, Robot, Shape, rpy_from_matrix

ROBOT_NAME = "walkman"

# ---------------------------------------------------------------------------------------------
# Parameter table
# ---------------------------------------------------------------------------------------------

THIGH = 0.356
"""Hip pitch axis to knee axis (m)."""
SHANK = 0.400
"""Knee axis to ankle axis (m)."""
ANKLE_TO_SOLE = 0.1435
"""Ankle axis to the sole's bottom face (m)."""
HIP_Y = 0.11
"""Lateral offset of each hip yaw axis from the pelvis origin (m)."""
HIP_YAW_Z = -0.09
"""Height of the hip yaw joint below the pelvis origin (m, negative = below)."""
HIP_YAW_TO_ROLL = -0.06
"""Hip yaw joint to the coincident hip roll/pitch axes, along z (m)."""
WAIST_ROLL_Z = 0.07
"""Waist roll joint above the pelvis origin (m)."""
WAIST_ROLL_TO_YAW = 0.06
"""Waist roll to waist yaw joint (m)."""
SHOULDER = (0.0, 0.22, 0.40)
"""Left shoulder pitch joint in the torso frame (m); the right one is mirrored in y."""
SHOULDER_PITCH_TO_ROLL = 0.05
"""Lateral offset shoulder pitch → shoulder roll joint (m, outward)."""
SHOULDER_ROLL_TO_YAW = -0.12
"""Shoulder roll → shoulder yaw joint along z (m)."""
UPPER_ARM = 0.34
"""Shoulder (roll) to elbow axis (m)."""
ELBOW_TO_FOREARM_YAW = -0.14
"""Elbow → forearm yaw joint along z (m)."""
FOREARM = 0.32
"""Elbow to wrist axes (m)."""
NECK_YAW_Z = 0.48
"""Neck yaw joint above the torso origin (m)."""
NECK_YAW_TO_PITCH = 0.06
"""Neck yaw → neck pitch joint (m)."""
HEAD_TOP = 0.19
"""Top of the head above the neck pitch axis (m)."""
CAMERA_IN_HEAD = (0.115, 0.0, 0.08)
"""Head camera optical centre in the head frame (m)."""
SOLE_SIZE = (0.24, 0.13, 0.035)
"""Sole box (length, width, thickness) (m)."""
SOLE_X = 0.03
"""Sole centre forward of the ankle axis (m)."""
PALM_SIZE = (0.075, 0.035, 0.10)
"""Palm box: width (x), thickness (y), length (z) at q = 0 (m)."""
PALM_Z = -0.07
"""Palm box centre below the wrist axes (m)."""

LEG_EFFORT = (400.0, 140.0, 400.0, 400.0, 330.0, 210.0)
"""Hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll torques (N·m)."""
ARM_EFFORT = (147.0, 120.0, 147.0, 147.0, 55.0, 55.0, 27.0)
"""Shoulder pitch, roll, yaw, elbow, forearm yaw, wrist pitch, wrist roll torques (N·m)."""
WAIST_EFFORT = (400.0, 147.0)
NECK_EFFORT = (20.0, 20.0)
FINGER_EFFORT = 5.0
BODY_VELOCITY = 6.3
"""Joint speed limit of the body joints (rad/s)."""
FINGER_VELOCITY = 3.0

LEG_LIMITS = ((-0.8, 0.8), (-0.35, 0.8), (-2.0, 0.6), (0.0, 2.3), (-1.2, 0.8), (-0.4, 0.4))
"""Left leg limits (rad); the right leg mirrors roll and yaw (negated, swapped)."""
ARM_LIMITS = ((-3.1, 1.2), (-0.3, 3.0), (-2.5, 2.5), (-2.4, 0.0), (-2.5, 2.5), (-1.4, 1.4), (-1.4, 1.4))
"""Left arm limits (rad); the right arm mirrors roll and yaw. The wrist roll (about x: it bends
the hand towards the palm and back) reaches ±1.4 rad (80°) as a human wrist's flexion and
extension do: at ±1.0 a side grasp of a cup near the body's middle saturated it and the QP
stopped the hand 11 cm short."""
WAIST_LIMITS = ((-0.5, 0.5), (-1.5, 1.5))
NECK_LIMITS = ((-1.3, 1.3), (-0.5, 1.0))

MASS = {
    "pelvis": 12.0,
    "hip_yaw_link": 2.0,
    "hip_roll_link": 2.5,
    "thigh": 9.0,
    "shank": 6.0,
    "ankle_link": 1.2,
    "foot": 2.5,
    "waist_link": 2.0,
    "torso": 26.0,
    "neck_link": 1.0,
    "head": 4.0,
    "shoulder_pitch_link": 2.0,
    "shoulder_roll_link": 1.5,
    "upper_arm": 3.5,
    "elbow_link": 2.0,
    "forearm": 1.5,
    "wrist_link": 0.5,
    "palm": 0.5,
    "phalanx": 0.03,
}
"""Link masses (kg), per side for limbs."""

FINGERS = ("thumb", "index", "middle", "ring")
PHALANX_LENGTH = (0.045, 0.035)
"""Proximal, distal phalanx lengths (m)."""
PHALANX_WIDTH = 0.018
SYNERGY_CLOSED = {"thumb": (2.2, 1.2), "index": (1.8, 1.2), "middle": (1.8, 1.2), "ring": (1.8, 1.2)}
"""Finger joint angles (rad) at synergy 1 (closed hand): proximal, distal; the open hand is 0.
The open thumb lies back along the palm towards the wrist, so it needs about 1.6 rad more than
the fingers (which start straight out) to reach across the palm."""
FINGER_X = {"index": 0.025, "middle": 0.0, "ring": -0.025}
"""Finger positions across the palm (palm x, m)."""
THUMB_FROM_TOP = 0.012
"""Thumb root below the palm's wrist-side edge (m)."""

COLORS = {
    "body": (0.75, 0.75, 0.78, 1.0),
    "dark": (0.25, 0.25, 0.28, 1.0),
    "accent": (0.9, 0.45, 0.1, 1.0),
    "frame": (1.0, 1.0, 1.0, 1.0),
}

SIDES = ("left", "right")
LEG_JOINT_NAMES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINT_NAMES = (
    "shoulder_pitch",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow",
    "forearm_yaw",
    "wrist_pitch",
    "wrist_roll",
)

JOINT_GROUPS: dict[str, tuple[str, ...]] = {
    "left_leg": tuple(f"left_{n}" for n in LEG_JOINT_NAMES),
    "right_leg": tuple(f"right_{n}" for n in LEG_JOINT_NAMES),
    "waist": ("waist_roll", "waist_yaw"),
    "neck": ("neck_yaw", "neck_pitch"),
    "left_arm": tuple(f"left_{n}" for n in ARM_JOINT_NAMES),
    "right_arm": tuple(f"right_{n}" for n in ARM_JOINT_NAMES),
    "left_hand": tuple(f"left_{f}_{k}" for f in FINGERS for k in (1, 2)),
    "right_hand": tuple(f"right_{f}_{k}" for f in FINGERS for k in (1, 2)),
}
"""Joint names per group, each group in kinematic order."""

BODY_GROUPS = ("left_leg", "right_leg", "waist", "neck", "left_arm", "right_arm")
"""The groups of the 30 body joints."""
HAND_JOINTS: tuple[str, ...] = JOINT_GROUPS["left_hand"] + JOINT_GROUPS["right_hand"]
"""The 16 finger joints, driven by the hand synergies."""

LEFT_SOLE, RIGHT_SOLE = "left_sole", "right_sole"
LEFT_GRASP, RIGHT_GRASP = "left_grasp", "right_grasp"
HEAD_CAMERA = "head_camera_optical"
TORSO, PELVIS = "torso", "pelvis"
FRAMES: tuple[str, ...] = (LEFT_SOLE, RIGHT_SOLE, LEFT_GRASP, RIGHT_GRASP, HEAD_CAMERA, TORSO, PELVIS)
"""Named frames; each is a URDF link (a Pinocchio BODY frame, a PyBullet link)."""

HOME_POSTURE: dict[str, float] = {
    **{j: 0.0 for g in BODY_GROUPS for j in JOINT_GROUPS[g]},
    **{f"{s}_hip_pitch": -0.25 for s in SIDES},
    **{f"{s}_knee": 0.5 for s in SIDES},
    **{f"{s}_ankle_pitch": -0.25 for s in SIDES},
    **{f"{s}_shoulder_pitch": -0.4 for s in SIDES},
    "left_shoulder_roll": 0.12,
    "right_shoulder_roll": -0.12,
    **{f"{s}_elbow": -1.45 for s in SIDES},
    "neck_pitch": 0.75,
}
"""Home posture of the 30 body joints (rad): knees bent 0.5 rad with the soles flat, upper arms
0.4 rad forward and forearms pointing forward 16° above horizontal (hands in front of the chest
at about 1.36 m, clear of the tallest object on a 0.95 m table), head pitched down 0.75 rad to
look at the table. Hands open (synergy 0)."""


def hand_synergy(side: str, synergy: float) -> dict[str, float]:
    """Finger joint targets (rad) of one hand for a synergy value.

    Args:
        side: ``"left"`` or ``"right"``.
        synergy: 0 = open, 1 = closed; values in between scale every finger joint linearly.

    Returns:
        ``{joint name: angle}`` for the hand's 8 finger joints.
    """
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    if not 0.0 <= synergy <= 1.0:
        raise ValueError(f"synergy must be in [0, 1], got {synergy}")
    return {f"{side}_{f}_{k + 1}": synergy * SYNERGY_CLOSED[f][k] for f in FINGERS for k in range(2)}


def _mirror(side: str, v: tuple[float, float, float]) -> tuple[float, float, float]:
    return (v[0], -v[1], v[2]) if side == "right" else v


def _limits(side: str, limits: tuple[float, float], axis_index: int) -> tuple[float, float]:
    """Mirror a left-side limit for the right side when the axis is x (roll) or z (yaw)."""
    lo, hi = limits
    return (-hi, -lo) if side == "right" and axis_index in (0, 2) else (lo, hi)


_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_LEG_AXES = (2, 0, 1, 1, 1, 0)
_ARM_AXES = (1, 0, 2, 1, 2, 1, 0)


def _cyl_z(radius: float, z0: float, z1: float) -> Shape:
    """A cylinder along z from z0 to z1."""
    return Shape("cylinder", (radius, abs(z1 - z0), 0.0), (0.0, 0.0, (z0 + z1) / 2))


def _leg(side: str) -> tuple[list[Link], list[Joint]]:
    p = side
    c, d = COLORS["body"], COLORS["dark"]
    sole_z = -ANKLE_TO_SOLE + SOLE_SIZE[2] / 2
    links = [
        Link(f"{p}_hip_yaw_link", MASS["hip_yaw_link"], (_cyl_z(0.05, 0.0, -0.06),), d),
        Link(f"{p}_hip_roll_link", MASS["hip_roll_link"], (Shape("box", (0.10, 0.08, 0.08)),), c),
        Link(f"{p}_thigh", MASS["thigh"], (_cyl_z(0.065, -0.03, -THIGH + 0.03),), c),
        Link(f"{p}_shank", MASS["shank"], (_cyl_z(0.055, -0.03, -SHANK + 0.03),), c),
        Link(f"{p}_ankle_link", MASS["ankle_link"], (Shape("box", (0.06, 0.06, 0.05)),), d),
        Link(
            f"{p}_foot",
            MASS["foot"],
            (
                Shape("box", (0.07, 0.07, 0.085), (0.0, 0.0, -0.07)),
                Shape("box", SOLE_SIZE, (SOLE_X, 0.0, sole_z)),
            ),
            d,
        ),
        Link(f"{p}_sole", 0.0),
    ]
    offsets = [
        (0.0, HIP_Y, HIP_YAW_Z),
        (0.0, 0.0, HIP_YAW_TO_ROLL),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, -THIGH),
        (0.0, 0.0, -SHANK),
        (0.0, 0.0, 0.0),
    ]
    parents = ["pelvis"] + [link.name for link in links[:5]]
    joints = [
        Joint(
            f"{p}_{LEG_JOINT_NAMES[k]}",
            "revolute",
            parents[k],
            links[k].name,
            _mirror(side, offsets[k]),
            axis=_AXES[_LEG_AXES[k]],
            lower=_limits(side, LEG_LIMITS[k], _LEG_AXES[k])[0],
            upper=_limits(side, LEG_LIMITS[k], _LEG_AXES[k])[1],
            effort=LEG_EFFORT[k],
            velocity=BODY_VELOCITY,
        )
        for k in range(6)
    ]
    joints.append(Joint(f"{p}_sole_joint", "fixed", f"{p}_foot", f"{p}_sole", (SOLE_X, 0.0, -ANKLE_TO_SOLE)))
    return links, joints


def _phalanx(name: str, length: float, sign: float) -> Link:
    """A finger phalanx box of ``length`` along the link's z axis (``sign`` -1: towards -z)."""
    size = (PHALANX_WIDTH, PHALANX_WIDTH, length)
    centre = (0.0, 0.0, sign * length / 2)
    return Link(name, MASS["phalanx"], (Shape("box", size, centre),), COLORS["accent"])


def _hand(side: str) -> tuple[list[Link], list[Joint]]:
    """Palm, fingers and grasp frame of one hand, attached to ``<side>_wrist_link``.

    At q = 0 the fingers point down (-z) from the palm's lower edge, the palm faces the body
    (normal -y on the left, +y on the right) and the thumb, rooted on the palm surface just below
    its upper (wrist) edge, points up (+z) along the palm. Fingers flex about the grasp frame's
    -y axis towards the palm (fingertips towards +z_grasp, then back towards the wrist); the
    thumb flexes the other way about the same line (+y_grasp): out of the palm, then towards
    the fingers.
    """
    p = side
    inward = -1.0 if side == "left" else 1.0
    links = [Link(f"{p}_palm", MASS["palm"], (Shape("box", PALM_SIZE, (0.0, 0.0, PALM_Z)),), COLORS["dark"])]
    joints: list[Joint] = []
    finger_axis = (inward, 0.0, 0.0)
    thumb_axis = (-inward, 0.0, 0.0)
    palm_bottom = PALM_Z - PALM_SIZE[2] / 2
    palm_top = PALM_Z + PALM_SIZE[2] / 2
    for finger in FINGERS:
        if finger == "thumb":
            origin = (0.0, inward * (PALM_SIZE[1] / 2 + PHALANX_WIDTH / 2), palm_top - THUMB_FROM_TOP)
            axis, sign = thumb_axis, 1.0
        else:
            origin, axis, sign = (FINGER_X[finger], 0.0, palm_bottom), finger_axis, -1.0
        parent = f"{p}_palm"
        for k, length in enumerate(PHALANX_LENGTH):
            name = f"{p}_{finger}_{k + 1}"
            link = _phalanx(f"{name}_link", length, sign)
            joints.append(
                Joint(
                    name,
                    "revolute",
                    parent,
                    link.name,
                    origin,
                    axis=axis,
                    lower=0.0,
                    upper=SYNERGY_CLOSED[finger][k],
                    effort=FINGER_EFFORT,
                    velocity=FINGER_VELOCITY,
                )
            )
            links.append(link)
            parent = link.name
            origin = (0.0, 0.0, sign * length)
    # grasp axes in palm coordinates: x = along the fingers (-z), z = palm normal, y = z × x
    x_axis, z_axis = np.array([0.0, 0.0, -1.0]), np.array([0.0, inward, 0.0])
    rot = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    links.append(Link(f"{p}_grasp", 0.0))
    joints.append(
        Joint(
            f"{p}_grasp_joint",
            "fixed",
            f"{p}_palm",
            f"{p}_grasp",
            (0.0, inward * PALM_SIZE[1] / 2, PALM_Z),
            rpy_from_matrix(rot),
        )
    )
    return links, joints


def _arm(side: str) -> tuple[list[Link], list[Joint]]:
    p = side
    c, d = COLORS["body"], COLORS["dark"]
    out = 1.0 if side == "left" else -1.0
    links = [
        Link(
            f"{p}_shoulder_pitch_link",
            MASS["shoulder_pitch_link"],
            (Shape("box", (0.09, 0.06, 0.09), (0.0, out * 0.02, 0.0)),),
            d,
        ),
        Link(f"{p}_shoulder_roll_link", MASS["shoulder_roll_link"], (_cyl_z(0.05, 0.02, SHOULDER_ROLL_TO_YAW),), c),
        Link(f"{p}_upper_arm", MASS["upper_arm"], (_cyl_z(0.05, 0.0, -(UPPER_ARM + SHOULDER_ROLL_TO_YAW) + 0.04),), c),
        Link(f"{p}_elbow_link", MASS["elbow_link"], (_cyl_z(0.045, 0.02, ELBOW_TO_FOREARM_YAW),), d),
        Link(f"{p}_forearm", MASS["forearm"], (_cyl_z(0.04, 0.0, -(FOREARM + ELBOW_TO_FOREARM_YAW) + 0.03),), c),
        Link(f"{p}_wrist_link", MASS["wrist_link"], (Shape("sphere", (0.03, 0.0, 0.0)),), d),
    ]
    offsets = [
        SHOULDER,
        (0.0, SHOULDER_PITCH_TO_ROLL, 0.0),
        (0.0, 0.0, SHOULDER_ROLL_TO_YAW),
        (0.0, 0.0, -(UPPER_ARM + SHOULDER_ROLL_TO_YAW)),
        (0.0, 0.0, ELBOW_TO_FOREARM_YAW),
        (0.0, 0.0, -(FOREARM + ELBOW_TO_FOREARM_YAW)),
        (0.0, 0.0, 0.0),
    ]
    hand_links, hand_joints = _hand(side)
    children = [*links, hand_links[0]]
    parents = ["torso"] + [link.name for link in links]
    joints = []
    for k in range(7):
        lo, hi = _limits(side, ARM_LIMITS[k], _ARM_AXES[k])
        joints.append(
            Joint(
                f"{p}_{ARM_JOINT_NAMES[k]}",
                "revolute",
                parents[k],
                children[k].name,
                _mirror(side, offsets[k]),
                axis=_AXES[_ARM_AXES[k]],
                lower=lo,
                upper=hi,
                effort=ARM_EFFORT[k],
                velocity=BODY_VELOCITY,
            )
        )
    return links + hand_links, joints + hand_joints


def build_robot() -> Robot:
    """The humanoid as a :class:`Robot` (links and joints in depth-first order)."""
    c, d = COLORS["body"], COLORS["dark"]
    links = [Link("pelvis", MASS["pelvis"], (Shape("box", (0.20, 0.30, 0.14), (0.0, 0.0, -0.02)),), d)]
    joints: list[Joint] = []
    for side in SIDES:
        leg_links, leg_joints = _leg(side)
        links += leg_links
        joints += leg_joints
    links += [
        Link("waist_link", MASS["waist_link"], (Shape("box", (0.10, 0.14, 0.06), (0.0, 0.0, 0.03)),), d),
        Link(
            "torso",
            MASS["torso"],
            (
                Shape("box", (0.24, 0.36, 0.30), (0.0, 0.0, 0.15)),
                Shape("box", (0.26, 0.40, 0.16), (0.0, 0.0, 0.37)),
            ),
            c,
        ),
    ]
    joints += [
        Joint(
            "waist_roll",
            "revolute",
            "pelvis",
            "waist_link",
            (0.0, 0.0, WAIST_ROLL_Z),
            axis=_AXES[0],
            lower=WAIST_LIMITS[0][0],
            upper=WAIST_LIMITS[0][1],
            effort=WAIST_EFFORT[0],
            velocity=BODY_VELOCITY,
        ),
        Joint(
            "waist_yaw",
            "revolute",
            "waist_link",
            "torso",
            (0.0, 0.0, WAIST_ROLL_TO_YAW),
            axis=_AXES[2],
            lower=WAIST_LIMITS[1][0],
            upper=WAIST_LIMITS[1][1],
            effort=WAIST_EFFORT[1],
            velocity=BODY_VELOCITY,
        ),
    ]
    head_box = Shape("box", (0.20, 0.18, 0.17), (0.02, 0.0, HEAD_TOP - 0.085))
    links += [
        Link("neck_link", MASS["neck_link"], (_cyl_z(0.04, 0.0, NECK_YAW_TO_PITCH),), d),
        Link("head", MASS["head"], (head_box,), c),
        Link(HEAD_CAMERA, 0.0),
    ]
    cam_rot = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # optical x, y, z in head
    joints += [
        Joint(
            "neck_yaw",
            "revolute",
            "torso",
            "neck_link",
            (0.0, 0.0, NECK_YAW_Z),
            axis=_AXES[2],
            lower=NECK_LIMITS[0][0],
            upper=NECK_LIMITS[0][1],
            effort=NECK_EFFORT[0],
            velocity=BODY_VELOCITY,
        ),
        Joint(
            "neck_pitch",
            "revolute",
            "neck_link",
            "head",
            (0.0, 0.0, NECK_YAW_TO_PITCH),
            axis=_AXES[1],
            lower=NECK_LIMITS[1][0],
            upper=NECK_LIMITS[1][1],
            effort=NECK_EFFORT[1],
            velocity=BODY_VELOCITY,
        ),
        Joint("head_camera_joint", "fixed", "head", HEAD_CAMERA, CAMERA_IN_HEAD, rpy_from_matrix(cam_rot)),
    ]
    for side in SIDES:
        arm_links, arm_joints = _arm(side)
        links += arm_links
        joints += arm_joints
    return Robot(ROBOT_NAME, tuple(links), tuple(joints))


def generate_urdf() -> str:
    """The humanoid's URDF text, generated from the parameter table."""
    return ROBOT.xml()


def urdf_path() -> Path:
    """Path of the committed, generated URDF (``robot_description/urdf/walkman.urdf``)."""
    return Path(__file__).resolve().parent / "urdf" / f"{ROBOT_NAME}.urdf"


ROBOT: Robot = build_robot()
"""The generated model (links and joints in URDF order)."""
JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in ROBOT.moving_joints)
"""All 46 revolute joints in URDF order, which is PyBullet's joint order and Pinocchio's
(``model.names[2:]`` with a free-flyer root): body and finger joints interleaved by the tree."""
BODY_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n not in HAND_JOINTS)
"""The 30 body joints, in URDF order."""
JOINTS: dict[str, Joint] = {j.name: j for j in ROBOT.moving_joints}
"""Joint specification (limits rad, effort N·m, velocity rad/s, axis) by name."""
TOTAL_MASS: float = sum(link.inertial()[0] for link in ROBOT.links)
"""Total mass of the generated model (kg)."""

STANDING_PELVIS_HEIGHT: float = ANKLE_TO_SOLE + SHANK + THIGH - HIP_YAW_TO_ROLL - HIP_YAW_Z
"""Pelvis origin above the soles with straight legs (m)."""
HEIGHT: float = STANDING_PELVIS_HEIGHT + WAIST_ROLL_Z + WAIST_ROLL_TO_YAW + NECK_YAW_Z + NECK_YAW_TO_PITCH + HEAD_TOP
"""Sole to top of head at q = 0 (m)."""


def main() -> None:
    """Write the generated URDF to :func:`urdf_path` (run ``python -m robot_description.humanoid``)."""
    path = urdf_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(generate_urdf())
    print(f"wrote {path} ({len(JOINT_NAMES)} revolute joints, {TOTAL_MASS:.1f} kg, {HEIGHT:.3f} m)")


if __name__ == "__main__":
    main()
