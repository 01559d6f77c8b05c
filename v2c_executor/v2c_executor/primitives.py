"""Motion primitives: one small object per primitive, each a sequence of phases that produce
minimum-jerk, time-parameterised hand targets (and hand synergies) for the whole-body controller,
and report running / done / failed with a reason.

A primitive reads the robot's state and what perception saw (:class:`WorldView`), never the
simulator's ground truth. Poses are world frame, metres and radians; durations seconds.
The hand grasp frame is robot_description's: z out of the palm (approach), x along the fingers,
y the fingers' flexion axis.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from robot_description.catalog import HOLDER_SLOT, UTENSIL_HOLDER
from v2c_vision.core import DetectedObject

RUNNING, DONE, FAILED = "running", "done", "failed"


@dataclass(frozen=True)
class PrimitiveConfig:
    """Motion settings shared by the primitives.

    Attributes:
        speed: average hand speed of a move (m/s); a move lasts distance / speed, at least ``min_move``.
        min_move: shortest move (s).
        settle: time a move may take past its nominal end to come within tolerance (s).
        position_tolerance: hand position error that counts as arrived (m).
        orientation_tolerance: hand orientation error that counts as arrived (rad).
        via_tolerance: position error that counts as arrived at a via pose (pre-grasp, over a
            target, lifted), where only the path matters (m).
        pregrasp: stand-off of the approach pose before a grasp, along the approach axis (m).
        grasp_clearance: gap left between the palm and the object's surface at the grasp pose (m);
            the closing fingers take it up.
        finger_offset: how far the palm centre stays behind the object's centre line along the
            fingers (m), so the object sits at the finger roots where the closing fingers wrap it.
        support_clearance: lowest height of a side grasp frame above the table top (m): half the
            palm's width plus a margin, so the palm never presses on the table.
        lift: height a taken object is lifted (m).
        hand_time: time to close or open a hand (s).
        place_settle: time a placed object is held on its support before the hand opens, so the
            servos' lag closes and it stands there (s).
        grasp_synergy: synergy of a closed grasp (0 open .. 1 closed).
        pinch_synergy: synergy a pinch (:func:`pinch_grasp`, and both hands' rim pinch,
            :func:`bimanual_grasps`) closes to: fully, the thumb and fingers stop on the handle
            (the rim) where they meet (about 0.9 without one).
        pour_angle: tilt of a held container when pouring (rad).
        pour_tilt_time: time to tilt it, and to tilt it back (s); tilted faster, it flung the
            contents out.
        pour_dwell: time the container stays tilted (s).
        pour_height: clearance of the untilted container's bottom above the target's rim before
            it tilts, and how much it rises as it turns back (m).
        pour_lead: how far the container's top centre stays back from over the opening's centre,
            against the way its mouth points once tilted (m): the contents slide out along the
            tilted container and land that much farther out.
        hold_time: how long ``hold`` keeps the object steady (s).
        stir_radius: radius of the circles the tool's tip stirs (m), at most the opening's radius
            less ``stir_margin``; stir_turns circles at stir_period (s) each.
        stir_margin: least room (m) between the circling tip and the container's inside wall.
        stir_depth: height of the stirring tip above the container's inside bottom (m).
        tool_clearance: height (m) of a held tool's tip above a target's top or rim (and above
            whatever stands near its way there) as it travels over it, before it goes down.
        cut_stroke: half length of a sawing stroke (m) along the blade, at most the cut
            object's radius less ``cut_margin``; cut_strokes strokes at cut_period (s) each.
        cut_margin: least distance (m) the blade's tip stays inside the cut object's outline.
        cut_depth: how far the blade's lowest edge goes below the top of what it cuts by the
            last stroke (m): it saws across the top (rigid fruit cannot be cut through in the
            simulation; pressed deeper, it slides away from under the blade).
        push_distance: how far ``push`` moves the object (m).
        approach_retries: how many times a one-handed reach (or take) whose hand stops short of a
            pose on its way to the grasp, or of the grasp, tries again from where it stopped
            (:meth:`Reach.recover`), and a one-handed take whose hand closed on nothing tries
            again from its pre-grasp stand-off (:meth:`Take.recover`), all told.
        retry_turn: least angle (rad) between a retried approach and every approach that stopped
            or closed on nothing.
        min_clearance: least clearance (m; negative: overlap) between the region a hand sweeps on
            its best approach (:data:`HAND_FOOTPRINT`, drawn with a margin) and the other objects'
            footprints (:func:`footprint_distance`) for a grasp to be tried; below it the primitive
            fails before moving. Overlaps up to about 1 cm were grasped without touching; 3.5 cm
            ran the palm into the neighbour.
        collision_force: contact force on a hand (from anything but the object it holds) that
            stops a via move (a path through free space: above, pre-grasp, lift, over a target,
            withdraw) as a collision (N): pressing on with the arm's effort tipped the robot.
    """

    speed: float = 0.25
    min_move: float = 0.8
    settle: float = 1.0
    position_tolerance: float = 0.02
    orientation_tolerance: float = 0.25
    via_tolerance: float = 0.05
    pregrasp: float = 0.10
    grasp_clearance: float = 0.0
    finger_offset: float = 0.006
    support_clearance: float = 0.05
    lift: float = 0.10
    hand_time: float = 0.6
    place_settle: float = 0.4
    grasp_synergy: float = 0.9
    pinch_synergy: float = 1.0
    pour_angle: float = 1.9
    pour_tilt_time: float = 3.0
    pour_dwell: float = 2.0
    pour_height: float = 0.03
    pour_lead: float = 0.05
    hold_time: float = 2.0
    stir_radius: float = 0.025
    stir_margin: float = 0.03
    stir_depth: float = 0.025
    stir_turns: int = 3
    stir_period: float = 1.5
    tool_clearance: float = 0.03
    cut_stroke: float = 0.03
    cut_strokes: int = 3
    cut_margin: float = 0.01
    cut_period: float = 1.5
    cut_depth: float = 0.002
    push_distance: float = 0.08
    approach_retries: int = 2
    retry_turn: float = float(np.radians(20.0))
    min_clearance: float = -0.02
    collision_force: float = 40.0


@dataclass
class Held:
    """An object in a hand: its name, its pose in the grasp frame (fixed while held), where it
    stood when taken (world, m; ``place`` without target puts it back there) and, for a tool,
    its working tip in the grasp frame (m; the spoon head's or the blade's far end; ``None``:
    the object's origin stands for it)."""

    name: str
    hand_to_object: pin.SE3
    taken_at: np.ndarray
    tip: np.ndarray | None = None

    @property
    def working_point(self) -> np.ndarray:
        """The point of the held object that does its work (grasp frame, m)."""
        return self.hand_to_object.translation if self.tip is None else self.tip


@dataclass
class WorldView:
    """What a primitive may read: hand poses of the robot, perceived objects, held objects.

    Attributes:
        time: controller time (s).
        hand_pose: side → current grasp frame pose (world).
        home_pose: side → grasp frame pose at the home posture (world).
        objects: name → latest perceived object.
        held: side → held object (absent when the hand is empty).
        synergy: side → current hand synergy command.
        grasped: side → whether the hand senses an object between its fingers.
        hand_force: side → contact force on the hand from anything but what it holds (N; empty
            when the plant cannot sense it).
        hand_hit: side → name of what presses hardest on the hand (absent when nothing does or
            the plant cannot tell).
    """

    time: float
    hand_pose: dict[str, pin.SE3]
    home_pose: dict[str, pin.SE3]
    objects: Mapping[str, DetectedObject]
    held: dict[str, Held] = field(default_factory=dict)
    synergy: dict[str, float] = field(default_factory=dict)
    grasped: dict[str, bool] = field(default_factory=dict)
    hand_force: dict[str, float] = field(default_factory=dict)
    hand_hit: dict[str, str] = field(default_factory=dict)


@dataclass
class Targets:
    """One tick's output: hand pose targets, hand synergies, a gaze point (world, m), and the
    hands whose target is a point's position and one axis direction only: side → (body axis and
    point in the hand frame, the axis's world direction); the hand's turn about that axis through
    the point is the controller's to choose."""

    hands: dict[str, pin.SE3] = field(default_factory=dict)
    synergy: dict[str, float] = field(default_factory=dict)
    gaze: np.ndarray | None = None
    free_axis: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)


def min_jerk(tau: float) -> float:
    """Minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ for τ clipped to [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return min(t**3 * (10 - 15 * t + 6 * t * t), 1.0)  # rounding can put it a hair above 1


def interpolate(a: pin.SE3, b: pin.SE3, s: float) -> pin.SE3:
    """Pose a fraction s of the way from a to b (straight line, geodesic rotation)."""
    rot = a.rotation @ pin.exp3(s * pin.log3(a.rotation.T @ b.rotation))
    return pin.SE3(rot, (1 - s) * a.translation + s * b.translation)


def interpolate_about(a: pin.SE3, b: pin.SE3, pivot: np.ndarray, s: float) -> pin.SE3:
    """Pose a fraction s of the way from a to b turning about a fixed world point ``pivot`` (m):
    what the hand holds turns about that point (a container about its rim) instead of swinging
    along the chord. Any part of b's position that the rotation about ``pivot`` does not explain
    is added in proportion, so s = 1 gives b."""
    turn = b.rotation @ a.rotation.T
    part = pin.exp3(s * pin.log3(turn))
    arm = a.translation - pivot
    residual = b.translation - (pivot + turn @ arm)
    return pin.SE3(part @ a.rotation, pivot + part @ arm + s * residual)


def pose_error(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    """(position distance (m), rotation angle (rad)) between two poses."""
    return float(np.linalg.norm(a.translation - b.translation)), float(
        np.linalg.norm(pin.log3(a.rotation.T @ b.rotation))
    )


class PrimitiveFailed(Exception):
    """A phase found the primitive cannot go on; the message is the reason."""


class Unreachable(PrimitiveFailed):
    """A move's hand stopped short of its pose (a joint at its limit, the balance limit)."""


