"""Grasp contacts and constraints on the real PyBullet humanoid (v2c_sim.grasp)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from robot_description.catalog import CATALOG
from v2c_executor.robots import default_spec
from v2c_executor.sim_plant import SimPlant
from v2c_executor.wbc.model import KinematicModel
from v2c_sim.grasp import Grasps, hand_links, spawn_particles
from v2c_sim.plant import RobotPlant
from v2c_sim.world import World, WorldConfig, yaw_pose

RADIUS, HEIGHT = 0.035, 0.16
"""Test cylinder (m)."""


class Setup:
    """The robot settled at home, a 0.3 kg cylinder standing on a fixed pedestal in front of its right
    palm (``gap`` m from the palm surface, 1.5 cm towards the fingertips)."""

    def __init__(self, gap: float) -> None:
        self.world = World()
        self.plant = RobotPlant(self.world)
        self.grasps = Grasps(self.plant)
        c = self.world.client
        self.plant.step(300)  # the robot settles on its feet first
        g = self.plant.frame_pose("right_grasp")
        centre = g[:3, 3] + (RADIUS + gap) * g[:3, 2] + 0.015 * g[:3, 0]
        shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=RADIUS, height=HEIGHT, physicsClientId=c)
        self.obj = pb.createMultiBody(0.3, shape, -1, basePosition=centre.tolist(), physicsClientId=c)
        pb.changeDynamics(self.obj, -1, lateralFriction=0.8, physicsClientId=c)
        block = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 0.05, 0.05], physicsClientId=c)
        under = [centre[0], centre[1], centre[2] - HEIGHT / 2 - 0.05]
        self.pedestal = pb.createMultiBody(0.0, block, -1, basePosition=under, physicsClientId=c)
        self.plant.step(100)

    def close_hand(self, synergy: float = 0.9, duration: float = 0.6) -> None:
        """Ramp the right hand's synergy to ``synergy`` over ``duration`` s (minimum jerk), then settle 0.3 s."""
        n = round(duration / 0.01)
        for k in range(1, n + 1):
            t = k / n
            self.plant.set_hand("right", synergy * t**3 * (10 - 15 * t + 6 * t * t))
            self.plant.step(10)
        self.plant.step(300)

    def object_height(self) -> float:
        """World z of the cylinder's centre (m)."""
        return float(pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.world.client)[0][2])

    def object_in_palm(self) -> np.ndarray:
        """Cylinder centre in the right palm frame (m)."""
        pos = pb.getBasePositionAndOrientation(self.obj, physicsClientId=self.world.client)[0]
        palm = self.plant.frame_pose("right_palm")
        return (np.linalg.inv(palm) @ np.append(pos, 1.0))[:3]


@pytest.fixture
def touching() -> Iterator[Setup]:
    s = Setup(gap=0.001)
    yield s
    s.world.close()


def test_hand_links_split_palm_side_and_fingers() -> None:
    palm_side, fingers = hand_links("left")
    assert palm_side == ("left_palm", "left_thumb_1_link", "left_thumb_2_link")
    assert len(fingers) == 6 and all("thumb" not in f for f in fingers)
    with pytest.raises(ValueError):
        hand_links("middle")


def test_closed_hand_attaches_and_the_object_follows_the_lifted_hand(touching: Setup) -> None:
    s = touching
    # open hand beside the object: no opposing contact → refused
    assert not s.grasps.opposing_contact("right", s.obj)
    ok, reason = s.grasps.attach("right", s.obj)
    assert not ok and "opposing" in reason
    s.close_hand()
    contacts = s.grasps.finger_contacts("right", s.obj)
    links = {c.link for c in contacts}
    assert links & {"right_palm", "right_thumb_1_link", "right_thumb_2_link"}
    assert links & {"right_index_2_link", "right_middle_2_link", "right_ring_2_link"}
    assert all(abs(np.linalg.norm(c.normal) - 1.0) < 1e-6 for c in contacts)
    assert s.grasps.opposing_contact("right", s.obj)
    assert s.grasps.touching("right") == [s.obj]
    pressing = s.grasps.external_contacts("right")
    assert set(pressing) == {s.obj} and pressing[s.obj] > 1.0  # pressing on an object it does not hold
    s.world.label(s.obj, "cup")
    force, name = SimPlant(s.plant, KinematicModel(default_spec())).hand_contact("right")
    assert name == "cup" and force == pytest.approx(pressing[s.obj])
    assert Grasps(s.plant, light_mass=50.0).external_contacts("right") == {}  # lighter than light_mass: ignored
    assert s.grasps.attach("right", s.obj) == (True, "")
    assert s.grasps.held("right") == s.obj
    assert sum(s.grasps.external_contacts("right").values()) < 1.0  # the held object does not count
    ok, reason = s.grasps.attach("right", s.obj)
    assert not ok and "already holds" in reason
    # take the support away: the object stays in the hand
    held_at = s.object_in_palm()
    s.world.remove(s.pedestal)
    s.plant.step(500)
    assert np.linalg.norm(s.object_in_palm() - held_at) < 0.005
    # lift the hand (shoulder pitch forward-up): the object goes up with it
    z0, hand0 = s.object_height(), s.plant.frame_pose("right_palm")[2, 3]
    q = s.plant.joint_state().as_dict()
    s.plant.set_joint_position_targets({"right_shoulder_pitch": q["right_shoulder_pitch"] - 0.3})
    s.plant.step(1000)
    assert s.plant.frame_pose("right_palm")[2, 3] - hand0 > 0.05
    assert s.object_height() - z0 > 0.05
    assert np.linalg.norm(s.object_in_palm() - held_at) < 0.01


