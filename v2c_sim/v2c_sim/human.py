"""The human demonstrator: example-robot-data's ``human_description`` rendered in PyBullet and
posed by Pinocchio inverse kinematics (hand trajectories are shaped with :func:`min_jerk`), and the stage it acts
on (:class:`DemoStage`: table, primitive-shaped objects, liquid particles, a camera).

The model (36 revolute joints, Y-up, X forward, Z to the body's right) is loaded from one URDF
text into both engines: Pinocchio for kinematics (damped least squares IK of both arms plus a
little torso lean), PyBullet for rendering. Body proportions are applied by rewriting that text
(segment lengths and mesh scales), so the two engines always agree.

Units: metres, radians, seconds. World frame: Z up.
"""

from __future__ import annotations

import importlib.metadata
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet as pb

from v2c_sim.world import Lighting

HANDS: tuple[str, ...] = ("right", "left")
"""Demonstrator hands, as named in the model's links (``right_hand``, ``left_hand``)."""

_URDF_IN_DIST = "cmeel.prefix/share/example-robot-data/robots/human_description/robots/human.urdf"
_ARM_LINKS = ("upperarm", "lowerarm", "hand")
_ARM_JOINTS = ("elbow_Z", "wrist_Z")
_TORSO_JOINTS = ("middle_lumbar_Z", "middle_lumbar_X", "middle_thoracic_Z", "middle_thoracic_X")
_ARM_IK_JOINTS = ("shoulder_Z", "shoulder_X", "shoulder_Y", "elbow_Z", "elbow_Y", "wrist_Z")
GRIP_OFFSET = np.array([0.02, -0.085, 0.0])
"""Grip point (palm centre) in the hand link's frame, for unit proportions (m)."""

# Body frame (X forward, Y up, Z right) -> world frame for a person facing world -Y at yaw 0.
_BODY_TO_WORLD = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def human_urdf_path() -> Path:
    """The installed example-robot-data ``human.urdf``.

    Raises:
        FileNotFoundError: example-robot-data is not installed in this environment.
    """
    try:
        path = Path(importlib.metadata.distribution("example-robot-data").locate_file(_URDF_IN_DIST))
    except importlib.metadata.PackageNotFoundError as e:
        raise FileNotFoundError("example-robot-data is not installed (needed for the human demonstrator)") from e
    if not path.is_file():
        raise FileNotFoundError(f"{path}: example-robot-data's human_description URDF is missing")
    return path


@dataclass(frozen=True)
class BodyProportions:
    """Scale factors of the demonstrator's body (1.0 = the model as shipped, about 1.75 m tall).

    Attributes:
        height: uniform scale of the whole body.
        arm: extra scale of upper arm, forearm and hand lengths.
        shoulder: extra scale of the shoulder width.
        girth: build: scale of the torso, arms and legs across their length (their meshes' width
            and depth) and of the hip width; lengths, head and hands keep their size, so the
            kinematics (and what the hands can reach) do not change.
    """

    height: float = 1.0
    arm: float = 1.0
    shoulder: float = 1.0
    girth: float = 1.0

    def __post_init__(self) -> None:
        for name in ("height", "arm", "shoulder", "girth"):
            value = getattr(self, name)
            if not 0.5 <= value <= 1.5:
                raise ValueError(f"BodyProportions.{name} must be within 0.5..1.5, got {value}")


def _scaled(text: str, factor: float, across: float = 1.0) -> str:
    """The xyz ``text`` scaled by ``factor``, and its x and z (across a segment: every link's length
    runs along y) by ``across`` more."""
    k = (factor * across, factor, factor * across)
    return " ".join(f"{float(v) * f:.6g}" for v, f in zip(text.split(), k, strict=True))


