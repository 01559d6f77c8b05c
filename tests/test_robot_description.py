"""robot_description: the generated humanoid URDF against the issue's numbers, PyBullet against
Pinocchio, and the kitchen object catalog."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from robot_description import catalog as C
from robot_description import humanoid as H
from robot_description.urdf_gen import rpy_matrix
from v2c_common.language import WORDS
from v2c_sim.kinematics import BODY_Q_INDEX, body_model, full_model
from v2c_sim.world import World, pose_matrix, pose_to_pos_quat


@pytest.fixture(scope="module")
def bullet():
    """A DIRECT client with the humanoid loaded on a floating base: (world, body, link index by name)."""
    world = World()
    body = world.load_urdf(H.urdf_path())
    yield world, body, world.link_indices(body)
    world.close()


NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?")


def same_urdf(a: str, b: str) -> bool:
    """The same text, numbers equal to 1e-9 relative: the inertias are products of small matrices,
    which OpenBLAS computes with whichever kernels the CPU has, so their last digit varies by
    machine."""
    if NUMBER.split(a) != NUMBER.split(b):
        return False
    x, y = (np.array([float(n) for n in NUMBER.findall(t)]) for t in (a, b))  # as many: same split
    return bool(np.allclose(x, y, rtol=1e-9, atol=1e-15))


def test_committed_urdfs_are_the_generated_ones():
    assert same_urdf(H.urdf_path().read_text(), H.generate_urdf()), "stale: run python -m robot_description.humanoid"
    texts = C.generate_urdfs()
    assert len(texts) == len(C.CATALOG) + 1
    for path, text in texts.items():
        assert same_urdf(path.read_text(), text), f"{path.name} is stale: run python -m robot_description.catalog"
    limit = 'upper="1.4"'
    assert not same_urdf(limit, 'upper="1.4000001"') and not same_urdf(limit, 'lower="1.4"')


def test_dof_counts_and_groups():
    g = H.JOINT_GROUPS
    assert [len(g[k]) for k in ("left_leg", "right_leg", "waist", "neck", "left_arm", "right_arm")] == [
        6,
        6,
        2,
        2,
        7,
        7,
    ]
    assert len(H.BODY_JOINTS) == 30 and len(set(H.BODY_JOINTS)) == 30
    assert len(g["left_hand"]) == len(g["right_hand"]) == 8
    assert set(H.JOINT_NAMES) == set(H.BODY_JOINTS) | set(H.HAND_JOINTS)
    assert len(H.JOINT_NAMES) == 46
    model = full_model()
    assert (model.nq, model.nv) == (53, 52)
    assert set(H.HOME_POSTURE) == set(H.BODY_JOINTS)


def test_joint_names_order_and_limits_agree(bullet):
    world, body, _ = bullet
    model = full_model()
    infos = [
        pb.getJointInfo(body, i, physicsClientId=world.client)
        for i in range(pb.getNumJoints(body, physicsClientId=world.client))
    ]
    revolute = [i for i in infos if i[2] == pb.JOINT_REVOLUTE]
    assert [i[1].decode() for i in revolute] == list(model.names)[2:] == list(H.JOINT_NAMES)
    for k, info in enumerate(revolute):
        spec = H.JOINTS[H.JOINT_NAMES[k]]
        assert (info[8], info[9], info[10], info[11]) == pytest.approx(
            (spec.lower, spec.upper, spec.effort, spec.velocity)
        )
        assert model.lowerPositionLimit[7 + k] == pytest.approx(spec.lower)
        assert model.upperPositionLimit[7 + k] == pytest.approx(spec.upper)
        assert model.effortLimit[6 + k] == pytest.approx(spec.effort)
        assert model.velocityLimit[6 + k] == pytest.approx(spec.velocity)


def test_frames_agree_between_pybullet_and_pinocchio_for_100_configurations(bullet):
    world, body, links = bullet
    c = world.client
    model = full_model()
    data = model.createData()
    index = {
        pb.getJointInfo(body, i, physicsClientId=c)[1].decode(): i
        for i in range(pb.getNumJoints(body, physicsClientId=c))
    }
    rng = np.random.default_rng(7)
    frames = (H.LEFT_GRASP, H.RIGHT_GRASP, H.LEFT_SOLE, H.RIGHT_SOLE, H.HEAD_CAMERA, H.TORSO)
    worst = 0.0
    for _ in range(100):
        joints = rng.uniform(model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        q = np.concatenate([rng.uniform(-1.0, 1.0, 3), quat, joints])
        world.set_body_pose(body, pose_matrix(q[:3], q[3:7]))
        for name, value in zip(H.JOINT_NAMES, joints, strict=True):
            pb.resetJointState(body, index[name], float(value), physicsClientId=c)
        pin.framesForwardKinematics(model, data, q)
        for f in frames:
            p_bullet = world.link_pose(body, links[f])[:3, 3]
            p_pin = data.oMf[model.getFrameId(f)].translation
            worst = max(worst, float(np.abs(p_bullet - p_pin).max()))
    assert worst < 1e-6, f"frames disagree by {worst:.2e} m"


def test_mass_height_lengths_and_limits():
    model = full_model()
    assert 95.0 <= pin.computeTotalMass(model) <= 125.0
    assert pin.computeTotalMass(model) == pytest.approx(H.TOTAL_MASS)
    data = model.createData()
    q = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q)

    def joint_pos(name: str) -> np.ndarray:
        return data.oMi[model.getJointId(name)].translation

    def frame_pos(name: str) -> np.ndarray:
        return data.oMf[model.getFrameId(name)].translation

    for s in H.SIDES:
        assert np.linalg.norm(joint_pos(f"{s}_hip_pitch") - joint_pos(f"{s}_knee")) == pytest.approx(0.356)
        assert np.linalg.norm(joint_pos(f"{s}_knee") - joint_pos(f"{s}_ankle_pitch")) == pytest.approx(0.400)
        assert joint_pos(f"{s}_ankle_roll")[2] - frame_pos(f"{s}_sole")[2] == pytest.approx(0.1435)
    # height from the collision geometry: every shape's extent, placed by Pinocchio's kinematics
    tops, bottoms = [], []
    for link in H.ROBOT.links:
        placement = data.oMf[model.getFrameId(link.name)]
        for shape in link.shapes:
            a, b, c = shape.size
            half = {"box": np.array([a, b, c]) / 2, "cylinder": np.array([a, a, b / 2]), "sphere": np.full(3, a)}[
                shape.kind
            ]
            rot = placement.rotation @ rpy_matrix(shape.rpy)
            centre = placement.act(np.asarray(shape.xyz))
            reach = np.abs(rot) @ half
            tops.append(centre[2] + reach[2])
            bottoms.append(centre[2] - reach[2])
    height = max(tops) - min(bottoms)
    assert min(bottoms) == pytest.approx(frame_pos("left_sole")[2], abs=1e-9)  # the soles are the lowest point
    assert 1.85 <= height <= 1.95, height
    assert height == pytest.approx(H.HEIGHT, abs=0.01)
    effort = {n: H.JOINTS[n].effort for n in H.JOINT_NAMES}
    for s in H.SIDES:
        assert [effort[j] for j in H.JOINT_GROUPS[f"{s}_leg"]] == [400, 140, 400, 400, 330, 210]
        assert [effort[j] for j in H.JOINT_GROUPS[f"{s}_arm"]] == [147, 120, 147, 147, 55, 55, 27]
    for n in H.BODY_JOINTS:
        j = H.JOINTS[n]
        assert j.velocity == pytest.approx(6.3)
        assert 0.5 <= j.upper - j.lower <= 2 * np.pi
        assert j.lower <= H.HOME_POSTURE[n] <= j.upper
    assert H.JOINTS["left_knee"].lower == 0.0 and H.JOINTS["left_knee"].upper > 2.0


def test_inertias_are_realistic():
    model = full_model()
    for k in range(1, model.njoints):
        inertia = model.inertias[k]
        if inertia.mass < 0.01:
            continue
        eig = np.linalg.eigvalsh(inertia.inertia)
        assert eig.min() > 0, model.names[k]
        assert not np.allclose(inertia.inertia, np.eye(3)), model.names[k]
        a, b, c = eig
        assert a + b >= c * (1 - 1e-9), f"{model.names[k]} violates the triangle inequality"
        # radius of gyration below one metre: no link is heavier-looking than its geometry
        assert np.sqrt(eig.max() / inertia.mass) < 0.5, model.names[k]


def test_frame_conventions_at_zero_posture():
    model = full_model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    cam = data.oMf[model.getFrameId(H.HEAD_CAMERA)].rotation
    np.testing.assert_allclose(cam[:, 2], [1, 0, 0], atol=1e-12)  # optical z = forward
    np.testing.assert_allclose(cam[:, 0], [0, -1, 0], atol=1e-12)  # x = right
    np.testing.assert_allclose(cam[:, 1], [0, 0, -1], atol=1e-12)  # y = down
    for side, inward in (("left", -1.0), ("right", 1.0)):
        g = data.oMf[model.getFrameId(f"{side}_grasp")]
        np.testing.assert_allclose(g.rotation[:, 2], [0, inward, 0], atol=1e-12)  # out of the palm
        np.testing.assert_allclose(g.rotation[:, 0], [0, 0, -1], atol=1e-12)  # along the fingers
        palm = data.oMf[model.getFrameId(f"{side}_palm")]
        assert np.sign(g.translation[1] - palm.translation[1]) == inward
        sole = data.oMf[model.getFrameId(f"{side}_sole")]
        np.testing.assert_allclose(sole.rotation, np.eye(3), atol=1e-12)


def test_hand_synergy_drives_every_finger_joint_and_closes_towards_the_palm():
    for side in H.SIDES:
        assert set(H.hand_synergy(side, 0.0).values()) == {0.0}
        closed = H.hand_synergy(side, 1.0)
        assert set(closed) == set(H.JOINT_GROUPS[f"{side}_hand"])
        assert all(closed[n] == H.JOINTS[n].upper for n in closed)
        half = H.hand_synergy(side, 0.5)
        assert all(half[n] == pytest.approx(closed[n] / 2) for n in closed)
    with pytest.raises(ValueError):
        H.hand_synergy("left", 1.5)
    with pytest.raises(ValueError):
        H.hand_synergy("middle", 0.5)
    # closing moves every fingertip towards the palm side of the grasp frame (+z)
    model = full_model()
    data = model.createData()
    for side in H.SIDES:
        depth = []
        for s in (0.0, 1.0):
            q = pin.neutral(model)
            for n, v in H.hand_synergy(side, s).items():
                q[model.idx_qs[model.getJointId(n)]] = v
            pin.framesForwardKinematics(model, data, q)
            g = data.oMf[model.getFrameId(f"{side}_grasp")]
            tips = [data.oMf[model.getFrameId(f"{side}_{f}_2_link")].translation for f in H.FINGERS]
            depth.append([(g.inverse().act(t))[2] for t in tips])
        assert all(closed > opened + 0.01 for opened, closed in zip(*depth, strict=True)), (side, depth)


def test_body_model_locks_the_fingers():
    model = body_model(0.0, 1.0)
    assert (model.nq, model.nv) == (37, 36)
    assert list(model.names)[2:] == list(H.BODY_JOINTS)
    full = full_model()
    q_full = pin.randomConfiguration(full)
    for n, v in H.hand_synergy("left", 0.0).items():
        q_full[full.idx_qs[full.getJointId(n)]] = v
    for n, v in H.hand_synergy("right", 1.0).items():
        q_full[full.idx_qs[full.getJointId(n)]] = v
    d_full, d_body = full.createData(), model.createData()
    pin.framesForwardKinematics(full, d_full, q_full)
    pin.framesForwardKinematics(model, d_body, q_full[BODY_Q_INDEX])
    for f in (*H.FRAMES, "right_index_2_link"):
        np.testing.assert_allclose(
            d_body.oMf[model.getFrameId(f)].homogeneous, d_full.oMf[full.getFrameId(f)].homogeneous, atol=1e-12
        )


def test_pose_quaternion_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        t = pose_matrix(rng.normal(size=3), quat)
        pos, q2 = pose_to_pos_quat(t)
        np.testing.assert_allclose(pose_matrix(pos, q2), t, atol=1e-12)


# --- catalog ---------------------------------------------------------------------------------

REQUIRED = (
    "bottle",
    "cup",
    "bowl",
    "kettle",
    "knife",
    "spoon",
    "spatula",
    "pan",
    "plate",
    "milk box",
    "butter box",
    "egg",
    "orange",
    "cutting board",
)


def test_affordance_ids():
    assert C.AFFORDANCES == (
        "background",
        "contain",
        "cut",
        "display",
        "engine",
        "grasp",
        "hit",
        "pound",
        "support",
        "w-grasp",
    )
    assert C.AFFORDANCE_ID["w-grasp"] == 9


def test_catalog_covers_the_issue_and_uses_the_language():
    assert len(C.CATALOG) >= 14
    for name in REQUIRED:
        assert name in C.CATALOG
    assert "fruit" in C.CATALOG["orange"].command_names
    for spec in (*C.CATALOG.values(), C.TABLE):
        for command_name in spec.command_names:
            assert set(command_name.split()) <= WORDS, command_name
        assert spec.name in spec.command_names
        assert set(spec.parts.values()) <= set(C.AFFORDANCES)
        assert spec.mass > 0
        assert all(s > 0 for s in spec.size)
        lo, hi = spec.size_range
        assert all(a <= b for a, b in zip(lo, hi, strict=True))
        assert spec.urdf.is_file()
    for spec in C.CATALOG.values():
        assert spec.grasps, spec.name
        assert spec.hands
        for g in spec.grasps:
            assert g.part in spec.parts
            assert 0 < g.synergy <= 1
            r = g.matrix()[:3, :3]
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert C.lookup("milk") is C.CATALOG["milk box"]
    assert C.lookup("chopping board") is C.CATALOG["cutting board"]
    with pytest.raises(KeyError):
        C.lookup("hammer")


def test_a_content_names_its_carrier_as_a_whole_phrase_and_its_container_when_stirred():
    """``pour water`` pours from the bottle and ``take coffee`` takes the kettle, as the SIM-V2C
    demonstrations show them; a ``water can`` or a ``coffee bag`` is neither (no fallback to the
    content's word); stirred, a content names the container it is stirred in."""
    assert C.objects_named(("water",)) == ("bottle",) and C.lookup("water") is C.CATALOG["bottle"]
    assert C.objects_named(("coffee",)) == ("kettle",)
    assert C.objects_named(("water", "can")) == () and C.objects_named(("coffee", "bag")) == ()
    assert C.objects_named(("milk", "cap")) == ("milk box",)  # a part still names its object
    assert C.objects_named(("coffee",), "stir") == ("cup", "mug") == C.objects_named(("milk",), "mix")
    assert C.objects_named(("egg",), "scramble") == ("bowl",) and C.objects_named(("egg",), "take") == ("egg",)
    assert C.objects_named(("bowl",), "stir") == ("bowl",)  # a container stirred is itself
    assert C.objects_named(("oil",)) == ()  # the oil bottle only the demonstrations show
    for spec in C.OBJECTS.values():
        assert all(set(c.split()) <= WORDS for c in spec.contents), spec.name
    for content, container in C.STIRRED_IN.items():
        assert set(content.split()) <= WORDS and container in C.CATALOG


def test_object_urdfs_match_the_catalog():
    with World() as world:
        c = world.client
        for spec in (*C.CATALOG.values(), C.TABLE):
            body = world.load_urdf(spec.urdf)
            links = world.link_indices(body)
            assert list(links) == list(spec.parts), spec.name
            mass = sum(pb.getDynamicsInfo(body, i, physicsClientId=c)[0] for i in links.values())
            assert mass == pytest.approx(spec.mass), spec.name
            world.remove(body)


@pytest.mark.parametrize("name", ["cup", "mug", "glass", "bowl", "pan", "kettle"])
def test_containers_are_hollow(name):
    """A ray straight down the middle reaches the inner bottom; one just outside the wall hits nothing
    until the table (the rim is a wall, not a lid)."""
    spec = C.CATALOG[name]
    with World() as world:
        body = world.load_urdf(spec.urdf)
        c = world.client
        top = spec.bounds[1][2]
        hit = pb.rayTest([0, 0, top + 0.1], [0, 0, -0.01], physicsClientId=c)[0]
        assert hit[0] == body
        assert 0.0 < hit[3][2] < 0.02, f"{name}: inside bottom at {hit[3][2]:.3f} m, expected near 0"
        # a ray hitting the wall's top edge stops at the rim height
        wall_x = spec.bounds[1][1] - 0.002
        rim = pb.rayTest([0, wall_x, top + 0.1], [0, wall_x, -0.01], physicsClientId=c)[0]
        assert rim[0] == body and rim[3][2] > 0.6 * top


def test_grasp_poses_face_their_part():
    """From each grasp frame, a ray along its approach axis (+z) hits the object's grasped part
    within 6 cm, and the frame itself lies outside the object (the palm touches, not penetrates)."""
    with World() as world:
        c = world.client
        for spec in C.CATALOG.values():
            body = world.load_urdf(spec.urdf)
            pb.performCollisionDetection(physicsClientId=c)  # ray tests need an updated broadphase
            links = world.link_indices(body)
            for g in spec.grasps:
                t = g.matrix()
                start, approach = t[:3, 3], t[:3, 2]
                hit = pb.rayTest(
                    (start - 0.005 * approach).tolist(), (start + 0.06 * approach).tolist(), physicsClientId=c
                )[0]
                assert hit[0] == body, f"{spec.name} {g.name}: the approach ray misses the object"
                assert hit[1] == links[g.part], f"{spec.name} {g.name}: the ray hits link {hit[1]}, not {g.part}"
            world.remove(body)
