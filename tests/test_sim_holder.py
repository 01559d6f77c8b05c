"""v2c_sim: a tool standing head down in the utensil holder (``SceneConfig.tool_holder``), what
the vision core makes of it, and the executor's pinch grasp and tip estimate on that view."""

from __future__ import annotations

import numpy as np
import pytest

from robot_description import humanoid as H
from robot_description.catalog import HOLDER_SLOT, TABLE_SIZE, UTENSIL_HOLDER
from v2c_executor.primitives import PINCH_POINT, pinch_grasp, pinched, tool_tip
from v2c_sim.camera import Camera
from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y, SceneConfig, build_scene
from v2c_vision.core import detect_in_frame


@pytest.mark.parametrize(("tool", "seed"), [("spoon", 4000), ("knife", 4001)])
def test_a_tool_stands_in_the_holder_and_the_vision_core_sees_its_handle(tool: str, seed: int) -> None:
    """The tool stands in the holder's slot, within 12° of vertical (the knife leans 10° on the slot's wall), its tip inside the slot; seen
    by the head camera, it is a standing tool whose handle the executor pinches (the pinch point
    on the handle's axis, over the holder's top by more than the fingers' reach below it), and
    its hidden tip is estimated within 1.5 cm."""
    config = SceneConfig(
        num_objects=4,
        required=(tool, "bowl"),
        required_y=HAND_SIDE_Y["right"],
        required_gap=HAND_ROOM,
        num_distractors=1,
        tool_holder=tool,
    )
    with build_scene(seed, config) as scene:
        assert UTENSIL_HOLDER.name in scene.objects and tool in scene.objects
        pose, holder = scene.object_pose(tool), scene.object_pose(UTENSIL_HOLDER.name)
        spec, scale = scene.objects[tool].spec, scene.objects[tool].scale
        assert pose[2, 0] < -np.cos(np.radians(12.0)), "head down, handle up"
        tip = (pose @ np.array([spec.bounds[1][0] * scale, 0.0, 0.0, 1.0]))[:3]
        local = (np.linalg.inv(holder) @ np.append(tip, 1.0))[:3]
        assert np.all(np.abs(local[:2]) < np.asarray(HOLDER_SLOT[:2]) / 2 + 1e-3) and local[2] < HOLDER_SLOT[2], local
        seen = {o.name: o for o in detect_in_frame(Camera(scene.world).render(scene.robot.frame_pose(H.HEAD_CAMERA)))}
        obj = seen[tool]
        assert pinched(obj) and not pinched(seen["bowl"])
        grasp = pinch_grasp(obj, "right", np.array([0.45, 0.9, 0.0]))
        handle = grasp.act(PINCH_POINT)
        axis_point = pose[:3, 3] + pose[:3, 0] * float((pose[2, 3] - handle[2]) / -pose[2, 0])
        assert np.linalg.norm(handle[:2] - axis_point[:2]) < 0.01
        assert grasp.translation[2] - 0.046 > TABLE_SIZE[2] + UTENSIL_HOLDER.size[2]
        assert np.linalg.norm(tool_tip(obj, seen) - tip) < 0.015


def test_default_scenes_have_no_holder_and_a_holder_takes_only_a_required_tool() -> None:
    with build_scene(4000, SceneConfig(required=("spoon",), with_robot=False, settle_time=0.0)) as scene:
        assert UTENSIL_HOLDER.name not in scene.objects
        assert abs(scene.object_pose("spoon")[2, 2]) > 0.99, "the spoon lies flat"
    with pytest.raises(ValueError):
        SceneConfig(required=("cup",), tool_holder="cup")
    with pytest.raises(ValueError):
        SceneConfig(required=("bowl",), tool_holder="spoon")


def test_the_committed_holder_urdf_is_the_generated_one() -> None:
    from test_robot_description import same_urdf

    from robot_description.catalog import generate_holder_urdf

    path, text = generate_holder_urdf()
    assert same_urdf(path.read_text(), text), "stale: run python -m robot_description.catalog"
