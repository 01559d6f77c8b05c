"""The robot plant: the WALK-MAN-like humanoid on a floating base in a :class:`~v2c_sim.world.World`,
driven by joint position targets through a joint PD loop at the physics rate (1 kHz).

State out: joint positions/velocities (rad, rad/s) in URDF order, base pose, frame poses,
Pinocchio-convention configuration and velocity. Commands in: joint position targets (rad) and
one synergy value per hand (0 open .. 1 closed).

Two servo kinds, both running at the physics rate:

* The 30 body joints (``PlantConfig.implicit_joints``): PyBullet's constraint-based
  position motors (``POSITION_CONTROL``), solved implicitly together with the contacts, with
  ``implicit_position_gain`` / ``implicit_velocity_gain`` and each joint's effort limit. An
  implicit servo stays stable however stiff. Targets arrive at the control rate (500 Hz), the
  servos run at the physics rate (1 kHz): each servo follows a reference that moves from the
  previous target to the new one over the interval between them (one command period late) at
  their rate of change, as its target velocity. A reference that jumps once per command with a
  zero target velocity makes the stiff motor accelerate and brake the joint within every
  command period: ±80 N·m at 500 Hz on a shoulder moving at 0.3 rad/s, hip, waist and
  shoulder torques at their limits on an ordinary reach, and a vibration that walked the feet
  across the floor (2-3 cm of slip). The position gain is low (0.1: a 10 ms correction time
  constant; the constraint force, not the gain, holds the load, so there is no sag): at 0.3 the
  stiff legs made the soles chatter on the floor (the robot's weight on one heel corner at a
  time) and creep by a centimetre during a reach. The legs need that: they carry the whole body, and
  the explicit gains below come from each joint's inertia in the *free-floating* mass matrix,
  which for a leg joint is only the light limb's; standing, the joint carries the body, so an
  explicit knee or hip servo is underdamped (damping ratio ≈ 0.07) and the body sways on its
  knees. The arms need it too: an explicit wrist servo, stable at the home posture, limit-cycles
  with its torque saturated once the arm reaches forward (the wrist pitch then lags its target
  by 60 mrad and the hand by 1-2 cm: the "±1.3 cm arm shake"); implicit arm servos track within
  1 mm. The waist and neck servos did the same with an arm reaching across the body (the neck yaw
  50 mrad off, the waist roll 50 mrad, and the robot fell). All implicit costs about 2.5 times
  the physics time of implicit ankles alone (0.8 vs 0.32 ms a step; each implicit joint adds
  solver rows).
* The finger joints: explicit PD in torque control with gravity compensation,
  ``tau = Kp (q* - q) - Kd q̇ + g(q)`` clipped to the effort limit (cheap: no solver rows).
  ``g`` is the torque that holds each joint's subtree against gravity (Pinocchio's generalized
  gravity of the floating-base model at the measured configuration, exact for the fingers, whose
  subtrees do not contain the base; refreshed every
  ``PlantConfig.gravity_period`` steps), so that these servos do not sag by their gravity
  torque over ``Kp``. With ``m_j`` the joint's effective inertia at the home posture (1 / diagonal of the inverse floating-base joint-space mass matrix, kg·m²) and ``dt``
  the time step: ``Kp = min(effort / saturation_angle, (omega_dt / dt)² m_j)`` (as stiff as the
  effort allows unless that makes the joint's own mode too fast for the explicit step, which
  binds for wrists and fingers) and ``Kd = damping_dt · m_j / dt``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pybullet as pb

from robot_description import humanoid as H
from v2c_sim.world import World, pose_to_pos_quat, yaw_pose


@dataclass(frozen=True)
class PlantConfig:
    """Robot spawn and joint-servo settings.

    Attributes:
        base_xy: pelvis position on the floor plane (m).
        base_yaw: heading (rad); 0 = facing +x.
        implicit_joints: joints servoed by PyBullet's implicit position motors.
        implicit_position_gain: PyBullet position-motor gain of those joints.
        implicit_velocity_gain: PyBullet velocity-motor gain of those joints.
        saturation_angle: position error at which an explicit servo reaches its effort limit (rad).
        omega_dt: upper bound of (explicit servo natural frequency × time step) for a joint alone.
        damping_dt: explicit Kd as a fraction of ``m_j / dt``.
        sole_friction: lateral friction coefficient of the feet.
        arm_force_fraction: share of their effort limit the arm servos may use. Half is ample
            for an arm holding a kilogram at full reach while it moves (< 70 N·m at a
            shoulder), and it keeps a hand or held object that runs into the table or another
            object from shoving the robot across the floor with the full 147 N·m.
        gravity_compensation: add the gravity torque to the explicit servos.
        gravity_period: physics steps between updates of that torque.
    """

    base_xy: tuple[float, float] = (0.0, 0.0)
    base_yaw: float = 0.0
    implicit_joints: tuple[str, ...] = tuple(H.BODY_JOINTS)
    implicit_position_gain: float = 0.1
    implicit_velocity_gain: float = 1.0
    saturation_angle: float = 0.03
    omega_dt: float = 0.5
    damping_dt: float = 0.5
    sole_friction: float = 1.0
    arm_force_fraction: float = 0.5
    gravity_compensation: bool = True
    gravity_period: int = 5

    def __post_init__(self) -> None:
        unknown = set(self.implicit_joints) - set(H.JOINT_NAMES)
        if unknown:
            raise ValueError(f"unknown implicit joints {sorted(unknown)}")
        if self.saturation_angle <= 0:
            raise ValueError("saturation_angle must be positive")
        if not (0 < self.omega_dt <= 1.0 and 0 < self.damping_dt <= 1.0):
            raise ValueError("omega_dt and damping_dt must be in (0, 1]")


@dataclass(frozen=True)
class JointState:
    """Joint state in URDF joint order (``names``).

    Attributes:
        names: joint names.
        positions: rad.
        velocities: rad/s.
        efforts: torque applied in the last step (N·m).
    """

    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray

    def as_dict(self) -> dict[str, float]:
        """``{joint name: position}``."""
        return dict(zip(self.names, self.positions.tolist(), strict=True))


class RobotPlant:
    """The humanoid in a world, standing in its home posture on the floor.

    Args:
        world: the world to spawn in (the plant registers its PD loop there: step the world or
            call :meth:`step`).
        config: spawn and servo settings.
        label: register the robot for label images now (instance name ``"robot"``, affordance
            background); pass False to register it later with ``world.label(plant.body, "robot")``.
    """

    def __init__(self, world: World, config: PlantConfig = PlantConfig(), label: bool = True) -> None:
        self.world = world
        self.config = config
        c = world.client
        self.body = world.load_urdf(H.urdf_path())
        links = world.link_indices(self.body)
        self._link = links
        self.joint_names: tuple[str, ...] = H.JOINT_NAMES
        joints = {}
        for i in range(pb.getNumJoints(self.body, physicsClientId=c)):
            info = pb.getJointInfo(self.body, i, physicsClientId=c)
            if info[2] == pb.JOINT_REVOLUTE:
                joints[info[1].decode()] = i
        if tuple(joints) != self.joint_names:
            raise RuntimeError("PyBullet's joint order differs from robot_description.humanoid.JOINT_NAMES")
        self._index = [joints[n] for n in self.joint_names]
        self._implicit = np.array([n in config.implicit_joints for n in self.joint_names])
        self._implicit_index = [i for i, imp in zip(self._index, self._implicit, strict=True) if imp]
        self._explicit_index = [i for i, imp in zip(self._index, self._implicit, strict=True) if not imp]
        self._pos = {n: k for k, n in enumerate(self.joint_names)}
        self.lower = np.array([H.JOINTS[n].lower for n in self.joint_names])
        self.upper = np.array([H.JOINTS[n].upper for n in self.joint_names])
        self.effort_limit = np.array([H.JOINTS[n].effort for n in self.joint_names])
        arm = {j for g in ("left_arm", "right_arm") for j in H.JOINT_GROUPS[g]}
        scale = np.array([config.arm_force_fraction if n in arm else 1.0 for n in self.joint_names])
        self._implicit_force = (self.effort_limit * scale)[self._implicit]
        # free joints: no default velocity motors, the PD loop applies torques
        pb.setJointMotorControlArray(
            self.body, self._index, pb.VELOCITY_CONTROL, forces=[0.0] * len(self._index), physicsClientId=c
        )
        for foot in ("left_foot", "right_foot"):
            pb.changeDynamics(
                self.body, links[foot], lateralFriction=config.sole_friction, frictionAnchor=1, physicsClientId=c
            )
        self._effort = np.zeros(len(self.joint_names))
        self.reset_posture(H.HOME_POSTURE)  # also sets self.targets
        self.kp, self.kd = self._gains()
        self._pushes: list[tuple[int, np.ndarray, int]] = []
        self._pin_model = pin.buildModelFromUrdf(str(H.urdf_path()), pin.JointModelFreeFlyer())
        self._pin_data = self._pin_model.createData()
        self._gravity = np.zeros(len(self.joint_names))
        self._steps = 0
        world.add_pre_step(self._control)
        if label:
            world.label(self.body, "robot")

    # --- spawning ---------------------------------------------------------------------------

    def reset_posture(self, posture: Mapping[str, float]) -> None:
        """Teleport to ``posture`` (joint name → rad; others 0) standing with both soles on the floor
        at ``config.base_xy`` / ``config.base_yaw``, at rest; the targets become that posture."""
        c = self.world.client
        q = np.array([posture.get(n, 0.0) for n in self.joint_names])
        self._check_names(posture)
        for i, v in zip(self._index, q, strict=True):
            pb.resetJointState(self.body, i, float(v), 0.0, physicsClientId=c)
        x, y = self.config.base_xy
        self.world.set_body_pose(self.body, yaw_pose(x, y, 0.0, self.config.base_yaw))
        lowest = min(self.frame_pose(s)[2, 3] for s in (H.LEFT_SOLE, H.RIGHT_SOLE))
        self.world.set_body_pose(self.body, yaw_pose(x, y, -lowest, self.config.base_yaw))
        pb.resetBaseVelocity(self.body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
        self.targets = np.clip(q, self.lower, self.upper)
        self._target_velocity = np.zeros(len(q))
        self._target_time = np.full(len(q), -np.inf)
        self._target_interval = np.zeros(len(q))
        self._previous_target = self.targets.copy()

    def _gains(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.world.client
        q = [s[0] for s in pb.getJointStates(self.body, self._index, physicsClientId=c)]
        mass = np.asarray(pb.calculateMassMatrix(self.body, q, physicsClientId=c))
        inertia = 1.0 / np.diag(np.linalg.inv(mass))[6:]  # floating base: the first 6 rows are the base
        dt = self.world.config.time_step
        kp = np.minimum(self.effort_limit / self.config.saturation_angle, (self.config.omega_dt / dt) ** 2 * inertia)
        return kp, self.config.damping_dt * inertia / dt

    # --- control ----------------------------------------------------------------------------

    def _check_names(self, names: Mapping[str, float]) -> None:
        unknown = sorted(set(names) - set(self.joint_names))
        if unknown:
            raise KeyError(f"unknown joints {unknown}")

    def set_joint_position_targets(self, targets: Mapping[str, float]) -> None:
        """Set position targets (rad) for some joints; others keep theirs. Targets are clipped to
        the joint limits. Raises KeyError for unknown joint names."""
        self._check_names(targets)
        for name, value in targets.items():
            if not np.isfinite(value):
                raise ValueError(f"target for {name} is not finite: {value}")
            k = self._pos[name]
            new = min(max(float(value), self.lower[k]), self.upper[k])
            elapsed = self.world.time - self._target_time[k]
            moving = 0.0 < elapsed <= 0.05
            self._target_velocity[k] = (new - self.targets[k]) / elapsed if moving else 0.0
            self._target_interval[k] = elapsed if moving else 0.0
            self._previous_target[k] = self.targets[k] if moving else new
            self._target_time[k] = self.world.time
            self.targets[k] = new

    def set_hand(self, side: str, synergy: float) -> None:
        """Open (0) or close (1) one hand (``"left"``/``"right"``) through its synergy."""
        self.set_joint_position_targets(H.hand_synergy(side, synergy))

    def push(self, frame: str, force: tuple[float, float, float], duration: float) -> None:
        """Apply ``force`` (N, world frame) at the origin of link ``frame`` for ``duration`` s from now."""
        if frame not in self._link:
            raise KeyError(f"unknown link {frame!r}")
        steps = round(duration / self.world.config.time_step)
        self._pushes.append((self._link[frame], np.asarray(force, dtype=float), steps))

    def _control(self) -> None:
        c = self.world.client
        states = pb.getJointStates(self.body, self._index, physicsClientId=c)
        q = np.fromiter((s[0] for s in states), float, len(states))
        qd = np.fromiter((s[1] for s in states), float, len(states))
        if self.config.gravity_compensation and self._steps % self.config.gravity_period == 0:
            pos, quat = pose_to_pos_quat(self.base_pose())
            config = np.concatenate([pos, quat, q])
            self._gravity = np.where(
                self._implicit, 0.0, pin.computeGeneralizedGravity(self._pin_model, self._pin_data, config)[6:]
            )
        self._steps += 1
        tau = np.clip(
            self.kp * (self.targets - q) - self.kd * qd + self._gravity, -self.effort_limit, self.effort_limit
        )
        imp = self._implicit
        # the position reference moves from the previous target to the new one over the interval
        # between the two commands (one command period late), at the rate the targets move
        since = self.world.time - self._target_time
        fresh = self._target_interval > 0.0
        share = np.clip(since / np.where(fresh, self._target_interval, 1.0), 0.0, 1.0)
        reference = np.where(
            fresh, self._previous_target + share * (self.targets - self._previous_target), self.targets
        )
        velocity = np.where(fresh & (since < self._target_interval), self._target_velocity, 0.0)
        self._effort = np.where(imp, [s[3] for s in states], tau)
        pb.setJointMotorControlArray(
            self.body, self._explicit_index, pb.TORQUE_CONTROL, forces=tau[~imp], physicsClientId=c
        )
        pb.setJointMotorControlArray(
            self.body,
            self._implicit_index,
            pb.POSITION_CONTROL,
            targetPositions=reference[imp],
            targetVelocities=velocity[imp],
            forces=self._implicit_force,
            positionGains=[self.config.implicit_position_gain] * len(self._implicit_index),
            velocityGains=[self.config.implicit_velocity_gain] * len(self._implicit_index),
            physicsClientId=c,
        )
        remaining = []
        for link, force, steps in self._pushes:
            pos = self.world.link_pose(self.body, link)[:3, 3]
            pb.applyExternalForce(self.body, link, force.tolist(), pos.tolist(), pb.WORLD_FRAME, physicsClientId=c)
            if steps > 1:
                remaining.append((link, force, steps - 1))
        self._pushes = remaining

    def step(self, n: int = 1) -> None:
        """Advance the world by ``n`` physics steps (the PD loop runs before each)."""
        self.world.step(n)

    # --- state ------------------------------------------------------------------------------

    def joint_state(self) -> JointState:
        """Positions, velocities and last torques of all joints, in URDF order."""
        states = pb.getJointStates(self.body, self._index, physicsClientId=self.world.client)
        return JointState(
            self.joint_names,
            np.array([s[0] for s in states]),
            np.array([s[1] for s in states]),
            self._effort.copy(),
        )

    def base_pose(self) -> np.ndarray:
        """World pose (4×4) of the pelvis link frame."""
        return self.world.body_pose(self.body)

    def frame_pose(self, frame: str) -> np.ndarray:
        """World pose (4×4) of a named frame or any link of the robot (e.g. ``"left_grasp"``)."""
        if frame not in self._link:
            raise KeyError(f"unknown robot frame {frame!r}; named frames: {H.FRAMES}")
        return self.world.link_pose(self.body, self._link[frame])

    def link_index(self, frame: str) -> int:
        """PyBullet link index of a robot link (-1 for the pelvis)."""
        return self._link[frame]

    def base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(linear velocity of the pelvis frame origin, angular velocity), both in the world frame."""
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=self.world.client)
        com = self.world.base_inertial_offset(self.body)[:3, 3]
        offset = self.base_pose()[:3, :3] @ com
        w = np.asarray(ang)
        return np.asarray(lin) - np.cross(w, offset), w

    def pinocchio_configuration(self) -> np.ndarray:
        """Configuration in Pinocchio's free-flyer convention: [x, y, z, qx, qy, qz, qw, joints...]
        (53 values, joints in URDF order)."""
        pos, quat = pose_to_pos_quat(self.base_pose())
        return np.concatenate([pos, quat, self.joint_state().positions])

    def pinocchio_velocity(self) -> np.ndarray:
        """Velocity in Pinocchio's free-flyer convention: [v, ω] of the pelvis in the pelvis
        frame, then joint velocities (52 values)."""
        rot = self.base_pose()[:3, :3]
        lin, ang = self.base_velocity()
        return np.concatenate([rot.T @ lin, rot.T @ ang, self.joint_state().velocities])
