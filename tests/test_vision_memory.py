"""v2c_vision.memory: an object the frame hides is remembered, one whose place the camera sees
past is forgotten, one seen only in part where it stood keeps its whole view (synthetic frames,
the real vision core)."""

from __future__ import annotations

import numpy as np
import pytest

from v2c_vision import synthetic as sy
from v2c_vision.core import LabelTable, detect_objects
from v2c_vision.memory import MemoryConfig, ObjectMemory, hidden_fraction, sample_points

W, H = 320, 240
K = sy.intrinsics(W, H, 60.0)
EYE = np.array([0.0, -0.7, 1.35])
T_CAM = sy.look_at(EYE, [0.1, 0.0, 0.8])
BOX = sy.Box(3, [0.0, 0.0, 0.85], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5)
CUP = sy.Cylinder(5, [0.22, 0.05, 0.81], sy.rot_z(0.0), 0.04, 0.12, side_affordance=5, top_affordance=1)
HAND = sy.Box(0, list(np.array(BOX.position) + 0.4 * (EYE - BOX.position)), np.eye(3), [0.16, 0.05, 0.16])
"""An unlabelled plate between the camera and where the box stood (a hand, for the camera)."""
LABELS = LabelTable({3: "milk box", 5: "cup"})


def detect(shapes: list, T_cam: np.ndarray = T_CAM) -> tuple[list, sy.Frame]:
    f = sy.render(shapes, K, T_cam, W, H, ground_z=0.75)
    return detect_objects(f.rgb, f.depth, f.instance, f.affordance, K, T_cam, LABELS), f


def update(memory: ObjectMemory, shapes: list, T_cam: np.ndarray = T_CAM) -> dict:
    seen, f = detect(shapes, T_cam)
    return {o.name: o for o in memory.update(seen, f.depth, K, T_cam)}


def test_a_hidden_object_is_remembered_where_it_was_seen() -> None:
    memory = ObjectMemory()
    first = update(memory, [BOX, CUP])
    assert set(first) == {"milk box", "cup"} and first["milk box"].pixel_count > 0
    seen, _ = detect([CUP, HAND])  # the box is gone from the labels: the plate hides it
    assert {o.name for o in seen} == {"cup"}
    now = update(memory, [CUP, HAND])
    box = now["milk box"]
    assert box.pixel_count == 0 and box.visibility == 0.0
    np.testing.assert_array_equal(box.position, first["milk box"].position)
    assert box.parts == first["milk box"].parts
    assert now["cup"].pixel_count > 0
    assert set(update(memory, [CUP, HAND])) == {"milk box", "cup"}  # still hidden: still there


def test_an_object_whose_place_is_seen_empty_is_forgotten() -> None:
    memory = ObjectMemory()
    update(memory, [BOX, CUP])
    assert set(update(memory, [CUP])) == {"cup"}  # the ground behind its place is in sight
    assert set(update(memory, [CUP, HAND])) == {"cup"}  # and it stays forgotten


def test_a_seen_object_replaces_its_memory() -> None:
    memory = ObjectMemory()
    update(memory, [BOX, CUP])
    moved = sy.Box(3, [-0.15, 0.05, 0.85], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5)
    now = update(memory, [moved, CUP])
    assert abs(now["milk box"].position[0] - (-0.15)) < 5e-3 and now["milk box"].pixel_count > 0


def _plate(dx: float, dz: float = 0.0) -> sy.Box:
    """A tall unlabelled plate between the camera and the box, moved ``dx`` and ``dz`` (m) from
    :data:`HAND`: at ``dx`` 0.05 it leaves a tenth of the box in sight."""
    return sy.Box(0, list(np.asarray(HAND.position) + np.array([dx, 0.0, dz])), np.eye(3), [0.16, 0.05, 0.3])


def test_a_part_seen_where_a_remembered_object_stood_keeps_the_whole_view() -> None:
    """A plate leaves a tenth of the box in sight: the part is fitted 5 cm off the box's centre and
    a third as long, so the memory keeps the box as it saw it whole, marked remembered, until it
    is seen whole again."""
    memory = ObjectMemory()
    whole = update(memory, [BOX, CUP])["milk box"]
    seen, _ = detect([BOX, CUP, _plate(0.05)])
    part = next(o for o in seen if o.name == "milk box")
    assert part.pixel_count < 0.2 * whole.pixel_count and part.extent[0] < 0.5 * whole.extent[0]
    assert memory.partial_view(part)
    now = update(memory, [BOX, CUP, _plate(0.05)])["milk box"]
    np.testing.assert_array_equal(now.position, whole.position)
    np.testing.assert_array_equal(now.extent, whole.extent)
    assert now.pixel_count == 0 and now.visibility == 0.0
    again = update(memory, [BOX, CUP])["milk box"]
    assert again.pixel_count > 0 and again.visibility > 0.9


def test_a_part_seen_elsewhere_replaces_the_remembered_object() -> None:
    """The same tenth of the box in sight, but the box lifted 10 cm (a hand took it) or slid 13
    cm along the table: the part is what the frame says of the box now."""
    memory = ObjectMemory()
    update(memory, [BOX, CUP])
    lifted = sy.Box(3, [0.0, 0.0, 0.95], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5)
    slid = sy.Box(3, [-0.13, 0.0, 0.85], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5)
    for box, plate, z in ((lifted, _plate(0.05, 0.1), 0.95), (slid, _plate(-0.02), 0.85)):
        seen, _ = detect([box, CUP, plate])
        part = next(o for o in seen if o.name == "milk box")
        assert part.visibility < memory.config.partial_visibility and not memory.partial_view(part)
        now = update(memory, [box, CUP, plate])["milk box"]
        assert now.pixel_count == part.pixel_count and abs(now.position[2] - z) < 5e-3
        update(memory, [BOX, CUP])


def test_an_object_out_of_the_image_is_remembered() -> None:
    memory = ObjectMemory()
    update(memory, [BOX, CUP])
    away = sy.look_at(EYE, [1.5, -0.7, 1.0])  # looking to the side: neither object in the image
    assert set(update(memory, [BOX, CUP], away)) == {"milk box", "cup"}
    memory.clear()
    assert update(memory, [BOX, CUP], away) == {}


def test_hidden_fraction_counts_points_behind_nearer_surfaces() -> None:
    seen, f = detect([BOX, CUP])
    box = next(o for o in seen if o.name == "milk box")
    points = sample_points(box)
    assert points.shape == (9, 3)
    assert hidden_fraction(points, f.depth, K, T_CAM, 0.03) == 1.0  # inside the box: its own faces hide them
    _, empty = detect([CUP])
    assert hidden_fraction(points, empty.depth, K, T_CAM, 0.03) == 0.0  # the ground behind its place in sight
    behind = points + 0.5 * (points - EYE)  # the same pixels, farther than what the camera sees there
    assert hidden_fraction(behind, f.depth, K, T_CAM, 0.03) == 1.0
    assert hidden_fraction(points, np.full((H, W), np.inf, np.float32), K, T_CAM, 0.03) == 0.0  # nothing there
    assert hidden_fraction(points, np.full((H, W), np.nan, np.float32), K, T_CAM, 0.03) == 1.0  # no depth


@pytest.mark.parametrize(
    "kwargs",
    [
        {"margin": 0.0},
        {"hidden_fraction": 0.0},
        {"hidden_fraction": 1.5},
        {"partial_visibility": 0.0},
        {"visibility_drop": -0.1},
        {"partial_pixels": 1.5},
        {"partial_rise": -0.01},
    ],
)
def test_memory_config_rejects_bad_values(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        MemoryConfig(**kwargs)
