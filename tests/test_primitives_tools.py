"""Tools on the kinematic plant (pure): a standing tool's handle is pinched, its tip kept in the
hand, and stir and cut move that tip (not the hand) inside the container and across the fruit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_primitives import CONFIG, FAST, TABLE_TOP, detected

from robot_description.catalog import HOLDER_SLOT, UTENSIL_HOLDER
from v2c_executor.executor import Executor, KinematicPlant
from v2c_executor.primitives import PINCH_POINT, edge_drop, grasp_candidates, pinched, tool_tip
from v2c_executor.robots import default_spec
from v2c_executor.wbc.model import KinematicModel
from v2c_vision.core import DetectedObject, PartFrame

UP = np.eye(3)
HOLDER_XY = (0.5, -0.2)
HOLDER_TOP = TABLE_TOP + UTENSIL_HOLDER.size[2]


def standing_tool(name: str, length: float, handle: float, rot: np.ndarray = UP) -> DetectedObject:
    """A tool standing in the holder at :data:`HOLDER_XY` as the vision core sees it: the part above
    the holder's top (``length`` m of it along its axis ``rot[:, 2]``, from the middle of the
    holder's top), its handle (the top ``handle`` m) a ``grasp`` part."""
    base, axis = np.array([*HOLDER_XY, HOLDER_TOP]), rot[:, 2]
    seen, grip = base + axis * length / 2, base + axis * (length - handle / 2)
    parts = (PartFrame("grasp", grip, rot, np.array([0.02, 0.015, handle]), 800),)
    return DetectedObject(5, name, "box", seen, rot, np.array([0.028, 0.018, length]), 1.0, 1000, parts)


def holder() -> DetectedObject:
    size = np.asarray(UTENSIL_HOLDER.size)
    return DetectedObject(
        9, UTENSIL_HOLDER.name, "box", np.array([*HOLDER_XY, TABLE_TOP + size[2] / 2]), UP, size, 1.0, 900
    )


@pytest.fixture(scope="module")
def robot() -> KinematicModel:
    return KinematicModel(default_spec())


def test_a_standing_tools_handle_is_pinched_and_its_hidden_tip_found() -> None:
    knife, seen = standing_tool("knife", 0.17, 0.10), {"utensil holder": holder()}
    assert pinched(knife)
    lying = DetectedObject(5, "knife", "box", knife.position, UP, np.array([0.24, 0.028, 0.018]), 1.0, 900, knife.parts)
    assert not pinched(lying)
    egg = DetectedObject(6, "egg", "sphere", knife.position, UP, np.array([0.039, 0.039, 0.041]), 1.0, 900, knife.parts)
    assert not pinched(egg), "a small round object standing with a grasp region is taken with a side grasp"
    for side, down in (("right", -1.0), ("left", 1.0)):
        g = grasp_candidates(knife, side, {"knife": knife, **seen}, floor=TABLE_TOP + 0.05)[0]
        assert g.rotation[2, 1] == pytest.approx(down), "flexion axis along the handle"
        assert abs(g.rotation[2, 2]) < 1e-9, "palm facing it horizontally"
        pinch = g.act(PINCH_POINT)
        assert np.allclose(pinch[:2], HOLDER_XY) and HOLDER_TOP + 0.17 - 0.10 < pinch[2] < HOLDER_TOP + 0.17
    tip = tool_tip(knife, seen)
    assert tip == pytest.approx([*HOLDER_XY, HOLDER_TOP - HOLDER_SLOT[2]])
    assert tool_tip(knife, {}) is None


def run_tool(robot: KinematicModel, commands: list[str], objects: list[DetectedObject], phase: str):
    """Run commands on the kinematic plant; the held tool's tip (world) at every tick of ``phase``."""
    plant = KinematicPlant(robot, objects, grasp_radius=0.06)
    ex = Executor(robot, plant, CONFIG)
    ex.set_objects(objects)
    for c in commands:
        ex.submit(c)
    tips = []
    while ex.busy and plant.time < 60.0:
        ex.tick()
        held = ex.view.held.get("right")
        if ex.status.primitive == phase and held is not None:
            tips.append(ex.view.hand_pose["right"].act(held.working_point))
    return ex, np.array(tips)


@pytest.mark.parametrize("stirred", ["bowl", "egg"])
def test_stir_circles_the_spoons_tip_inside_the_bowl(robot: KinematicModel, stirred: str) -> None:
    """``stir bowl``, and ``stir egg`` (an egg is stirred in a bowl) though an egg stands by."""
    spoon = standing_tool("spoon", 0.11, 0.11)
    bowl = detected("bowl", (0.56, 0.05), (0.15, 0.15, 0.065), 6, "grasp contain")
    egg = detected("egg", (0.62, -0.12), (0.044, 0.044, 0.045), 7, "grasp")
    commands = ["righthand take spoon", f"righthand stir {stirred}"]
    ex, tips = run_tool(robot, commands, [spoon, holder(), bowl, egg], "stir/stir")
    assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]
    assert ex.history[-1].object == "bowl"
    off = np.linalg.norm(tips[:, :2] - bowl.position[:2], axis=1)
    assert off.max() == pytest.approx(FAST.stir_radius, abs=0.005), "circles of stir_radius about the centre"
    assert np.allclose(tips[:, 2], TABLE_TOP + FAST.stir_depth, atol=0.01), "near the bowl's bottom"


def test_cut_saws_the_knifes_tip_across_the_top_of_the_fruit(robot: KinematicModel) -> None:
    knife = standing_tool("knife", 0.17, 0.10)
    orange = detected("orange", (0.58, -0.02), (0.074, 0.074, 0.076), 7, "grasp")
    ex, tips = run_tool(robot, ["righthand take knife", "righthand cut orange"], [knife, holder(), orange], "cut/saw")
    assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]
    top = TABLE_TOP + 0.076
    off = np.linalg.norm(tips[:, :2] - orange.position[:2], axis=1)
    assert 0.01 < off.max() <= 0.037 - FAST.cut_margin + 0.003, "strokes over the fruit"
    assert np.all(tips[:, 2] <= top + 0.003) and tips[:, 2].min() == pytest.approx(top - FAST.cut_depth, abs=0.003)


def test_the_blades_lowest_corner_not_its_tip_saws_on_the_top(robot: KinematicModel) -> None:
    """A knife leaning 20° across its width in the slot: its hidden end leans with it, and the saw
    keeps the end's lowest corner (at most the slot's half length out from the tip) on the top."""
    assert edge_drop(UP) == 0.0
    lean = pin.utils.rotate("y", np.radians(20.0))
    drop = 0.5 * HOLDER_SLOT[1] * np.sin(np.radians(20.0))
    assert edge_drop(lean) == pytest.approx(drop)
    knife = standing_tool("knife", 0.17, 0.10, lean)
    orange = detected("orange", (0.58, -0.02), (0.074, 0.074, 0.076), 7, "grasp")
    ex, tips = run_tool(robot, ["righthand take knife", "righthand cut orange"], [knife, holder(), orange], "cut/saw")
    assert [h.result for h in ex.history] == ["ok", "ok"], [(h.command, h.reason) for h in ex.history]
    top = TABLE_TOP + 0.076
    assert tips[:, 2].min() == pytest.approx(top + drop - FAST.cut_depth, abs=0.002), "the corner, not the tip"