@cache
def human_urdf_text(proportions: BodyProportions = BodyProportions()) -> str:
    """The human URDF with absolute mesh paths and ``proportions`` applied (joint offsets, visual
    offsets and mesh scales)."""
    path = human_urdf_path()
    mesh_root = path.parent.parent
    tree = ET.parse(path)
    robot = tree.getroot()
    for link in robot.iter("link"):
        name = link.get("name", "")
        k = proportions.height * (proportions.arm if name.split("_", 1)[-1] in _ARM_LINKS else 1.0)
        across = proportions.girth if _link_group(name) in ("torso", "arms", "legs") and "foot" not in name else 1.0
        for origin in link.iter("origin"):
            origin.set("xyz", _scaled(origin.get("xyz", "0 0 0"), k, across))
        for mesh in link.iter("mesh"):
            mesh.set("filename", str(mesh_root / mesh.get("filename", "").split("human_description/", 1)[1]))
            mesh.set("scale", _scaled(mesh.get("scale", "1 1 1"), k, across))
    for joint in robot.iter("joint"):
        name = joint.get("name", "")
        origin = joint.find("origin")
        if origin is None:
            continue
        k = proportions.height * (proportions.arm if name.split("_", 1)[-1] in _ARM_JOINTS else 1.0)
        xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()]) * k
        if name.endswith("shoulder_Z"):
            xyz[2] *= proportions.shoulder
        if name.endswith("hip_Z"):
            xyz[2] *= proportions.girth
        origin.set("xyz", " ".join(f"{v:.6g}" for v in xyz))
    return ET.tostring(robot, encoding="unicode")