def test_detach_on_open_drops_the_object(touching: Setup) -> None:
    s = touching
    s.close_hand()
    assert s.grasps.attach("right", s.obj)[0]
    s.world.remove(s.pedestal)
    s.plant.step(200)
    z0 = s.object_height()
    s.plant.set_hand("right", 0.0)
    assert s.grasps.detach("right")
    assert s.grasps.held("right") is None
    assert not s.grasps.detach("right")
    s.plant.step(500)
    assert s.object_height() < z0 - 0.2


def test_attach_refused_without_contact_and_for_fixed_bodies() -> None:
    s = Setup(gap=0.10)
    try:
        s.close_hand()
        assert s.grasps.finger_contacts("right", s.obj) == []
        assert not s.grasps.opposing_contact("right", s.obj)
        ok, reason = s.grasps.attach("right", s.obj)
        assert not ok and "opposing" in reason
        assert s.grasps.held("right") is None
        ok, reason = s.grasps.attach("right", s.pedestal)
        assert not ok and "fixed" in reason
        # the hand closed on nothing: its fingers reached their targets
        assert s.grasps.touching("right") == []
    finally:
        s.world.close()


def test_particles_fill_a_cup_and_spill_without_it() -> None:
    with World() as world:
        cup = world.load_urdf(CATALOG["cup"].urdf, yaw_pose(0.3, 0.0, 0.0, 0.4))
        balls = spawn_particles(world, world.body_pose(cup), 0.035, 0.006, count=32, radius=0.005)
        assert len(set(balls)) == 32
        world.step(500)
        frame = world.body_pose(cup)
        local = [(np.linalg.inv(frame) @ np.append(world.body_pose(b)[:3, 3], 1.0))[:3] for b in balls]
        assert all(np.hypot(p[0], p[1]) < 0.035 and 0.006 < p[2] < 0.095 for p in local)
        assert max(p[2] for p in local) > 0.006 + 0.005 + 0.005  # some rest on others, not on the bottom
        world.remove(cup)
        world.step(500)
        assert all(world.body_pose(b)[2, 3] < 0.0055 for b in balls)
        spread = np.ptp([world.body_pose(b)[:2, 3] for b in balls], axis=0)
        assert spread.max() > 0.07  # they rolled apart
        with pytest.raises(ValueError):
            spawn_particles(world, np.eye(4), 0.004, 0.0, radius=0.005)


def test_sim_plant_takes_hold_when_pinched_and_lets_go_as_the_hand_opens(touching: Setup) -> None:
    from v2c_executor.robots import default_spec
    from v2c_executor.sim_plant import SimPlant
    from v2c_executor.wbc.model import KinematicModel

    s = touching
    plant = SimPlant(s.plant, KinematicModel(default_spec()))
    q = plant.configuration()
    ramp = [t**3 * (10 - 15 * t + 6 * t * t) for t in np.linspace(0.0, 1.0, 301)[1:]]
    for k in ramp:  # close over 0.6 s at 500 Hz, the robot holding its posture
        plant.command(q, {"right": 0.9 * k})
        plant.advance(0.002)
        if k < 0.3:
            assert not plant.grasped("right")
    assert plant.grasped("right") and plant.grasps.held("right") == s.obj
    s.world.remove(s.pedestal)
    for _ in range(250):
        plant.command(q, {"right": 0.9})
        plant.advance(0.002)
    assert plant.grasped("right")
    z_held = s.object_height()
    for k in ramp:
        plant.command(q, {"right": 0.9 * (1.0 - k)})
        plant.advance(0.002)
    assert not plant.grasped("right")
    s.plant.step(300)
    assert s.object_height() < z_held - 0.2


