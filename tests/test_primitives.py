"""Primitive library on the kinematic plant (pure: Pinocchio + QP, no physics): every primitive
runs to done from real commands, take holds and lifts, unreachable targets fail with the robot
then standing still, bimanual grasps, and the minimum-jerk profile."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from v2c_executor.executor import Executor, ExecutorConfig, KinematicPlant
from v2c_executor.primitives import PrimitiveConfig, interpolate, interpolate_about, min_jerk
from v2c_executor.robots import default_spec
from v2c_executor.wbc.controller import WbcConfig
from v2c_executor.wbc.model import KinematicModel
from v2c_vision.core import DetectedObject, PartFrame

TABLE_TOP = 0.95
CAMERA = np.array([0.12, 0.0, 1.68])
FAST = PrimitiveConfig(
    speed=0.5, min_move=0.5, hand_time=0.3, pour_dwell=0.5, hold_time=0.5, stir_turns=1, cut_strokes=1
)
CONFIG = ExecutorConfig(wbc=WbcConfig(solver="daqp"), primitives=FAST)


def detected(
    name: str, xy: tuple[float, float], extent: tuple[float, float, float], iid: int, parts: str
) -> DetectedObject:
    """An object standing on the table as the vision node describes it: x axis away from the
    camera, z up; a side grasp region (approach from the camera, closing horizontal) and, for
    containers, an opening at the top (approach down)."""
    centre = np.array([xy[0], xy[1], TABLE_TOP + extent[2] / 2])
    away = centre[:2] - CAMERA[:2]
    x = np.array([*away / np.linalg.norm(away), 0.0])
    rot = np.column_stack([x, np.cross([0.0, 0.0, 1.0], x), [0.0, 0.0, 1.0]])
    frames = []
    if "grasp" in parts:
        frames.append(PartFrame("w-grasp", centre, rot, np.asarray(extent), 800))
    if "contain" in parts:
        down = np.column_stack([[0.0, 0.0, -1.0], rot[:, 1], np.cross([0.0, 0.0, -1.0], rot[:, 1])])
        frames.append(PartFrame("contain", centre + np.array([0.0, 0.0, extent[2] / 2]), down, np.asarray(extent), 400))
    if "support" in parts:
        down = np.column_stack([[0.0, 0.0, -1.0], rot[:, 1], np.cross([0.0, 0.0, -1.0], rot[:, 1])])
        frames.append(PartFrame("support", centre + np.array([0.0, 0.0, extent[2] / 2]), down, np.asarray(extent), 400))
    return DetectedObject(iid, name, "box", centre, rot, np.asarray(extent), 1.0, 1000, tuple(frames))


def kitchen() -> list[DetectedObject]:
    return [
        detected("milk box", (0.50, -0.25), (0.07, 0.07, 0.2), 2, "grasp contain"),  # clear of the spoon's palm
        detected("cup", (0.48, 0.02), (0.08, 0.08, 0.095), 3, "grasp contain"),
        detected("plate", (0.55, -0.40), (0.2, 0.2, 0.022), 4, "support"),
        detected("spoon", (0.56, -0.03), (0.03, 0.03, 0.12), 5, "grasp"),
        detected("bowl", (0.55, 0.22), (0.15, 0.15, 0.065), 6, "grasp contain"),
        detected("orange", (0.40, 0.44), (0.074, 0.074, 0.076), 7, "grasp"),
    ]


TRAY = detected("tray", (0.58, 0.0), (0.26, 0.36, 0.04), 8, "grasp")
"""A tray, on a table of its own: it would stand under the cup and spoon of :func:`kitchen`."""


@pytest.fixture(scope="module")
def robot() -> KinematicModel:
    return KinematicModel(default_spec())


def run(
    robot: KinematicModel, commands: list[str], objects: list[DetectedObject] | None = None, max_time: float = 60.0
):
    objects = kitchen() if objects is None else objects
    plant = KinematicPlant(robot, objects)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(objects)
    for c in commands:
        ex.submit(c)
    while ex.busy and plant.time < max_time:
        ex.tick()
    return ex, plant


def test_min_jerk_profile() -> None:
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    assert min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0
    eps = 1e-4
    assert (min_jerk(eps) - min_jerk(0.0)) / eps < 1e-6, "zero start velocity"
    assert np.all(np.diff([min_jerk(t) for t in np.linspace(0, 1, 50)]) >= 0)
    # the polynomial rounds above 1 just short of τ = 1: a hand opening from 0.9 was then
    # commanded a synergy of -2e-16, which the plant rejects (it stopped a physical pour run)
    assert max(min_jerk(t) for t in np.linspace(0.99, 1.0, 200001)) <= 1.0


def test_a_turn_about_a_pivot_keeps_the_pivot_still_and_ends_at_the_goal() -> None:
    """Pour's tilt: the held container's top centre (the pivot) stays where it is all the way,
    as it would not along a straight line, and the last pose is the goal, rise included."""
    rng = np.random.default_rng(0)
    a = pin.SE3(pin.exp3(rng.normal(size=3)), np.array([0.5, -0.2, 1.1]))
    pivot = np.array([0.55, -0.1, 1.2])
    turn = pin.exp3(np.array([-0.9, 1.6, 0.0]))
    b = pin.SE3(turn @ a.rotation, pivot + turn @ (a.translation - pivot))
    top = a.actInv(pivot)  # the pivot in the hand's frame
    for s in np.linspace(0.0, 1.0, 11):
        assert np.allclose(interpolate_about(a, b, pivot, s).act(top), pivot, atol=1e-9)
    assert max(np.linalg.norm(interpolate(a, b, s).act(top) - pivot) for s in np.linspace(0, 1, 11)) > 0.02
    risen = pin.SE3(b.rotation, b.translation + np.array([0.0, 0.0, 0.03]))
    end = interpolate_about(a, risen, pivot, 1.0)
    assert np.allclose(end.translation, risen.translation) and np.allclose(end.rotation, risen.rotation)


def test_status_names_the_seen_object_a_word_meant(robot: KinematicModel) -> None:
    """The word fruit names an orange, an apple and a lemon: the executor takes the one nearest the acting
    shoulder, and its status says which (watch-and-act judges that one); a target is named too."""
    objects = [
        detected("orange", (0.45, 0.25), (0.074, 0.074, 0.076), 7, "grasp"),
        detected("apple", (0.45, -0.15), (0.08, 0.08, 0.08), 9, "grasp"),
    ]
    ex, _ = run(robot, ["righthand take fruit"], objects)
    (done,) = ex.history
    assert done.result == "ok" and (done.object, done.target) == ("apple", ""), done
    assert ex.view.held["right"].name == "apple"
    assert done.as_dict()["object"] == "apple"  # what the node publishes
    ex, _ = run(robot, ["righthand take milk box", "righthand pour milk to cup"])
    assert [(h.result, h.object, h.target) for h in ex.history] == [("ok", "milk box", ""), ("ok", "milk box", "cup")]


def test_take_reaches_grasps_and_lifts(robot: KinematicModel) -> None:
    ex, _ = run(robot, ["righthand take milk box"])
    assert [h.result for h in ex.history] == ["ok"], ex.history
    assert ex.view.held["right"].name == "milk box"
    hand = ex.view.hand_pose["right"].translation
    milk = kitchen()[0].position
    assert hand[2] - milk[2] == pytest.approx(FAST.lift, abs=0.02)
    # palm on the near face (half depth 0.035 m) plus the grasp clearance
    assert np.linalg.norm(hand[:2] - milk[:2]) == pytest.approx(0.035 + FAST.grasp_clearance, abs=0.01)


@pytest.mark.parametrize(
    "commands",
    [
        ["righthand reach cup"],
        ["lefthand hold bowl"],
        [
            "righthand take milk box",
            "righthand pour milk to cup",
            "righthand place milk box to plate",
            "righthand retract milk",
        ],
        ["righthand carry milk to plate", "righthand release milk"],
        ["righthand take spoon", "righthand stir cup", "righthand put spoon"],
        ["lefthand transfer orange to bowl"],
        ["righthand push cup"],
        ["bothhand take tray", "bothhand place tray"],
    ],
)
def test_commands_run_to_done(robot: KinematicModel, commands: list[str]) -> None:
    ex, plant = run(robot, commands, [TRAY] if "tray" in commands[0] else None)
    assert [h.result for h in ex.history] == ["ok"] * len(commands), [(h.command, h.reason) for h in ex.history]
    q = plant.configuration()
    lo, hi = robot.position_limits()
    assert np.all(q[7:] >= lo) and np.all(q[7:] <= hi)


def test_transfer_lets_go_of_the_object_resting_on_the_targets_rim(robot: KinematicModel) -> None:
    """The object is lowered onto the target's top before the hand opens: dropped from a lift
    above it, fruit bounced out of the bowl and rolled off the table (physical seeds 4016-4018)."""
    objects = kitchen()
    plant = KinematicPlant(robot, objects)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(objects)
    ex.submit("lefthand transfer orange to bowl")
    bowl = next(o for o in objects if o.name == "bowl")
    lowest = np.inf
    while ex.busy and plant.time < 60.0:
        ex.tick()
        held = ex.view.held.get("left")
        if held is not None and ex.status.primitive.startswith("transfer/place"):
            lowest = min(lowest, float((ex.view.hand_pose["left"] * held.hand_to_object).translation[2]))
    assert [h.result for h in ex.history] == ["ok"], ex.history
    orange = next(o for o in objects if o.name == "orange")
    rest = bowl.position[2] + bowl.extent[2] / 2 + orange.extent[2] / 2
    assert lowest == pytest.approx(rest, abs=0.015)


def test_cut_needs_a_knife_in_hand(robot: KinematicModel) -> None:
    knife = detected("knife", (0.45, -0.1), (0.03, 0.03, 0.1), 9, "grasp")
    orange = detected("orange", (0.60, -0.30), (0.074, 0.074, 0.076), 7, "grasp")  # on the right hand's side
    objects = [o for o in kitchen() if o.name not in ("orange", "plate", "milk box")] + [knife, orange]
    ex, _ = run(robot, ["righthand cut orange"], objects)
    assert ex.history[-1].result == "failed" and "knife" in ex.history[-1].reason
    ex, _ = run(robot, ["righthand take knife", "righthand cut orange"], objects)
    assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]


def test_unreachable_target_fails_and_the_robot_stands_still(robot: KinematicModel) -> None:
    """An object passing the reach pre-check (0.92 m from the shoulder) that the hand cannot get
    to (grasp point 2.45 m high, above the stretched arm): the reach fails with the remaining
    distance, the queue is dropped, and afterwards the joint targets do not change."""
    high = detected("cup", (0.2, -0.25), (0.08, 0.08, 3.0), 3, "grasp")  # grasp centre at z = 2.45 m
    ex, plant = run(robot, ["righthand reach cup", "righthand retract cup"], [high])
    last = ex.history[-1]
    assert last.result == "failed" and "unreachable" in last.reason and "dropped" in last.reason, last
    q = plant.configuration()
    for _ in range(200):
        ex.tick()
    np.testing.assert_array_equal(plant.configuration(), q)
    assert ex.status.state == "failed"


@pytest.mark.parametrize(
    ("command", "reason"),
    [
        ("righthand take", "cannot"),
        ("garbage", "not actionable"),
        ("lefthand open cabinet", "no primitive"),
        ("righthand take kettle", "no kettle seen"),
        ("righthand take pancake", "no object model"),
        ("righthand take coffee", "no coffee seen"),  # the kettle's content, and no kettle stands there
        ("righthand carry coffee bag", "no object model for 'coffee bag'"),
        ("righthand place cup to stove", "no object model for 'stove'"),
        ("bothhand pour milk to cup", "one-hand"),
        ("righthand take knife", "no knife seen"),
        ("Righthand take cup", "invalid character"),
        ("righthand transfer fruit to fruit", "no fruit seen besides the orange (looked for apple, lemon)"),
        ("righthand carry orange to orange", "the orange can only be the orange itself"),
    ],
)
def test_refused_commands_do_not_move_the_robot(robot: KinematicModel, command: str, reason: str) -> None:
    plant = KinematicPlant(robot)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(kitchen())
    q = plant.configuration()
    status = ex.submit(command)
    for _ in range(50):
        ex.tick()
    assert status.state == "refused" and status.result == "refused"
    assert reason in status.reason or (reason == "cannot" and status.reason), status.reason
    np.testing.assert_array_equal(plant.configuration(), q)


def test_the_target_is_another_object_than_the_object(robot: KinematicModel) -> None:
    """``transfer fruit to fruit`` with an orange and an apple seen moves one onto the other:
    the nearer fruit to the right shoulder is the object, the other one the target, unless the
    target words name the nearer one."""
    apple = detected("apple", (0.45, -0.15), (0.075, 0.075, 0.075), 9, "grasp")
    plant = KinematicPlant(robot)
    ex = Executor(robot, plant, CONFIG)
    objects = [apple, *(o for o in kitchen() if o.name == "orange")]
    ex.set_objects(objects)
    assert ex.submit("righthand transfer fruit to fruit").state == "idle"
    ex.tick()
    assert ex.status.state == "running", ex.status
    assert (ex.status.object, ex.status.target) == ("apple", "orange"), ex.status
    ex = Executor(robot, KinematicPlant(robot), CONFIG)  # the target words name the nearer fruit
    ex.set_objects(objects)
    assert ex.submit("righthand transfer fruit to apple").state == "idle"
    ex.tick()
    assert (ex.status.state, ex.status.object, ex.status.target) == ("running", "orange", "apple"), ex.status


def test_far_object_is_refused_before_moving(robot: KinematicModel) -> None:
    far = detected("cup", (1.4, -0.2), (0.08, 0.08, 0.095), 3, "grasp")
    plant = KinematicPlant(robot)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects([far])
    status = ex.submit("righthand take cup")
    assert status.state == "refused" and status.reason.startswith("unreachable")


def test_object_without_grasp_region_gets_a_side_grasp(robot: KinematicModel) -> None:
    glass = detected("glass", (0.5, -0.2), (0.066, 0.066, 0.12), 9, "contain")
    ex, _ = run(robot, ["righthand take glass"], [glass])
    assert [h.result for h in ex.history] == ["ok"], [(h.command, h.reason) for h in ex.history]


def test_a_command_refused_when_it_starts_drops_the_rest(robot: KinematicModel) -> None:
    """Commands are checked against perception again when they start: an object that vanished
    meanwhile refuses the command (no motion) and drops the commands queued after it."""
    plant = KinematicPlant(robot)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(kitchen())
    assert ex.submit("righthand take spoon").state == "idle"
    assert ex.submit("righthand stir cup").state == "idle"
    ex.set_objects([o for o in kitchen() if o.name != "spoon"])
    q = plant.configuration()
    for _ in range(20):
        ex.tick()
    assert [h.state for h in ex.history] == ["refused"] and "dropped" in ex.history[0].reason, ex.history
    assert not ex.busy
    np.testing.assert_array_equal(plant.configuration(), q)


def _round(name: str, xy: tuple[float, float], radius: float, height: float, parts: list[PartFrame], iid: int):
    centre = np.array([xy[0], xy[1], TABLE_TOP + height / 2])
    return DetectedObject(
        iid, name, "cylinder", centre, np.eye(3), np.array([2 * radius, 2 * radius, height]), 1.0, 900, tuple(parts)
    )


def test_round_grasp_sits_on_the_surface_and_a_cup_is_taken_by_its_body_away_from_the_handle() -> None:
    from v2c_executor.primitives import NATURAL_APPROACH, grasp_pose

    # an orange: the palm one radius from the centre, along the hand's natural approach
    orange = _round("orange", (0.5, 0.0), 0.037, 0.074, [], 2)
    g = grasp_pose(orange, "right")
    np.testing.assert_allclose(g.rotation[:, 2], NATURAL_APPROACH["right"], atol=1e-9)
    assert np.linalg.norm(g.translation - orange.position) == pytest.approx(0.037, abs=1e-6)
    # a cup whose handle points at the right hand's palm side: the approach turns away from it,
    # and the hand closes on the body (its centre), not on the handle
    centre = np.array([0.5, 0.0, TABLE_TOP + 0.05])
    handle_at = centre - 0.06 * NATURAL_APPROACH["right"]
    handle = PartFrame("grasp", handle_at, np.eye(3), np.array([0.02, 0.01, 0.05]), 200)
    contain = PartFrame("contain", centre + np.array([0.0, 0.0, 0.05]), np.eye(3), np.array([0.08, 0.08, 0.1]), 400)
    cup = DetectedObject(
        3, "cup", "cylinder", centre, np.eye(3), np.array([0.116, 0.08, 0.1]), 1.0, 900, (handle, contain)
    )
    g = grasp_pose(cup, "right")
    away = (handle_at - centre)[:2] / np.linalg.norm((handle_at - centre)[:2])
    assert float(g.rotation[:2, 2] @ away) > float(NATURAL_APPROACH["right"][:2] @ away) + 0.3  # turned 50°
    assert np.linalg.norm((g.translation - centre)[:2]) == pytest.approx(0.04, abs=1e-6)  # body radius


def test_side_grasp_turns_away_from_a_neighbour_in_the_hands_way() -> None:
    from v2c_executor.primitives import NATURAL_APPROACH, grasp_candidates, hand_clearance

    orange = _round("orange", (0.5, 0.0), 0.037, 0.074, [], 2)
    preferred = grasp_candidates(orange, "right", {"orange": orange}, TABLE_TOP + 0.05)[0]
    np.testing.assert_allclose(preferred.rotation[:, 2], NATURAL_APPROACH["right"], atol=1e-9)
    # a box where the preferred approach's fingers would be
    fingers = preferred.translation + 0.09 * preferred.rotation[:, 0]
    box = DetectedObject(
        4,
        "milk box",
        "box",
        np.array([fingers[0], fingers[1], TABLE_TOP + 0.1]),
        np.eye(3),
        np.array([0.07, 0.07, 0.2]),
        1.0,
        900,
    )
    objects = {"orange": orange, "milk box": box}
    assert hand_clearance(preferred, [box]) < 0.0
    chosen = grasp_candidates(orange, "right", objects, TABLE_TOP + 0.05)[0]
    assert hand_clearance(chosen, [box]) > hand_clearance(preferred, [box])
    assert np.linalg.norm(chosen.translation[:2] - orange.position[:2]) == pytest.approx(0.037, abs=1e-6)


def test_nothing_may_stand_under_the_palm_at_the_pre_grasp_pose() -> None:
    """Primitives reach seed 4001: a distractor block 1.3 cm into the footprint behind the palm
    passed the sweep's overlap tolerance, and the palm came down on it (392 N). Under the palm the
    overlap counts 2 cm more: that approach is out, and the grasp turns away from the block."""
    from v2c_executor.primitives import (
        HAND_FOOTPRINT,
        NATURAL_APPROACH,
        PALM_MARGIN,
        PrimitiveConfig,
        footprint_distance,
        grasp_candidates,
        hand_clearance,
    )

    orange = _round("orange", (0.5, 0.0), 0.037, 0.074, [], 2)
    natural = grasp_candidates(orange, "right", {"orange": orange}, TABLE_TOP + 0.05)[0]
    np.testing.assert_allclose(natural.rotation[:, 2], NATURAL_APPROACH["right"], atol=1e-9)
    # a 10 x 5 cm block, long across the approach, its footprint 1.3 cm into the palm's back at the
    # pre-grasp pose
    behind = natural.translation - (0.14 - 0.013 + 0.025 + 0.005) * natural.rotation[:, 2]
    block = DetectedObject(
        4, "distractor", "box", np.array([behind[0], behind[1], TABLE_TOP + 0.023]), natural.rotation[:, [0, 2, 1]] * [1, 1, -1],
        np.array([0.10, 0.05, 0.046]), 1.0, 900,
    )  # fmt: skip
    sweep = natural.translation[:2] + HAND_FOOTPRINT @ np.vstack([natural.rotation[:2, 0], natural.rotation[:2, 2]])
    assert float(np.min(footprint_distance(sweep, block))) == pytest.approx(-0.013, abs=1e-3)
    tolerance = PrimitiveConfig().min_clearance
    assert float(np.min(footprint_distance(sweep, block))) > tolerance  # the sweep alone let it through
    assert hand_clearance(natural, [block]) == pytest.approx(-0.013 - PALM_MARGIN, abs=1e-3)
    chosen = grasp_candidates(orange, "right", {"orange": orange, "distractor": block}, TABLE_TOP + 0.05, tolerance)[0]
    assert hand_clearance(chosen, [block]) >= tolerance
    assert float(chosen.rotation[:, 2] @ natural.rotation[:, 2]) < np.cos(np.radians(5.0))


def test_footprints_follow_the_seen_outline_a_pans_handle_and_a_boards_faces() -> None:
    """Watch-and-act seed 7,000,000: an egg 15 cm from a pan's rim, its handle pointing away, was
    refused (every left hand approach swept through the circle round the pan's corners). The
    footprint is the body's circle and the handle's box; a long box's is its rectangle."""
    from v2c_executor.primitives import BOX_MARGIN, FOOTPRINT_MARGIN, footprint_distance, grasp_candidates

    body = np.array([0.60, 0.32, TABLE_TOP + 0.03])
    contain = PartFrame(
        "contain", body + np.array([0.0, 0.0, 0.027]), np.eye(3), np.array([0.256, 0.256, 0.054]), 15000
    )
    handle = PartFrame("grasp", np.array([0.80, 0.32, TABLE_TOP + 0.05]), np.eye(3), np.array([0.2, 0.026, 0.02]), 1000)
    pan = DetectedObject(
        1, "pan", "cylinder", np.array([0.68, 0.32, TABLE_TOP + 0.03]), np.eye(3), np.array([0.46, 0.26, 0.06]),
        1.0, 16000, (contain, handle),
    )  # fmt: skip
    beside = np.array([[0.60, 0.32 - 0.13 - 0.05], [0.80, 0.32 + 0.013 + 0.05], [0.60 - 0.13 - 0.05, 0.32]])
    np.testing.assert_allclose(footprint_distance(beside, pan), 0.05 - FOOTPRINT_MARGIN, atol=1e-9)
    # the old circle through the seen extents' corners put the near side's point 6.7 cm inside
    assert float(np.linalg.norm(beside[0] - pan.position[:2])) < 0.5 * np.hypot(0.46, 0.26)
    egg = _round("egg", (0.52, 0.06), 0.023, 0.046, [], 2)
    g = grasp_candidates(egg, "left", {"egg": egg, "pan": pan}, TABLE_TOP + 0.05, -0.02)[0]
    assert np.linalg.norm(g.translation[:2] - egg.position[:2]) == pytest.approx(0.023, abs=1e-6)
    # a cutting board, 34 x 21 cm, turned 30 degrees: 5 cm off its long face, and off its corner
    yaw = pin.exp3(np.array([0.0, 0.0, np.radians(30.0)]))
    board = DetectedObject(
        3, "cutting board", "box", np.array([0.5, -0.3, TABLE_TOP + 0.01]), yaw, np.array([0.34, 0.21, 0.02]), 1.0, 9000
    )
    face = board.position[:2] + (0.105 + 0.05) * yaw[:2, 1]
    corner = board.position[:2] + yaw[:2, :2] @ np.array([0.17 + 0.03, 0.105 + 0.04])
    np.testing.assert_allclose(
        footprint_distance(np.array([face, corner]), board), [0.05 - BOX_MARGIN, 0.05 - BOX_MARGIN]
    )


def test_a_move_free_about_an_axis_holds_the_point_and_the_axis_and_leaves_the_turn_to_the_controller() -> None:
    """Pour seed 4011: reaching across the body with the orientation the cup was taken with, the
    left arm came to its joint limits, flipped over at 3 rad/s turning back from the tilt and spun
    the robot 33° on its soles. The pour's moves now hold the cup's centre and axis only."""
    from v2c_executor.primitives import Move, Targets, WorldView

    axis, point = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.04])  # hand frame: cup axis, centre
    now = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.7])), np.array([0.5, 0.3, 1.1]))
    end = pin.SE3(pin.exp3(np.array([0.0, 0.0, -0.4])), np.array([0.5, -0.1, 1.1]))
    view = WorldView(0.0, {"left": now}, {"left": now}, {})
    targets = Targets(hands={"left": now})
    move = Move("over target", lambda v: {"left": end}, FAST, via=True, free_axis=axis, free_point=point)
    move.begin(view, targets)
    view.time = move.duration
    move.update(view, targets)
    got = targets.hands["left"]
    np.testing.assert_allclose(got.rotation, now.rotation)  # the turn is left as it is
    np.testing.assert_allclose(got.act(point), end.act(point), atol=1e-12)  # the cup's centre on the path
    free, p, direction = targets.free_axis["left"]
    np.testing.assert_allclose(direction, end.rotation @ axis, atol=1e-12)
    np.testing.assert_allclose(p, point)
    np.testing.assert_allclose(free, axis)
    # arrived: the cup's centre and axis are where they should be, whatever the turn about the axis
    view.hand_pose["left"] = pin.SE3(
        end.rotation @ pin.exp3(0.9 * axis), end.act(point) - end.rotation @ pin.exp3(0.9 * axis) @ point
    )
    assert move.update(view, targets)
    fixed = Move("over target", lambda v: {"left": end}, FAST, via=True)
    fixed.begin(view, targets)
    assert "left" not in targets.free_axis  # a move with a full pose target takes the turn back


