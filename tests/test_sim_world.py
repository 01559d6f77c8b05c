"""v2c_sim: the robot standing on a floating base, the plant API, objects resting on the table,
renders with correct labels, depth and intrinsics, and seeded determinism."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from robot_description import catalog as C
from robot_description import humanoid as H
from v2c_sim.camera import Camera, CameraConfig, look_at
from v2c_sim.kinematics import full_model
from v2c_sim.plant import RobotPlant
from v2c_sim.scene import NUM_TEXTURES, SceneConfig, build_scene, texture_path
from v2c_sim.sheet import main as sheet_main
from v2c_sim.world import World, yaw_pose


def _tilt_deg(pose: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, pose[2, 2])))


def test_robot_stands_60_s_and_survives_a_50_n_push():
    with World() as world:
        robot = RobotPlant(world)
        base0 = robot.base_pose()
        soles0 = [robot.frame_pose(s)[:3, 3] for s in (H.LEFT_SOLE, H.RIGHT_SOLE)]
        worst_dz = worst_tilt = 0.0
        for _ in range(60):
            robot.step(1000)
            base = robot.base_pose()
            worst_dz = max(worst_dz, abs(base[2, 3] - base0[2, 3]))
            worst_tilt = max(worst_tilt, _tilt_deg(base))
        assert world.time == pytest.approx(60.0)
        slip = max(
            np.linalg.norm(robot.frame_pose(s)[:3, 3] - p0)
            for s, p0 in zip((H.LEFT_SOLE, H.RIGHT_SOLE), soles0, strict=True)
        )
        assert worst_dz < 0.01, f"pelvis height changed by {worst_dz * 1000:.1f} mm"
        assert worst_tilt < 2.0, f"pelvis tilted {worst_tilt:.2f} deg"
        assert slip < 0.005, f"soles slipped {slip * 1000:.1f} mm"

        before = robot.frame_pose(H.TORSO)[:3, 3]
        robot.push(H.TORSO, (50.0, 0.0, 0.0), 0.2)
        robot.step(200)
        moved = robot.frame_pose(H.TORSO)[:3, 3] - before
        for _ in range(3):
            robot.step(1000)
            assert _tilt_deg(robot.base_pose()) < 2.0
            assert abs(robot.base_pose()[2, 3] - base0[2, 3]) < 0.01
        # the push did act (the torso moved forward while pushed), and the robot stayed upright
        assert moved[0] > 2e-5


def test_plant_tracks_targets_and_closes_hands():
    with World() as world:
        robot = RobotPlant(world)
        target = {"right_elbow": -1.4, "right_shoulder_yaw": 0.3, "neck_yaw": 0.4}
        robot.set_joint_position_targets(target)
        robot.set_hand("left", 1.0)
        robot.step(1500)
        state = robot.joint_state().as_dict()
        for name, value in target.items():
            assert state[name] == pytest.approx(value, abs=0.02), name
        for name, value in H.hand_synergy("left", 1.0).items():
            assert state[name] == pytest.approx(value, abs=0.05), name
        for name in H.JOINT_GROUPS["right_hand"]:
            assert abs(state[name]) < 0.05
        assert _tilt_deg(robot.base_pose()) < 2.0
        # targets beyond the limits are clipped
        robot.set_joint_position_targets({"left_knee": -1.0})
        assert robot.targets[H.JOINT_NAMES.index("left_knee")] == 0.0
        with pytest.raises(KeyError):
            robot.set_joint_position_targets({"tail": 0.0})
        with pytest.raises(ValueError):
            robot.set_joint_position_targets({"neck_yaw": float("nan")})
        with pytest.raises(ValueError):
            robot.set_hand("right", -0.1)
        with pytest.raises(KeyError):
            robot.frame_pose("nose")


def test_pinocchio_state_matches_the_simulation():
    """The plant's Pinocchio-convention q gives the simulated frame poses; its v integrates q."""
    model = full_model()
    data = model.createData()
    with World() as world:
        robot = RobotPlant(world)
        robot.set_joint_position_targets({"left_shoulder_pitch": -1.2, "waist_yaw": 0.3})
        robot.push(H.TORSO, (0.0, 200.0, 0.0), 0.05)
        robot.step(30)
        q0, v0 = robot.pinocchio_configuration(), robot.pinocchio_velocity()
        pin.framesForwardKinematics(model, data, q0)
        for f in (H.LEFT_GRASP, H.RIGHT_SOLE, H.HEAD_CAMERA):
            np.testing.assert_allclose(data.oMf[model.getFrameId(f)].homogeneous, robot.frame_pose(f), atol=1e-6)
        robot.step(1)
        q1, v1 = robot.pinocchio_configuration(), robot.pinocchio_velocity()
        # PyBullet integrates semi-implicitly: q1 = q0 ⊕ v1 dt
        predicted = pin.integrate(model, q0, v1 * world.config.time_step)
        assert np.abs(pin.difference(model, predicted, q1)).max() < 1e-6
        assert np.abs(v0[:6]).max() > 1e-3  # the base really moved