def min_jerk(s: np.ndarray | float) -> np.ndarray:
    """The minimum-jerk time scaling ``10 s^3 - 15 s^4 + 6 s^5`` of normalised time ``s`` (clipped to 0..1)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def idle_wander(rng: np.random.Generator, amplitude: float = 0.03) -> np.ndarray:
    """Parameters ``(3, 3)`` (amplitude m, frequency Hz, phase rad per axis) of a small smooth motion
    of a hand that is not acting; evaluate with :func:`wander_offset`."""
    amp = rng.uniform(0.4, 1.0, 3) * amplitude
    freq = rng.uniform(0.15, 0.5, 3)
    phase = rng.uniform(0.0, 2 * np.pi, 3)
    return np.stack([amp, freq, phase])


def wander_offset(params: np.ndarray, t: float) -> np.ndarray:
    """Offset (m) at time ``t`` (s) of the motion described by :func:`idle_wander`'s ``params``;
    zero at ``t = 0``."""
    amp, freq, phase = params
    return amp * (np.sin(2 * np.pi * freq * t + phase) - np.sin(phase))


def _link_group(link: str) -> str:
    """The colour group (torso, head, arms, hands, legs) of a human link."""
    part = link.split("_", 1)[-1]
    if part.startswith("hand"):
        return "hands"
    if part.startswith(("upperarm", "lowerarm", "clavicle")):
        return "arms"
    if part.startswith(("upperleg", "lowerleg", "foot", "pelvis")):
        return "legs"
    return "head" if part.startswith("head") else "torso"


_STL_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def _read_stl(path: Path) -> np.ndarray:
    """Triangles ``(N, 3, 3)`` of a binary STL file."""
    raw = path.read_bytes()
    n = int.from_bytes(raw[80:84], "little")
    if len(raw) != 84 + 50 * n:
        raise ValueError(f"{path}: not a binary STL file")
    return np.frombuffer(raw, dtype=_STL_RECORD, count=n, offset=84)["v"].astype(np.float64)


def decimate_triangles(tris: np.ndarray, cells: int) -> np.ndarray:
    """Vertex-clustering simplification of triangles ``(N, 3, 3)`` on a grid of ``cells`` along the
    longest side: vertices in one cell merge at their mean, collapsed and repeated triangles go."""
    verts = tris.reshape(-1, 3)
    lo = verts.min(axis=0)
    size = float((verts.max(axis=0) - lo).max()) / cells or 1.0
    keys = np.floor((verts - lo) / size).astype(np.int64)
    _, cluster = np.unique(keys, axis=0, return_inverse=True)
    cluster = cluster.reshape(-1)
    sums = np.zeros((cluster.max() + 1, 3))
    np.add.at(sums, cluster, verts)
    means = sums / np.bincount(cluster)[:, None]
    faces = cluster.reshape(-1, 3)
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[keep]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    return means[faces[np.sort(first)]]


def _write_stl(path: Path, tris: np.ndarray) -> None:
    rec = np.zeros(len(tris), dtype=_STL_RECORD)
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    rec["normal"] = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    rec["v"] = tris
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(b"v2c decimated".ljust(80, b" ") + len(tris).to_bytes(4, "little") + rec.tobytes())
    tmp.replace(path)


MESH_CELLS = 10
"""Grid cells along a mesh's longest side when simplifying the human's meshes for rendering."""


@cache
def render_mesh(path: str) -> str:
    """A simplified copy (cached in the temp folder) of the STL mesh at ``path``, for fast CPU rendering."""
    src = Path(path)
    out_dir = Path(tempfile.gettempdir()) / "v2c_human_meshes"
    out_dir.mkdir(exist_ok=True)
    out = out_dir / f"{src.stem}_{MESH_CELLS}.stl"
    if not out.exists():
        _write_stl(out, decimate_triangles(_read_stl(src), MESH_CELLS))
    return str(out)


def _floats(text: str | None, default: str) -> list[float]:
    return [float(v) for v in (text or default).split()]


def _visual_links(urdf: str, client: int, rgba: Mapping[str, Sequence[float]]) -> list[tuple[str, int]]:
    """One massless, collision-free PyBullet body per URDF link with visuals (simplified meshes):
    the demonstrator is posed kinematically, so physics never integrates it."""
    robot = ET.fromstring(urdf)
    materials = {
        m.get("name"): _floats(m.find("color").get("rgba"), "0.7 0.7 0.7 1")
        for m in robot.iter("material")
        if m.find("color") is not None
    }  # type: ignore[union-attr]
    links = []
    for link in robot.iter("link"):
        visuals = link.findall("visual")
        if not visuals:
            continue
        name = link.get("name", "")
        files, scales, pos, orn, colours = [], [], [], [], []
        for vis in visuals:
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            origin = vis.find("origin")
            files.append(render_mesh(mesh.get("filename", "")))
            scales.append(_floats(mesh.get("scale"), "1 1 1"))
            pos.append(_floats(origin.get("xyz") if origin is not None else None, "0 0 0"))
            orn.append(pb.getQuaternionFromEuler(_floats(origin.get("rpy") if origin is not None else None, "0 0 0")))
            mat = vis.find("material")
            colours.append(
                list(
                    rgba.get(
                        _link_group(name),
                        materials.get(mat.get("name") if mat is not None else None, [0.7, 0.7, 0.7, 1.0]),
                    )
                )
            )
        vis_id = pb.createVisualShapeArray(
            [pb.GEOM_MESH] * len(files),
            fileNames=files,
            meshScales=scales,
            rgbaColors=colours,
            visualFramePositions=pos,
            visualFrameOrientations=orn,
            physicsClientId=client,
        )
        links.append((name, pb.createMultiBody(0.0, -1, vis_id, physicsClientId=client)))
    return links


class HumanDemonstrator:
    """The demonstrator in a PyBullet world, posed by Pinocchio IK.

    Args:
        client: PyBullet physics client id.
        position: world position (m) of the pelvis.
        yaw: heading (rad); 0 faces world -Y.
        proportions: body scale factors.
        rgba: colours (RGBA 0..1) by link group: ``torso``, ``head``, ``arms``, ``hands``, ``legs``
            (the pelvis counts as legs); missing groups keep the model's colour (blue body, red
            right side, green left side).
    """

    def __init__(
        self,
        client: int,
        position: Sequence[float],
        yaw: float = 0.0,
        proportions: BodyProportions = BodyProportions(),
        rgba: Mapping[str, Sequence[float]] | None = None,
    ):
        self.client = client
        self.proportions = proportions
        text = human_urdf_text(proportions)
        self.model = pin.buildModelFromXML(text)
        self.data = self.model.createData()
        c, s = np.cos(yaw), np.sin(yaw)
        yaw_rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self.base = pin.SE3(yaw_rot @ _BODY_TO_WORLD, np.asarray(position, dtype=float))
        grip = GRIP_OFFSET * proportions.height * proportions.arm
        self._grip_frames: dict[str, int] = {}
        for hand in HANDS:
            parent = self.model.getFrameId(f"{hand}_hand")
            frame = self.model.frames[parent]
            placement = frame.placement * pin.SE3(np.eye(3), grip)
            self._grip_frames[hand] = self.model.addFrame(
                pin.Frame(f"{hand}_grip", frame.parentJoint, parent, placement, pin.FrameType.OP_FRAME)
            )
        self.data = self.model.createData()
        self._links = _visual_links(text, client, rgba or {})
        self._link_frames = [self.model.getFrameId(name) for name, _ in self._links]
        self._ik_idx = {
            hand: [self._v(f"{hand}_{j}") for j in ("clavicle_joint_X", *_ARM_IK_JOINTS, "wrist_X")] for hand in HANDS
        }
        self._torso_idx = [self._v(j) for j in _TORSO_JOINTS]
        self.q = self.rest_configuration()
        self.apply(self.q)

    def _v(self, joint: str) -> int:
        return self.model.joints[self.model.getJointId(joint)].idx_v

    def rest_configuration(self) -> np.ndarray:
        """Standing, upper arms hanging, elbows flexed so the forearms point forward, head bowed."""
        q = pin.neutral(self.model)
        for hand in HANDS:
            q[self._v(f"{hand}_shoulder_Z")] = 0.2
            q[self._v(f"{hand}_elbow_Z")] = 1.2
            q[self._v(f"{hand}_elbow_Y")] = 0.6
        q[self._v("middle_cervical_Z")] = -0.35
        return q

    def apply(self, q: np.ndarray) -> None:
        """Set the configuration ``q`` in Pinocchio and pose the PyBullet link bodies."""
        self.q = np.asarray(q, dtype=float).copy()
        pin.framesForwardKinematics(self.model, self.data, self.q)
        for (_, body), frame in zip(self._links, self._link_frames, strict=True):
            world = self.base * self.data.oMf[frame]
            quat = pin.Quaternion(world.rotation).coeffs()  # x, y, z, w as PyBullet wants
            pb.resetBasePositionAndOrientation(body, world.translation, quat, physicsClientId=self.client)

    def grip_position(self, hand: str) -> np.ndarray:
        """World position (m) of ``hand``'s grip point in the current configuration."""
        return self.base.act(self.data.oMf[self._grip_frames[hand]].translation)

    def shoulder_position(self, hand: str) -> np.ndarray:
        """World position (m) of ``hand``'s shoulder joint."""
        return self.base.act(self.data.oMi[self.model.getJointId(f"{hand}_shoulder_Z")].translation)

    def solve_ik(
        self,
        targets: Mapping[str, Sequence[float]],
        iterations: int = 12,
        damping: float = 0.02,
        posture_weight: float = 0.003,
        torso_weight: float = 0.015,
    ) -> float:
        """Move the grip points toward world ``targets`` (``{"right": xyz, ...}``, m) by damped least
        squares on the arm joints and a little torso lean, starting from the current configuration,
        and apply the result.

        Arms without a target are not moved. Joint limits are enforced by clamping. ``damping``
        (rad) regularises near singularities; ``posture_weight`` and ``torso_weight`` pull arm and
        torso joints toward the rest pose (per rad², against m² of grip error).

        Returns:
            The largest remaining grip position error (m).
        """
        model, data = self.model, self.data
        hands = [h for h in HANDS if h in targets]
        idx = [i for h in hands for i in self._ik_idx[h]] + self._torso_idx
        local = {h: self.base.actInv(np.asarray(targets[h], dtype=float)) for h in hands}
        rest = self.rest_configuration()[idx]
        weight = np.full(len(idx), posture_weight)
        weight[-len(self._torso_idx) :] = torso_weight  # lean only a little
        q = self.q.copy()
        lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
        for _ in range(iterations):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            err = np.concatenate([local[h] - data.oMf[self._grip_frames[h]].translation for h in hands])
            jac = np.vstack(
                [
                    pin.getFrameJacobian(model, data, self._grip_frames[h], pin.LOCAL_WORLD_ALIGNED)[:3, idx]
                    for h in hands
                ]
            )
            lhs = jac.T @ jac + np.diag(damping**2 + weight)
            dq = np.linalg.solve(lhs, jac.T @ err + weight * (rest - q[idx]))
            q[idx] = np.clip(q[idx] + dq, lo, hi)
        self.apply(q)
        return max(
            (float(np.linalg.norm(local[h] - self.data.oMf[self._grip_frames[h]].translation)) for h in hands),
            default=0.0,
        )