def test_a_guarded_move_that_runs_into_something_fails_naming_it() -> None:
    from v2c_executor.primitives import Move, PrimitiveFailed, Targets, WorldView

    now = pin.SE3(np.eye(3), np.array([0.5, -0.3, 1.1]))
    end = pin.SE3(np.eye(3), np.array([0.6, -0.1, 1.0]))
    view = WorldView(0.0, {"right": now}, {"right": now}, {})
    targets = Targets(hands={"right": now})
    move = Move("pre-grasp", lambda v: {"right": end}, FAST, guard=True)
    move.begin(view, targets)
    view.hand_force = {"right": FAST.collision_force - 1.0}
    assert not move.update(view, targets)  # below the limit: on its way
    view.hand_force, view.hand_hit = {"right": FAST.collision_force + 100.0}, {"right": "bowl"}
    with pytest.raises(PrimitiveFailed, match=r"the right hand ran into the bowl \(\d+ N\) on its pre-grasp move"):
        move.update(view, targets)
    view.hand_hit = {}  # a body without a name
    with pytest.raises(PrimitiveFailed, match="ran into something"):
        move.update(view, targets)


def test_a_side_grasp_closes_higher_to_pass_over_a_low_neighbour_but_not_over_a_tall_one() -> None:
    """Pour seed 4009: the palm, just inside a butter box's footprint, came down on its top. The
    grasp now closes just high enough for the hand to pass over a low neighbour; a tall one
    cannot be passed over, so the grasp stays at the grasp region's height."""
    from v2c_executor.primitives import GRASP_RAISE, LOWEST_FINGER, grasp_candidates, hand_clearance

    glass = _round("glass", (0.5, 0.0), 0.036, 0.13, [], 2)
    alone = grasp_candidates(glass, "right", {"glass": glass}, TABLE_TOP + 0.05)[0]
    behind = alone.translation - 0.1 * alone.rotation[:, 2]  # under the pre-grasp pose
    low = detected("butter box", (float(behind[0]), float(behind[1])), (0.06, 0.06, 0.05), 3, "")
    assert hand_clearance(alone, [low]) < 0.0  # in the way at the glass's grasp height
    raised = grasp_candidates(glass, "right", {"glass": glass, "butter box": low}, TABLE_TOP + 0.05, -0.02)[0]
    over = TABLE_TOP + 0.05 + LOWEST_FINGER
    assert raised.translation[2] == pytest.approx(over, abs=2e-3)
    assert alone.translation[2] < raised.translation[2] <= alone.translation[2] + GRASP_RAISE
    assert hand_clearance(raised, [low]) == np.inf  # the box is below the hand now
    tall = detected("bottle", (float(behind[0]), float(behind[1])), (0.06, 0.06, 0.25), 3, "")
    kept = grasp_candidates(glass, "right", {"glass": glass, "bottle": tall}, TABLE_TOP + 0.05, -np.inf)[0]
    assert kept.translation[2] == pytest.approx(alone.translation[2])


