"""The whole-body QP: one tick turns tasks and limits into joint and base velocities.

    minimise   Σ_i w_i ‖C_i (J_i v + r_i)‖² + λ‖v‖²    (r_i = k_i e_i, optionally bounded)
    subject to J_s v = −k_s e_s                 (soles fixed, hard)
               G v ≤ h                          (support polygon, self-collision)
               lb ≤ v ≤ ub                      (joint position and velocity limits)

v is in the model's tangent space (6 base velocities, then one per joint); after solving, v is
clamped into [lb, ub] so that the joint position limits hold whatever the solver's tolerance.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import osqp
import pinocchio as pin
import qpsolvers
from scipy import sparse

from v2c_executor.wbc.limits import (
    InequalityLimit,
    JointPositionLimit,
    JointVelocityLimit,
    SelfCollisionLimit,
    SupportPolygonLimit,
)
from v2c_executor.wbc.model import KinematicModel
from v2c_executor.wbc.tasks import FramePoseTask, Task


@dataclass(frozen=True)
class WbcConfig:
    """Whole-body controller settings.

    Attributes:
        dt: control period (s); 0.002 is 500 Hz.
        solver: a name from ``qpsolvers.available_solvers``.
        osqp_eps: OSQP absolute and relative tolerance (tightened from its default 1e-3).
        damping: Tikhonov weight λ on ‖v‖².
        position_limit_gain: share of the remaining joint range one tick may use, in (0, 1].
        joint_velocity_cap: bound on any joint speed (rad/s).
        base_velocity_limit: bound on each base velocity component (m/s, rad/s). The executor
            uses 0.2: the pelvis of a standing humanoid only sways, and a QP free to shift it at
            metres per second (to chase a
            hand target out of the arm's reach) slid 115 kg 13 cm sideways in 0.6 s, faster than
            the physical robot's hips follow, and it toppled over its sole edge.
        sole_gain: convergence rate of the fixed-sole equalities (1/s).
        com_margin: shrink of the support polygon (m).
        com_gain: velocity-damper gain of the support polygon limit.
        acceleration_limit: bound on how much any arm joint velocity may change per second
            (rad/s²), ``None``: off (a stateless controller, as the unit tests drive it).
        trunk_acceleration_limit: the same for the legs, waist and neck (rad/s²).
        base_acceleration_limit: the same for the floating base (m/s², rad/s²).
            These bound v within v_prev ± a·dt each tick (relaxed where the joint limits need
            it, dropped for a tick whose QP they make infeasible). A velocity step of the trunk
            at the first tick of a motion (a waist yaw at 1.2 rad/s from rest) throws the
            upper body's reaction torque onto the soles, more than their friction holds.
        collision_distance: minimum hand-to-body clearance (m).
        collision_gain: velocity-damper gain of the self-collision limit.
    """

    dt: float = 0.002
    solver: str = "osqp"
    osqp_eps: float = 1e-6
    damping: float = 1e-4
    position_limit_gain: float = 0.5
    joint_velocity_cap: float = 3.0
    base_velocity_limit: float = 2.0
    sole_gain: float = 50.0
    com_margin: float = 0.03
    com_gain: float = 0.5
    acceleration_limit: float | None = None
    trunk_acceleration_limit: float = 4.0
    base_acceleration_limit: float = 1.0
    collision_distance: float = 0.02
    collision_gain: float = 0.5

    def __post_init__(self) -> None:
        if self.dt <= 0:
            raise ValueError(f"dt must be positive, got {self.dt}")
        if self.solver not in qpsolvers.available_solvers:
            raise ValueError(f"QP solver {self.solver!r} not installed; available: {qpsolvers.available_solvers}")


@dataclass
class Solution:
    """One tick's result.

    Attributes:
        v: tangent velocity (nv,) after clamping (zeros when the QP failed).
        ok: whether the solver returned a solution.
        solve_time: wall time of kinematics + QP (s).
        clamped: largest amount any component was clamped by (rad/s).
    """

    v: np.ndarray
    ok: bool
    solve_time: float
    clamped: float = 0.0
    reason: str = field(default="")


class OsqpSolver:
    """OSQP kept across ticks: set up once with a dense sparsity pattern, then updated and warm-started.

    The QP's matrices have the same shape every tick, so re-using the factorisation pattern and the
    previous solution avoids OSQP's per-call setup (the bulk of its time on a 36-variable problem).
    """

    residual_tolerance = 2e-3
    """Largest constraint violation (rad/s, m/s) accepted from an inaccurate or truncated solve: at
    dt = 2 ms it moves a constraint by at most 4 µm in one tick, which the sole gain and the limit
    dampers pull back; joint position limits are exact anyway (the result is clamped)."""

    def __init__(self, eps: float) -> None:
        self.eps = eps
        self._solver: osqp.OSQP | None = None
        self._shape: tuple[int, int] | None = None

    def solve(self, P, c, G, h, A, b, lb, ub) -> tuple[np.ndarray | None, str]:
        """Solve min ½vᵀPv + cᵀv s.t. Gv ≤ h, Av = b, lb ≤ v ≤ ub; (v or None, status text)."""
        n = len(c)
        M = np.vstack([G, A, np.eye(n)])
        lo = np.concatenate([np.full(len(h), -np.inf), b, lb])
        hi = np.concatenate([h, b, ub])
        rows, cols = np.tril_indices(n)  # lower triangle row-major = upper triangle column-major
        p_data, m_data = P[cols, rows], M.ravel(order="F")
        if self._solver is None or self._shape != M.shape:
            P_csc = sparse.csc_matrix((p_data, cols, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])), (n, n))
            m, _ = M.shape
            M_csc = sparse.csc_matrix((m_data, np.tile(np.arange(m), n), np.arange(0, m * n + 1, m)), M.shape)
            self._solver = osqp.OSQP()
            self._solver.setup(
                P=P_csc,
                q=c,
                A=M_csc,
                l=lo,
                u=hi,
                verbose=False,
                eps_abs=self.eps,
                eps_rel=self.eps,
                eps_prim_inf=1e-9,
                polishing=True,
                max_iter=4000,
            )
            self._shape = M.shape
        else:
            self._solver.update(q=c, l=lo, u=hi, Px=p_data, Ax=m_data)
        res = self._solver.solve(raise_error=False)
        status = res.info.status_val
        usable = (
            osqp.SolverStatus.OSQP_SOLVED,
            osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
            osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
        )
        if status in usable and res.x is not None and np.all(np.isfinite(res.x)):
            violation = max(float(np.max(M @ res.x - hi)), float(np.max(lo - M @ res.x)))
            if violation <= self.residual_tolerance:
                return res.x, ""
            self._solver = None  # start afresh next tick rather than warm-start from a bad iterate
            return None, f"OSQP: {res.info.status}, constraints violated by {violation:.2g}"
        self._solver = None
        return None, f"OSQP: {res.info.status}"


class WholeBodyController:
    """Builds and solves the QP of one tick for a :class:`KinematicModel`."""

    def __init__(self, robot: KinematicModel, config: WbcConfig = WbcConfig()) -> None:
        self.robot = robot
        self.config = config
        self.position_limit = JointPositionLimit(config.position_limit_gain)
        self.velocity_limit = JointVelocityLimit(config.joint_velocity_cap, config.base_velocity_limit)
        self.support = SupportPolygonLimit(config.com_margin, config.com_gain)
        self.inequality_limits: list[InequalityLimit] = [self.support]
        if robot.spec.hand_spheres and robot.spec.body_spheres:
            self.inequality_limits.append(
                SelfCollisionLimit.from_spec(robot, config.collision_distance, config.collision_gain)
            )
        self._osqp = OsqpSolver(config.osqp_eps) if config.solver == "osqp" else None
        self.soles: list[FramePoseTask] = []
        self.set_stance(self.robot.q)
        self.v_prev = np.zeros(robot.nv)
        arm = {j for joints in robot.spec.arm_joints.values() for j in joints}
        if config.acceleration_limit is not None:
            self.acceleration = np.concatenate(
                [
                    np.full(6, config.base_acceleration_limit),
                    [
                        config.acceleration_limit if n in arm else config.trunk_acceleration_limit
                        for n in robot.joint_names
                    ],
                ]
            )
        else:
            self.acceleration = None

    def reset_motion(self) -> None:
        """Forget the last velocity (the robot is at rest): the next tick accelerates from zero."""
        self.v_prev = np.zeros(self.robot.nv)

    def set_stance(self, q: np.ndarray) -> None:
        """Hold both soles where they are at ``q`` (hard equalities) and take the support polygon there."""
        self.robot.update(q)
        self.soles = [
            FramePoseTask(s, self.robot.placement(s).copy(), gain=self.config.sole_gain) for s in self.robot.spec.soles
        ]
        self.support.set_stance(self.robot)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lb, ub) on v at the robot's current state."""
        lb, ub = self.velocity_limit.bounds(self.robot)
        plo, phi = self.position_limit.bounds(self.robot, self.config.dt)
        lb[6:] = np.maximum(lb[6:], plo)
        ub[6:] = np.minimum(ub[6:], phi)
        return lb, np.maximum(ub, lb)

    def solve(self, q: np.ndarray, tasks: list[Task]) -> Solution:
        """Velocities for one tick from configuration ``q`` (the robot model is updated to ``q``)."""
        t0 = time.perf_counter()
        robot, nv = self.robot, self.robot.nv
        robot.update(q)
        P = self.config.damping * np.eye(nv)
        c = np.zeros(nv)
        for task in tasks:
            jac, rate = task.jacobian(robot), task.rate(robot)
            rows = task.cost_rows()
            w = task.weight * (np.ones(len(rate)) if rows is None else rows)
            wj = jac * w[:, None]
            P += jac.T @ wj
            c += wj.T @ rate
        A = np.vstack([s.jacobian(robot) for s in self.soles])
        b = np.concatenate([-s.gain * s.error(robot) for s in self.soles])
        Gh = [lim.inequalities(robot, self.config.dt) for lim in self.inequality_limits]
        G = np.vstack([g for g, _ in Gh])
        h = np.concatenate([h for _, h in Gh])
        lb, ub = self.bounds()
        boxes = [(lb, ub)]
        if self.acceleration is not None:
            step = self.acceleration * self.config.dt
            # inside the hard box wherever the joint limits ask for more than the acceleration allows
            boxes.insert(0, (np.clip(self.v_prev - step, lb, ub), np.clip(self.v_prev + step, lb, ub)))
        for lo, hi in boxes:
            v, reason = self._solve_qp(P, c, G, h, A, b, lo, hi)
            if v is not None and np.all(np.isfinite(v)):
                break
        if v is None or not np.all(np.isfinite(v)):
            self.v_prev = np.zeros(nv)
            return Solution(np.zeros(nv), False, time.perf_counter() - t0, reason=reason or "QP returned NaN")
        clamped = np.clip(v, lo, hi)
        self.v_prev = clamped
        return Solution(clamped, True, time.perf_counter() - t0, float(np.max(np.abs(clamped - v))))

    def _solve_qp(self, P, c, G, h, A, b, lb, ub) -> tuple[np.ndarray | None, str]:
        if self._osqp is not None:
            return self._osqp.solve(P, c, G, h, A, b, lb, ub)
        try:
            v = qpsolvers.solve_qp(P, c, G, h, A, b, lb, ub, solver=self.config.solver)
        except (ValueError, qpsolvers.SolverError) as e:
            return None, f"QP solver error: {e}"
        return v, "" if v is not None else f"{self.config.solver}: no solution"

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """q ⊕ v·dt (the bounds on v keep the joints inside their limits)."""
        return pin.integrate(self.robot.model, q, v * self.config.dt)

    def step(self, q: np.ndarray, tasks: list[Task]) -> tuple[np.ndarray, Solution]:
        """Solve one tick and integrate: (next configuration, solution)."""
        sol = self.solve(q, tasks)
        return self.integrate(q, sol.v), sol
