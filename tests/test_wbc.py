"""Whole-body controller core: task and limit Jacobians against finite differences, joint limits
never crossed under random QP ticks, hard sole and CoM constraints under aggressive reaching."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from v2c_executor.robots import default_spec
from v2c_executor.wbc.controller import WbcConfig, WholeBodyController
from v2c_executor.wbc.limits import SelfCollisionLimit, SupportPolygonLimit, convex_hull
from v2c_executor.wbc.model import KinematicModel
from v2c_executor.wbc.tasks import (
    ComTask,
    FramePoseTask,
    FramePositionAxisTask,
    GazeTask,
    PostureTask,
    UprightTask,
)


@pytest.fixture(scope="module")
def robot() -> KinematicModel:
    return KinematicModel(default_spec())


def random_config(robot: KinematicModel, rng: np.random.Generator, spread: float = 1.0) -> np.ndarray:
    """A random configuration within joint limits, with a random base pose."""
    lo, hi = robot.position_limits()
    q = robot.neutral_standing()
    mid = 0.5 * (lo + hi)
    q[7:] = mid + spread * (rng.uniform(lo, hi) - mid)
    base = pin.SE3(pin.exp3(rng.normal(0, 0.3, 3)), rng.normal(0, 0.2, 3) + np.array([0, 0, 1.0]))
    q[:7] = pin.SE3ToXYZQUAT(base)
    return q


def finite_difference(robot: KinematicModel, fn, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central differences of fn(robot) along each tangent direction at q."""
    cols = []
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = eps
        robot.update(pin.integrate(robot.model, q, dq))
        plus = fn(robot)
        robot.update(pin.integrate(robot.model, q, -dq))
        minus = fn(robot)
        cols.append((plus - minus) / (2 * eps))
    robot.update(q)
    return np.stack(cols, axis=1)


def _tasks(robot: KinematicModel, rng: np.random.Generator) -> list:
    spec = robot.spec
    target = pin.SE3(pin.exp3(rng.normal(0, 1, 3)), rng.normal(0, 0.5, 3) + np.array([0.5, 0, 1.0]))
    return [
        FramePoseTask(spec.grasp_frames["right"], target),
        FramePoseTask(spec.pelvis_frame, target, position_cost=0.0),
        FramePositionAxisTask(spec.grasp_frames["left"], rng.normal(0, 1, 3), rng.normal(0, 1, 3), rng.normal(0, 1, 3)),
        GazeTask(spec.camera_frame, rng.normal(0, 0.3, 3) + np.array([1.0, 0, 0.8])),
        PostureTask(random_config(robot, rng)),
        ComTask(rng.normal(0, 0.1, 2)),
        UprightTask(spec.torso_frame, np.array([0.3, -0.5, 0.8]), np.array([0.2, 0.1, 1.0])),  # draws no rng
        # a point held off the frame (a cup's centre beside the palm), free to turn about an axis through it
        FramePositionAxisTask(
            spec.grasp_frames["right"],
            rng.normal(0, 1, 3),
            rng.normal(0, 1, 3),
            rng.normal(0, 1, 3),
            point=rng.normal(0, 0.1, 3),
        ),
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_task_jacobians_match_finite_differences(robot: KinematicModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = random_config(robot, rng, spread=0.8)
    tasks = _tasks(robot, rng)
    robot.update(q)
    for task in tasks:
        analytic = task.jacobian(robot)
        numeric = finite_difference(robot, task.error, q)
        assert analytic.shape == (len(task.error(robot)), robot.nv)
        np.testing.assert_allclose(analytic, numeric, atol=1e-5, err_msg=type(task).__name__)


def test_limit_jacobians_match_finite_differences(robot: KinematicModel) -> None:
    rng = np.random.default_rng(7)
    q = random_config(robot, rng, spread=0.8)
    robot.update(q)
    support = SupportPolygonLimit()
    support.set_stance(robot)
    for limit in (support, SelfCollisionLimit.from_spec(robot)):
        g, analytic = limit.evaluate(robot)
        numeric = finite_difference(robot, lambda r, lim=limit: lim.evaluate(r)[0], q)
        assert analytic.shape == (len(g), robot.nv)
        np.testing.assert_allclose(analytic, numeric, atol=1e-5, err_msg=type(limit).__name__)


def test_convex_hull_is_counter_clockwise_and_drops_inner_points() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.7]])
    hull = convex_hull(square)
    assert len(hull) == 4
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(1.0)