def test_a_hand_travels_over_a_tall_object_in_its_way_before_it_goes_down() -> None:
    """Seed 4018: a bottle stood under the left hand's home pose, and the straight way down to
    above the pre-grasp pose ran the palm into its top. The reach now travels above it first."""
    from v2c_executor.primitives import LOWEST_FINGER, Reach, WorldView, path_blocker_top

    orange = _round("orange", (0.62, 0.12), 0.035, 0.07, [], 2)
    home = pin.SE3(np.eye(3), np.array([0.5, 0.3, 1.35]))
    bottle = _round("bottle", (0.5, 0.28), 0.035, 0.26, [], 3)
    view = WorldView(0.0, {"left": home}, {"left": home}, {"orange": orange, "bottle": bottle})
    moves = {ph.label: ph for ph in Reach(("left",), "orange", None, FAST).plan(view)}
    assert "travel" in moves
    travel = moves["travel"].goal(view)["left"]
    above = moves["above"].goal(view)["left"]
    top = TABLE_TOP + 0.26
    assert travel.translation[2] >= top + LOWEST_FINGER
    np.testing.assert_allclose(travel.translation[:2], above.translation[:2])
    assert path_blocker_top(home.translation, travel.translation, [bottle]) is None
    assert path_blocker_top(home.translation, above.translation, [bottle]) == pytest.approx(top)
    clear = WorldView(0.0, {"left": home}, {"left": home}, {"orange": orange})
    assert "travel" not in {ph.label for ph in Reach(("left",), "orange", None, FAST).plan(clear)}