class EmptyGrasp(PrimitiveFailed):
    """A hand closed on its grasp and feels nothing between its fingers."""


Goal = Callable[[WorldView], dict[str, pin.SE3]]
"""Computes a phase's end poses (side → grasp frame pose) when the phase starts."""


class Phase:
    """One step of a primitive. ``begin`` is called once, then ``update`` every tick until it
    returns True (finished); it raises :class:`PrimitiveFailed` when the step cannot succeed."""

    label = "phase"
    duration = 0.0

    def begin(self, view: WorldView, targets: Targets) -> None:
        self.t0 = view.time

    def update(self, view: WorldView, targets: Targets) -> bool:
        raise NotImplementedError


class Move(Phase):
    """Move hands from where they are to goal poses along minimum-jerk paths, then wait (up to
    ``settle``) until they are within tolerance; fail with the remaining distance otherwise.
    A guarded move (by default a via move, through free space) fails as a collision as soon as
    a moving hand feels more than ``collision_force``. With a ``pivot`` (world point, m) the hands
    turn about it (:func:`interpolate_about`) instead of moving along straight lines. With a
    ``free_axis`` and ``free_point`` (hand frame: e.g. a held container's up axis and centre)
    only that point's position and that axis's world direction are held to the path: the
    controller picks the hands' turn about the axis through the point, so an arm reaching across
    the body can settle where its joints are comfortable (the pose target then follows the
    measured orientation, for the next phase to start from)."""

    def __init__(
        self,
        label: str,
        goal: Goal,
        config: PrimitiveConfig,
        duration: float | None = None,
        via: bool = False,
        guard: bool | None = None,
        pivot: np.ndarray | None = None,
        free_axis: np.ndarray | None = None,
        free_point: np.ndarray | None = None,
    ) -> None:
        self.label = label
        self.goal = goal
        self.config = config
        self.fixed_duration = duration
        self.tolerance = config.via_tolerance if via else config.position_tolerance
        self.guard = via if guard is None else guard
        self.pivot = None if pivot is None else np.asarray(pivot, float)
        self.free_axis = None if free_axis is None else np.asarray(free_axis, float) / np.linalg.norm(free_axis)
        self.free_point = np.zeros(3) if free_point is None else np.asarray(free_point, float)

    def begin(self, view: WorldView, targets: Targets) -> None:
        super().begin(view, targets)
        self.ends = self.goal(view)
        self.starts = {s: targets.hands.get(s, view.hand_pose[s]).copy() for s in self.ends}
        for s in self.ends:
            targets.free_axis.pop(s, None)
        far = max(pose_error(self.starts[s], self.ends[s])[0] for s in self.ends)
        self.duration = self.fixed_duration or max(self.config.min_move, far / self.config.speed)

    def update(self, view: WorldView, targets: Targets) -> bool:
        t = view.time - self.t0
        if self.guard:
            hit = {s: f for s, f in view.hand_force.items() if s in self.ends and f > self.config.collision_force}
            if hit:
                side, f = max(hit.items(), key=lambda kv: kv[1])
                what = f"the {view.hand_hit[side]}" if side in view.hand_hit else "something"
                raise PrimitiveFailed(
                    f"collision: the {side} hand ran into {what} ({f:.0f} N) on its {self.label} move"
                )
        s = min_jerk(t / self.duration)
        for side, end in self.ends.items():
            start = self.starts[side]
            pose = interpolate(start, end, s) if self.pivot is None else interpolate_about(start, end, self.pivot, s)
            if self.free_axis is not None:
                point, now = pose.act(self.free_point), view.hand_pose[side].rotation
                targets.free_axis[side] = (self.free_axis, self.free_point, pose.rotation @ self.free_axis)
                pose = pin.SE3(now, point - now @ self.free_point)
            targets.hands[side] = pose
        if t < self.duration:
            return False
        errors = {side: self._error(view.hand_pose[side], end) for side, end in self.ends.items()}
        c = self.config
        if all(p <= self.tolerance and r <= c.orientation_tolerance for p, r in errors.values()):
            return True
        if t > self.duration + c.settle:
            side, (p, r) = max(errors.items(), key=lambda kv: kv[1][0])
            raise Unreachable(
                f"target unreachable: {side} hand stopped {p:.3f} m / {np.degrees(r):.0f} deg from its {self.label} pose"
            )
        return False

    def _error(self, now: pin.SE3, end: pin.SE3) -> tuple[float, float]:
        """(position error (m), orientation error (rad)): of the free point and the free axis's
        direction only when the turn about that axis is free."""
        if self.free_axis is None:
            return pose_error(now, end)
        cos = float(np.clip((now.rotation @ self.free_axis) @ (end.rotation @ self.free_axis), -1.0, 1.0))
        return float(np.linalg.norm(now.act(self.free_point) - end.act(self.free_point))), float(np.arccos(cos))


class Path(Phase):
    """Hands follow a time-parameterised path (side → pose at t) for a fixed duration."""

    def __init__(self, label: str, path: Callable[[WorldView, float], dict[str, pin.SE3]], duration: float) -> None:
        self.label = label
        self.path = path
        self.duration = duration

    def begin(self, view: WorldView, targets: Targets) -> None:
        super().begin(view, targets)
        self.origin = {s: p.copy() for s, p in targets.hands.items()}

    def update(self, view: WorldView, targets: Targets) -> bool:
        t = view.time - self.t0
        targets.hands.update(self.path(view, min(t, self.duration)))
        return t >= self.duration


class Hand(Phase):
    """Open or close hands to a synergy over ``duration``; optionally require the object in hand after closing."""

    def __init__(self, label: str, synergy: dict[str, float], duration: float, check_grasp: bool = False) -> None:
        self.label = label
        self.target = synergy
        self.duration = duration
        self.check_grasp = check_grasp

    def begin(self, view: WorldView, targets: Targets) -> None:
        super().begin(view, targets)
        self.start = {s: targets.synergy.get(s, view.synergy.get(s, 0.0)) for s in self.target}

    def update(self, view: WorldView, targets: Targets) -> bool:
        t = view.time - self.t0
        s = min_jerk(t / self.duration)
        for side, goal in self.target.items():  # clipped: rounding must not leave [0, 1]
            targets.synergy[side] = min(max((1 - s) * self.start[side] + s * goal, 0.0), 1.0)
        if t < self.duration:
            return False
        if self.check_grasp:
            empty = [side for side in self.target if not view.grasped.get(side, False)]
            if empty:
                raise EmptyGrasp(f"grasp failed: nothing between the {' and '.join(empty)} hand's fingers")
        return True


class Wait(Phase):
    """Keep the current targets for ``duration``."""

    def __init__(self, label: str, duration: float) -> None:
        self.label = label
        self.duration = duration

    def update(self, view: WorldView, targets: Targets) -> bool:
        return view.time - self.t0 >= self.duration


# ---------------------------------------------------------------------------------------------
# grasp geometry from perception


NATURAL_APPROACH = {
    "right": np.array([0.5, 1.0, 0.0]) / np.sqrt(1.25),
    "left": np.array([0.5, -1.0, 0.0]) / np.sqrt(1.25),
}
"""Preferred horizontal approach direction of each hand (world, robot facing +x): mostly toward
the body's middle and a little forward, as the hands are held at the home posture (palms facing
inward), so the palm meets the object from its outer side with the forearm behind it."""


HANDLE_AVOID = np.radians(75.0)
"""How far (rad) a side grasp of a vessel with a handle may turn its approach away from the hand's
natural direction to keep the handle clear of the palm, thumb and fingers."""


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    return v / (np.linalg.norm(v) + 1e-12)


