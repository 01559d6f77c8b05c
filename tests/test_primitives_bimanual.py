"""Two-handed take and place: both hands pinch an object's left and right rims from above
(:func:`v2c_executor.primitives.bimanual_grasps`), and each hand carries and puts the object down
by its own hold on it; on the physical plant a tray is taken that way."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from v2c_executor.primitives import (
    PINCH_POINT,
    RIM_BACK,
    RIM_CORNER,
    RIM_DEPTH,
    RIM_INSET,
    RIM_TILT,
    Held,
    Place,
    PrimitiveConfig,
    Targets,
    WorldView,
    bimanual_grasps,
    top,
)
from v2c_vision.core import DetectedObject, PartFrame

TABLE_TOP = 0.95


def rimmed(name: str, extent: tuple[float, float, float], yaw: float) -> DetectedObject:
    """A flat rimmed object on the table at (0.6, 0.05), turned ``yaw`` (rad) about the vertical."""
    rot = pin.exp3(np.array([0.0, 0.0, yaw]))
    centre = np.array([0.6, 0.05, TABLE_TOP + extent[2] / 2])
    rim = PartFrame("w-grasp", centre, rot, np.asarray(extent), 800)
    return DetectedObject(1, name, "box", centre, rot, np.asarray(extent), 1.0, 1000, (rim,))


def check_pinch(grasp: pin.SE3, obj: DetectedObject, outward: np.ndarray) -> np.ndarray:
    """Assert a rim pinch (palm down, tipped RIM_TILT, fingers inward across the rim, the rim
    along the flexion axis, the thumb and fingers meeting RIM_DEPTH below the top, the palm above
    the rim and the open thumb outside it) on the rim whose outward normal is ``outward``; return
    where the thumb and fingers meet (world, m)."""
    pinch = grasp.act(PINCH_POINT)
    assert pinch[2] == pytest.approx(float(top(obj)[2]) - RIM_DEPTH, abs=1e-9)
    assert float(grasp.rotation[2, 2]) == pytest.approx(-np.cos(RIM_TILT), abs=1e-9)
    assert float(grasp.rotation[:, 0] @ -outward) == pytest.approx(np.cos(RIM_TILT), abs=1e-9)
    assert abs(float(grasp.rotation[:, 1] @ outward)) < 1e-9 and abs(float(grasp.rotation[2, 1])) < 1e-9
    assert grasp.translation[2] > float(top(obj)[2]) + 0.03
    assert float((grasp.act(np.array([-0.08, 0.0, 0.0])) - pinch) @ outward) > 0.06
    return pinch


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.7, -1.4])
def test_both_hands_pinch_a_trays_left_and_right_rims_from_above_at_their_near_ends(yaw: float) -> None:
    """A 3.5 cm tray: the palm used to face the rim from the side, its centre clamped 5 cm above
    the table, so the fingers closed over the rim and felt nothing (seed 4000). Each hand pinches
    its rim at the end nearest the robot, RIM_CORNER short of it."""
    tray = rimmed("tray", (0.33, 0.24, 0.035), yaw)
    grasps = bimanual_grasps(tray)
    rot = np.asarray(tray.rotation)
    k = int(np.argmax(np.abs(rot[1, :2])))
    lateral = rot[:, k] * np.sign(rot[1, k])
    along = np.cross([0.0, 0.0, 1.0], lateral)
    half, run = float(tray.extent[k]) / 2, float(tray.extent[1 - k]) / 2 - RIM_CORNER
    for side, sign in (("left", 1.0), ("right", -1.0)):
        pinch = check_pinch(grasps[side], tray, sign * lateral)
        assert float((pinch - tray.position) @ lateral) == pytest.approx(sign * (half - RIM_INSET), abs=1e-9)
        slid = float((pinch - tray.position) @ along)
        assert abs(slid) == pytest.approx(run, abs=1e-9) and slid * along[0] < 0.0  # towards the robot


def test_a_round_object_is_pinched_behind_its_sides_whatever_its_seen_yaw() -> None:
    """A plate is seen as a low box of equal sides, its axes anywhere. Turned 37°, its rims across
    those axes put the left hand on the far rim, fingers pointing back at the body; across world y
    at 0.65 m, both arms reached forward till the centre of mass stood at the support's edge
    (seed 4008). A round object is pinched RIM_BACK round from its sides towards the robot."""
    plate = rimmed("plate", (0.22, 0.216, 0.02), np.radians(37.0))
    grasps = bimanual_grasps(plate)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        outward = np.array([-np.sin(RIM_BACK), sign * np.cos(RIM_BACK), 0.0])
        pinch = check_pinch(grasps[side], plate, outward)
        assert pinch[:2] - plate.position[:2] == pytest.approx((0.109 - RIM_INSET) * outward[:2], abs=1e-9)


def test_each_hand_places_the_object_by_its_own_hold() -> None:
    """The two hands hold the object at different poses in their grasp frames (the right hand
    closed 1.5 cm low and 1 cm forward of its grasp pose); each hand's over and lower poses put
    the object where its own hold says, at the place it was taken from and lifted over it. With
    the first hand's hold used for both, a hand was sent 5 cm off and stopped short of its over
    or lower pose (seeds 4002, 4003)."""
    bowl = rimmed("bowl", (0.16, 0.16, 0.07), 0.4)
    grasps = bimanual_grasps(bowl)
    grasps["right"] = pin.SE3(grasps["right"].rotation, grasps["right"].translation + np.array([0.01, 0.0, -0.015]))
    world_obj = pin.SE3(np.eye(3), np.asarray(bowl.position) + np.array([0.0, 0.0, -0.035]))
    lift = np.array([0.0, 0.0, 0.1])
    hands = {s: pin.SE3(g.rotation, g.translation + lift) for s, g in grasps.items()}
    held = {s: Held("bowl", g.actInv(world_obj), world_obj.translation.copy()) for s, g in grasps.items()}
    assert not np.allclose(held["left"].hand_to_object.translation, held["right"].hand_to_object.translation)
    view = WorldView(0.0, hands, hands, {"bowl": bowl}, held=held)
    config = PrimitiveConfig()
    phases = Place(("left", "right"), "bowl", None, config).plan(view)
    over, lower = phases[0], phases[1]
    assert (over.label, lower.label) == ("over", "lower")
    for phase, height in ((over, config.lift + 0.005), (lower, 0.005)):
        phase.begin(view, Targets())
        for s, goal in phase.ends.items():
            placed = (goal * held[s].hand_to_object).translation
            assert placed == pytest.approx(world_obj.translation + np.array([0.0, 0.0, height]), abs=1e-9), s


def test_a_tray_is_taken_with_both_hands_on_the_physical_plant() -> None:
    """Seed 4000: both hands pinch the tray's rims, feel it and hold it 10 cm up (the simulator's
    judge: ≥ 5 cm above the table for 2 s), the robot steady on its feet."""
    from v2c_executor.evaluate import run_episode

    ep = run_episode("take", "bothhand", 4000, 20.0)
    assert ep.commands == ["bothhand take tray"]
    assert ep.result == "ok", ep.reason
    assert ep.success and ep.stable and ep.judge["min_height"] >= 0.05