def test_a_low_hand_whose_way_crosses_the_object_itself_rises_and_travels_over_it() -> None:
    """The demo's seed 0: having put the milk box down, the right hand stood 1 cm above the
    cup's top, beside it, and the way up to above the cup's pre-grasp pose crossed the cup (45 N
    collision). The reach now rises straight up first and travels over it; from a hand high
    above, the same reach keeps its direct way."""
    from v2c_executor.primitives import LOWEST_FINGER, Reach, WorldView

    cup = _round("cup", (0.476, -0.267), 0.04, 0.10, [], 2)
    low = pin.SE3(np.eye(3), np.array([0.556, -0.17, TABLE_TOP + 0.115]))
    view = WorldView(0.0, {"right": low}, {"right": low}, {"cup": cup})
    moves = {ph.label: ph for ph in Reach(("right",), "cup", None, FAST).plan(view)}
    assert list(moves)[:3] == ["rise", "travel", "above"]
    rise = moves["rise"].goal(view)["right"].translation
    np.testing.assert_allclose(rise[:2], low.translation[:2])
    assert rise[2] >= TABLE_TOP + 0.10 + LOWEST_FINGER
    assert moves["travel"].goal(view)["right"].translation[2] == pytest.approx(rise[2])
    high = pin.SE3(np.eye(3), np.array([0.556, -0.17, TABLE_TOP + 0.4]))
    view = WorldView(0.0, {"right": high}, {"right": high}, {"cup": cup})
    assert [ph.label for ph in Reach(("right",), "cup", None, FAST).plan(view)] == ["above", "pre-grasp", "grasp"]