@dataclass(frozen=True)
class Part:
    """One primitive of an object's shape (collision and visual).

    Attributes:
        kind: ``"box"``, ``"cylinder"`` (axis along z) or ``"sphere"``.
        size: box: (x, y, z) edge lengths; cylinder: (radius, length); sphere: (radius,); metres.
        xyz: centre in the object frame (m).
        rpy: orientation in the object frame (rad).
        rgba: colour (0..1).
    """

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)

    def __post_init__(self) -> None:
        need = {"box": 3, "cylinder": 2, "sphere": 1}.get(self.kind)
        if need is None:
            raise ValueError(f"unknown part kind {self.kind!r}")
        if len(self.size) < need or any(v <= 0 for v in self.size[:need]):
            raise ValueError(f"a {self.kind} part needs {need} positive sizes, got {self.size}")


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Attributes:
        eye: camera position (m, world).
        target: point looked at (m, world).
        fov_deg: vertical field of view (degrees).
        width: image width (px).
        height: image height (px).
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_deg: float = 55.0
    width: int = 320
    height: int = 240


MAX_SHAPES_PER_LINK = 16
"""Most primitives PyBullet accepts in one collision or visual shape array (more crash it)."""


def _pb_part_args(parts: Sequence[Part]) -> dict[str, list]:
    args: dict[str, list] = {"shapeTypes": [], "radii": [], "halfExtents": [], "lengths": [], "pos": [], "orn": []}
    kinds = {"box": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE}
    for part in parts:
        args["shapeTypes"].append(kinds[part.kind])
        args["halfExtents"].append([v / 2 for v in part.size] if part.kind == "box" else [0.0, 0.0, 0.0])
        args["radii"].append(part.size[0] if part.kind != "box" else 0.0)
        args["lengths"].append(part.size[1] if part.kind == "cylinder" else 0.0)
        args["pos"].append(list(part.xyz))
        args["orn"].append(list(pb.getQuaternionFromEuler(part.rpy)))
    return args