APPROACH_TURN = np.radians(50.0)
"""How far (rad) a side grasp of a round object may turn its approach away from the hand's natural
direction to keep the hand clear of other objects (and a cup's handle clear of the hand)."""
WIDE_TURN = np.radians(120.0)
"""How far (rad) a side grasp may turn its approach when every approach within :data:`APPROACH_TURN`
sweeps the hand into a neighbour (:func:`grasp_candidates`): the hand then comes round to the
object's far side or its near side. (Watch-and-act seeds 7,000,036, 038 and 058: an egg beside a
spatula, an egg beside a bowl, an orange beside an apple, every approach within 50° 2.9, 2.1 and
2.9 cm into the neighbour; taken from 100°, 100° and 90° round.) Not a standing tool's handle
(:func:`pinched`): come round a spoon in its holder, a left hand stopped 4.4 cm short of the pinch
and a sole slid 1.8 cm (stir seed 4049)."""
APPROACH_STEP = np.radians(10.0)
"""Angle (rad) between neighbouring approaches of a round object's side grasp."""
HAND_FOOTPRINT = np.array(
    [(x, z) for x in (-0.14, -0.1, -0.06, -0.02, 0.02, 0.06, 0.1, 0.13) for z in (-0.14, -0.12, -0.08, -0.04, 0.0)]
    + [(x, z) for x in (0.06, 0.1, 0.13) for z in (0.04, 0.08)]
)
"""Points (grasp x = along the fingers, grasp z = approach; m) of the region the hand and wrist
sweep from the pre-grasp pose (the palm's back 3.5 cm behind it: the row at -0.14, added after a
left hand's palm came down on a bottle behind it, seed 4018) to the grasp pose and while closing,
in the grasp frame."""
UNDER_HAND = (HAND_FOOTPRINT[:, 0] >= -0.06) & (HAND_FOOTPRINT[:, 1] <= -0.12)
"""Which points of :data:`HAND_FOOTPRINT` the hand covers at the pre-grasp pose, palm and open
fingers, which it comes straight down onto: what stands under them is hit, however little it
overlaps."""
PALM_MARGIN = 0.02
"""A neighbour's clearance from :data:`UNDER_HAND` counts this much (m) less than from the rest
of :data:`HAND_FOOTPRINT`: the overlap :attr:`PrimitiveConfig.min_clearance` lets the hand's
sweep to the grasp make is none under the hand coming down (palms came down on a distractor block
0.2 and 1.3 cm into its footprint, 393 N and 392 N: watch-and-act seed 7,000,005, primitives reach
seed 4001; open fingertips on a butter box 1.5 cm in, 270 N: reach seed 4047)."""
CLEARANCE_WANTED = 0.02
"""Clearance (m) from other objects beyond which a grasp approach is not preferred for more."""
GRASP_RAISE = 0.04
"""How much higher (m) than its grasp region's centre a side grasp may close to pass over a low
neighbour (a reach judged on the catalog grasp frame, within 3 cm, then counts a miss)."""
LOWEST_FINGER = 0.045
"""Depth (m) of the hand below a side grasp frame (half the palm's width, and a margin): objects
whose top is lower do not stand in the hand's way."""
GRASP_TOP_MARGIN = 0.025
"""A raised side grasp keeps the palm's centre at least this far (m) below the object's top."""


def _grasp_region(obj: DetectedObject) -> tuple[np.ndarray, np.ndarray, bool]:
    """(centre, extent, vessel): what a side grasp closes on. The largest wrap-grasp (``w-grasp``)
    region; for a round vessel without one (a cup: its ``grasp`` region is a handle, too thin and
    too far out for the hand to close on) the body itself; else the largest ``grasp`` region; else
    the whole object."""
    wrap = obj.parts_of("w-grasp")
    vessel = obj.shape in ("cylinder", "sphere") and not wrap and bool(obj.parts_of("contain"))
    parts = wrap or ([] if vessel else obj.parts_of("grasp"))
    if parts:
        part = max(parts, key=lambda p: p.pixel_count)
        return np.asarray(part.position, float), np.asarray(part.extent, float), vessel
    return np.asarray(obj.position, float), np.asarray(obj.extent, float), vessel


def grasp_approaches(obj: DetectedObject, side: str, turn: float = APPROACH_TURN) -> list[tuple[np.ndarray, float]]:
    """Candidate horizontal approach directions of a side grasp, each with a preference (higher is
    better): for round objects every :data:`APPROACH_STEP` within ``turn`` (rad) of the hand's natural
    direction (:data:`NATURAL_APPROACH`), preferring it, and for a cup the direction that puts
    its handle farthest from the palm; for boxes the horizontal face normals within
    ``turn`` of it, preferring the closest (the closest alone when none is). A
    standing tool's handle (:func:`pinched`) is approached as a round object is."""
    natural = NATURAL_APPROACH[side]
    rot = np.asarray(obj.rotation, float)
    if obj.shape in ("cylinder", "sphere") or pinched(obj):
        handles = obj.parts_of("grasp")
        _, _, vessel = _grasp_region(obj)
        handle = None
        if vessel and handles:
            handle = _horizontal(np.asarray(max(handles, key=lambda p: p.pixel_count).position) - obj.position)
        out = []
        for a in np.linspace(-turn, turn, 2 * round(turn / APPROACH_STEP) + 1):
            z = pin.exp3(np.array([0.0, 0.0, a])) @ natural
            pref = 0.02 * float(z @ natural) + (0.05 * float(z @ handle) if handle is not None else 0.0)
            out.append((z, pref))
        return out
    faces = [_horizontal(sign * rot[:, k]) for k in range(3) for sign in (1.0, -1.0) if abs(rot[2, k]) < 0.5]
    if not faces:
        return [(natural, 0.0)]
    turn_cos = np.cos(turn)
    near = [(f, 0.02 * float(f @ natural)) for f in faces if float(f @ natural) >= turn_cos]
    return near or [(max(faces, key=lambda f: float(f @ natural)), 0.0)]


def grasp_pose(obj: DetectedObject, side: str, approach: np.ndarray | None = None) -> pin.SE3:
    """Side-grasp frame pose (world) for one hand on a perceived object.

    The palm faces the grasp region (:func:`_grasp_region`) along ``approach`` (horizontal; by
    default the most preferred of :func:`grasp_approaches`) and sits on its surface: the region's
    centre moved back along the approach by the object's radius (round: its smaller horizontal
    extent, as a handle lengthens the other) or half depth (box). The flexion axis y is vertical,
    down for the right hand and up for the left (the hands mirror each other); the fingers point
    forward, the thumb back.
    """
    rot = np.asarray(obj.rotation, float)
    centre, extent, _ = _grasp_region(obj)
    z = approach if approach is not None else max(grasp_approaches(obj, side), key=lambda c: c[1])[0]
    z = _horizontal(np.asarray(z, float))
    if obj.shape in ("cylinder", "sphere"):
        horizontal = [float(extent[k]) for k in range(3) if abs(rot[2, k]) < 0.5] or [float(extent[0])]
        depth = 0.5 * min(horizontal)
    else:
        depth = 0.5 * float(np.abs(rot.T @ z) @ extent)
    y = np.array([0.0, 0.0, -1.0 if side == "right" else 1.0])
    x = np.cross(y, z)
    return pin.SE3(np.column_stack([x, y, z]), centre - depth * z)


PINCH_POINT = np.array([0.02, 0.0, 0.052])
"""Where the thumb's tip meets the fingers' tips as the hand closes (grasp frame, m: 20 mm along
the fingers, 52 mm out of the palm): a thin handle held there is pinched between them, at
synergy 0.7–0.75 (spoon and knife handles, 8–22 mm, either way round; at 47 mm a floating knife
handle was knocked away, at 35–40 mm the palm pushes it). A power grasp leaves 17 mm between the closed fingers and the palm, too loose for
a spoon's 8–14 mm handle."""
PINCH_WIDTH = 0.04
"""Largest horizontal extent (m) of a standing object whose handle is pinched (a tool standing
in a holder, seen from the side: its handle and the part of its head above the holder)."""
PINCH_ABOVE = 0.25
"""A handle is pinched this share of its seen length above its centre: the hand's lower fingers
then stay over the holder's top (at the centre of a spoon's handle they were 3 mm above it)."""
PINCH_UPRIGHT = np.cos(np.radians(30.0))
"""A standing tool's long axis is within 30° of vertical (cosine)."""
PINCH_ELONGATION = 2.0
"""A standing tool is seen at least this many times as tall as it is wide (an egg, 4 cm round and
a little taller, is not one)."""


def pinched(obj: DetectedObject) -> bool:
    """True for a tool standing up (its long axis within 30° of vertical, :data:`PINCH_ELONGATION`
    times its horizontal extents, which are at most :data:`PINCH_WIDTH`) whose handle the vision
    core reports as a ``grasp`` part: a hand pinches that handle (:func:`pinch_grasp`)."""
    ext = np.asarray(obj.extent, float)
    upright = float(obj.rotation[2, 2]) >= PINCH_UPRIGHT and ext[2] >= PINCH_ELONGATION * ext[:2].max()
    return bool(obj.parts_of("grasp")) and upright and float(ext[:2].max()) <= PINCH_WIDTH


def pinch_grasp(obj: DetectedObject, side: str, approach: np.ndarray) -> pin.SE3:
    """Grasp frame pose (world) that pinches a standing tool's handle (:func:`pinched`) between
    the thumb and the fingers: the point of its axis :data:`PINCH_ABOVE` of the handle's (its
    ``grasp`` part's) seen length above the handle's centre at :data:`PINCH_POINT`,
    the flexion axis y along the handle's axis (down for the right hand, up for the left, as a
    side grasp), the palm facing it along ``approach`` (made perpendicular to the axis)."""
    handle = max(obj.parts_of("grasp"), key=lambda p: p.pixel_count)
    axis = np.asarray(obj.rotation[:, 2], float)
    y = -axis if side == "right" else axis
    z = np.asarray(approach, float) - float(np.asarray(approach) @ axis) * axis
    z = z / np.linalg.norm(z)
    x = np.cross(y, z)
    rot = np.column_stack([x, y, z])
    point = np.asarray(handle.position, float) + PINCH_ABOVE * float(handle.extent[2]) * axis
    return pin.SE3(rot, point - rot @ PINCH_POINT)