def test_a_held_object_that_perception_lost_is_still_the_one_used(robot: KinematicModel) -> None:
    """The object in a hand may leave /v2c/objects (held in front of the body, out of the head
    camera's view): the next command on it grounds to the held object (no reach check, no lookup
    of its perceived pose) instead of failing."""
    plant = KinematicPlant(robot, kitchen())
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(kitchen())
    ex.submit("righthand take milk box")
    while ex.busy and plant.time < 30:
        ex.tick()
    assert ex.view.held["right"].name == "milk box"
    ex.set_objects([o for o in kitchen() if o.name != "milk box"])
    assert ex.submit("righthand pour milk to cup").state == "idle"
    while ex.busy and plant.time < 60:
        ex.tick()
    assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]


def test_the_object_named_is_taken_before_another_that_answers_to_the_word(robot: KinematicModel) -> None:
    """``take cup`` with a cup on the right and a mug (which answers to "cup" too) nearer the
    right shoulder: the right hand takes the cup, not the mug across the table (a physical run
    of seed 3006 carried the right hand over to the mug and reported the take done); with the
    cup gone from view, the mug."""
    cup = detected("cup", (0.62, -0.38), (0.08, 0.08, 0.095), 3, "grasp contain")
    mug = detected("mug", (0.42, -0.05), (0.09, 0.09, 0.1), 9, "grasp contain")
    ex, _ = run(robot, ["righthand take cup"], [cup, mug])
    assert [h.result for h in ex.history] == ["ok"], [(h.command, h.reason) for h in ex.history]
    assert ex.view.held["right"].name == "cup"
    ex, _ = run(robot, ["righthand take cup"], [mug])
    assert [h.result for h in ex.history] == ["ok"], [(h.command, h.reason) for h in ex.history]
    assert ex.view.held["right"].name == "mug"