class DemoStage:
    """A PyBullet world (DIRECT, 240 Hz) holding the demonstrator, a table, objects made of
    :class:`Part` primitives and liquid particles, rendered by PyBullet's CPU renderer.

    Objects are dynamic (they rest, fall and are pushed by physics) unless held: a held object is
    made kinematic and posed by the caller each frame (:meth:`hold`, :meth:`set_pose`, :meth:`release`).
    """

    TIMESTEP = 1.0 / 120.0
    """Physics step (s); particles use continuous collision detection, so they do not tunnel."""

    def __init__(self) -> None:
        self.client = pb.connect(pb.DIRECT)
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.TIMESTEP, numSolverIterations=10, physicsClientId=self.client)
        self._mass: dict[int, list[float]] = {}  # body -> mass of its base and of each link

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> DemoStage:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_human(self, position: Sequence[float], yaw: float = 0.0, **kwargs: object) -> HumanDemonstrator:
        """Place a :class:`HumanDemonstrator` (keyword arguments as its constructor's)."""
        return HumanDemonstrator(self.client, position, yaw, **kwargs)  # type: ignore[arg-type]

    def add_body(
        self,
        parts: Sequence[Part],
        position: Sequence[float],
        quaternion: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        mass: float = 0.0,
        friction: float = 0.8,
        visible: bool = True,
    ) -> int:
        """Create a rigid body from ``parts`` at ``position`` (m) / ``quaternion`` (x, y, z, w); ``mass`` (kg)
        0 makes it static; ``visible=False`` makes it invisible (collisions only). Returns its body id."""
        # PyBullet takes at most MAX_SHAPES_PER_LINK shapes a collision/visual shape array: a
        # body with more parts gets the rest on links fixed to its base (one mass, spread by parts).
        chunks = [parts[i : i + MAX_SHAPES_PER_LINK] for i in range(0, len(parts), MAX_SHAPES_PER_LINK)] or [[]]
        shapes = [self._shape_arrays(chunk, visible) for chunk in chunks]
        masses = [mass * len(chunk) / max(1, len(parts)) for chunk in chunks]
        k = len(chunks) - 1
        body = pb.createMultiBody(
            masses[0],
            shapes[0][0],
            shapes[0][1],
            list(position),
            list(quaternion),
            linkMasses=masses[1:],
            linkCollisionShapeIndices=[c for c, _ in shapes[1:]],
            linkVisualShapeIndices=[v for _, v in shapes[1:]],
            linkPositions=[[0.0, 0.0, 0.0]] * k,
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * k,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * k,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * k,
            linkParentIndices=[0] * k,
            linkJointTypes=[pb.JOINT_FIXED] * k,
            linkJointAxis=[[0.0, 0.0, 1.0]] * k,
            physicsClientId=self.client,
        )
        for link in range(-1, k):
            if not visible:  # without a visual shape PyBullet would draw the collision shape
                pb.changeVisualShape(body, link, rgbaColor=[0.0, 0.0, 0.0, 0.0], physicsClientId=self.client)
            pb.changeDynamics(
                body,
                link,
                lateralFriction=friction,
                rollingFriction=0.002,
                spinningFriction=0.002,
                activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                physicsClientId=self.client,
            )
        self._mass[body] = masses
        return body

    def _shape_arrays(self, parts: Sequence[Part], visible: bool) -> tuple[int, int]:
        """Collision and visual shape ids (visual -1 when not ``visible``) of up to
        :data:`MAX_SHAPES_PER_LINK` parts."""
        a = _pb_part_args(parts)
        col = pb.createCollisionShapeArray(
            a["shapeTypes"],
            radii=a["radii"],
            halfExtents=a["halfExtents"],
            lengths=a["lengths"],
            collisionFramePositions=a["pos"],
            collisionFrameOrientations=a["orn"],
            physicsClientId=self.client,
        )
        vis = -1
        if visible:
            vis = pb.createVisualShapeArray(
                a["shapeTypes"],
                radii=a["radii"],
                halfExtents=a["halfExtents"],
                lengths=a["lengths"],
                rgbaColors=[list(p.rgba) for p in parts],
                visualFramePositions=a["pos"],
                visualFrameOrientations=a["orn"],
                physicsClientId=self.client,
            )
        return col, vis

    def add_particles(
        self, positions: np.ndarray, radius: float, rgba: Sequence[float], mass: float = 0.002
    ) -> list[int]:
        """Spheres of ``radius`` (m) and ``mass`` (kg) at ``positions`` (N, 3); returns their body ids."""
        col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=radius, physicsClientId=self.client)
        vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba), physicsClientId=self.client)
        ids = []
        for p in np.asarray(positions, dtype=float):
            body = pb.createMultiBody(mass, col, vis, p.tolist(), physicsClientId=self.client)
            pb.changeDynamics(
                body,
                -1,
                lateralFriction=0.3,
                restitution=0.05,
                ccdSweptSphereRadius=radius * 0.9,
                activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                physicsClientId=self.client,
            )
            ids.append(body)
        return ids

    def remove(self, body: int) -> None:
        """Remove a body from the world."""
        pb.removeBody(body, physicsClientId=self.client)
        self._mass.pop(body, None)

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and quaternion (x, y, z, w) of ``body``."""
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return np.array(pos), np.array(quat)

    def positions(self, bodies: Sequence[int]) -> np.ndarray:
        """``(N, 3)`` positions (m) of ``bodies``."""
        return np.array([pb.getBasePositionAndOrientation(b, physicsClientId=self.client)[0] for b in bodies]).reshape(
            -1, 3
        )

    def set_pose(self, body: int, position: Sequence[float], quaternion: Sequence[float]) -> None:
        """Teleport ``body`` (velocity zeroed)."""
        pb.resetBasePositionAndOrientation(body, list(position), list(quaternion), physicsClientId=self.client)
        pb.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=self.client)

    def hold(self, body: int) -> None:
        """Make ``body`` kinematic (massless to physics) while a hand carries it."""
        for link in range(-1, len(self._mass.get(body, [0.0])) - 1):
            pb.changeDynamics(body, link, mass=0.0, physicsClientId=self.client)

    def release(self, body: int) -> None:
        """Give ``body`` back its mass, so physics moves it again."""
        for link, mass in enumerate(self._mass.get(body, [0.0]), start=-1):
            pb.changeDynamics(body, link, mass=mass, physicsClientId=self.client)
        pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_WAKE_UP, physicsClientId=self.client)

    def step(self, seconds: float) -> None:
        """Advance physics by ``seconds`` (rounded to whole steps, at least one)."""
        for _ in range(max(1, round(seconds / self.TIMESTEP))):
            pb.stepSimulation(physicsClientId=self.client)

    def render(self, camera: Camera, light: Lighting | None = None, backdrop: Backdrop | None = None) -> np.ndarray:
        """``(height, width, 3)`` uint8 RGB image seen by ``camera`` under ``light`` (default
        :class:`v2c_sim.world.Lighting`); pixels where no body is hit show ``backdrop`` (else the
        renderer's background)."""
        light = light or Lighting()
        view = pb.computeViewMatrix(camera.eye, camera.target, (0.0, 0.0, 1.0), physicsClientId=self.client)
        proj = pb.computeProjectionMatrixFOV(
            camera.fov_deg, camera.width / camera.height, 0.05, 20.0, physicsClientId=self.client
        )
        _, _, rgba, depth, _ = pb.getCameraImage(
            camera.width,
            camera.height,
            view,
            proj,
            lightDirection=list(light.direction),
            lightColor=list(light.color),
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            shadow=int(light.shadow),
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
        )
        image = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)[:, :, :3].copy()
        if backdrop is not None:
            empty = np.asarray(depth, dtype=np.float32).reshape(camera.height, camera.width) >= 0.9999
            image[empty] = backdrop_image(camera, backdrop)[empty]
        return image


