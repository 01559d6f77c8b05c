"""The robot spec the executor drives: robot_description's WALK-MAN-like humanoid, plus the frames,
joints and collision spheres the whole-body controller needs."""

from __future__ import annotations

from robot_description import humanoid as H
from v2c_executor.wbc.model import CollisionSphere, RobotSpec

SIDES = ("left", "right")


def walkman_spec() -> RobotSpec:
    """robot_description's humanoid: 30 body joints, finger joints locked (hand synergy is separate).

    Self-collision spheres: one around each palm (radius 0.07 m) against two along the torso,
    one on the pelvis and one on each thigh (the limbs the hands can hit when working in front of the body).
    """
    hands = {s: (CollisionSphere(f"{s}_grasp", 0.07, (0.0, 0.0, -0.02)),) for s in SIDES}
    body = (
        CollisionSphere(H.TORSO, 0.17, (0.0, 0.0, 0.15)),
        CollisionSphere(H.TORSO, 0.17, (0.0, 0.0, 0.33)),
        CollisionSphere(H.PELVIS, 0.15),
        *(CollisionSphere(f"{s}_thigh", 0.09, (0.0, 0.0, -0.15)) for s in SIDES),
    )
    return RobotSpec(
        urdf=H.urdf_path().read_text(),
        body_joints=tuple(H.BODY_JOINTS),
        home=dict(H.HOME_POSTURE),
        soles=(H.LEFT_SOLE, H.RIGHT_SOLE),
        sole_half_extents=(0.5 * H.SOLE_SIZE[0], 0.5 * H.SOLE_SIZE[1]),
        grasp_frames={"left": H.LEFT_GRASP, "right": H.RIGHT_GRASP},
        arm_joints={s: tuple(H.JOINT_GROUPS[f"{s}_arm"]) for s in SIDES},
        camera_frame=H.HEAD_CAMERA,
        pelvis_frame=H.PELVIS,
        torso_frame=H.TORSO,
        hand_spheres=hands,
        body_spheres=body,
    )


def default_spec() -> RobotSpec:
    """The humanoid the executor drives by default."""
    return walkman_spec()