def test_a_fault_inside_a_primitive_fails_its_command_and_the_executor_goes_on(robot: KinematicModel) -> None:
    """An exception raised while a command runs (a bug, or the plant rejecting a target) ends
    that command as failed with the error as its reason and drops the queue; the executor keeps
    running and carries out the next command."""
    plant = KinematicPlant(robot, kitchen())
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(kitchen())
    ex.submit("righthand reach cup")
    ex.submit("righthand take milk box")
    ex.tick()

    def broken(view: object, targets: object) -> None:
        raise ValueError("synergy must be in [0, 1], got -2e-16")

    ex.current[0].step = broken
    assert ex.tick().state == "failed"
    assert ex.history[-1].reason.startswith("reach: internal error: ValueError: synergy must be in [0, 1]")
    assert not ex.busy and "1 queued command(s) dropped" in ex.history[-1].reason
    ex.submit("righthand take milk box")
    while ex.busy and plant.time < 30:
        ex.tick()
    assert ex.history[-1].result == "ok" and ex.view.held["right"].name == "milk box"


def test_a_take_whose_every_approach_is_blocked_fails_before_the_robot_moves(robot: KinematicModel) -> None:
    """An orange hemmed in by boxes on every side a right hand could come from: the take fails at
    once, naming a neighbour in the way, and the joints never move (a palm driven into the
    neighbour had pushed it at 680 N)."""
    from v2c_executor.primitives import NATURAL_APPROACH

    orange = _round("orange", (0.5, -0.1), 0.037, 0.074, [], 2)
    walls = []
    for k, turn in enumerate(np.radians([-50.0, -25.0, 0.0, 25.0, 50.0])):
        back = -(pin_rotz(turn) @ NATURAL_APPROACH["right"])  # where the hand comes from
        xy = orange.position[:2] + 0.1 * back[:2]
        walls.append(detected(f"box{k}", (float(xy[0]), float(xy[1])), (0.08, 0.08, 0.2), 10 + k, ""))
    objects = [orange, *walls]
    plant = KinematicPlant(robot, objects)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(objects)
    q0 = plant.configuration().copy()
    assert ex.submit("righthand take orange").state == "idle"
    for _ in range(50):
        ex.tick()
    last = ex.history[-1]
    assert last.result == "failed" and "blocked" in last.reason and "box" in last.reason, last
    np.testing.assert_array_equal(plant.configuration()[7:], q0[7:])


