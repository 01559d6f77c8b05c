"""The human demonstrator (real Pinocchio IK, real PyBullet rendering) and its stage."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from v2c_sim.human import (
    HANDS,
    BodyProportions,
    Camera,
    DemoStage,
    Part,
    decimate_triangles,
    human_urdf_path,
    human_urdf_text,
    idle_wander,
    min_jerk,
    wander_offset,
)
from v2c_translator.dataset.catalog import CATALOG


def test_urdf_found() -> None:
    path = human_urdf_path()
    assert path.name == "human.urdf" and "human_description" in str(path)


def test_min_jerk_profile() -> None:
    s = np.linspace(0, 1, 1001)
    x = min_jerk(s)
    assert x[0] == 0 and x[-1] == pytest.approx(1.0)
    v = np.gradient(x, s)
    assert abs(v[0]) < 1e-2 and abs(v[-1]) < 1e-2  # zero velocity at both ends
    assert v.max() == pytest.approx(1.875, abs=1e-3)  # peak velocity of the minimum-jerk profile
    assert np.all(np.diff(x) >= 0)
    assert min_jerk(0.5) == pytest.approx(0.5) and min_jerk(-1.0) == 0.0 and min_jerk(2.0) == 1.0


def test_wander_starts_at_zero_and_stays_small() -> None:
    params = idle_wander(np.random.default_rng(3), amplitude=0.02)
    assert np.allclose(wander_offset(params, 0.0), 0.0)
    offsets = np.array([wander_offset(params, t) for t in np.linspace(0, 10, 200)])
    assert 0.002 < np.abs(offsets).max() <= 0.04


def test_decimation_keeps_shape() -> None:
    # a finely tessellated unit sphere: 2 triangles per (u, v) grid cell
    n_u, n_v = 40, 80
    u, v = np.meshgrid(np.linspace(0, np.pi, n_u), np.linspace(0, 2 * np.pi, n_v), indexing="ij")
    pts = np.stack([np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u)], -1)
    a, b, c, d = pts[:-1, :-1], pts[1:, :-1], pts[1:, 1:], pts[:-1, 1:]
    tris = np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3), np.stack([a, c, d], -2).reshape(-1, 3, 3)])
    out = decimate_triangles(tris, 8)
    assert 0 < len(out) < len(tris) / 2
    assert np.allclose(out.reshape(-1, 3).min(0), -1, atol=0.3) and np.allclose(out.reshape(-1, 3).max(0), 1, atol=0.3)


def test_proportions_scale_the_arm() -> None:
    with DemoStage() as stage:
        base = stage.add_human((0.0, 0.4, 1.0))
        long = stage.add_human((1.0, 0.4, 1.0), proportions=BodyProportions(arm=1.2))
        reach = [np.linalg.norm(h.grip_position("right") - h.shoulder_position("right")) for h in (base, long)]
        assert reach[1] / reach[0] == pytest.approx(1.2, rel=0.02)
    with pytest.raises(ValueError, match="arm"):
        BodyProportions(arm=2.0)


def test_girth_widens_the_body_not_its_kinematics() -> None:
    slim, heavy = BodyProportions(girth=0.7), BodyProportions(girth=1.3)
    assert human_urdf_text(slim) != human_urdf_text(heavy)
    with DemoStage() as stage:
        a = stage.add_human((0.0, 0.4, 1.0), proportions=slim)
        b = stage.add_human((0.0, 0.4, 1.0), proportions=heavy)
        for h in HANDS:  # same joint chain: the hands are where they were
            np.testing.assert_allclose(a.grip_position(h), b.grip_position(h), atol=1e-9)
    mesh = {
        p: ET.fromstring(human_urdf_text(p)).find("link[@name='middle_thorax']/visual/geometry/mesh")
        for p in (slim, heavy)
    }
    (sx0, sy0, sz0), (sx1, sy1, sz1) = ([float(v) for v in m.get("scale").split()] for m in mesh.values())
    assert sy0 == pytest.approx(sy1) and sx1 / sx0 == pytest.approx(1.3 / 0.7) and sz1 / sz0 == pytest.approx(1.3 / 0.7)


def test_ik_reaches_table_targets_within_limits() -> None:
    with DemoStage() as stage:
        human = stage.add_human((0.0, 0.42, 1.0))
        model = human.model
        rng = np.random.default_rng(1)
        for hand, xs in (("right", (-0.3, 0.05)), ("left", (-0.05, 0.3))):
            for _ in range(5):
                human.apply(human.rest_configuration())
                target = np.array([rng.uniform(*xs), rng.uniform(-0.05, 0.15), rng.uniform(0.88, 1.05)])
                other = human.grip_position("left" if hand == "right" else "right")
                err = 1.0
                for _ in range(10):
                    err = human.solve_ik({hand: target}, iterations=8)
                assert err < 0.015, (hand, target, err)
                assert np.linalg.norm(human.grip_position(hand) - target) == pytest.approx(err, abs=1e-9)
                # the other arm was not asked to move: it stays (only the torso lean shifts it)
                assert np.linalg.norm(human.grip_position("left" if hand == "right" else "right") - other) < 0.05
                assert np.all(human.q >= model.lowerPositionLimit - 1e-9) and np.all(
                    human.q <= model.upperPositionLimit + 1e-9
                )
        human.apply(human.rest_configuration())
        far = human.solve_ik({"right": [-0.3, -1.5, 0.9]}, iterations=50)
        assert far > 0.5  # out of reach: the error says so


def test_stage_renders_the_human() -> None:
    cam = Camera((0.0, -1.1, 1.3), (0.0, 0.15, 1.05), 52.0, 160, 120)
    with DemoStage() as stage:
        stage.add_body([Part("box", (1.3, 0.65, 0.86), rgba=(0.6, 0.45, 0.3, 1.0))], (0, 0, 0.43))
        empty = stage.render(cam)
        human = stage.add_human((0.0, 0.42, 1.0), rgba={"torso": (0.1, 0.1, 0.9, 1.0)})
        with_human = stage.render(cam)
        assert with_human.shape == (120, 160, 3) and with_human.dtype == np.uint8
        changed = np.abs(with_human.astype(int) - empty.astype(int)).sum(-1) > 30
        assert changed.mean() > 0.03
        blue = (with_human[..., 2] > 120) & (with_human[..., 0] < 80)
        assert blue[:60].sum() > 50  # the blue torso is in the upper half of the image
        before = stage.render(cam)
        human.solve_ik({h: human.grip_position(h) + np.array([0.0, -0.1, 0.15]) for h in HANDS}, iterations=30)
        assert not np.array_equal(before, stage.render(cam))  # raising the arms changes the picture


def test_particles_fall_into_a_container() -> None:
    with DemoStage() as stage:
        stage.add_body([Part("box", (1.0, 1.0, 0.1))], (0, 0, -0.05))
        bowl = CATALOG["bowl"]  # robot_description's bowl, as the demonstrations build it
        cup = stage.add_body(bowl.parts, (0, 0, 0.0), mass=bowl.mass)
        rng = np.random.default_rng(0)
        drops = np.column_stack([rng.uniform(-0.01, 0.01, (20, 2)), np.linspace(0.15, 0.4, 20)])
        ids = stage.add_particles(drops, 0.006, (1, 1, 1, 1))
        missed = stage.add_particles(np.array([[0.2, 0.0, 0.2]]), 0.006, (1, 1, 1, 1))
        stage.step(1.5)
        pos = stage.positions(ids)
        assert np.all(np.hypot(pos[:, 0], pos[:, 1]) < bowl.inner_radius + 0.004) and np.all(pos[:, 2] < bowl.height)
        assert stage.positions(missed)[0, 2] < 0.01  # outside: on the ground
        assert np.linalg.norm(stage.pose(cup)[0]) < 0.01