def test_every_catalog_object_rests_on_the_table():
    """Each object alone on its own table: after settling, it moves < 1 mm over 10 s."""
    with World() as world:
        bodies = {}
        for k, spec in enumerate(C.CATALOG.values()):
            x = 2.0 * k
            world.load_urdf(C.TABLE.urdf, yaw_pose(x, 0.0, 0.0, 0.0), fixed=True)
            bodies[spec.name] = world.load_urdf(spec.urdf, yaw_pose(x, 0.0, C.TABLE_SIZE[2] + 5e-4, 0.3 * k))
        world.step(300)
        start = {n: world.body_pose(b) for n, b in bodies.items()}
        world.step(10_000)
        for name, body in bodies.items():
            pose = world.body_pose(body)
            moved = np.linalg.norm(pose[:3, 3] - start[name][:3, 3])
            assert moved < 1e-3, f"{name} moved {moved * 1000:.2f} mm"
            assert pose[2, 3] == pytest.approx(C.TABLE_SIZE[2], abs=2e-3), f"{name} is not on the table top"
            assert pose[2, 2] > math.cos(math.radians(1.0)), f"{name} tipped over"


def _affordances_seen(cam: Camera, poses: list[np.ndarray], instance_id: int) -> set[int]:
    """Affordance ids on the pixels of one instance, over renders from several poses."""
    seen: set[int] = set()
    for pose in poses:
        frame = cam.render(pose)
        seen |= set(np.unique(frame.affordance[frame.instance == instance_id]).tolist())
    return seen


def test_every_affordance_part_shows_with_its_label():
    """Each object rendered from three sides, first whole (its pixels carry exactly its parts'
    affordances), then one part at a time with the other parts made invisible (that part shows,
    and every pixel of the object then carries that part's affordance)."""
    cam_config = CameraConfig(width=160, height=120, fov_y_deg=50.0)
    with World() as world:
        world.load_urdf(C.TABLE.urdf, fixed=True)
        cam = Camera(world, cam_config)
        for spec in C.CATALOG.values():
            body = world.load_urdf(spec.urdf, yaw_pose(0.0, 0.0, C.TABLE_SIZE[2], 0.0))
            entry = world.label(body, spec.name, list(spec.parts.values()))
            assert world.label_table()["instances"][entry.instance_id] == spec.name
            centre = np.array([0.0, 0.0, C.TABLE_SIZE[2] + spec.size[2] / 2])
            reach = max(spec.size) * 1.6 + 0.15
            poses = [
                look_at(centre + reach * np.array([math.cos(az) * 0.7, math.sin(az) * 0.7, 0.75]), centre)
                for az in (0.6, 0.6 + math.pi, 2.2)
            ]
            assert _affordances_seen(cam, poses, entry.instance_id) == set(spec.affordance_ids()), spec.name
            links = world.link_indices(body)
            for part, affordance in spec.parts.items():
                for other, link in links.items():
                    alpha = 1.0 if other == part else 0.0
                    pb.changeVisualShape(body, link, rgbaColor=[0.5, 0.5, 0.5, alpha], physicsClientId=world.client)
                assert _affordances_seen(cam, poses, entry.instance_id) == {C.AFFORDANCE_ID[affordance]}, (
                    spec.name,
                    part,
                )
            world.remove(body)