def tool_tip(obj: DetectedObject, objects: Mapping[str, DetectedObject]) -> np.ndarray | None:
    """World point (m) of a standing tool's lower end, hidden in the utensil holder it stands in:
    its axis followed down from what the camera sees of it to the slot's bottom (the holder's
    seen top less the slot's depth, ``robot_description.catalog.HOLDER_SLOT``). ``None`` when no
    holder is seen under it."""
    axis = np.asarray(obj.rotation[:, 2], float)
    low = np.asarray(obj.position, float) - axis * float(obj.extent[2]) / 2
    holder = objects.get(UTENSIL_HOLDER.name)
    if holder is None or float(np.linalg.norm(np.asarray(holder.position)[:2] - low[:2])) > PINCH_WIDTH:
        return None
    bottom = float(top(holder)[2]) - HOLDER_SLOT[2]
    return low + axis * (bottom - float(low[2])) / float(axis[2])


FOOTPRINT_MARGIN = 0.015
"""Margin (m) added all round a round object's seen outline (:func:`footprint_distance`) for the
error of its fitted circle: as generous as the circle through a 7 cm object's corners that the
grasp clearances (:attr:`PrimitiveConfig.min_clearance`) were first measured against, but no
longer growing with the object (that circle put a pan's handle-side corners 13 cm out from its
rim, and an egg 15 cm from the rim was refused: every approach swept through the pan, watch-and-act
seed 7,000,000)."""
BOX_MARGIN = 0.005
"""Margin (m) added all round a box's shadow: its fitted faces are where the camera sees them
(:mod:`v2c_vision.core`), and at its corners the circle the clearances were first measured
against had none."""
ROUND_BODY_RATIO = 1.15
"""A round object without a ``contain`` region that is seen this much longer one way than the
other has something sticking out of its body where no region says (its footprint is then the
circle through the corners of its seen extents)."""


def _box_distance(points: np.ndarray, centre: np.ndarray, rot: np.ndarray, extent: np.ndarray) -> np.ndarray:
    """Signed horizontal distance (m; negative inside) from world points ``points`` (N, 2) to the
    shadow of a box (``centre`` (3,), axes the columns of ``rot``, sizes ``extent`` along them) on
    the table: the rectangle along the box's two most horizontal axes that holds its corners."""
    up = int(np.argmax(np.abs(rot[2, :])))
    axes = [_horizontal(rot[:, k])[:2] for k in range(3) if k != up]
    half = np.array([0.5 * float(np.abs(rot[:2, :].T @ a) @ extent) for a in axes])
    q = np.abs((points - np.asarray(centre, float)[:2]) @ np.array(axes).T) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def footprint_distance(points: np.ndarray, obj: DetectedObject) -> np.ndarray:
    """Horizontal distance (m; negative inside) from world points ``points`` (N, 2) to an object's
    footprint: its seen outline on the table, :data:`BOX_MARGIN` (a box) or
    :data:`FOOTPRINT_MARGIN` (a round object) wider all round.

    The outline of a box is its shadow (:func:`_box_distance`). A cylinder (its axis the one
    closest to world up, see :mod:`v2c_vision.core`) or a sphere is its body's circle, its smaller
    horizontal extent across (a handle lengthens the other), centred on its ``contain`` region if
    it has one, with the box of each other region (a pan's or a cup's handle, along the object's
    axes) added. A round object
    seen :data:`ROUND_BODY_RATIO` longer one way with no ``contain`` region to centre its body on
    (a bottle lying down, a jug whose handle is not seen as a region) is the circle through the
    corners of its seen extents."""
    points = np.asarray(points, float)
    rot, extent = np.asarray(obj.rotation, float), np.asarray(obj.extent, float)
    centre = np.asarray(obj.position, float)
    if obj.shape not in ("cylinder", "sphere"):
        return _box_distance(points, centre, rot, extent) - BOX_MARGIN
    across = sorted(float(extent[k]) for k in range(2))
    contain = obj.parts_of("contain")
    if not contain and across[1] > ROUND_BODY_RATIO * across[0]:
        radius = 0.5 * float(np.hypot(*across))
        return np.linalg.norm(points - centre[:2], axis=1) - radius - FOOTPRINT_MARGIN
    body = np.asarray(max(contain, key=lambda p: p.pixel_count).position if contain else centre, float)
    dist = np.linalg.norm(points - body[:2], axis=1) - 0.5 * across[0]
    for part in obj.parts:
        if part.affordance != "contain":
            dist = np.minimum(dist, _box_distance(points, part.position, rot, np.asarray(part.extent, float)))
    return dist - FOOTPRINT_MARGIN


def hand_clearance(grasp: pin.SE3, others: list[DetectedObject]) -> float:
    """Smallest horizontal distance (m; negative: overlap) between the region a hand sweeps to
    ``grasp`` (:data:`HAND_FOOTPRINT`; under the hand at the pre-grasp pose, :data:`UNDER_HAND`,
    :data:`PALM_MARGIN` less) and the footprints (:func:`footprint_distance`) of ``others`` that
    rise above the lowest finger (inf without any)."""
    pts = grasp.translation[:2] + HAND_FOOTPRINT @ np.vstack([grasp.rotation[:2, 0], grasp.rotation[:2, 2]])
    best = np.inf
    for o in others:
        if float(top(o)[2]) < grasp.translation[2] - LOWEST_FINGER:
            continue
        d = footprint_distance(pts, o)
        best = min(best, float(np.min(d)), float(np.min(d[UNDER_HAND])) - PALM_MARGIN)
    return best


RISE_MIN = 0.01
"""A hand that must travel over an object's top and is more than this (m) below the travel height
rises straight up to it before it moves sideways."""
HAND_REACH = 0.08
"""Horizontal distance (m) around a hand's grasp frame that its palm and fingers occupy on a move."""