def _pressure_and_mass_centres(s: Setup) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of the centre of pressure under the robot's soles and of the centre of mass
    of the robot and the cylinder (m)."""
    c, body = s.world.client, s.plant.body
    force, moment = 0.0, np.zeros(2)
    for cp in pb.getContactPoints(bodyA=body, physicsClientId=c):
        if cp[2] not in (body, s.obj):  # the floor
            force += cp[9]
            moment += cp[9] * np.asarray(cp[5][:2])
    masses = [
        (
            pb.getDynamicsInfo(body, -1, physicsClientId=c)[0],
            pb.getBasePositionAndOrientation(body, physicsClientId=c)[0],
        )
    ]
    masses += [
        (pb.getDynamicsInfo(body, k, physicsClientId=c)[0], pb.getLinkState(body, k, physicsClientId=c)[0])
        for k in range(pb.getNumJoints(body, physicsClientId=c))
    ]
    masses.append((0.3, pb.getBasePositionAndOrientation(s.obj, physicsClientId=c)[0]))
    total = sum(m for m, _ in masses)
    return moment / force, sum(m * np.asarray(p[:2]) for m, p in masses) / total


def test_a_held_object_is_not_squeezed_and_the_soles_carry_the_robot_under_its_centre_of_mass(touching: Setup) -> None:
    """Once the plant attaches what the fingers pinch they stay where they touched it: closing on
    to the 0.9 synergy against the constraint, they squeezed this cylinder at 233 N (a cup in a
    pour at 540 N, where PyBullet turned the squeeze into a wrench on the robot that moved the
    soles' centre of pressure 11 cm behind the centre of mass, and the robot tipped over on its
    heels: ``test_a_pour_with_the_arm_far_out_keeps_the_robot_on_its_feet``). Held, the robot
    standing still stands on the soles under its centre of mass."""
    s = touching
    plant = SimPlant(s.plant, KinematicModel(default_spec()))
    q = plant.configuration()
    ramp = [t**3 * (10 - 15 * t + 6 * t * t) for t in np.linspace(0.0, 1.0, 301)[1:]]
    for k in [*ramp, *[1.0] * 500]:  # close over 0.6 s, then hold 1 s, the robot holding its posture
        plant.command(q, {"right": 0.9 * k})
        plant.advance(0.002)
    assert plant.grasps.held("right") == s.obj
    squeeze = sum(c.force for c in plant.grasps.finger_contacts("right", s.obj))
    pressure, mass = _pressure_and_mass_centres(s)
    assert np.linalg.norm(pressure - mass) < 0.01, (pressure, mass, squeeze)
    assert squeeze < 20.0


@pytest.mark.parametrize("handle", [(0.014, 0.008), (0.022, 0.018)], ids=["spoon", "knife"])
def test_a_thin_handle_at_the_pinch_point_is_pinched_between_thumb_and_fingers(handle: tuple[float, float]) -> None:
    """A spoon's or knife's handle (width × thickness, m; floating, gravity off) along the right
    hand's flexion axis at the executor's pinch point (``PINCH_POINT``, where the thumb's and the
    fingers' tips meet) is touched from opposing sides by the closing hand, so the plant may
    attach it; where a power grasp would hold it (17 mm out of the palm) it is not."""
    from v2c_executor.primitives import PINCH_POINT

    for point, pinched in ((PINCH_POINT, True), (np.array([0.015, 0.0, 0.017]), False)):
        with World(WorldConfig(gravity=0.0)) as world:
            plant = RobotPlant(world)
            c = world.client
            plant.step(300)
            g = plant.frame_pose("right_grasp")
            half = [handle[0] / 2, handle[1] / 2, 0.06]  # width along grasp x, 12 cm along grasp y
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            axes = np.column_stack([g[:3, 0], g[:3, 2], -g[:3, 1]])
            quat = pin.Quaternion(axes).coeffs().tolist()
            rod = pb.createMultiBody(0.05, shape, -1, (g[:3, :3] @ point + g[:3, 3]).tolist(), quat, physicsClientId=c)
            grasps = Grasps(plant)
            for k in range(1, 61):
                t = k / 60
                plant.set_hand("right", t**3 * (10 - 15 * t + 6 * t * t))
                plant.step(10)
                if grasps.held("right") is None and grasps.opposing_contact("right", rod):
                    assert grasps.attach("right", rod)[0]
            assert (grasps.held("right") == rod) is pinched, point
