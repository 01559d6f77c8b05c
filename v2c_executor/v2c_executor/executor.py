"""The executor core (no ROS, no PyBullet): a queue of commands, each mapped to primitives,
grounded in perceived objects, run tick by tick through the whole-body QP onto a plant.

Per control tick (``1 / control_rate`` s of plant time): read the plant's configuration, step the
running primitive (hand targets, synergies, gaze) on the measured hand poses, solve the QP from
the commanded configuration (the controller's own model, its base re-anchored to the measured
pelvis when a command starts: closing the loop on the base through the sole constraints would
fight the physics), integrate the velocities into joint position targets, command the plant,
advance the plant by one tick. The robot only moves while a primitive runs: a refused command,
an idle queue or a failure leaves the joint targets untouched.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin

from v2c_common.language import CommandParseError, parse
from v2c_executor.lexicon import CommandPlan, Refusal, map_command
from v2c_executor.primitives import (
    DONE,
    FAILED,
    PINCH_POINT,
    PRIMITIVES,
    Primitive,
    PrimitiveConfig,
    Targets,
    WorldView,
    min_jerk,
)
from v2c_executor.wbc.controller import WbcConfig, WholeBodyController
from v2c_executor.wbc.model import KinematicModel
from v2c_executor.wbc.tasks import (
    ComTask,
    FramePoseTask,
    FramePositionAxisTask,
    GazeTask,
    PostureTask,
    Task,
    UprightTask,
)
from v2c_vision.core import DetectedObject

IDLE, RUNNING, REFUSED = "idle", "running", "refused"
NEEDS_HOLD = frozenset({"carry", "place", "pour"})
"""Primitives that act on the object in the hand: taken first when the hand does not hold it."""
EMPTY_HAND = frozenset({"take", "reach", "hold", "transfer", "push"})
"""Primitives that start with an open hand. A hand that holds another object (or, for
:data:`NEEDS_HOLD`, not the command's) first places it back where it was taken from."""


@dataclass(frozen=True)
class ExecutorConfig:
    """Executor settings (mirrored by the node's ROS parameters).

    Attributes:
        control_rate: QP ticks per second of plant time (Hz); at least 500.
        wbc: whole-body controller settings (its ``dt`` is replaced by ``1 / control_rate``).
        primitives: motion settings.
        reach: farthest object or target from the acting shoulder that is attempted (m).
        hand_gain: hand task convergence rate (1/s).
        hand_max_speed: bound on the hand speed the hand task asks for to close its error (m/s):
            a hand that falls behind its target (an arm joint at its limit) makes the QP throw
            the waist and legs after it at the hand gain × the gap otherwise, and that lunge
            (waist roll at 1 rad/s within 0.1 s) slid the feet and felled the robot.
        hand_max_angular_speed: the same for the hand's rotation (rad/s).
        idle_hand_weight: weight of holding a hand the running primitive does not use at its
            pose: low, so the waist may turn to help the working arm reach across the body (a
            hand held fixed in the world at full weight pins the torso's yaw).
        hand_orientation_cost: weight of hand orientation relative to position.
        hand_feedback_limit: largest correction of a hand target for the measured hand's gap to
            the model's (m). Off by default: the plant's implicit arm servos track within a
            millimetre, and the correction, an integral action on the measured hand at the hand
            gain, only pushed a hand blocked by a contact harder into it.
        posture_weight: weight of the home posture task.
        gaze_weight: weight of the head camera gaze task.
        pelvis_weight: weight of keeping the pelvis level (its orientation at the command's start).
        pelvis_position_cost: share of that weight on keeping the pelvis where it was (no crouching).
        com_weight: weight of keeping the CoM over the middle of the feet (the support polygon
            is a hard limit besides).
        torso_weight: weight of keeping the torso upright (its yaw stays free for reaching; 0:
            off). Without it a hand whose arm reaches a joint limit is chased by rolling the
            waist, fast enough (1 rad/s within 0.1 s, 400 N·m at the waist) to slide the feet
            and fell the robot.
        com_shift_time: time over which the CoM target moves from where the CoM is when a
            command starts to the middle of the feet (s; minimum-jerk). A target that jumps
            makes the QP jerk the whole body at the first tick, and that impulse rocks the
            robot heel to toe on its soles (±3 mrad at 3 Hz for 2 s, ±5 mm at the hands).
    """

    control_rate: float = 500.0
    wbc: WbcConfig = field(
        default_factory=lambda: WbcConfig(
            acceleration_limit=20.0, base_velocity_limit=0.05, base_acceleration_limit=0.2
        )
    )
    primitives: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    reach: float = 1.0
    hand_gain: float = 20.0
    hand_max_speed: float = 1.0
    idle_hand_weight: float = 0.05
    hand_max_angular_speed: float = 6.0
    hand_orientation_cost: float = 0.5
    hand_feedback_limit: float = 0.0
    posture_weight: float = 1e-3
    gaze_weight: float = 0.02
    pelvis_weight: float = 1.0
    pelvis_position_cost: float = 0.1
    com_weight: float = 1.0
    com_shift_time: float = 1.5
    torso_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.control_rate < 500.0:
            raise ValueError(f"control_rate must be at least 500 Hz, got {self.control_rate}")
        object.__setattr__(self, "wbc", WbcConfig(**{**self.wbc.__dict__, "dt": 1.0 / self.control_rate}))


class Plant(Protocol):
    """What the executor drives: a simulated (or real) humanoid."""

    time: float
    """Plant time (s)."""

    def configuration(self) -> np.ndarray:
        """Measured body configuration in the controller model's convention (base pose + body joints)."""

    def command(self, q: np.ndarray, synergy: dict[str, float]) -> None:
        """The controller's next configuration (its joint part is the joint position targets, rad;
        its base part is where the controller expects the pelvis) and hand synergies (0 open .. 1 closed)."""

    def advance(self, dt: float) -> None:
        """Run the plant for ``dt`` seconds."""

    def grasped(self, side: str) -> bool:
        """Whether the hand feels an object between its fingers."""


@dataclass
class Status:
    """What the executor reports (the node publishes it as diagnostic key/values).

    Attributes:
        state: ``idle``, ``running``, ``refused``, ``failed`` or ``done``.
        command: the command text concerned.
        primitive: running primitive and phase, e.g. ``take/grasp``.
        progress: fraction of the command done (0..1).
        result: ``ok``, ``failed``, ``refused`` or empty while running.
        reason: why it was refused or failed.
        queued: commands waiting.
        object: the seen object the command acts on, once it runs (a word may name several:
            ``fruit`` an orange, an apple or a lemon; the one a hand holds is taken, else the one
            named exactly, else the nearest to the acting shoulder).
        target: the seen object it acts on or into (``pour milk to cup``: the cup); empty if none.
    """

    state: str = IDLE
    command: str = ""
    primitive: str = ""
    progress: float = 0.0
    result: str = ""
    reason: str = ""
    queued: int = 0
    object: str = ""
    target: str = ""

    def as_dict(self) -> dict[str, str]:
        """Key/values for diagnostic_msgs (all strings)."""
        return {k: (f"{v:.2f}" if isinstance(v, float) else str(v)) for k, v in self.__dict__.items()}


class Executor:
    """Command queue → primitives → whole-body QP → plant.

    Args:
        robot: the controller's kinematic model (its spec names frames and arms).
        plant: what is driven.
        config: settings.
    """

    def __init__(self, robot: KinematicModel, plant: Plant, config: ExecutorConfig = ExecutorConfig()) -> None:
        self.robot = robot
        self.plant = plant
        self.config = config
        self.wbc = WholeBodyController(robot, config.wbc)
        self.objects: dict[str, DetectedObject] = {}
        self.queue: deque[tuple[str, CommandPlan]] = deque()
        self.status = Status()
        self.history: list[Status] = []
        self.current: list[Primitive] = []
        self.balance: list[Task] = []
        self.com_task: ComTask | None = None
        self.com_path: tuple[float, np.ndarray, np.ndarray] | None = None
        self.command_text = ""
        self.grounded = ("", "")  # (object, target) of the running command
        q = plant.configuration()
        self.q_cmd = q.copy()
        self.home = robot.neutral_standing()
        self.posture = PostureTask(self.home, weight=config.posture_weight)
        self.robot.update(q)
        self.home_hands = self._hands_at(self.home, q)
        self.targets = Targets()
        self.view = WorldView(plant.time, {}, self.home_hands, self.objects)
        self.synergy = {s: 0.0 for s in robot.spec.grasp_frames}

    # -- perception and commands -------------------------------------------------------------

    def set_objects(self, objects: list[DetectedObject]) -> None:
        """Replace the perceived objects (the latest /v2c/objects)."""
        self.objects.clear()
        for obj in sorted(objects, key=lambda o: -o.pixel_count):
            self.objects.setdefault(obj.name, obj)

    def submit(self, text: str) -> Status:
        """Parse, map and check a command; queue it, or refuse it (no motion) with the reason."""
        try:
            plan = map_command(parse(text))
            self._ground(plan)
        except CommandParseError as e:
            return self._report(Status(REFUSED, text[:80], result="refused", reason=e.problem))
        except Refusal as e:
            return self._report(Status(REFUSED, text, result="refused", reason=str(e)))
        self.queue.append((text, plan))
        if self.status.state != RUNNING:
            self.status = Status(IDLE, text, queued=len(self.queue), reason="queued")
        return self.status

    def _report(self, status: Status) -> Status:
        status.queued = len(self.queue)
        self.status = status
        self.history.append(status)
        return status

    def _ground(self, plan: CommandPlan) -> tuple[str, str | None]:
        """(object name, target name) seen by perception and within reach, else :class:`Refusal`.
        The target is never the object itself: ``transfer fruit to fruit`` moves one fruit to
        another, and is refused when only one fruit is seen; ``transfer fruit to apple`` with an
        apple and an orange seen moves the orange."""
        names = plan.objects
        if plan.command.target:
            present = set(self.objects) | self._held()
            only = set(plan.targets) & present
            if len(only) == 1 and (set(names) & present) - only:  # the target words name one seen object
                names = tuple(n for n in names if n not in only)
        obj = self._seen(names, plan.command.object_name, plan.sides)
        target_words = plan.command.target_name or "container"
        target = None
        if plan.targets:
            others = tuple(n for n in plan.targets if n != obj)
            if not others:
                raise Refusal(f"the {target_words} can only be the {obj} itself, the object of the command")
            target = self._seen(others, target_words, plan.sides, besides=obj)
        held = self._held()
        for name in (obj, target):
            if name is None or name == "table" or name in held:  # what a hand holds is within reach
                continue
            for side in plan.sides:
                dist = float(np.linalg.norm(np.asarray(self.objects[name].position) - self._shoulder(side)))
                if dist > self.config.reach:
                    raise Refusal(
                        f"unreachable: the {name} is {dist:.2f} m from the {side} shoulder (reach {self.config.reach:.2f} m)"
                    )
        return obj, target

    def _held(self) -> set[str]:
        """Names of the objects the hands hold."""
        return {h.name for h in self.view.held.values()}

    def _seen(self, names: tuple[str, ...], words: str, sides: tuple[str, ...], besides: str = "") -> str:
        """The object the words mean, among the catalog ``names``: one a hand holds; else the seen
        object named exactly by the words (``cup``: the cup, though a mug answers to it too); else,
        among those the words may mean, the nearest to the acting shoulder. ``besides`` names the
        command's object when ``names`` are its target's (it is left out of them already)."""
        held = [h.name for h in self.view.held.values() if h.name in names]
        if held:
            return held[0]
        seen = [n for n in names if n in self.objects]
        if not seen:
            other = f" besides the {besides}" if besides else ""
            looked = f" (looked for {', '.join(names)})" if len(names) > 1 else ""
            raise Refusal(f"no {words} seen{other}{looked}")
        if words in seen:
            return words
        hand = self._shoulder(sides[0])
        return min(seen, key=lambda n: float(np.linalg.norm(np.asarray(self.objects[n].position) - hand)))

    def _shoulder(self, side: str) -> np.ndarray:
        joint = self.robot.model.getJointId(self.robot.spec.arm_joints[side][0])
        return self.robot.data.oMi[joint].translation.copy()

    def _hands_at(self, q: np.ndarray, base_from: np.ndarray) -> dict[str, pin.SE3]:
        q = q.copy()
        q[:7] = base_from[:7]
        self.robot.update(q)
        return {s: self.robot.placement(f).copy() for s, f in self.robot.spec.grasp_frames.items()}

    # -- control ----------------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        """True while a command runs or waits."""
        return bool(self.current) or bool(self.queue)

    def _start_next(self) -> None:
        text, plan = self.queue.popleft()
        try:
            obj, target = self._ground(plan)
        except Refusal as e:  # the later commands build on this one: drop them too
            dropped = len(self.queue)
            self.queue.clear()
            note = f" ({dropped} queued command(s) dropped)" if dropped else ""
            self._report(Status(REFUSED, text, result="refused", reason=f"{e}{note}"))
            return
        cfg = self.config.primitives
        held = self.view.held.get(plan.sides[0])
        steps: list[Primitive] = []
        takes = plan.primitive in EMPTY_HAND or (plan.primitive in NEEDS_HOLD and (held is None or held.name != obj))
        for side in plan.sides if takes else ():  # put down what is in the way first, never drop it
            other = self.view.held.get(side)
            if other is not None and other.name != obj:
                steps.append(PRIMITIVES["place"]((side,), other.name, None, cfg))
        if plan.primitive in NEEDS_HOLD and (held is None or held.name != obj):
            steps.append(PRIMITIVES["take"](plan.sides, obj, None, cfg))
        if plan.primitive == "take" and target is not None:
            steps += [PRIMITIVES["take"](plan.sides, obj, None, cfg), PRIMITIVES["carry"](plan.sides, obj, target, cfg)]
        else:
            steps.append(PRIMITIVES[plan.primitive](plan.sides, obj, target, cfg))
        self.current, self.command_text, self.n_steps = steps, text, len(steps)
        self.grounded = (obj, target or "")
        q = self.plant.configuration()
        self.q_cmd[:7] = q[:7]
        self.wbc.set_stance(self.q_cmd)
        self.wbc.reset_motion()
        c = self.config
        pelvis = self.robot.placement(self.robot.spec.pelvis_frame).copy()
        pelvis.rotation = pin.exp3(np.array([0.0, 0.0, pin.log3(pelvis.rotation)[2]]))  # level, same heading
        middle = np.mean([self.robot.placement(s).translation[:2] for s in self.robot.spec.soles], axis=0)
        self.com_task = ComTask(self.robot.com[:2].copy(), weight=c.com_weight)
        self.com_path = (self.plant.time, self.robot.com[:2].copy(), middle)
        self.balance = [
            FramePoseTask(
                self.robot.spec.pelvis_frame, pelvis, position_cost=c.pelvis_position_cost, weight=c.pelvis_weight
            ),
            self.com_task,
        ]
        if c.torso_weight > 0 and self.robot.spec.torso_frame:
            self.balance.append(UprightTask(self.robot.spec.torso_frame, weight=c.torso_weight))
        self.targets = Targets(hands=self._hands_at(self.q_cmd, q), synergy=dict(self.synergy))
        self.status = Status(RUNNING, text, steps[0].name, queued=len(self.queue), object=obj, target=target or "")

    def tick(self) -> Status:
        """One control tick; returns the status."""
        dt = self.config.wbc.dt
        if not self.current and self.queue:
            self._start_next()
        if not self.current:
            self.plant.advance(dt)
            return self.status
        q = self.plant.configuration()
        self.robot.update(q)
        view = self.view
        view.time = self.plant.time
        view.hand_pose = {s: self.robot.placement(f).copy() for s, f in self.robot.spec.grasp_frames.items()}
        view.synergy = dict(self.synergy)
        view.grasped = {s: self.plant.grasped(s) for s in self.robot.spec.grasp_frames}
        contact = getattr(self.plant, "hand_contact", None)
        touch = {s: contact(s) for s in self.robot.spec.grasp_frames} if contact else {}
        view.hand_force = {s: f for s, (f, _) in touch.items()}
        view.hand_hit = {s: name for s, (_, name) in touch.items() if name}
        prim = self.current[0]
        try:
            prim.step(view, self.targets)
        except Exception as e:  # a fault in a primitive fails its command; the executor goes on
            self._finish(FAILED, f"{prim.name}: internal error: {type(e).__name__}: {e}")
            return self.status
        done_steps = self.n_steps - len(self.current)
        if prim.status == FAILED:
            self._finish(FAILED, f"{prim.name}: {prim.reason}")
            return self.status
        if prim.status == DONE:
            self.current.pop(0)
            if not self.current:
                self._finish(DONE, "")
                return self.status
        self.status = Status(
            RUNNING,
            self.command_text,
            f"{prim.name}/{prim.phase}" if prim.status != DONE else self.current[0].name,
            (done_steps + prim.progress) / self.n_steps,
            queued=len(self.queue),
            object=self.grounded[0],
            target=self.grounded[1],
        )
        try:
            self._control()
        except Exception as e:  # e.g. the plant rejected a command: stop there, keep running
            self._finish(FAILED, f"{prim.name}: internal error: {type(e).__name__}: {e}")
        return self.status

    def _finish(self, state: str, reason: str) -> None:
        dropped = len(self.queue) if state == FAILED else 0
        if dropped:
            reason += f" ({dropped} queued command(s) dropped)"
            self.queue.clear()
        self.current = []
        self._report(
            Status(
                state,
                self.command_text,
                progress=1.0 if state == DONE else self.status.progress,
                result="ok" if state == DONE else "failed",
                reason=reason,
                object=self.grounded[0],
                target=self.grounded[1],
            )
        )

    def tasks(self) -> list[Task]:
        """The QP tasks of the current targets.

        Hand targets are shifted by the gap between the model's hand (at the commanded
        configuration) and the measured hand, at most ``hand_feedback_limit``: joint servo lag
        and contact forces then no longer leave the real hand short of its target.
        """
        c = self.config
        self.robot.update(self.q_cmd)
        tasks: list[Task] = []
        active = set(self.current[0].sides) if self.current else set(self.targets.hands)
        for s, pose in self.targets.hands.items():
            frame = self.robot.spec.grasp_frames[s]
            gap = self.robot.placement(frame).translation - self.view.hand_pose[s].translation
            norm = float(np.linalg.norm(gap))
            if norm > c.hand_feedback_limit:
                gap *= c.hand_feedback_limit / norm
            target = pin.SE3(pose.rotation, pose.translation + gap)
            if s in self.targets.free_axis:
                axis, point, direction = self.targets.free_axis[s]
                tasks.append(
                    FramePositionAxisTask(
                        frame,
                        target.act(point),
                        axis,
                        direction,
                        point=point,
                        axis_cost=c.hand_orientation_cost,
                        gain=c.hand_gain,
                        weight=1.0 if s in active else c.idle_hand_weight,
                        max_speed=c.hand_max_speed,
                    )
                )
                continue
            tasks.append(
                FramePoseTask(
                    frame,
                    target,
                    orientation_cost=c.hand_orientation_cost,
                    gain=c.hand_gain,
                    max_speed=c.hand_max_speed,
                    max_angular_speed=c.hand_max_angular_speed,
                    weight=1.0 if s in active else c.idle_hand_weight,
                )
            )
        if self.com_path is not None:
            t0, start, end = self.com_path
            s = min_jerk((self.plant.time - t0) / c.com_shift_time)
            self.com_task.target_xy = (1 - s) * start + s * end
        tasks += [self.posture, *self.balance]
        if self.targets.gaze is not None:
            tasks.append(GazeTask(self.robot.spec.camera_frame, self.targets.gaze, weight=c.gaze_weight))
        return tasks

    def _control(self) -> None:
        sol = self.wbc.solve(self.q_cmd, self.tasks())
        if sol.ok:
            self.q_cmd = self.wbc.integrate(self.q_cmd, sol.v)
        self.synergy.update(self.targets.synergy)
        self.plant.command(self.q_cmd.copy(), dict(self.synergy))
        self.plant.advance(self.config.wbc.dt)


class KinematicPlant:
    """A plant without physics: the configuration is exactly what the controller commands (base
    included), for planning previews and the pure tests.

    Grasp sensing: a hand closed past half-synergy feels an object when the grasp frame origin
    (where a power grasp holds it against the palm) or the pinch point (``PINCH_POINT``, where the
    thumb's and fingers' tips meet on a handle or a rim) is within ``grasp_radius`` (m) of the box
    of one of ``objects`` (the scene as the test knows it).
    """

    def __init__(self, robot: KinematicModel, objects: list[DetectedObject] | None = None, grasp_radius: float = 0.03):
        self.robot = robot
        self.q = robot.neutral_standing()
        self.time = 0.0
        self.objects = list(objects or [])
        self.grasp_radius = grasp_radius
        self.synergy = {s: 0.0 for s in robot.spec.grasp_frames}

    def configuration(self) -> np.ndarray:
        return self.q.copy()

    def command(self, q: np.ndarray, synergy: dict[str, float]) -> None:
        self.q = np.asarray(q, float).copy()
        self.synergy.update(synergy)

    def advance(self, dt: float) -> None:
        self.time += dt

    def grasped(self, side: str) -> bool:
        if self.synergy.get(side, 0.0) < 0.5:
            return False
        self.robot.update(self.q)
        hand = self.robot.placement(self.robot.spec.grasp_frames[side])
        for o in self.objects:
            for point in (hand.translation, hand.act(PINCH_POINT)):
                local = np.asarray(o.rotation).T @ (point - np.asarray(o.position))
                if np.linalg.norm(np.maximum(np.abs(local) - np.asarray(o.extent) / 2, 0.0)) < self.grasp_radius:
                    return True
        return False