def path_blocker_top(
    start: np.ndarray, end: np.ndarray, others: list[DetectedObject], samples: int = 25
) -> float | None:
    """Highest top (m, world z) among ``others`` that the hand would run into on a straight move
    from ``start`` to ``end`` (grasp frame positions): objects whose footprint comes within
    :data:`HAND_REACH` of the path where the path is less than :data:`LOWEST_FINGER` above their
    top. ``None`` when the path is clear."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    path = (1.0 - s) * np.asarray(start, float) + s * np.asarray(end, float)
    worst = None
    for o in others:
        t = float(top(o)[2])
        near = footprint_distance(path[:, :2], o) < HAND_REACH
        if np.any(near & (path[:, 2] - LOWEST_FINGER < t)):
            worst = t if worst is None else max(worst, t)
    return worst


def _scored_grasps(
    obj: DetectedObject,
    side: str,
    approaches: list[tuple[np.ndarray, float]],
    others: list[DetectedObject],
    floor: float,
) -> list[tuple[float, float, pin.SE3]]:
    """(score, clearance (m), grasp) of the side grasp along each of ``approaches`` (see
    :func:`grasp_candidates`: the pinch of a standing tool, else the lowest of the clearest
    heights from ``floor`` up to :data:`GRASP_RAISE` higher)."""
    scored = []
    highest = float(top(obj)[2]) - GRASP_TOP_MARGIN
    # the heights at which the palm passes just over a neighbour's top (see hand_clearance)
    over = sorted(float(top(o)[2]) + LOWEST_FINGER + 1e-3 for o in others)
    for z, pref in approaches:
        if pinched(obj):  # the handle at the pinch point: no other height
            g = pinch_grasp(obj, side, z)
            clearance = hand_clearance(g, others)
            scored.append((min(clearance, CLEARANCE_WANTED) + pref, clearance, g))
            continue
        base = grasp_pose(obj, side, z)
        low = max(float(base.translation[2]), floor)
        heights = [low, *(h for h in over if low < h <= min(highest, low + GRASP_RAISE))]
        tried = []
        for h in heights:
            g = pin.SE3(base.rotation, np.array([base.translation[0], base.translation[1], h]))
            tried.append((hand_clearance(g, others), g))
            if tried[-1][0] >= CLEARANCE_WANTED:
                break
        best = max(min(c, CLEARANCE_WANTED) for c, _ in tried)  # the lowest height that is as clear
        clearance, g = next((c, g) for c, g in tried if min(c, CLEARANCE_WANTED) == best)
        scored.append((min(clearance, CLEARANCE_WANTED) + pref, clearance, g))
    return scored


def grasp_candidates(
    obj: DetectedObject,
    side: str,
    objects: Mapping[str, DetectedObject],
    floor: float,
    min_clearance: float = -np.inf,
) -> list[pin.SE3]:
    """Side grasps, best first: the side grasp (a pinch for a standing tool, :func:`pinch_grasp`) among
    :func:`grasp_approaches` whose swept hand region keeps clearest of the other perceived objects (up to :data:`CLEARANCE_WANTED`; then the most preferred), among those
    at least ``min_clearance`` clear, its frame raised to at least ``floor`` (m, world z).

    An approach whose hand would sweep close to a low neighbour (under :data:`CLEARANCE_WANTED`)
    is tried again just high enough for the hand to pass above that neighbour's top, up to
    :data:`GRASP_RAISE` higher, as long as the palm's centre stays :data:`GRASP_TOP_MARGIN` below
    the object's top; the lowest of the clearest heights wins. (Pour seed 4009: the palm, 1.8 cm
    into a butter box's footprint, ran onto its top; 3.3 cm higher it passes over it.) The other
    approaches at least ``min_clearance`` clear follow, in the same order. When none within
    :data:`APPROACH_TURN` of the hand's natural direction is, those turned up to
    :data:`WIDE_TURN` are scored the same way (not for a standing tool's handle).

    Raises:
        PrimitiveFailed: every approach sweeps the hand closer than ``min_clearance`` (m; negative:
            an overlap) to another object, which the hand would run into; the reason names it.
    """
    others = [o for n, o in objects.items() if n not in (obj.name, "table")]
    near = grasp_approaches(obj, side)
    scored = _scored_grasps(obj, side, near, others, floor)
    clear = [sg for sg in scored if sg[1] >= min_clearance]
    if not clear and not pinched(obj):  # come round the object: the approaches beyond the natural turn
        wide = [
            (z, p) for z, p in grasp_approaches(obj, side, WIDE_TURN) if all(float(z @ n) < 1 - 1e-9 for n, _ in near)
        ]
        scored += _scored_grasps(obj, side, wide, others, floor)
        clear = [sg for sg in scored if sg[1] >= min_clearance]
    if not clear:
        _, clearance, grasp = max(scored, key=lambda sg: sg[1])
        blocker = min(others, key=lambda o: hand_clearance(grasp, [o]))
        raise PrimitiveFailed(
            f"blocked: every {side} hand approach to the {obj.name} sweeps through the {blocker.name} "
            f"({-clearance:.3f} m overlap)"
        )
    return [g for _, _, g in sorted(clear, key=lambda sg: -sg[0])]


RIM_TILT = np.radians(20.0)
"""How far (rad) a rim pinch (:func:`bimanual_grasps`) tips the fingers down from horizontal: the
thumb's swing out of the palm, which dips 4 cm below the pinch point with the palm flat, then
stays above the table beside a 2 cm plate (closing tried on a tray's, a plate's and a bowl's rim
at 0°–50°: 20°–35° pinched each rim without touching the table or the tray's bottom)."""
RIM_INSET = 0.006
"""How far (m) inside the object's outer edge a rim pinch takes the rim's middle: its walls are
8–15 mm thick (the pinch held with the point 5 mm either way)."""
RIM_DEPTH = 0.006
"""How far (m) below the object's top a rim pinch holds its rim (5–10 mm held; a plate's rim is
10 mm high)."""
RIM_CORNER = 0.055
"""Least distance (m) along a box's rim from a rim pinch to the rim's outer end: the outer
fingers' edges stand 3.4 cm either way of the pinch along the rim, and the 1 cm thick rim across
the corner stays 1.2 cm beyond them."""
RIM_BACK = np.radians(40.0)
"""How far (rad) round the rim of a round object (a bowl, a plate), from its left and right sides
towards the robot, the two hands pinch it: 5–7 cm nearer the body than its sides, the forearms
behind the hands."""
ROUND_RATIO = 0.9
"""A low object whose horizontal extents are this close (smaller / larger) is round (a plate is
seen as a box)."""


def bimanual_grasps(obj: DetectedObject) -> dict[str, pin.SE3]:
    """Grasp frame poses (world) for both hands holding a rimmed object (a tray, a plate, a bowl)
    by its rims on its left and right sides, as near the robot (least world x) as they go: the
    centre of mass may not leave the soles' support, and two arms reaching 0.61 m forward low
    over the table brought it there (a plate at 0.65 m, seed 4008). A round object is pinched
    :data:`RIM_BACK` round from its left and right sides towards the robot; a box on the rims
    across its horizontal axis closest to world y, each pinch at its rim's end nearest the robot,
    :data:`RIM_CORNER` short of it.

    Each hand pinches its rim from above: the rim runs along the flexion axis y, the fingers
    point inward over it (towards the object's centre), tipped down :data:`RIM_TILT`, the thumb
    stays outside, and :data:`PINCH_POINT`, where the thumb's and fingers' tips meet, sits on the
    rim's middle, :data:`RIM_INSET` inside the object's edge and :data:`RIM_DEPTH` below its top.
    (From the side, a palm centred on a 2–4 cm high tray's or plate's rim, clamped clear of the
    table, rose above it, and fingers closing along a straight rim touch it on one side only:
    seed 4000's hands closed on nothing.)
    """
    rot, extent = np.asarray(obj.rotation, float), np.asarray(obj.extent, float)
    centre = np.asarray(obj.position, float)
    wide = sorted(float(extent[j]) for j in range(2))
    round_ = obj.shape in ("cylinder", "sphere") or wide[0] >= ROUND_RATIO * wide[1]
    k = int(np.argmax(np.abs(rot[1, :2])))  # the horizontal object axis closest to world y
    lateral = _horizontal(rot[:, k] * np.sign(rot[1, k]))
    along = np.cross([0.0, 0.0, 1.0], lateral)
    run = max(float(extent[1 - k]) / 2 - RIM_CORNER, 0.0)
    up = np.array([0.0, 0.0, 1.0])
    c, s = np.cos(RIM_TILT), np.sin(RIM_TILT)
    out = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        if round_:
            outward = np.array([-np.sin(RIM_BACK), sign * np.cos(RIM_BACK), 0.0])
            rim = centre + (0.25 * sum(wide) - RIM_INSET) * outward
        else:
            outward = sign * lateral
            rim = centre + (float(extent[k]) / 2 - RIM_INSET) * outward - run * np.sign(along[0]) * along
        x = -c * outward - s * up  # fingers inward over the rim, tipped down
        z = s * outward - c * up  # palm facing down, a little outward
        rot_hand = np.column_stack([x, np.cross(z, x), z])
        point = np.array([rim[0], rim[1], float(top(obj)[2]) - RIM_DEPTH])
        out[side] = pin.SE3(rot_hand, point - rot_hand @ PINCH_POINT)
    return out


def offset(pose: pin.SE3, world_delta: np.ndarray) -> pin.SE3:
    """``pose`` translated by a world vector (m)."""
    return pin.SE3(pose.rotation.copy(), pose.translation + np.asarray(world_delta, float))


def opening(obj: DetectedObject) -> np.ndarray:
    """World point at the centre of an object's opening (its contain part) or top face (m)."""
    parts = obj.parts_of("contain")
    if parts:
        return np.asarray(max(parts, key=lambda p: p.pixel_count).position, float)
    return np.asarray(obj.position, float) + obj.rotation[:, 2] * obj.extent[2] / 2


def top(obj: DetectedObject) -> np.ndarray:
    """World point at the centre of an object's top (m)."""
    return np.asarray(obj.position, float) + np.array([0.0, 0.0, obj.extent[2] / 2])


def _seen(view: WorldView, name: str) -> DetectedObject:
    obj = view.objects.get(name)
    if obj is None:
        raise PrimitiveFailed(f"the {name} is no longer seen")
    return obj


# ---------------------------------------------------------------------------------------------
# primitives


class Primitive:
    """Base: runs its phases in order; ``status`` is running / done / failed, ``reason`` why."""

    name = "primitive"

    def __init__(self, sides: tuple[str, ...], obj: str, target: str | None, config: PrimitiveConfig) -> None:
        self.sides = sides
        self.obj = obj
        self.target = target
        self.config = config
        self.status = RUNNING
        self.reason = ""
        self.phases: list[Phase] = []
        self.index = -1

    def plan(self, view: WorldView) -> list[Phase]:
        """The phases, built when the primitive starts."""
        raise NotImplementedError

    @property
    def phase(self) -> str:
        """Label of the current phase."""
        return self.phases[self.index].label if 0 <= self.index < len(self.phases) else ""

    @property
    def progress(self) -> float:
        """Fraction of phases finished (0..1)."""
        return 1.0 if self.status == DONE else max(self.index, 0) / max(len(self.phases), 1)

    def step(self, view: WorldView, targets: Targets) -> None:
        """Advance by one tick, writing into ``targets`` (kept between ticks by the caller)."""
        if self.status != RUNNING:
            return
        self._gaze(view, targets, self.target or self.obj)
        try:
            if self.index < 0:
                self.phases = self.plan(view)
                self.index = 0
                self.phases[0].begin(view, targets)
            while self.phases[self.index].update(view, targets):
                self.on_phase_done(self.phases[self.index].label, view)
                self.index += 1
                if self.index == len(self.phases):
                    self.status = DONE
                    return
                self.phases[self.index].begin(view, targets)
        except PrimitiveFailed as e:
            if not self.recover(e, view, targets):
                self.status, self.reason = FAILED, str(e)

    def recover(self, error: PrimitiveFailed, view: WorldView, targets: Targets) -> bool:
        """Hook: try another way after ``error`` (True: new phases are running; the base never does)."""
        return False

    def on_phase_done(self, label: str, view: WorldView) -> None:
        """Hook: bookkeeping after a phase (e.g. record a grasp)."""

    def _gaze(self, view: WorldView, targets: Targets, name: str | None) -> None:
        """Look at the object worked on (the head camera keeps it in view)."""
        if name and name in view.objects:
            targets.gaze = np.asarray(view.objects[name].position, float)

    def _holds(self, view: WorldView) -> dict[str, Held]:
        """side → each acting hand's hold on the object (both hands' for a two-handed primitive:
        each has its own pose of the object in its grasp frame)."""
        holds = {}
        for side in self.sides:
            held = view.held.get(side)
            if held is None or held.name != self.obj:
                raise PrimitiveFailed(f"the {side} hand does not hold the {self.obj}")
            holds[side] = held
        return holds

    def _held(self, view: WorldView) -> Held:
        """The first acting hand's hold on the object."""
        return self._holds(view)[self.sides[0]]


class Reach(Primitive):
    """Bring the hand(s) above the pre-grasp pose (so the hand does not sweep the table; a hand
    lower than that rises straight up first), down to it, then onto the object's grasp frame.
    When the straight way to above the pre-grasp pose passes over another object's top
    (:func:`path_blocker_top`), the hand first travels at a height that clears it to above that
    pose, then goes down. A single hand that stops short of a pose on that way tries again
    from where it stopped with another approach (:meth:`recover`)."""

    name = "reach"
    approach_phases = ("rise", "travel", "above", "pre-grasp", "grasp")
    """The phases on the way to the grasp (and onto it) whose stopping short :meth:`recover` answers."""

    def __init__(self, sides: tuple[str, ...], obj: str, target: str | None, config: PrimitiveConfig) -> None:
        super().__init__(sides, obj, target, config)
        self.stopped: list[np.ndarray] = []
        """Horizontal approach directions (world, unit) with which the hand stopped short."""

    def _grasp(self, obj: DetectedObject, view: WorldView, floor: float) -> pin.SE3:
        """The best single-hand grasp whose approach is at least ``retry_turn`` away from every
        approach in :attr:`stopped`."""
        side, c = self.sides[0], self.config
        for g in grasp_candidates(obj, side, view.objects, floor, c.min_clearance):
            z = _horizontal(g.rotation[:, 2])
            if all(float(z @ d) < np.cos(c.retry_turn) for d in self.stopped):
                return g
        raise PrimitiveFailed(f"no other {side} hand approach to the {obj.name}")

    def recover(self, error: PrimitiveFailed, view: WorldView, targets: Targets) -> bool:
        """After the hand stopped short on its way to the grasp or onto it (a joint at its
        limit), plan again from where it is with the best approach not tried, up to ``approach_retries``
        times. (Pour seed 4002, left hand: taking a cup 14 cm right of the body's middle, the
        hand stopped 6.3 cm short of the pose above its pre-grasp, its shoulder's roll and its
        wrist's at their limits; approached 20° more from the front, it takes the cup.)"""
        if not isinstance(error, Unreachable) or self.phase not in self.approach_phases:
            return False
        side = self.sides[0]

        def again() -> list[Phase]:
            targets.hands[side] = view.hand_pose[side].copy()  # the next moves start where it stopped
            return self.plan(view)

        return self._retry(again, view, targets)

    def _retry(self, phases: Callable[[], list[Phase]], view: WorldView, targets: Targets) -> bool:
        """Count the approach just tried as one not to take again (a single hand, within
        ``approach_retries``) and run the phases ``phases`` builds; False when no retry is left
        or they cannot be built."""
        if len(self.sides) != 1 or len(self.stopped) >= self.config.approach_retries:
            return False
        self.stopped.append(_horizontal(self.grasps[self.sides[0]].rotation[:, 2]))
        try:
            self.phases = phases()
        except PrimitiveFailed:
            return False
        self.index = 0
        self.phases[0].begin(view, targets)
        return True

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        obj = _seen(view, self.obj)
        table = view.objects.get("table")
        floor = top(table)[2] + c.support_clearance if table is not None else -np.inf
        two = len(self.sides) == 2
        self.grasps = grasps = bimanual_grasps(obj) if two else {self.sides[0]: self._grasp(obj, view, floor)}
        along = 0.0 if two or pinched(obj) else c.finger_offset
        grasps = {
            s: pin.SE3(g.rotation, g.translation - c.grasp_clearance * g.rotation[:, 2] - along * g.rotation[:, 0])
            for s, g in grasps.items()
        }
        if table is not None:
            for g in grasps.values():
                if abs(g.rotation[2, 2]) < 0.5:  # side grasp (approach roughly horizontal)
                    g.translation = np.array([g.translation[0], g.translation[1], max(g.translation[2], floor)])
        pre = {s: pin.SE3(g.rotation, g.translation - c.pregrasp * g.rotation[:, 2]) for s, g in grasps.items()}
        above = {s: offset(p, [0.0, 0.0, c.lift]) for s, p in pre.items()}
        others = [o for n, o in view.objects.items() if n not in (obj.name, "table")]
        rise, travel = {}, {}
        for s, a in above.items():
            now = view.hand_pose[s]
            height = float(a.translation[2])  # a hand well below the height it travels at goes
            # straight up first: it may have just let go of an object beside it, and would sweep across its top
            rises = now.translation[2] < height - c.via_tolerance
            start = now.translation.copy()
            start[2] = max(start[2], height) if rises else start[2]
            blocker = path_blocker_top(start, a.translation, others)
            # nor across the object itself, short of the last pre-grasp stand-off of the way (the
            # demo's seed 0: withdrawn from the milk box it had put down, the hand was 1 cm above
            # the cup's top, and the way up to above the cup's pre-grasp pose ran through it)
            way = a.translation[:2] - start[:2]
            if float(np.linalg.norm(way)) > c.pregrasp:
                short = a.translation - (a.translation - start) * (c.pregrasp / float(np.linalg.norm(way)))
                own = path_blocker_top(start, short, [obj])
                blocker = max((t for t in (blocker, own) if t is not None), default=None)
            if blocker is not None:  # e.g. a tall bottle under the hand's home pose: travel over it
                height = max(height, blocker + LOWEST_FINGER + 0.02)
                travel[s] = pin.SE3(a.rotation, np.array([a.translation[0], a.translation[1], height]))
                rises = now.translation[2] < height - RISE_MIN
            if rises:
                rise[s] = offset(now, [0.0, 0.0, height - now.translation[2]])
        return [
            *([Move("rise", lambda v: rise, c, via=True)] if rise else []),
            *([Move("travel", lambda v: {s: travel.get(s, above[s]) for s in above}, c, via=True)] if travel else []),
            Move("above", lambda v: above, c, via=True),
            Move("pre-grasp", lambda v: pre, c, via=True),
            Move("grasp", lambda v: grasps, c),
        ]


class Take(Reach):
    """Reach, close the hand(s) (the grasp must be felt; a standing tool's handle is pinched, as
    both hands pinch an object's rims), lift the object. A tool taken out of its holder keeps its
    tip (:func:`tool_tip`) in the hand's frame. A single hand that closed on nothing opens, backs
    off to its pre-grasp stand-off and takes it again with another approach (:meth:`recover`)."""

    name = "take"
    BACK_OFF = "back off"
    """Label of the move away from a grasp that closed on nothing, after which the take plans again."""

    def recover(self, error: PrimitiveFailed, view: WorldView, targets: Targets) -> bool:
        """After the hand closed on nothing (:class:`EmptyGrasp`: it pushed the object as it came,
        or came too high), open it, back it off along its approach by the pre-grasp stand-off and
        plan the take again with the best approach at least ``retry_turn`` from every one tried,
        within ``approach_retries`` retries in all. Not a standing tool's pinch (placed from what
        the camera sees of its handle, another approach would be placed from the same). (Watch-and-act
        seed 7,000,020: come round an egg from the robot's side, the hand stopped 8 mm high and
        closed on nothing; from the far side it takes the egg.) Else :meth:`Reach.recover`."""
        if not isinstance(error, EmptyGrasp):
            return super().recover(error, view, targets)
        obj = view.objects.get(self.obj)
        if obj is None or pinched(obj):
            return False
        side, c = self.sides[0], self.config
        back = -c.pregrasp * view.hand_pose[side].rotation[:, 2]
        return self._retry(
            lambda: [
                Hand("open", {side: 0.0}, c.hand_time),
                # unguarded, as a release's withdraw: the opening fingers may brush the object
                Move(self.BACK_OFF, lambda v: {side: offset(v.hand_pose[side], back)}, c, via=True, guard=False),
            ],
            view,
            targets,
        )

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        lift = np.array([0.0, 0.0, c.lift])
        pinch = pinched(_seen(view, self.obj)) or len(self.sides) == 2  # a tool's handle, or rims
        synergy = c.pinch_synergy if pinch else c.grasp_synergy
        return [
            Hand("open", {s: 0.0 for s in self.sides}, c.hand_time),
            *super().plan(view),
            Hand("close", {s: synergy for s in self.sides}, c.hand_time, check_grasp=True),
            Move("lift", lambda v: {s: offset(v.hand_pose[s], lift) for s in self.sides}, c, via=True),
        ]

    def on_phase_done(self, label: str, view: WorldView) -> None:
        if label == self.BACK_OFF:  # the take again, from where the hand backed off to
            try:
                again = self.plan(view)
            except PrimitiveFailed as e:
                raise PrimitiveFailed(f"grasp failed: the {self.sides[0]} hand closed on nothing, and {e}") from e
            self.phases = [*self.phases[: self.index + 1], *again]
        if label == "close":
            obj = view.objects.get(self.obj)
            if obj is not None:
                world_obj = pin.SE3(np.asarray(obj.rotation, float), np.asarray(obj.position, float))
                tip = tool_tip(obj, view.objects) if pinched(obj) else None
                for s in self.sides:
                    hand = view.hand_pose[s]
                    view.held[s] = Held(
                        self.obj,
                        hand.actInv(world_obj),
                        world_obj.translation.copy(),
                        None if tip is None else hand.actInv(tip),
                    )


class Hold(Take):
    """Take the object and keep it steady for ``hold_time`` (no lift)."""

    name = "hold"

    def plan(self, view: WorldView) -> list[Phase]:
        phases = super().plan(view)[:-1]
        return [*phases, Wait("hold", self.config.hold_time)]


def _object_at(held: Held, hand: pin.SE3) -> pin.SE3:
    return hand * held.hand_to_object


def _hand_for_object_at(held: Held, hand_now: pin.SE3, position: np.ndarray) -> pin.SE3:
    """Hand pose that puts the held object's origin at ``position`` without rotating the hand."""
    obj_now = _object_at(held, hand_now)
    return offset(hand_now, np.asarray(position) - obj_now.translation)


class Carry(Primitive):
    """Move the held object (lifted) to above the target, or sideways by 15 cm without target."""

    name = "carry"

    def destination(self, view: WorldView) -> np.ndarray:
        """Where the held object's origin goes (m, world)."""
        held = self._held(view)
        hand = view.hand_pose[self.sides[0]]
        now = _object_at(held, hand).translation
        if self.target is None:
            toward_middle = -np.sign(hand.translation[1]) or 1.0
            return now + np.array([0.0, 0.15 * toward_middle, 0.0])
        tgt = _seen(view, self.target)
        return top(tgt) + np.array([0.0, 0.0, self.config.lift + _half_height(view, self.obj)])

    def plan(self, view: WorldView) -> list[Phase]:
        dest = self.destination(view)
        holds = self._holds(view)
        return [
            Move(
                "carry",
                lambda v: {s: _hand_for_object_at(h, v.hand_pose[s], dest) for s, h in holds.items()},
                self.config,
            )
        ]


def _half_height(view: WorldView, name: str) -> float:
    obj = view.objects.get(name)
    return float(obj.extent[2]) / 2 if obj is not None else 0.05


class Release(Primitive):
    """Open the hand(s) and withdraw the palm along its approach axis."""

    name = "release"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        back = {s: -c.pregrasp * view.hand_pose[s].rotation[:, 2] for s in self.sides}
        return [
            Hand("open", {s: 0.0 for s in self.sides}, c.hand_time),
            # unguarded: the opening fingers may still brush the object just let go
            Move(
                "withdraw", lambda v: {s: offset(v.hand_pose[s], back[s]) for s in self.sides}, c, via=True, guard=False
            ),
        ]

    def on_phase_done(self, label: str, view: WorldView) -> None:
        if label == "open":
            for s in self.sides:
                view.held.pop(s, None)


class Retract(Primitive):
    """Open the hand(s) and return them to the home pose."""

    name = "retract"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        return [
            Hand("open", {s: 0.0 for s in self.sides}, c.hand_time),
            Move("home", lambda v: {s: view.home_pose[s] for s in self.sides}, c, via=True),
        ]

    def on_phase_done(self, label: str, view: WorldView) -> None:
        if label == "open":
            for s in self.sides:
                view.held.pop(s, None)


class Place(Carry):
    """Carry the held object over the target (or back to where it was taken), lower it onto the
    support, open the hand(s), withdraw."""

    name = "place"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        holds = self._holds(view)  # each hand puts the object where its own hold says it is
        half = _half_height(view, self.obj)
        if self.target is None:
            rest = holds[self.sides[0]].taken_at + np.array([0.0, 0.0, 0.005])
        else:
            rest = top(_seen(view, self.target)) + np.array([0.0, 0.0, half + 0.005])
        above = rest + np.array([0.0, 0.0, c.lift])

        def at(point: np.ndarray) -> Goal:
            return lambda v: {s: _hand_for_object_at(h, v.hand_pose[s], point) for s, h in holds.items()}

        return [
            Move("over", at(above), c, via=True),
            Move("lower", at(rest), c),
            Wait("settle", c.place_settle),
            *Release(self.sides, self.obj, None, c).plan(view),
        ]

    on_phase_done = Release.on_phase_done


class Pour(Primitive):
    """Bring the held container's top above the target's opening (``pour_lead`` short of its
    centre, ``pour_height`` above its rim), turn it about its top by ``pour_angle`` about the
    horizontal axis across the way to the target over ``pour_tilt_time``, keep it tilted
    ``pour_dwell`` (until it has emptied), turn it back while rising ``pour_height``. When an
    object near the way there stands taller than the container's bottom, the container first
    rises straight up until its bottom clears that top by ``tool_clearance``, crosses at that
    height and comes down over the target (:func:`tip_travel_height`, for the bottom): carried
    straight across, a glass ran the hand into a 26 cm bottle between it and the bowl (78 N,
    right hand, seed 4007)."""

    name = "pour"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        side = self.sides[0]
        held = self._held(view)
        if self.target is None:
            raise PrimitiveFailed("pour needs a target")
        tgt = _seen(view, self.target)
        hand = view.hand_pose[side]
        obj_now = _object_at(held, hand)
        half = _half_height(view, self.obj)
        spout_offset = obj_now.rotation[:, 2] * half
        # the container's top centre (the pivot of the tilt) over the target's opening, high
        # enough that the untilted container's bottom clears the target's rim by pour_height
        # (the opening's own point lies below the rim, inside): the tilt then only raises the
        # container, which never dips into the target
        rim = max(float(opening(tgt)[2]), float(top(tgt)[2]))
        goal_spout = np.array([*opening(tgt)[:2], rim + 2.0 * half + c.pour_height])
        toward = goal_spout[:2] - hand.translation[:2]
        toward = toward / (np.linalg.norm(toward) + 1e-9)
        # tilt axis: horizontal, perpendicular to the direction from the hand to the target
        axis = np.array([-toward[1], toward[0], 0.0])
        tilt = pin.exp3(-c.pour_angle * axis)
        # the contents leave the tilted mouth sliding along the container and land farther out
        # along its axis: the pivot stays back from the target's centre by pour_lead
        mouth = _horizontal(tilt @ obj_now.rotation[:, 2])
        goal_spout = goal_spout - c.pour_lead * mouth
        above = goal_spout - spout_offset
        over = _hand_for_object_at(held, hand, above)
        bottom_now, bottom_over = obj_now.translation - spout_offset, above - spout_offset
        others = [o for n, o in view.objects.items() if n not in (tgt.name, held.name, "table")]
        height = tip_travel_height(bottom_now, bottom_over, others, c.tool_clearance)
        rise = offset(hand, [0.0, 0.0, height - float(bottom_now[2])])
        across = offset(over, [0.0, 0.0, height - float(bottom_over[2])])

        # the container turns about its top centre (the spout stays over the target) both ways:
        # along a straight line its body swung out and dipped, flinging the particles wide and
        # knocking the target's rim on the way back
        pivot = above + spout_offset
        # on the way over, the hand may turn about the container's axis (a cup is the same all
        # round): reaching across the body with the orientation it was taken with put the arm at
        # its joint limits, and turning back from the tilt there the arm flipped over at 3 rad/s
        # and spun the robot 33° on its soles (pour seed 4011, left hand). The tilt and its undoing
        # start from the orientation the hand settled in, and keep the turn about the axis free.
        axis, centre = held.hand_to_object.rotation[:, 2], held.hand_to_object.translation
        level: dict[str, pin.SE3] = {}

        def poured(v: WorldView) -> dict[str, pin.SE3]:
            now = v.hand_pose[side].rotation  # the container's centre where it was to go
            level[side] = pin.SE3(now, over.act(centre) - now @ centre)
            lv = level[side]
            return {side: pin.SE3(tilt @ lv.rotation, pivot + tilt @ (lv.translation - pivot))}

        def clear(v: WorldView) -> dict[str, pin.SE3]:  # rising as it turns back, clear of the rim
            return {side: offset(level[side], [0.0, 0.0, c.pour_height])}

        free = {"via": True, "free_axis": axis, "free_point": centre}
        return [
            *([Move("rise", lambda v: {side: rise}, c, **free)] if height - bottom_now[2] > RISE_MIN else []),
            *([Move("across", lambda v: {side: across}, c, **free)] if height - bottom_over[2] > RISE_MIN else []),
            Move("over target", lambda v: {side: over}, c, **free),
            Move(
                "tilt", poured, c, duration=c.pour_tilt_time, via=True, pivot=pivot, free_axis=axis, free_point=centre
            ),
            Wait("pouring", c.pour_dwell),
            Move(
                "untilt", clear, c, duration=c.pour_tilt_time, via=True, pivot=pivot, free_axis=axis, free_point=centre
            ),
        ]


def _worked_on(view: WorldView, side: str, obj: str, target: str | None, tool: str) -> DetectedObject:
    """What a held tool works on: the command's object, or its target when the object is the tool."""
    held = view.held.get(side)
    if held is None:
        raise PrimitiveFailed(f"the {side} hand holds no {tool}")
    name = target if held.name == obj else obj
    if name is None:
        raise PrimitiveFailed(f"nothing to use the {held.name} on")
    return _seen(view, name)


def _tip_pose(rot: np.ndarray, tip: np.ndarray, point: np.ndarray) -> pin.SE3:
    """Hand pose of orientation ``rot`` that puts a held tool's tip (grasp frame) at a world point (m)."""
    return pin.SE3(rot, np.asarray(point, float) - rot @ tip)


def tip_travel_height(
    start: np.ndarray, end: np.ndarray, others: list[DetectedObject], clearance: float, samples: int = 25
) -> float:
    """Height (m, world z) at which a held tool's tip travels from ``start`` to above ``end``
    (world points): at least both points' heights, and ``clearance`` above the top of every
    object whose footprint comes within :data:`HAND_REACH` of the straight way between them."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    way = ((1.0 - s) * np.asarray(start, float) + s * np.asarray(end, float))[:, :2]
    height = max(float(start[2]), float(end[2]))
    for o in others:
        if np.any(footprint_distance(way, o) < HAND_REACH):
            height = max(height, float(top(o)[2]) + clearance)
    return height


class _ToolUse(Primitive):
    """Base of what a held tool does over a target: the tool's tip (:attr:`Held.working_point`)
    rises straight up to a travel height clear of what stands near its way
    (:func:`tip_travel_height`), travels over the target, goes down to the start of the work;
    the hand keeps the orientation it took the tool with."""

    def _tool(self, view: WorldView, tool: str) -> tuple[DetectedObject, Held, np.ndarray, np.ndarray]:
        """(what is worked on, the held tool, the hand's orientation, the tip in the grasp frame)."""
        side = self.sides[0]
        tgt = _worked_on(view, side, self.obj, self.target, tool)
        held = view.held[side]
        return tgt, held, view.hand_pose[side].rotation.copy(), held.working_point

    def _approach(
        self, view: WorldView, tgt: DetectedObject, held: Held, rot: np.ndarray, tip: np.ndarray, over: np.ndarray
    ) -> list[Phase]:
        """Phases that bring the tip from where it is to ``over`` (world, above the target)."""
        c, side = self.config, self.sides[0]
        now = view.hand_pose[side].act(tip)
        others = [o for n, o in view.objects.items() if n not in (tgt.name, held.name, "table")]
        height = tip_travel_height(now, over, others, c.tool_clearance)
        up = np.array([now[0], now[1], height])
        across = np.array([over[0], over[1], height])
        phases: list[Phase] = []
        if height - now[2] > c.via_tolerance:
            phases.append(Move("rise", lambda v: {side: _tip_pose(rot, tip, up)}, c, via=True))
        phases.append(Move("over target", lambda v: {side: _tip_pose(rot, tip, across)}, c, via=True))
        if height - over[2] > c.via_tolerance:
            phases.append(Move("above", lambda v: {side: _tip_pose(rot, tip, over)}, c, via=True))
        return phases


class Stir(_ToolUse):
    """Bring the held tool's tip over the container (the command's object, or its target when the
    object is the tool), lower it to ``stir_depth`` above the inside bottom, move it in
    ``stir_turns`` circles of ``stir_radius`` (less where the opening is narrow), raise it."""

    name = "stir"

    def plan(self, view: WorldView) -> list[Phase]:
        c, side = self.config, self.sides[0]
        tgt, held, rot, tip = self._tool(view, "tool to stir with")
        centre = opening(tgt)
        rim = max(float(centre[2]), float(top(tgt)[2]))
        over = np.array([centre[0], centre[1], rim + c.tool_clearance])
        inside = np.array([centre[0], centre[1], float(tgt.position[2]) - float(tgt.extent[2]) / 2 + c.stir_depth])
        radius = float(np.clip(0.5 * float(np.min(tgt.extent[:2])) - c.stir_margin, 0.0, c.stir_radius))
        period = c.stir_period

        def circle(v: WorldView, t: float) -> dict[str, pin.SE3]:
            ramp = min(t / period, 1.0)  # from the centre out onto the circle during the first turn
            ang = 2 * np.pi * t / period
            d = radius * ramp * np.array([np.cos(ang), np.sin(ang), 0.0])
            return {side: _tip_pose(rot, tip, inside + d)}

        return [
            *self._approach(view, tgt, held, rot, tip, over),
            Move("lower", lambda v: {side: _tip_pose(rot, tip, inside)}, c),
            Path("stir", circle, c.stir_turns * period),
            Move("raise", lambda v: {side: _tip_pose(rot, tip, over)}, c, via=True),
        ]


def edge_drop(tool_in_world: np.ndarray) -> float:
    """How far (m) the lowest corner of a held tool's hidden end may hang below its tip (the end's
    centre, :func:`tool_tip`) for the tool's axes in the world now (``tool_in_world``: columns x,
    y, z of the tool as seen standing: x its width, y its thickness, z its axis): the end is no
    larger than the utensil holder's slot it stood in (``HOLDER_SLOT``: its width along the
    slot's long side), and a tool tilted in the hand tilts that end with it."""
    x, y = tool_in_world[:, 0], tool_in_world[:, 1]
    return 0.5 * (HOLDER_SLOT[1] * abs(float(x[2])) + HOLDER_SLOT[0] * abs(float(y[2])))


class Cut(_ToolUse):
    """Sawing strokes of the held knife's blade across the top of the target object (the command's
    object is the thing cut when the hand holds a knife; the held tool otherwise): over it, down
    until the blade's lowest edge (:func:`edge_drop` below its tip) is on the top,
    ``cut_strokes`` strokes of ±``cut_stroke`` (less on a small fruit) along the blade (its
    horizontal width as perceived) with that edge sinking to ``cut_depth`` below the top, back
    up. With the tip's centre on the top and 5 mm in, a blade's corner (6° down across its
    width) pressed into an orange at up to 140 N and pushed it 4.1 cm along one stroke (5.5 cm in all), off the
    blade's path (cut, left hand, seed 4003)."""

    name = "cut"

    def plan(self, view: WorldView) -> list[Phase]:
        c, side = self.config, self.sides[0]
        tgt, held, rot, tip = self._tool(view, "knife to cut with")
        tool = rot @ held.hand_to_object.rotation
        surface = top(tgt) + np.array([0.0, 0.0, edge_drop(tool)])
        over = surface + np.array([0.0, 0.0, c.tool_clearance])
        along = _horizontal(tool[:, 0])
        half = float(np.clip(0.5 * float(np.min(tgt.extent[:2])) - c.cut_margin, 0.0, c.cut_stroke))
        period, strokes = c.cut_period, c.cut_strokes

        def saw(v: WorldView, t: float) -> dict[str, pin.SE3]:
            depth = -c.cut_depth * min(t / (strokes * period), 1.0)
            stroke = half * np.sin(2 * np.pi * t / period) * along
            return {side: _tip_pose(rot, tip, surface + stroke + np.array([0.0, 0.0, depth]))}

        return [
            *self._approach(view, tgt, held, rot, tip, over),
            Move("onto", lambda v: {side: _tip_pose(rot, tip, surface)}, c),
            Path("saw", saw, strokes * period),
            Move("raise", lambda v: {side: _tip_pose(rot, tip, over)}, c, via=True),
        ]


class Push(Primitive):
    """Put the open hand behind the object (robot side) and push it ``push_distance`` away from
    the robot, or toward the target."""

    name = "push"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        side = self.sides[0]
        obj = _seen(view, self.obj)
        centre = np.asarray(obj.position, float)
        if self.target is not None:
            d = np.asarray(_seen(view, self.target).position, float) - centre
        else:  # away from the robot: from the middle of its chest (between the home hands)
            d = centre - 0.5 * (view.home_pose["left"].translation + view.home_pose["right"].translation)
        d[2] = 0.0
        d = d / (np.linalg.norm(d) + 1e-9)
        # palm (z) facing the push direction, fingers up
        x = np.array([0.0, 0.0, 1.0])
        rot = np.column_stack([x, np.cross(d, x), d])
        radius = float(max(obj.extent[0], obj.extent[1])) / 2
        contact = centre - d * (radius + 0.03)
        start = pin.SE3(rot, contact - d * c.pregrasp)
        end = pin.SE3(rot, contact + d * c.push_distance)
        return [
            Hand("open", {side: 0.0}, c.hand_time),
            Move("behind", lambda v: {side: start}, c, via=True),
            Move(
                "push", lambda v: {side: end}, c, duration=max(c.min_move, c.push_distance / 0.1), via=True, guard=False
            ),
            Move("back", lambda v: {side: start}, c, via=True),
        ]


class Transfer(Primitive):
    """Take the object (if not held), bring it over the target, lower it to rest on the target's
    top (a container's rim: it then drops inside from that low), release it, retract. Released a
    lift higher, fruit bounced out of the bowl and rolled off the table."""

    name = "transfer"

    def plan(self, view: WorldView) -> list[Phase]:
        c = self.config
        if self.target is None:
            raise PrimitiveFailed("transfer needs a target")
        self.parts = []
        if view.held.get(self.sides[0]) is None or view.held[self.sides[0]].name != self.obj:
            self.parts.append(Take(self.sides, self.obj, None, c))
        self.parts += [
            Place(self.sides, self.obj, self.target, c),
            Retract(self.sides, self.obj, None, c),
        ]
        return [_Sub(p) for p in self.parts]


class _Sub(Phase):
    """A whole primitive run as one phase of another."""

    def __init__(self, primitive: Primitive) -> None:
        self.primitive = primitive
        self.label = primitive.name

    def update(self, view: WorldView, targets: Targets) -> bool:
        self.primitive.step(view, targets)
        if self.primitive.status == FAILED:
            raise PrimitiveFailed(f"{self.primitive.name}: {self.primitive.reason}")
        return self.primitive.status == DONE


PRIMITIVES: dict[str, type[Primitive]] = {
    p.name: p for p in (Reach, Take, Hold, Carry, Place, Pour, Transfer, Stir, Cut, Push, Release, Retract)
}
"""Primitive name → class."""
