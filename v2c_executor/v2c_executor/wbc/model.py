"""Kinematic model of a floating-base humanoid for the whole-body controller (Pinocchio only).

The controller works on a reduced model holding only the body joints (legs, waist, neck, arms)
on a free-flyer root; hand joints are driven outside the QP (hand synergy) and are locked out.
All lengths are metres, angles radians, velocities in the tangent space of the configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class CollisionSphere:
    """A sphere rigidly attached to a frame, for self-collision distance limits.

    Attributes:
        frame: frame name in the model.
        radius: sphere radius (m).
        offset: centre in the frame's coordinates (m).
    """

    frame: str
    radius: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RobotSpec:
    """What the controller needs to know about a humanoid besides its URDF.

    Attributes:
        urdf: the humanoid's URDF text.
        body_joints: revolute joints the QP controls (everything else is locked at its home value).
        home: home posture, joint name → angle (rad); unlisted joints at 0.
        soles: (left, right) sole frames, on the ground plane when standing.
        sole_half_extents: half length (x) and half width (y) of a sole in the sole frame (m).
        grasp_frames: arm name ("left"/"right") → grasp frame of its hand.
        arm_joints: arm name → the arm's joints, shoulder to wrist.
        camera_frame: head camera optical frame (z forward, x right, y down).
        pelvis_frame: frame whose tilt the controller keeps level.
        torso_frame: the upper body's frame, kept upright (yaw free); empty: none.
        hand_spheres: arm name → spheres around the hand (self-collision, moving side).
        body_spheres: spheres around torso and legs (self-collision, static side).
    """

    urdf: str
    body_joints: tuple[str, ...]
    home: dict[str, float]
    soles: tuple[str, str]
    sole_half_extents: tuple[float, float]
    grasp_frames: dict[str, str]
    arm_joints: dict[str, tuple[str, ...]]
    camera_frame: str
    pelvis_frame: str
    torso_frame: str = ""
    hand_spheres: dict[str, tuple[CollisionSphere, ...]] = field(default_factory=dict)
    body_spheres: tuple[CollisionSphere, ...] = ()


class KinematicModel:
    """A reduced Pinocchio model of the body joints on a free-flyer, with its data.

    Call :meth:`update` once per tick; the frame, Jacobian and CoM queries then read that state.
    """

    def __init__(self, spec: RobotSpec) -> None:
        full = pin.buildModelFromXML(spec.urdf, pin.JointModelFreeFlyer())
        missing = [j for j in spec.body_joints if not full.existJointName(j)]
        if missing:
            raise ValueError(f"body joints missing from the URDF: {missing}")
        keep = set(spec.body_joints) | {"universe", "root_joint"}
        lock = [full.getJointId(n) for n in full.names if n not in keep]
        q_full = pin.neutral(full)
        self.model: pin.Model = pin.buildReducedModel(full, lock, q_full) if lock else full
        self.data: pin.Data = self.model.createData()
        self.spec = spec
        self._frame_ids: dict[str, int] = {}
        if self.model.nq != self.model.nv + 1:
            raise ValueError("every body joint must be a 1-DoF revolute or prismatic joint with limits")
        frames = (*spec.soles, *spec.grasp_frames.values(), spec.camera_frame, spec.pelvis_frame)
        for frame in (*frames, *([spec.torso_frame] if spec.torso_frame else [])):
            if not self.model.existFrame(frame):
                raise ValueError(f"frame {frame!r} missing from the URDF")
        self.joint_names: tuple[str, ...] = tuple(self.model.names[2:])
        """Controlled joints in tangent order (after the 6 base velocities)."""
        self.q: np.ndarray = self.neutral_standing()

    @property
    def nv(self) -> int:
        """Tangent dimension: 6 base velocities + one per controlled joint."""
        return self.model.nv

    def frame_id(self, name: str) -> int:
        """Frame index of ``name``; raises ValueError for unknown frames."""
        fid = self._frame_ids.get(name)
        if fid is None:
            if not self.model.existFrame(name):
                raise ValueError(f"unknown frame {name!r}")
            fid = self._frame_ids[name] = self.model.getFrameId(name)
        return fid

    def joint_index(self, name: str) -> tuple[int, int]:
        """(idx_q, idx_v) of a controlled joint."""
        if name not in self.joint_names:
            raise ValueError(f"{name!r} is not a controlled joint")
        j = self.model.joints[self.model.getJointId(name)]
        return j.idx_q, j.idx_v

    def neutral_standing(self) -> np.ndarray:
        """Home posture with the base placed so that the lower sole touches z = 0, x/y centred."""
        q = pin.neutral(self.model)
        for name, angle in self.spec.home.items():
            if name in self.joint_names:
                q[self.joint_index(name)[0]] = angle
        self.update(q)
        soles = [self.placement(s).translation for s in self.spec.soles]
        q[0] -= 0.5 * (soles[0][0] + soles[1][0])
        q[1] -= 0.5 * (soles[0][1] + soles[1][1])
        q[2] -= min(soles[0][2], soles[1][2])
        self.update(q)
        return q

    def joints_from_config(self, q: np.ndarray) -> dict[str, float]:
        """Joint name → angle (rad) of a configuration vector."""
        return {n: float(q[self.joint_index(n)[0]]) for n in self.joint_names}

    def update(self, q: np.ndarray) -> None:
        """Compute forward kinematics, joint Jacobians and the CoM at ``q``."""
        self.q = np.asarray(q, dtype=float).copy()
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        pin.jacobianCenterOfMass(self.model, self.data, self.q, False)

    def placement(self, frame: str | int) -> pin.SE3:
        """World pose of a frame at the last :meth:`update`."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        return self.data.oMf[fid]

    def frame_jacobian(self, frame: str | int, reference: pin.ReferenceFrame = LWA) -> np.ndarray:
        """6×nv Jacobian (linear; angular) of a frame at the last :meth:`update`."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        return pin.getFrameJacobian(self.model, self.data, fid, reference)

    def point(self, sphere: CollisionSphere) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and 3×nv Jacobian of a sphere centre."""
        placement = self.placement(sphere.frame)
        r = placement.rotation @ np.asarray(sphere.offset)
        jac = self.frame_jacobian(sphere.frame)
        return placement.translation + r, jac[:3] - pin.skew(r) @ jac[3:]

    @property
    def com(self) -> np.ndarray:
        """Centre of mass (3,) in world, at the last :meth:`update`."""
        return self.data.com[0]

    @property
    def com_jacobian(self) -> np.ndarray:
        """3×nv CoM Jacobian at the last :meth:`update`."""
        return self.data.Jcom

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint position limits (rad) of the controlled joints, in tangent order."""
        return self.model.lowerPositionLimit[7:].copy(), self.model.upperPositionLimit[7:].copy()

    def velocity_limits(self) -> np.ndarray:
        """Joint velocity limits (rad/s) of the controlled joints, in tangent order."""
        return self.model.velocityLimit[6:].copy()
