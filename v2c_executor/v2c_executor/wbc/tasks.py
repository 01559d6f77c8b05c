"""QP tasks: small objects with an error e(q) and its Jacobian J = ∂e/∂q (tangent space).

Every task asks the controller for J v = -gain · e (v: joint and base velocities), weighted by
``weight`` in the QP cost; a task can also be imposed as a hard equality (the soles).
Errors are in metres (positions), radians (orientations) or unitless (axis directions).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from v2c_executor.wbc.model import KinematicModel


class Task:
    """Base class: a residual the controller drives to zero at rate ``gain`` (1/s)."""

    gain: float
    weight: float

    def error(self, robot: KinematicModel) -> np.ndarray:
        """Task error at the robot's last update."""
        raise NotImplementedError

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        """Jacobian ∂e/∂q (rows × nv) at the robot's last update."""
        raise NotImplementedError

    def cost_rows(self) -> np.ndarray | None:
        """Per-row cost multipliers (None: all ones)."""
        return None

    def rate(self, robot: KinematicModel) -> np.ndarray:
        """The error rate the controller asks for (J v = -rate): ``gain · e``."""
        return self.gain * self.error(robot)


def _bounded_rate(r: np.ndarray, max_speed: float | None, max_angular_speed: float | None) -> np.ndarray:
    """``r`` (6,) with its position rows scaled down to norm ``max_speed`` and its other 3 rows to
    ``max_angular_speed`` where they exceed them (None: unbounded)."""
    for rows, bound in ((slice(0, 3), max_speed), (slice(3, 6), max_angular_speed)):
        n = float(np.linalg.norm(r[rows]))
        if bound is not None and n > bound:
            r[rows] *= bound / n
    return r


class FramePoseTask(Task):
    """6D pose of a frame: e = log6(T_target⁻¹ · T(q)) (local twist: position; rotation).

    Args:
        frame: frame name.
        target: desired world pose.
        position_cost: weight multiplier on the 3 position rows (0 disables them).
        orientation_cost: weight multiplier on the 3 rotation rows (0 disables them).
        gain: convergence rate (1/s).
        weight: task weight in the QP cost.
        max_speed: bound on the asked convergence speed of the position rows (m/s; None: none).
        max_angular_speed: bound on that of the rotation rows (rad/s; None: none). A target the
            frame cannot follow (a joint at its limit, a hand blocked) then no longer asks for
            ever faster motion (``gain`` × a growing error), which would throw the rest of the
            body (waist, legs) into the gap at metres per second.
    """

    def __init__(
        self,
        frame: str,
        target: pin.SE3,
        position_cost: float = 1.0,
        orientation_cost: float = 1.0,
        gain: float = 20.0,
        weight: float = 1.0,
        max_speed: float | None = None,
        max_angular_speed: float | None = None,
    ) -> None:
        self.frame = frame
        self.target = target
        self.position_cost = position_cost
        self.orientation_cost = orientation_cost
        self.gain = gain
        self.weight = weight
        self.max_speed = max_speed
        self.max_angular_speed = max_angular_speed

    def rate(self, robot: KinematicModel) -> np.ndarray:
        return _bounded_rate(self.gain * self.error(robot), self.max_speed, self.max_angular_speed)

    def _relative(self, robot: KinematicModel) -> pin.SE3:
        return self.target.actInv(robot.placement(self.frame))

    def error(self, robot: KinematicModel) -> np.ndarray:
        return np.array(pin.log6(self._relative(robot)).vector)

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        return pin.Jlog6(self._relative(robot)) @ robot.frame_jacobian(self.frame, pin.ReferenceFrame.LOCAL)

    def cost_rows(self) -> np.ndarray:
        return np.array([self.position_cost] * 3 + [self.orientation_cost] * 3)