@pytest.mark.parametrize(("solver", "ticks"), [("osqp", 2000), ("daqp", 8000)])
def test_joint_limits_never_crossed_over_random_ticks(robot: KinematicModel, solver: str, ticks: int) -> None:
    """10,000 ticks in all (both solvers). Random standing starts (upper-body joints random, some exactly at a limit), targets beyond
    reach, posture references outside the limits: every integrated configuration stays inside
    [q_min, q_max]."""
    rng = np.random.default_rng(42)
    ctrl = WholeBodyController(robot, WbcConfig(solver=solver))
    lo, hi = robot.position_limits()
    worst = -np.inf
    solved = 0
    for tick in range(ticks):
        if tick % 50 == 0:
            q = robot.neutral_standing()
            q[7 + 12 :] = rng.uniform(lo[12:], hi[12:])  # legs at home (a standing start), the rest random
            at_limit = (rng.random(len(lo)) < 0.2) & (np.arange(len(lo)) >= 12)
            q[7:][at_limit] = np.where(rng.random(at_limit.sum()) < 0.5, lo[at_limit], hi[at_limit])
            outside = robot.neutral_standing()
            outside[7:] = np.where(rng.random(len(lo)) < 0.5, lo - 1.0, hi + 1.0)
            tasks = [*_tasks(robot, rng)[:4], PostureTask(outside, gain=50.0, weight=1.0)]
            ctrl.set_stance(q)
        q, sol = ctrl.step(q, tasks)
        solved += sol.ok
        worst = max(worst, float(np.max(q[7:] - hi)), float(np.max(lo - q[7:])))
    assert worst <= 0.0, f"a joint crossed its limit by {worst} rad"
    assert solved > 0.8 * ticks, f"only {solved}/{ticks} QPs solved"


def test_soles_and_com_hold_while_reaching_far(robot: KinematicModel) -> None:
    ctrl = WholeBodyController(robot, WbcConfig())
    q = robot.neutral_standing()
    ctrl.set_stance(q)
    sole_poses = [robot.placement(s).copy() for s in robot.spec.soles]
    grasp = robot.spec.grasp_frames["right"]
    far = pin.SE3(robot.placement(grasp).rotation, np.array([1.2, -0.6, 0.3]))
    support = SupportPolygonLimit(margin=0.03)
    support.set_stance(robot)
    failed = 0
    for _ in range(600):
        before = q
        q, sol = ctrl.step(q, [FramePoseTask(grasp, far, weight=10.0), PostureTask(robot.neutral_standing())])
        if not sol.ok:  # a failed tick holds the robot where it is
            failed += 1
            np.testing.assert_array_equal(q, before)
        robot.update(q)
        assert np.min(support.evaluate(robot)[0]) > -1e-3, "CoM left the shrunk support polygon"
    for sole, before in zip(robot.spec.soles, sole_poses, strict=True):
        assert np.linalg.norm(pin.log6(before.actInv(robot.placement(sole))).vector) < 1e-3  # 1 mm / 1 mrad
    assert failed <= 10, f"{failed}/600 QPs failed"
    assert np.linalg.norm(robot.placement(grasp).translation - far.translation) > 0.2, "target should be out of reach"


def test_unknown_solver_is_rejected() -> None:
    with pytest.raises(ValueError, match="not installed"):
        WbcConfig(solver="no-such-solver")


def test_bounded_task_rate_and_acceleration_limit(robot: KinematicModel) -> None:
    """A frame task's asked rate is bounded by max_speed / max_angular_speed, and with an
    acceleration limit the velocity changes by at most a·dt per tick."""
    spec = robot.spec
    q = robot.neutral_standing()
    robot.update(q)
    far = pin.SE3(pin.exp3(np.array([0.0, 0.0, 2.0])), robot.placement(spec.grasp_frames["right"]).translation + 0.5)
    task = FramePoseTask(spec.grasp_frames["right"], far, max_speed=0.3, max_angular_speed=1.0)
    rate = task.rate(robot)
    assert np.linalg.norm(rate[:3]) == pytest.approx(0.3) and np.linalg.norm(rate[3:]) == pytest.approx(1.0)
    assert np.linalg.norm(FramePoseTask(spec.grasp_frames["right"], far).rate(robot)[:3]) > 1.0
    config = WbcConfig(acceleration_limit=20.0, trunk_acceleration_limit=4.0, base_acceleration_limit=1.0)
    ctrl = WholeBodyController(robot, config)
    ctrl.set_stance(q)
    step = ctrl.acceleration * config.dt
    before = np.zeros(robot.nv)
    for _ in range(50):
        q, sol = ctrl.step(q, [FramePoseTask(spec.grasp_frames["right"], far), PostureTask(robot.neutral_standing())])
        assert sol.ok
        assert np.all(np.abs(sol.v - before) <= step + 1e-9)
        before = sol.v