def test_depth_and_intrinsics_are_metric():
    """A camera 1.2 m above the table top looking down: depth of the top is 1.2 m; a cube's
    projected centre pixel belongs to the cube."""
    with World() as world:
        table = world.load_urdf(C.TABLE.urdf, fixed=True)
        world.label(table, "table", list(C.TABLE.parts.values()))
        cube = world.load_urdf(C.CATALOG["butter box"].urdf, yaw_pose(0.2, 0.1, C.TABLE_SIZE[2], 0.0))
        entry = world.label(cube, "butter box", list(C.CATALOG["butter box"].parts.values()))
        cam = Camera(world, CameraConfig(width=320, height=240))
        eye = np.array([0.0, 0.0, C.TABLE_SIZE[2] + 1.2])
        pose = look_at(eye, [0.0, 0.0, 0.0], up=(1.0, 0.0, 0.0))
        frame = cam.render(pose)
        assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (240, 320, 3)
        assert (
            frame.depth.dtype == np.float32 and frame.instance.dtype == np.int32 and frame.affordance.dtype == np.int32
        )
        table_px = frame.instance == 1
        assert table_px.mean() > 0.3
        np.testing.assert_allclose(
            frame.depth[table_px & (frame.affordance == C.AFFORDANCE_ID["support"])], 1.2, atol=2e-3
        )
        top = C.TABLE_SIZE[2] + C.CATALOG["butter box"].size[2]
        point = np.array([0.2, 0.1, top, 1.0])
        in_cam = np.linalg.inv(frame.pose) @ point
        u, v, w = frame.K @ in_cam[:3]
        col, row = round(u / w), round(v / w)
        assert frame.instance[row, col] == entry.instance_id
        assert frame.depth[row, col] == pytest.approx(in_cam[2], abs=2e-3)
        # sky: nothing hit
        up = cam.render(look_at(eye, eye + np.array([0.0, 0.0, 1.0]), up=(1.0, 0.0, 0.0)))
        assert np.isinf(up.depth).all() and (up.instance == 0).all()
    with pytest.raises(ValueError):
        CameraConfig(width=0)


def test_scene_is_seeded_and_well_formed():
    config = SceneConfig(num_objects=5, required=("cup", "bottle"), settle_time=0.1, random_textures=True)
    cam_config = CameraConfig(width=200, height=150)
    results = []
    for seed in (11, 11, 12):
        with build_scene(seed, config) as scene:
            assert {"cup", "bottle"} <= set(scene.objects)
            assert len(scene.objects) == 5 and len(scene.distractors) == 2
            frame = Camera(scene.world, cam_config).render(scene.robot.frame_pose(H.HEAD_CAMERA))
            # every object is on the table inside the reach rectangle and seen by the head camera
            for name, obj in scene.objects.items():
                pose = scene.object_pose(name)
                assert config.reach_x[0] <= pose[0, 3] <= config.reach_x[1]
                assert config.reach_y[0] <= pose[1, 3] <= config.reach_y[1]
                assert pose[2, 3] == pytest.approx(C.TABLE_SIZE[2], abs=2e-3)
                assert (frame.instance == obj.instance_id).any(), f"{name} not visible from the head camera"
            assert frame.labels["instances"][scene.table.instance_id] == "table"
            assert frame.labels["instances"][max(frame.labels["instances"])] == "robot"
            before = scene.world.state_bytes()
            Camera(scene.world, cam_config).render(scene.robot.frame_pose(H.HEAD_CAMERA))
            assert scene.world.state_bytes() == before  # rendering does not touch the physics state
            scene.robot.set_joint_position_targets({"right_elbow": -1.2})
            scene.world.step(300)
            results.append(
                (
                    scene.world.state_bytes(),
                    frame.rgb.tobytes(),
                    frame.depth.tobytes(),
                    frame.affordance.tobytes(),
                    list(scene.objects),
                )
            )
    assert results[0] == results[1]
    assert results[0][0] != results[2][0]
    with pytest.raises(ValueError):
        SceneConfig(required=("unicorn",))
    with pytest.raises(ValueError):
        SceneConfig(num_objects=1, required=("cup", "bowl"))
    with pytest.raises(RuntimeError):
        build_scene(0, SceneConfig(num_objects=20, max_large=20, with_robot=False))


def test_a_task_layout_puts_its_objects_on_the_hands_side_with_room_around_them():
    """required_y and required_gap: over a few seeds the required objects stand in the right
    hand's strip, and no other footprint comes within the gap of theirs (object centres at least
    gap + the two inscribed radii apart); the others still spread over the whole reach width."""
    from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y

    lo, hi = HAND_SIDE_Y["right"]
    config = SceneConfig(
        num_objects=5,
        required=("cup", "milk box"),
        required_y=(lo, hi),
        required_gap=HAND_ROOM,
        with_robot=False,
        settle_time=0.0,
    )
    others_y = []
    for seed in range(6):
        with build_scene(seed, config) as scene:
            spawned = {**scene.objects, **{f"block{k}": d for k, d in enumerate(scene.distractors)}}
            xy = {n: scene.world.body_pose(o.body)[:2, 3] for n, o in spawned.items()}
            for name in config.required:
                assert lo <= xy[name][1] <= hi, (seed, name, xy[name])
                r = 0.5 * min(spawned[name].footprint)
                for other, p in xy.items():
                    gap = np.linalg.norm(p - xy[name]) - r - 0.5 * min(spawned[other].footprint)
                    assert other == name or gap >= HAND_ROOM - 1e-3, (seed, name, other, gap)
            others_y += [p[1] for n, p in xy.items() if n in scene.objects and n not in config.required]
    assert max(others_y) > hi  # the rest of the table is still used
    with pytest.raises(ValueError):
        SceneConfig(required_y=(0.2, -0.2))
    with pytest.raises(ValueError):
        SceneConfig(required_gap=-0.1)