class FramePositionAxisTask(Task):
    """Position of a point fixed in a frame plus one body axis direction: e = [p(q) − p*; a(q) − a*].

    ``p(q) = R(q) · point + t(q)`` is the point in world (the frame's origin by default), ``a(q) =
    R(q) · axis`` the frame's body axis in world; the rotation about that axis through the point is
    free (e.g. a hand that must approach along a direction but may roll, or a hand holding a cup
    by its side that may turn about the cup's axis).

    Args:
        frame: frame name.
        position: desired world position of the point (m).
        axis: body axis in frame coordinates (unit).
        direction: desired world direction of that axis (unit).
        axis_cost: weight multiplier on the 3 axis rows.
        gain: convergence rate (1/s).
        weight: task weight.
        max_speed: bound on the asked convergence speed of the position rows (m/s; None: none),
            as in :class:`FramePoseTask`.
        point: the point in frame coordinates (m; default the origin).
    """

    def __init__(
        self,
        frame: str,
        position: np.ndarray,
        axis: np.ndarray,
        direction: np.ndarray,
        axis_cost: float = 0.3,
        gain: float = 20.0,
        weight: float = 1.0,
        max_speed: float | None = None,
        point: np.ndarray | None = None,
    ) -> None:
        self.frame = frame
        self.position = np.asarray(position, dtype=float)
        self.point = np.zeros(3) if point is None else np.asarray(point, dtype=float)
        self.axis = _unit(axis)
        self.direction = _unit(direction)
        self.axis_cost = axis_cost
        self.gain = gain
        self.weight = weight
        self.max_speed = max_speed

    def rate(self, robot: KinematicModel) -> np.ndarray:
        return _bounded_rate(self.gain * self.error(robot), self.max_speed, None)

    def error(self, robot: KinematicModel) -> np.ndarray:
        m = robot.placement(self.frame)
        return np.concatenate([m.act(self.point) - self.position, m.rotation @ self.axis - self.direction])

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        m = robot.placement(self.frame)
        jac = robot.frame_jacobian(self.frame)
        a = m.rotation @ self.axis
        return np.vstack([jac[:3] - pin.skew(m.rotation @ self.point) @ jac[3:], -pin.skew(a) @ jac[3:]])

    def cost_rows(self) -> np.ndarray:
        return np.array([1.0] * 3 + [self.axis_cost] * 3)


class UprightTask(Task):
    """Keep one body axis of a frame along a world direction (e.g. the torso's z up): e = R(q) a − d.

    Only the tilt is held: rotation about ``direction`` (a torso's yaw) stays free.

    Args:
        frame: frame name.
        axis: body axis in frame coordinates (unit).
        direction: desired world direction (unit).
        gain: convergence rate (1/s).
        weight: task weight.
    """

    def __init__(
        self,
        frame: str,
        axis: np.ndarray = (0.0, 0.0, 1.0),
        direction: np.ndarray = (0.0, 0.0, 1.0),
        gain: float = 5.0,
        weight: float = 1.0,
    ) -> None:
        self.frame = frame
        self.axis = _unit(axis)
        self.direction = _unit(direction)
        self.gain = gain
        self.weight = weight

    def error(self, robot: KinematicModel) -> np.ndarray:
        return robot.placement(self.frame).rotation @ self.axis - self.direction

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        a = robot.placement(self.frame).rotation @ self.axis
        return -pin.skew(a) @ robot.frame_jacobian(self.frame)[3:]


class GazeTask(Task):
    """Point the camera's optical axis (+z) at a world point: e = z(q) − (p − c(q)) / |p − c(q)|."""

    def __init__(self, frame: str, point: np.ndarray, gain: float = 5.0, weight: float = 0.05) -> None:
        self.frame = frame
        self.point = np.asarray(point, dtype=float)
        self.gain = gain
        self.weight = weight

    def _geometry(self, robot: KinematicModel) -> tuple[np.ndarray, np.ndarray, float]:
        m = robot.placement(self.frame)
        ray = self.point - m.translation
        dist = float(np.linalg.norm(ray))
        if dist < 1e-6:
            raise ValueError("gaze point coincides with the camera centre")
        return m.rotation[:, 2], ray / dist, dist

    def error(self, robot: KinematicModel) -> np.ndarray:
        z, d, _ = self._geometry(robot)
        return z - d

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        z, d, dist = self._geometry(robot)
        jac = robot.frame_jacobian(self.frame)
        return -pin.skew(z) @ jac[3:] + (np.eye(3) - np.outer(d, d)) / dist @ jac[:3]


class PostureTask(Task):
    """Joint angles towards a reference posture: e = q_joints − q_ref_joints (rad)."""

    def __init__(self, reference: np.ndarray, gain: float = 2.0, weight: float = 1e-3) -> None:
        self.reference = np.asarray(reference, dtype=float).copy()
        self.gain = gain
        self.weight = weight

    def error(self, robot: KinematicModel) -> np.ndarray:
        return robot.q[7:] - self.reference[7:]

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        return np.hstack([np.zeros((robot.nv - 6, 6)), np.eye(robot.nv - 6)])


class ComTask(Task):
    """Horizontal centre of mass towards a point (soft; the support polygon is the hard limit)."""

    def __init__(self, target_xy: np.ndarray, gain: float = 5.0, weight: float = 0.1) -> None:
        self.target_xy = np.asarray(target_xy, dtype=float)
        self.gain = gain
        self.weight = weight

    def error(self, robot: KinematicModel) -> np.ndarray:
        return robot.com[:2] - self.target_xy

    def jacobian(self, robot: KinematicModel) -> np.ndarray:
        return robot.com_jacobian[:2]


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise ValueError("axis must be non-zero")
    return v / n
