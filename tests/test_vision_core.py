"""Vision core on exact synthetic frames: boxes and cylinders ray-cast at known poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from v2c_vision import synthetic as sy
from v2c_vision.core import (
    LabelTable,
    LabelTableError,
    VisionConfig,
    VisionInputError,
    detect_objects,
)
from v2c_vision.sync import ExactSync

W, H = 640, 480
K = sy.intrinsics(W, H, 60.0)
EYE = np.array([0.0, -0.7, 1.35])
T_CAM = sy.look_at(EYE, [0.1, 0.0, 0.8])
TABLE_Z = 0.75
LABELS = LabelTable({1: "milk box", 2: "cup", 3: "knife", 4: "bottle"})
MM, DEG = 1e-3, 1.0


def detect(shapes, cfg=None, T=T_CAM, labels=LABELS, mutate=None):
    fr = sy.render(shapes, K, T, W, H, ground_z=TABLE_Z)
    depth = fr.depth.copy()
    if mutate is not None:
        mutate(depth)
    objs = detect_objects(fr.rgb, depth, fr.instance, fr.affordance, K, T, labels, cfg)
    return {o.instance_id: o for o in objs}


def angle_deg(a, b) -> float:
    """Angle between two lines (sign ignored), degrees."""
    c = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, c)))


def assert_box_axes(obj, box: sy.Box) -> None:
    """Each object axis matches the box axis of the same length to 1°, and the frame is right-handed."""
    assert np.linalg.det(obj.rotation) == pytest.approx(1.0, abs=1e-9)
    for k in range(3):
        j = int(np.argmin([abs(obj.extent[k] - s) for s in box.size]))
        assert angle_deg(obj.rotation[:, k], box.rotation[:, j]) < 1 * DEG
        assert obj.extent[k] == pytest.approx(box.size[j], abs=2 * MM)


@pytest.mark.parametrize("yaw", [0.0, 23.0, 61.0, 118.0])
def test_upright_box_pose_to_1mm_and_1deg(yaw: float) -> None:
    box = sy.Box(1, [0.02, 0.03, TABLE_Z + 0.1], sy.rot_z(yaw), [0.12, 0.07, 0.2])
    obj = detect([box])[1]
    assert obj.name == "milk box" and obj.shape == "box"
    assert np.linalg.norm(obj.position - box.position) < 1 * MM
    assert_box_axes(obj, box)
    # convention: z up, x (the longest horizontal side) signed away from the camera
    assert obj.rotation[:, 2] @ [0, 0, 1] > 0.99
    assert obj.extent[0] == pytest.approx(0.12, abs=2 * MM)
    assert obj.rotation[:, 0] @ (obj.position - EYE) > 0
    assert np.allclose(obj.major_axis, obj.rotation[:, 2])


def test_tilted_box_pose() -> None:
    R = sy.rot_z(35.0) @ sy.rot_x(25.0)
    box = sy.Box(1, [0.0, 0.05, TABLE_Z + 0.15], R, [0.16, 0.09, 0.05])
    obj = detect([box])[1]
    assert obj.shape == "box"
    assert np.linalg.norm(obj.position - box.position) < 1 * MM
    assert_box_axes(obj, box)


@pytest.mark.parametrize("yaw", [0.0, 40.0])
def test_upright_cylinder_pose(yaw: float) -> None:
    cyl = sy.Cylinder(2, [0.2, 0.05, TABLE_Z + 0.1], sy.rot_z(yaw), 0.04, 0.2)
    obj = detect([cyl])[2]
    assert obj.name == "cup" and obj.shape == "cylinder"
    assert np.linalg.norm(obj.position - cyl.position) < 1 * MM
    assert angle_deg(obj.rotation[:, 2], [0, 0, 1]) < 1 * DEG
    assert obj.extent == pytest.approx([0.08, 0.08, 0.2], abs=1 * MM)
    assert np.allclose(obj.major_axis, obj.rotation[:, 2])
    # the round axes: x is the horizontal line of sight
    view = obj.position - EYE
    view[2] = 0
    assert angle_deg(obj.rotation[:, 0], view) < 1 * DEG


def test_lying_cylinder_axis() -> None:
    R = sy.rot_z(20.0) @ sy.rot_x(90.0)  # axis horizontal
    cyl = sy.Cylinder(4, [0.0, 0.0, TABLE_Z + 0.035], R, 0.035, 0.25)
    obj = detect([cyl])[4]
    assert obj.shape == "cylinder"
    assert np.linalg.norm(obj.position - cyl.position) < 1 * MM
    assert angle_deg(obj.major_axis, R[:, 2]) < 1 * DEG
    assert obj.extent[0] == pytest.approx(0.25, abs=1 * MM)


def test_thin_flat_object_gets_top_grasp() -> None:
    knife = sy.Box(3, [0.05, 0.0, TABLE_Z + 0.005], sy.rot_z(-30.0), [0.22, 0.025, 0.01], affordance=5)
    obj = detect([knife])[3]
    assert np.linalg.norm(obj.position - knife.position) < 1 * MM
    assert angle_deg(obj.major_axis, knife.rotation[:, 0]) < 1 * DEG
    (grasp,) = obj.parts_of("grasp")
    assert grasp.approach == pytest.approx([0, 0, -1], abs=1e-9)
    assert angle_deg(grasp.closing, knife.rotation[:, 1]) < 1 * DEG


def test_part_frames_of_a_cup_and_a_box() -> None:
    box = sy.Box(
        1, [0.0, 0.0, TABLE_Z + 0.1], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5, face_affordance={"+z": 8}
    )
    cup = sy.Cylinder(2, [0.22, 0.05, TABLE_Z + 0.06], sy.rot_z(0.0), 0.04, 0.12, side_affordance=5, top_affordance=1)
    objs = detect([box, cup])
    c = objs[2]
    (contain,) = c.parts_of("contain")
    assert np.linalg.norm(contain.position - [0.22, 0.05, TABLE_Z + 0.12]) < 1 * MM  # rim centre
    assert contain.approach == pytest.approx([0, 0, -1])  # into the opening; the opening axis is up
    (grasp,) = c.parts_of("grasp")
    assert np.linalg.norm(grasp.position - cup.position) < 1 * MM  # on the axis, mid-height
    assert grasp.extent == pytest.approx([0.08, 0.08, 0.12], abs=1 * MM)  # the body's width, not the visible half
    view = cup.position - EYE
    view[2] = 0
    assert angle_deg(grasp.approach, view) < 1 * DEG and grasp.approach @ view > 0
    assert abs(grasp.approach[2]) < 1e-9 and abs(grasp.closing[2]) < 1e-9
    assert np.linalg.det(grasp.rotation) == pytest.approx(1.0)
    b = objs[1]
    (support,) = b.parts_of("support")
    assert np.linalg.norm(support.position - [0.0, 0.0, TABLE_Z + 0.2]) < 1 * MM  # top face centre
    (bgrasp,) = b.parts_of("grasp")
    # side grasp square to the box face that faces the camera
    normals = [box.rotation[:, 0], box.rotation[:, 1]]
    assert min(angle_deg(bgrasp.approach, n) for n in normals) < 1 * DEG
    assert bgrasp.approach @ (b.position - EYE) > 0


def test_label_image_types_and_negative_affordance_ids() -> None:
    """Any integer type of label image gives the same detections as int32 (ROS 32SC1), and a
    negative affordance id means none, as 0 does."""
    box = sy.Box(
        1, [0.0, 0.0, TABLE_Z + 0.1], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5, face_affordance={"+z": 8}
    )
    cup = sy.Cylinder(2, [0.22, 0.05, TABLE_Z + 0.06], sy.rot_z(0.0), 0.04, 0.12, side_affordance=5, top_affordance=1)
    fr = sy.render([box, cup], K, T_CAM, W, H, ground_z=TABLE_Z)

    def detections(inst: np.ndarray, aff: np.ndarray) -> list[tuple]:
        objs = detect_objects(fr.rgb, fr.depth, inst, aff, K, T_CAM, LABELS)
        return [
            (o.instance_id, o.shape, o.position.tolist(), [(p.affordance, p.pixel_count) for p in o.parts])
            for o in objs
        ]

    ref = detections(fr.instance, fr.affordance)
    assert [r[0] for r in ref] == [1, 2]
    assert detections(fr.instance.astype(np.uint16), fr.affordance.astype(np.uint8)) == ref
    assert detections(fr.instance.astype(np.int64), fr.affordance.astype(np.int64)) == ref
    grasp = fr.affordance == 5
    neg, zero = fr.affordance.copy(), fr.affordance.copy()
    neg[grasp], zero[grasp] = -1, 0
    without_grasp = detections(fr.instance, zero)
    assert detections(fr.instance, neg) == without_grasp
    assert all("grasp" not in [a for a, _ in r[3]] for r in without_grasp)


def test_two_separate_regions_of_one_class_give_two_frames() -> None:
    tray = sy.Box(1, [0.0, 0.05, TABLE_Z + 0.02], sy.rot_z(0.0), [0.3, 0.15, 0.04], affordance=8)
    handles = [
        sy.Box(1, [x, 0.05, TABLE_Z + 0.02], sy.rot_z(0.0), [0.04, 0.05, 0.045], affordance=5) for x in (-0.17, 0.17)
    ]
    obj = detect([tray, *handles])[1]
    grasps = obj.parts_of("grasp")
    assert len(grasps) == 2
    xs = sorted(g.position[0] for g in grasps)
    assert xs == pytest.approx([-0.17, 0.17], abs=3 * MM)


def test_occluded_cylinder_still_fitted_and_visibility_drops() -> None:
    cyl = sy.Cylinder(2, [0.0, 0.1, TABLE_Z + 0.1], sy.rot_z(0.0), 0.04, 0.2)
    blocker = sy.Box(1, [-0.03, -0.1, TABLE_Z + 0.1], sy.rot_z(0.0), [0.05, 0.05, 0.2])
    alone = detect([cyl])[2]
    objs = detect([cyl, blocker])
    occluded = objs[2]
    assert occluded.pixel_count < 0.85 * alone.pixel_count
    assert np.linalg.norm(occluded.position - cyl.position) < 1 * MM
    assert angle_deg(occluded.rotation[:, 2], [0, 0, 1]) < 1 * DEG
    assert alone.visibility > 0.98 and objs[1].visibility > 0.98
    assert occluded.visibility < 0.9


def test_truncation_by_the_image_border_lowers_visibility() -> None:
    box = sy.Box(1, [0.0, 0.0, TABLE_Z + 0.1], sy.rot_z(10.0), [0.12, 0.07, 0.2])
    T = sy.look_at(EYE, [0.42, 0.0, 0.8])  # the left image border cuts the box
    obj = detect([box], T=T)[1]
    assert obj.visibility < 0.95


def test_min_pixel_filter() -> None:
    small = sy.Box(1, [0.0, 0.0, TABLE_Z + 0.01], sy.rot_z(10.0), [0.02, 0.02, 0.02])
    n = detect([small])[1].pixel_count
    assert 50 < n < 2000
    assert 1 in detect([small], VisionConfig(min_pixels=n))
    assert detect([small], VisionConfig(min_pixels=n + 1)) == {}


def test_nan_zero_and_inf_depth_are_ignored() -> None:
    box = sy.Box(1, [0.02, 0.03, TABLE_Z + 0.1], sy.rot_z(23.0), [0.12, 0.07, 0.2])
    cyl = sy.Cylinder(2, [0.22, 0.05, TABLE_Z + 0.1], sy.rot_z(0.0), 0.04, 0.2)
    rng = np.random.default_rng(0)
    clean = detect([box, cyl])

    def holes(depth: np.ndarray) -> None:
        interior = np.zeros(depth.shape, bool)
        interior[5:-5, 5:-5] = True
        m = (rng.random(depth.shape) < 0.15) & interior
        vals = np.array([np.nan, 0.0, np.inf], np.float32)
        depth[m] = vals[rng.integers(0, 3, m.sum())]

    holed = detect([box, cyl], mutate=holes)
    for i, true_pos in ((1, box.position), (2, cyl.position)):
        assert holed[i].pixel_count < 0.9 * clean[i].pixel_count
        assert np.all(np.isfinite(holed[i].position))
        assert np.linalg.norm(holed[i].position - true_pos) < 2 * MM
    assert_box_axes(holed[1], box)
    assert angle_deg(holed[2].rotation[:, 2], [0, 0, 1]) < 1 * DEG

    def blank_box(depth: np.ndarray) -> None:
        fr = sy.render([box, cyl], K, T_CAM, W, H, ground_z=TABLE_Z)
        depth[fr.instance == 1] = np.nan

    assert set(detect([box, cyl], mutate=blank_box)) == {2}


def test_noisy_depth_within_2mm() -> None:
    """1 mm Gaussian depth noise (a good RGB-D sensor at 1 m): the wider normal baseline keeps
    the shape fits; positions within 2 mm, axes within 1°."""
    box = sy.Box(1, [0.02, 0.03, TABLE_Z + 0.1], sy.rot_z(23.0), [0.12, 0.07, 0.2])
    cyl = sy.Cylinder(2, [0.22, 0.05, TABLE_Z + 0.1], sy.rot_z(0.0), 0.04, 0.2)
    rng = np.random.default_rng(1)

    def noise(depth: np.ndarray) -> None:
        depth += rng.normal(0.0, 1e-3, depth.shape).astype(np.float32)

    objs = detect([box, cyl], mutate=noise)
    assert objs[1].shape == "box" and objs[2].shape == "cylinder"
    assert np.linalg.norm(objs[1].position - box.position) < 2 * MM
    assert np.linalg.norm(objs[2].position - cyl.position) < 2 * MM
    assert angle_deg(objs[1].rotation[:, 0], box.rotation[:, 0]) < 1 * DEG
    assert angle_deg(objs[2].rotation[:, 2], [0, 0, 1]) < 1 * DEG


def test_unlabelled_instances_are_not_reported() -> None:
    box = sy.Box(7, [0.0, 0.0, TABLE_Z + 0.1], sy.rot_z(10.0), [0.12, 0.07, 0.2])
    assert detect([box]) == {}


def test_bad_inputs_raise_clear_errors() -> None:
    fr = sy.render([], K, T_CAM, 64, 48)
    args = (fr.rgb, fr.depth, fr.instance, fr.affordance, K, T_CAM, LABELS)
    with pytest.raises(VisionInputError, match="sizes differ"):
        detect_objects(fr.rgb, fr.depth, fr.instance[:, :10], fr.affordance, K, T_CAM, LABELS)
    with pytest.raises(VisionInputError, match="integer"):
        detect_objects(fr.rgb, fr.depth, fr.instance.astype(float), fr.affordance, K, T_CAM, LABELS)
    with pytest.raises(VisionInputError, match="rigid"):
        detect_objects(*args[:5], 2 * np.eye(4), LABELS)
    with pytest.raises(VisionInputError, match="K must"):
        detect_objects(*args[:4], np.zeros((3, 3)), T_CAM, LABELS)
    assert detect_objects(*args) == []
    with pytest.raises(ValueError, match="min_pixels"):
        VisionConfig(min_pixels=0)


def test_label_table_json() -> None:
    t = LabelTable.from_json('{"stamp": [3, 5], "instances": {"1": "cup"}, "affordances": {"5": "grasp"}}')
    assert t.instances == {1: "cup"} and t.affordances == {5: "grasp"} and t.stamp == (3, 5)
    assert LabelTable.from_json(t.to_json()) == t
    assert t.affordance_name(1) == "contain" and t.affordance_name(42) == "affordance_42"
    for bad in ("not json", "[]", '{"instances": 3}', '{"instances": {"x": "cup"}}', '{"instances": {}, "stamp": 4}'):
        with pytest.raises(LabelTableError):
            LabelTable.from_json(bad)


def test_exact_sync() -> None:
    s = ExactSync(("a", "b"), max_pending=2)
    assert s.add("a", (1, 0), "a1") is None
    assert s.add("a", (2, 0), "a2") is None
    assert s.add("b", (2, 0), "b2") == {"a": "a2", "b": "b2"}
    assert s.dropped == 1 and s.pending == 0  # (1, 0) can no longer complete
    for t in range(3, 7):
        s.add("a", (t, 0), t)
    assert s.dropped == 3 and s.pending == 2
    with pytest.raises(KeyError):
        s.add("c", (1, 0), None)