def test_a_take_blocked_on_the_hands_side_comes_round_the_object(robot: KinematicModel) -> None:
    """A tall box 10 cm behind an orange on the right hand's natural way in: every approach within
    the natural turn sweeps the hand into it, so the hand comes round the orange (more than
    ``APPROACH_TURN``, at most ``WIDE_TURN`` from its natural direction) and takes it."""
    from v2c_executor.primitives import (
        APPROACH_TURN,
        NATURAL_APPROACH,
        WIDE_TURN,
        _horizontal,
        grasp_approaches,
        grasp_pose,
        hand_clearance,
    )

    orange = _round("orange", (0.5, -0.1), 0.037, 0.074, [], 2)
    xy = orange.position[:2] - 0.1 * NATURAL_APPROACH["right"][:2]
    wall = detected("box", (float(xy[0]), float(xy[1])), (0.08, 0.08, 0.2), 10, "")
    floor = TABLE_TOP + FAST.support_clearance
    for z, _ in grasp_approaches(orange, "right"):
        g = grasp_pose(orange, "right", z)
        g.translation = np.array([*g.translation[:2], max(float(g.translation[2]), floor)])
        assert hand_clearance(g, [wall]) < FAST.min_clearance
    plant = KinematicPlant(robot, [orange, wall])
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects([orange, wall])
    ex.submit("righthand take orange")
    while ex.busy and plant.time < 30:
        ex.tick()
    assert ex.history[-1].result == "ok" and ex.view.held["right"].name == "orange", ex.history[-1]
    approach = _horizontal(ex.view.hand_pose["right"].rotation[:, 2])
    turn = float(np.arccos(np.clip(approach @ NATURAL_APPROACH["right"], -1.0, 1.0)))
    assert APPROACH_TURN + np.radians(5.0) < turn <= WIDE_TURN + np.radians(5.0), np.degrees(turn)


def pin_rotz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_a_turned_box_is_taken_by_whichever_face_near_the_hands_way_is_clear() -> None:
    """A box turned 20° offers the right hand two faces within the approach turn; a neighbour
    behind the preferred one's palm makes the grasp take the other, clearer one."""
    from v2c_executor.primitives import grasp_approaches, grasp_candidates, hand_clearance

    rot = pin_rotz(np.radians(20.0))
    centre = np.array([0.5, -0.1, TABLE_TOP + 0.1])
    box = DetectedObject(2, "milk box", "box", centre, rot, np.array([0.07, 0.07, 0.2]), 1.0, 900)
    faces = grasp_approaches(box, "right")
    assert len(faces) == 2
    alone = grasp_candidates(box, "right", {"milk box": box}, TABLE_TOP + 0.05)[0]
    behind = alone.translation - 0.08 * alone.rotation[:, 2]
    blocker = detected("cup", (float(behind[0]), float(behind[1])), (0.06, 0.06, 0.1), 3, "")
    chosen = grasp_candidates(box, "right", {"milk box": box, "cup": blocker}, TABLE_TOP + 0.05)[0]
    assert hand_clearance(chosen, [blocker]) > hand_clearance(alone, [blocker]) + 0.01
    assert abs(float(chosen.rotation[:, 2] @ alone.rotation[:, 2])) < 1e-6  # the perpendicular face


def test_the_reach_judge_takes_a_box_side_grasp_on_any_vertical_face() -> None:
    from robot_description.catalog import CATALOG
    from v2c_executor.evaluate import grasp_distance

    spec, pose = CATALOG["milk box"], np.eye(4)
    (side,) = [g for g in spec.grasps if g.name == "side"]
    x, _, z = side.xyz
    for point in ([x, 0.0, z], [-x, 0.0, z], [0.0, x, z], [0.0, -x, z]):
        assert grasp_distance(spec, 1.0, pose, np.array(point)) == pytest.approx(0.0, abs=1e-9)
    assert grasp_distance(spec, 1.0, pose, np.array([0.0, 0.0, z])) == pytest.approx(abs(x), abs=1e-9)
    assert grasp_distance(spec, 1.0, pose, np.array([x, 0.0, z + 0.05])) == pytest.approx(0.05, abs=1e-9)


def test_a_hand_holding_something_else_puts_it_back_before_it_takes_the_next(robot: KinematicModel) -> None:
    """'take cup' then 'pour milk to cup' (the demo's mistranslated first clip): the right hand
    places the cup back where it stood, then takes the milk box and pours; it never opens over
    the table with the cup still in it, and rises clear of the cup before it moves on."""
    objects = kitchen()
    plant = KinematicPlant(robot, objects)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(objects)
    ex.submit("righthand take cup")
    while ex.busy and plant.time < 30:
        ex.tick()
    assert ex.submit("righthand pour milk to cup").state == "idle"
    steps: list[str] = []
    while ex.busy and plant.time < 90:
        status = ex.tick()
        if status.primitive and (not steps or steps[-1] != status.primitive):
            steps.append(status.primitive)
    assert [h.result for h in ex.history] == ["ok", "ok"], ex.history
    assert list(dict.fromkeys(s.split("/")[0] for s in steps)) == ["place", "take", "pour"]
    # the hand that let the cup go beside it rises clear before it travels to the milk box
    assert steps[steps.index("place/withdraw") + 1 :][:3] == ["take", "take/open", "take/rise"], steps
    assert ex.view.held["right"].name == "milk box"