@dataclass(frozen=True)
class Backdrop:
    """A tiled back wall (the plane ``y = wall_y``) and floor (``z = 0``), drawn analytically behind
    everything the renderer draws: far cheaper than wall and floor bodies filling the frame.

    Attributes:
        wall_y: distance of the wall plane along +y (m).
        wall_rgba: wall colour (0..1).
        floor_rgba: floor colour (0..1).
        tile: tile size (m); 0 for plain surfaces.
        grout: tile joint shade, multiplied into the colour (0..1).
    """

    wall_y: float = 1.3
    wall_rgba: tuple[float, float, float, float] = (0.85, 0.85, 0.8, 1.0)
    floor_rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.55, 1.0)
    tile: float = 0.15
    grout: float = 0.8


@cache
def backdrop_image(camera: Camera, backdrop: Backdrop) -> np.ndarray:
    """The ``(height, width, 3)`` uint8 image of ``backdrop`` seen by ``camera`` (cached)."""
    eye, target = np.asarray(camera.eye), np.asarray(camera.target)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tan_y = np.tan(np.radians(camera.fov_deg) / 2)
    tan_x = tan_y * camera.width / camera.height
    u = (np.arange(camera.width) + 0.5) / camera.width * 2 - 1
    v = 1 - (np.arange(camera.height) + 0.5) / camera.height * 2
    rays = fwd + u[None, :, None] * tan_x * right + v[:, None, None] * tan_y * up
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = np.where(rays[..., 1] > 0, (backdrop.wall_y - eye[1]) / rays[..., 1], np.inf)
        t_floor = np.where(rays[..., 2] < 0, -eye[2] / rays[..., 2], np.inf)
    floor = t_floor < t_wall
    t = np.where(floor, t_floor, t_wall)
    t = np.where(np.isfinite(t), t, 0.0)
    hit = eye + rays * t[..., None]
    a, b = np.where(floor, hit[..., 0], hit[..., 0]), np.where(floor, hit[..., 1], hit[..., 2])
    colour = np.where(floor[..., None], np.asarray(backdrop.floor_rgba[:3]), np.asarray(backdrop.wall_rgba[:3]))
    if backdrop.tile > 0:
        size = np.where(floor, 2 * backdrop.tile, backdrop.tile)
        joint = (np.mod(a / size, 1.0) < 0.04) | (np.mod(b / size, 1.0) < 0.04)
        colour = colour * np.where(joint, backdrop.grout, 1.0)[..., None]
    shade = np.where(floor, 0.85, 1.0 - 0.15 * np.clip(1.2 - hit[..., 2], 0, 1))  # darker low on the wall
    return np.clip(colour * shade[..., None] * 255, 0, 255).astype(np.uint8)