def _two_handed_layout(sides: dict[str, str], num_objects: int) -> SceneConfig:
    """A robot-free scene whose required objects each stand in the strip of the hand named."""
    from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y

    return SceneConfig(
        num_objects=num_objects,
        required=tuple(sides),
        required_y_of=tuple((n, HAND_SIDE_Y[s]) for n, s in sides.items()),
        required_gap=HAND_ROOM,
        with_robot=False,
        settle_time=0.0,
    )


def test_a_two_handed_task_layout_puts_each_object_on_its_hands_side():
    """required_y_of: a task whose hands each work on their own objects (the right pours from the
    milk box, the left puts the apple in the bowl both use) gets each object in its own strip."""
    from v2c_sim.scene import HAND_SIDE_Y

    sides = {"milk box": "right", "apple": "left", "bowl": "both"}
    config = _two_handed_layout(sides, 5)
    for seed in range(4):
        with build_scene(seed, config) as scene:
            for name, side in sides.items():
                lo, hi = HAND_SIDE_Y[side]
                y = scene.world.body_pose(scene.objects[name].body)[1, 3]
                assert lo <= y <= hi, (seed, name, y)
    with pytest.raises(ValueError):
        SceneConfig(required=("cup",), required_y_of=(("bowl", (-0.1, 0.1)),))  # not required
    with pytest.raises(ValueError):
        SceneConfig(required=("cup",), required_y_of=(("cup", (0.1, -0.1)),))


def test_clutter_that_fits_nowhere_around_a_task_layout_is_left_out():
    """Watch-and-act seed 7,000,129 (right hand pours from the milk box into the bowl, the left
    puts the orange in the pan): with the four laid out in their strips, the last clutter object
    fit nowhere and the run stopped. Now it is left out; the task's objects are all there."""
    sides = {"milk box": "right", "bowl": "right", "orange": "left", "pan": "left"}
    config = _two_handed_layout(sides, 6)
    with build_scene(7_000_129, config) as scene:
        assert set(sides) <= set(scene.objects) and len(scene.objects) == 5
    with pytest.raises(RuntimeError, match="without overlap"):  # no task layout: still an error
        build_scene(0, SceneConfig(num_objects=12, with_robot=False, settle_time=0.0))


def test_world_sheet_command_writes_pngs(tmp_path):
    out, small = tmp_path / "sheet.png", tmp_path / "small.png"
    assert sheet_main(["--seed", "3", "--out", str(out), "--small", str(small), "--small-width", "640"]) == 0
    sheet, thumb = iio.imread(out), iio.imread(small)
    assert sheet.shape[1] == 1920 and sheet.shape[0] > 1000
    assert thumb.shape[1] == 640
    assert len(np.unique(sheet.reshape(-1, sheet.shape[-1])[::97], axis=0)) > 50  # a real picture
    assert sheet_main(["--small-width", "10"]) == 2


def test_random_textures_vary_the_table_top():
    for k in range(NUM_TEXTURES):
        img = iio.imread(texture_path(k))
        assert img.shape[:2] == (128, 128) and img.std() > 3
    with pytest.raises(ValueError):
        texture_path(NUM_TEXTURES)
    spread = {}
    for textured in (False, True):
        config = SceneConfig(
            num_objects=1, num_distractors=0, with_robot=False, random_textures=textured, settle_time=0.0
        )
        with build_scene(5, config) as scene:
            eye = np.array([0.72, 0.0, 2.0])
            frame = Camera(scene.world, CameraConfig(width=160, height=120)).render(look_at(eye, [0.72, 0.01, 0.0]))
            top = (frame.instance == scene.table.instance_id) & (frame.affordance == C.AFFORDANCE_ID["support"])
            spread[textured] = float(frame.rgb[top].astype(float).std(axis=0).mean())
    assert spread[True] > spread[False] + 2.0, spread