def test_a_hand_that_stops_short_of_its_grasp_plans_again_with_another_approach(robot: KinematicModel) -> None:
    """A cup 22 cm right of the body's middle and 30 cm out, for the left hand: its best approach
    stops 2.3 cm short of the grasp pose (an arm joint at its limit). Allowed no retry, the take
    fails there; allowed them, the hand plans again from where it stopped with an approach at
    least ``retry_turn`` from that one and takes the cup."""
    import dataclasses

    cup = dataclasses.replace(detected("cup", (0.30, -0.22), (0.08, 0.08, 0.095), 3, "grasp contain"), shape="cylinder")
    for retries in (0, 2):
        config = dataclasses.replace(CONFIG, primitives=dataclasses.replace(FAST, approach_retries=retries))
        plant = KinematicPlant(robot, [cup], grasp_radius=0.06)
        ex = Executor(robot, plant, config)
        ex.set_objects([cup])
        ex.submit("lefthand take cup")
        take = None
        while ex.busy and plant.time < 30.0:
            ex.tick()
            take = ex.current[0] if ex.current else take
        last = ex.history[-1]
        if retries == 0:
            assert last.result == "failed" and "stopped" in last.reason and "grasp pose" in last.reason, last
            assert take.stopped == []
            continue
        assert last.result == "ok", last
        assert ex.view.held["left"].name == "cup"
        assert len(take.stopped) == 1
        used = take.grasps["left"].rotation[:, 2]
        assert float(used[:2] @ take.stopped[0][:2]) / np.linalg.norm(used[:2]) <= np.cos(FAST.retry_turn) + 1e-9


class _MissesOnce(KinematicPlant):
    """A kinematic plant whose hands feel nothing while they close for the first time (the object
    pushed away as the hand came); from the next closing on they feel what :class:`KinematicPlant`
    feels."""

    closings = 0

    def command(self, q: np.ndarray, synergy: dict[str, float]) -> None:
        if any(self.synergy.get(s, 0.0) < 0.5 <= v for s, v in synergy.items()):
            self.closings += 1
        super().command(q, synergy)

    def grasped(self, side: str) -> bool:
        return self.closings > 1 and super().grasped(side)


def test_a_take_that_closed_on_nothing_backs_off_and_takes_it_with_another_approach(robot: KinematicModel) -> None:
    """The first close of a take feels nothing. Allowed no retry, the take fails there; allowed
    them, the hand opens, backs off along its approach by the pre-grasp stand-off, and takes the
    orange with an approach at least ``retry_turn`` from the first one; with no approach that far
    from it, the take fails saying both."""
    import dataclasses

    orange = _round("orange", (0.45, -0.2), 0.037, 0.074, [], 2)
    for retries, turn in ((0, FAST.retry_turn), (2, np.pi + 0.1), (2, FAST.retry_turn)):
        primitives = dataclasses.replace(FAST, approach_retries=retries, retry_turn=turn)
        config = dataclasses.replace(CONFIG, primitives=primitives)
        plant = _MissesOnce(robot, [orange])
        ex = Executor(robot, plant, config)
        ex.set_objects([orange])
        ex.submit("righthand take orange")
        take, phases, backed = None, [], None
        while ex.busy and plant.time < 30.0:
            status = ex.tick()
            take = ex.current[0] if ex.current else take
            if status.primitive and (not phases or phases[-1] != status.primitive):
                phases.append(status.primitive)
                if status.primitive == "take/back off":
                    closed = ex.view.hand_pose["right"].translation.copy()
            if phases and phases[-1] == "take/back off":
                backed = ex.view.hand_pose["right"].translation.copy()
        last = ex.history[-1]
        if retries == 0:
            assert last.result == "failed" and "nothing between the right hand's fingers" in last.reason, last
            assert "take/back off" not in phases
            continue
        if turn > np.pi:
            assert last.result == "failed" and "closed on nothing, and no other right hand approach" in last.reason
            continue
        assert last.result == "ok" and ex.view.held["right"].name == "orange", last
        i = phases.index("take/back off")
        assert phases[i - 2 : i] == ["take/close", "take/open"] and phases.count("take/close") == 2, phases
        assert len(take.stopped) == 1
        away = take.stopped[0] @ (closed - backed)  # backed off along the first approach
        assert away == pytest.approx(FAST.pregrasp, abs=FAST.via_tolerance), away
        used = take.grasps["right"].rotation[:, 2]
        assert float(used[:2] @ take.stopped[0][:2]) / np.linalg.norm(used[:2]) <= np.cos(FAST.retry_turn) + 1e-9


def test_a_poured_container_crosses_over_a_tall_bottle_in_its_way(robot: KinematicModel) -> None:
    """A 26 cm bottle between the milk box and the cup: the lifted milk box rises until its bottom
    clears the bottle's top by ``tool_clearance``, crosses, comes down over the cup and pours.
    Without the bottle it goes straight over (no rise, no crossing)."""
    from v2c_executor.primitives import RISE_MIN

    milk, cup = kitchen()[0], kitchen()[1]
    bottle = detected("bottle", (0.49, -0.12), (0.07, 0.07, 0.26), 9, "grasp")
    half = float(milk.extent[2]) / 2
    for objects in ([milk, cup, bottle], [milk, cup]):
        plant = KinematicPlant(robot, objects)
        ex = Executor(robot, plant, CONFIG)
        ex.set_objects(objects)
        ex.submit("righthand take milk box")
        ex.submit("righthand pour milk to cup")
        phases, lowest = [], np.inf
        while ex.busy and plant.time < 60.0:
            ex.tick()
            held = ex.view.held.get("right")
            if ex.status.command.startswith("righthand pour") and held is not None:
                phases.append(ex.status.primitive)
                box = ex.view.hand_pose["right"] * held.hand_to_object
                bottom = box.translation - box.rotation[:, 2] * half
                if np.linalg.norm(bottom[:2] - bottle.position[:2]) < 0.07:
                    lowest = min(lowest, float(bottom[2]))
        assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]
        crossed = {"pour/rise", "pour/across"} <= set(phases)
        if bottle in objects:
            assert crossed, sorted(set(phases))
            assert np.isfinite(lowest) and lowest >= TABLE_TOP + 0.26 + FAST.tool_clearance - RISE_MIN, "over its top"
        else:
            assert not crossed and "pour/over target" in phases
