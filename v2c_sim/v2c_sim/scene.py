"""Scenes built from a seed: a table in front of the standing robot, catalog objects placed on it
without overlap inside the robot's reach, random colours and lighting, and distractor blocks.

World layout (robot frame = world frame when ``SceneConfig.robot_xy = (0, 0)``): the robot stands
at the origin facing +x; the table's near edge is ``table_distance`` ahead of the pelvis; objects
are placed in the rectangle ``reach_x`` × ``reach_y`` (m, world frame) on the table top.

Instance ids: the table is 1, objects follow in placement order (2, 3, ...), then distractors
(named ``"distractor"``, affordance background), then the robot (``"robot"``, background).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import pybullet as pb

from robot_description.catalog import (
    CATALOG,
    HOLDER_BOTTOM,
    HOLDER_TOOLS,
    TABLE,
    TABLE_SIZE,
    UTENSIL_HOLDER,
    ObjectSpec,
)
from v2c_common.seeding import derive_seed
from v2c_sim.plant import PlantConfig, RobotPlant
from v2c_sim.world import Lighting, World, WorldConfig, yaw_pose

SPAWN_CLEARANCE = 5e-4
"""Objects are spawned this far above the table top (m) and settle onto it."""
LARGE_FOOTPRINT = 0.05
"""Objects whose bounding footprint exceeds this area (m²) count as large (pan, tray, board, plate)."""
HAND_SIDE_Y: dict[str, tuple[float, float]] = {
    "right": (-0.45, 0.15),
    "left": (-0.15, 0.45),
    "both": (-0.15, 0.15),
}
"""Table strip (y range of object centres, m, world; the robot faces +x, its left is +y) each hand
works on: its own half and 15 cm past the middle; both hands together: the middle 30 cm."""
TASK_LAYOUT_TRIES = 50
"""Times the task's (required) objects of a task layout are drawn afresh together before giving up."""
HOLDER_SETTLE = 1.0
"""Extra time (s) a scene with a tool in the utensil holder settles: the knife, heavier at its
handle than over its blade's tip, leans over against the slot's wall in about 0.5 s."""
HAND_ROOM = 0.10
"""Clearance (m) a person setting the table for a task leaves around the task's objects (a
``required_gap``): about a hand's width, so a hand's approach passes beside the neighbours."""


def is_large(spec: ObjectSpec) -> bool:
    """True for objects with a footprint above ``LARGE_FOOTPRINT``."""
    return spec.size[0] * spec.size[1] > LARGE_FOOTPRINT


@dataclass(frozen=True)
class SceneConfig:
    """What a scene holds.

    Attributes:
        num_objects: number of catalog objects on the table (including ``required``).
        required: catalog names that must be in the scene (e.g. a command's object and target).
        candidates: catalog names to draw the rest from (all of the catalog when empty).
        max_large: at most this many large objects (see ``is_large``) besides required ones.
        num_distractors: plain blocks placed among the objects. With a task layout (a
            ``required_y``, or a ``required_gap`` above ``gap``) a block that finds no room is
            left out, and an object other than the required ones that finds none gives way to a
            smaller one.
        table_distance: pelvis to the table's near edge along +x (m).
        reach_x: x range of object centres (m, world).
        reach_y: y range of object centres (m, world).
        required_y: y range (m, world) of the ``required`` objects' centres (None: ``reach_y``);
            e.g. :data:`HAND_SIDE_Y` of the hand a task uses, as a person sets a table for it.
        required_y_of: (name, y range) pairs that give single ``required`` objects their own
            range instead (a task whose hands each work on their own objects); others keep
            ``required_y``.
        gap: minimum clearance between object footprints (m).
        required_gap: minimum clearance between a required object's footprint and any other (m;
            at most ``gap`` has no effect): room for a hand to reach it.
        random_colors: recolour objects and distractors at random (else catalog colours).
        random_light: random light direction and strength (else ``Lighting()``).
        random_textures: give the table top one of ``NUM_TEXTURES`` procedural textures (wood grain
            or stone speckle), tinted at random, and the floor a random grey (off by default:
            texture sampling costs about 6 % of a head-camera frame).
        tool_holder: a required tool (one of ``HOLDER_TOOLS``) that stands head down in the
            utensil holder (``robot_description.catalog.UTENSIL_HOLDER``, named ``"utensil
            holder"`` in the scene) where the tool would lie: the holder takes the tool's place
            in the layout and the tool stands in it (``None``: every tool lies on the table).
        with_robot: spawn the robot.
        settle_time: simulated time stepped after spawning so everything is at rest (s).
        world: physics settings of the scene's world.
        plant: robot settings.
    """

    num_objects: int = 5
    required: tuple[str, ...] = ()
    candidates: tuple[str, ...] = ()
    max_large: int = 1
    num_distractors: int = 2
    table_distance: float = 0.32
    reach_x: tuple[float, float] = (0.42, 0.68)
    reach_y: tuple[float, float] = (-0.45, 0.45)
    required_y: tuple[float, float] | None = None
    required_y_of: tuple[tuple[str, tuple[float, float]], ...] = ()
    gap: float = 0.02
    required_gap: float = 0.0
    random_colors: bool = True
    random_light: bool = True
    random_textures: bool = False
    tool_holder: str | None = None
    with_robot: bool = True
    settle_time: float = 0.3
    world: WorldConfig = field(default_factory=WorldConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)

    def __post_init__(self) -> None:
        for name in (*self.required, *self.candidates):
            if name not in CATALOG:
                raise ValueError(f"unknown catalog object {name!r}; known: {sorted(CATALOG)}")
        if len(set(self.required)) != len(self.required):
            raise ValueError("required objects must be distinct")
        pool = set(self.candidates or CATALOG) | set(self.required)
        if not len(self.required) <= self.num_objects <= len(pool):
            raise ValueError(
                f"num_objects must be between len(required)={len(self.required)} and {len(pool)} available objects"
            )
        if self.tool_holder is not None and (
            self.tool_holder not in HOLDER_TOOLS or self.tool_holder not in self.required
        ):
            raise ValueError(f"tool_holder must be a required one of {HOLDER_TOOLS}, got {self.tool_holder!r}")
        if self.num_distractors < 0 or self.settle_time < 0 or self.required_gap < 0:
            raise ValueError("num_distractors, settle_time and required_gap must be >= 0")
        table_far = self.table_distance + TABLE_SIZE[1]
        if not (self.table_distance < self.reach_x[0] < self.reach_x[1] < table_far):
            raise ValueError("reach_x must lie on the table")
        ranges = (("reach_y", self.reach_y), ("required_y", self.required_y or self.reach_y), *self.required_y_of)
        for name, (y0, y1) in ranges:
            if not (-TABLE_SIZE[0] / 2 < y0 < y1 < TABLE_SIZE[0] / 2):
                raise ValueError(f"{name} must be an increasing range on the table, got {(y0, y1)}")
        if any(name not in self.required for name, _ in self.required_y_of):
            raise ValueError("required_y_of must name required objects")


@dataclass(frozen=True)
class SpawnedObject:
    """An object in a scene.

    Attributes:
        name: catalog name (``"table"``, ``"distractor"`` for blocks).
        spec: the catalog entry (``None`` for distractors).
        body: PyBullet body id.
        instance_id: id in instance images.
        scale: uniform scale it was spawned at.
        footprint: (length, width) of its footprint on the table (m), in its own frame.
    """

    name: str
    spec: ObjectSpec | None
    body: int
    instance_id: int
    scale: float
    footprint: tuple[float, float]


@dataclass
class Scene:
    """A built scene; close it (or use ``with``) to free the physics client.

    Attributes:
        seed: the seed it was built from.
        config: what it holds.
        world: its world.
        table: the table.
        objects: catalog objects by name, in placement order.
        distractors: distractor blocks.
        robot: the robot plant (``None`` without robot).
    """

    seed: int
    config: SceneConfig
    world: World
    table: SpawnedObject
    objects: dict[str, SpawnedObject]
    distractors: list[SpawnedObject]
    robot: RobotPlant | None

    def object_pose(self, name: str) -> np.ndarray:
        """World pose (4×4) of an object's frame (bottom centre, z up)."""
        if name not in self.objects:
            raise KeyError(f"no {name!r} in this scene; it has {list(self.objects)}")
        return self.world.body_pose(self.objects[name].body)

    def part_link(self, name: str, part: str) -> int:
        """PyBullet link index of an object's part (-1 for the root part)."""
        spec = self.objects[name].spec
        assert spec is not None
        if part not in spec.parts:
            raise KeyError(f"{name} has no part {part!r}; parts: {list(spec.parts)}")
        return list(spec.parts).index(part) - 1

    def close(self) -> None:
        """Close the world."""
        self.world.close()

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def _overlap(a: np.ndarray, b: np.ndarray, gap: float) -> bool:
    """Separating-axis test of two convex quadrilaterals, each grown by ``gap / 2``."""
    for poly in (a, b):
        for k in range(4):
            edge = poly[(k + 1) % 4] - poly[k]
            axis = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb_ = a @ axis, b @ axis
            if pa.max() + gap / 2 < pb_.min() - gap / 2 or pb_.max() + gap / 2 < pa.min() - gap / 2:
                return False
    return True


NUM_TEXTURES = 6
"""Procedural table-top textures (even: wood grain, odd: stone speckle)."""


def texture_path(k: int) -> Path:
    """PNG file of procedural texture ``k`` (0 ≤ k < ``NUM_TEXTURES``), generated on first use into
    the temporary directory (same content every time: PyBullet loads textures from files only)."""
    if not 0 <= k < NUM_TEXTURES:
        raise ValueError(f"texture index must be in [0, {NUM_TEXTURES}), got {k}")
    folder = Path(tempfile.gettempdir()) / "v2c_sim_textures_v1"
    path = folder / f"texture_{k}.png"
    if path.exists():
        return path
    rng = np.random.default_rng(derive_seed(k, "texture"))
    size = 128
    y, x = np.mgrid[0:size, 0:size] / size
    if k % 2 == 0:
        warp = 0.08 * np.sin(2 * np.pi * (y * rng.uniform(1, 3) + rng.uniform()))
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * rng.uniform(6, 14) * (x + warp))
        value = 0.75 + 0.25 * grain + rng.normal(0, 0.03, (size, size))
    else:
        value = 0.8 + cv2.GaussianBlur(rng.normal(0, 0.25, (size, size)), (0, 0), 1.5)
    gray = (255 * np.clip(value, 0, 1)).astype(np.uint8)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".texture_{k}.{os.getpid()}.png"
    cv2.imwrite(str(tmp), cv2.merge([gray, gray, gray]))
    os.replace(tmp, path)  # atomic: concurrent processes write the same bytes
    return path


def _random_color(rng: np.random.Generator) -> list[float]:
    hue, sat, val = rng.uniform(0, 1), rng.uniform(0.3, 0.9), rng.uniform(0.45, 0.95)
    k = (np.array([5.0, 3.0, 1.0]) + hue * 6) % 6
    rgb = val - val * sat * np.clip(np.minimum(k, 4 - k), 0, 1)
    return [*map(float, rgb), 1.0]


def build_scene(seed: int, config: SceneConfig = SceneConfig()) -> Scene:
    """Build a scene in a new :class:`World`.

    Same seed and config → the same scene, byte for byte (``World.state_bytes`` and renders).

    Around a task layout (``required_y``, ``required_y_of`` or a ``required_gap`` wider than
    ``gap``), the task's objects are laid out first; a clutter object that then fits nowhere gives
    way to a smaller one, and is left out when none is left.

    Raises:
        RuntimeError: the objects cannot be placed without overlap in the reach rectangle.
    """
    rng = np.random.default_rng(derive_seed(seed, "scene"))
    lighting = Lighting()
    if config.random_light:
        az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(35), math.radians(80))
        lighting = Lighting(
            direction=(math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)),
            ambient=float(rng.uniform(0.45, 0.7)),
            diffuse=float(rng.uniform(0.35, 0.6)),
            specular=float(rng.uniform(0.0, 0.1)),
        )
    world_config = config.world
    if config.random_textures:
        grey = float(rng.uniform(0.4, 0.75))
        world_config = replace(
            world_config, floor_rgba=(grey, grey, min(1.0, grey * float(rng.uniform(0.95, 1.1))), 1.0)
        )
    world = World(world_config, lighting)
    try:
        return _populate(world, seed, config, rng)
    except BaseException:
        world.close()
        raise


def _populate(world: World, seed: int, config: SceneConfig, rng: np.random.Generator) -> Scene:
    c = world.client
    top = TABLE_SIZE[2]
    table_x = config.table_distance + TABLE_SIZE[1] / 2
    # Bodies are created roughly front to back as the head camera sees them (robot, objects,
    # table; the floor is drawn last by the camera): TinyRenderer draws in creation order and
    # skips shading hidden pixels, so this order is the cheapest to render. Instance ids follow
    # the documented order (table, objects, distractors, robot) through the label calls.
    robot = RobotPlant(world, config.plant, label=False) if config.with_robot else None
    pool = [str(n) for n in rng.permutation(sorted(set(config.candidates or CATALOG) - set(config.required)))]
    names = list(config.required)
    large = 0
    for name in pool:
        if len(names) == config.num_objects:
            break
        if is_large(CATALOG[name]):
            if large == config.max_large:
                continue
            large += 1
        names.append(name)
    if len(names) < config.num_objects:
        raise RuntimeError(f"only {len(names)} objects fit the candidates and max_large={config.max_large}")
    # place the biggest footprints first; with a task layout, the task's (required) objects first
    task_first = config.required_y is not None or bool(config.required_y_of) or config.required_gap > config.gap
    names.sort(key=lambda n: (task_first and n not in config.required, -_area(_layout_spec(config, n))))
    placed: list[tuple[np.ndarray, bool]] = []
    spawned: list[tuple[str, int, float, tuple[float, float]]] = []
    task = [n for n in names if n in config.required] if task_first else []
    laid_out: dict[str, tuple[float, tuple[float, float, float]]] = {}
    for _ in range(TASK_LAYOUT_TRIES):  # the task's objects together, redrawn until they fit
        try:
            placed.clear()
            laid_out = {name: _draw_pose(rng, config, placed, name) for name in task}
            break
        except RuntimeError:
            continue
    if len(laid_out) < len(task):
        raise RuntimeError(
            f"cannot lay out {task} in required_y={config.required_y}, required_y_of={config.required_y_of} "
            f"with {config.required_gap} m of room"
        )
    spare = [n for n in pool if n not in names and not is_large(CATALOG[n])] if task_first else []
    for name in names:
        while name and name not in laid_out:
            try:
                laid_out[name] = _draw_pose(rng, config, placed, name)
            except RuntimeError:  # around a task layout, an object that does not fit gives way to a smaller one
                if not (spare or task_first):
                    raise
                name = spare.pop(0) if spare else ""  # clutter that fits nowhere is left out
        if not name:
            continue
        spec = CATALOG[name]
        scale, (x, y, yaw) = laid_out[name]
        pose = yaw_pose(x, y, top + SPAWN_CLEARANCE, yaw)
        if name == config.tool_holder:  # the holder where the tool would lie, the tool standing in it
            holder = world.load_urdf(UTENSIL_HOLDER.urdf, pose)
            body = world.load_urdf(spec.urdf, pose @ standing_in_holder(spec, scale), scale=scale)
            for b, s in ((body, spec), (holder, UTENSIL_HOLDER)):
                if config.random_colors:
                    _recolor(world, rng, b, s)
            spawned.append((name, body, scale, (spec.size[2] * scale, spec.size[1] * scale)))
            spawned.append((UTENSIL_HOLDER.name, holder, 1.0, UTENSIL_HOLDER.size[:2]))
            continue
        length, width = spec.size[0] * scale, spec.size[1] * scale
        body = world.load_urdf(spec.urdf, pose, scale=scale)
        if config.random_colors:
            _recolor(world, rng, body, spec)
        spawned.append((name, body, scale, (length, width)))

    blocks: list[tuple[int, tuple[float, float]]] = []
    for _ in range(config.num_distractors):
        size = rng.uniform(0.03, 0.07, 3)
        try:
            x, y, yaw = _place(rng, config, placed, float(size[0]), float(size[1]), "distractor")
        except RuntimeError:
            if task_first:  # clutter around a task layout: left out where it does not fit
                continue
            raise
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=(size / 2).tolist(), physicsClientId=c)
        visual = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=(size / 2).tolist(), rgbaColor=_random_color(rng), physicsClientId=c
        )
        body = pb.createMultiBody(0.1, shape, visual, physicsClientId=c)
        world.set_body_pose(body, yaw_pose(x, y, top + size[2] / 2 + SPAWN_CLEARANCE, yaw))
        blocks.append((body, (float(size[0]), float(size[1]))))

    # the table's long side (its x) runs along the world y axis, facing the robot
    table_body = world.load_urdf(TABLE.urdf, yaw_pose(table_x, 0.0, 0.0, math.pi / 2), fixed=True)
    if config.random_textures:
        texture = pb.loadTexture(str(texture_path(int(rng.integers(NUM_TEXTURES)))), physicsClientId=c)
        tint = np.clip(np.asarray(_random_color(rng)[:3]) * 0.5 + np.array([0.75, 0.55, 0.35]) * 0.7, 0, 1)
        pb.changeVisualShape(
            table_body, -1, textureUniqueId=texture, rgbaColor=[*tint.tolist(), 1.0], physicsClientId=c
        )
    table_id = world.label(table_body, "table", list(TABLE.parts.values())).instance_id
    table = SpawnedObject("table", TABLE, table_body, table_id, 1.0, (TABLE_SIZE[0], TABLE_SIZE[1]))
    objects: dict[str, SpawnedObject] = {}
    for name, body, scale, footprint in spawned:
        spec = UTENSIL_HOLDER if name == UTENSIL_HOLDER.name else CATALOG[name]
        entry = world.label(body, name, list(spec.parts.values()))
        objects[name] = SpawnedObject(name, spec, body, entry.instance_id, scale, footprint)
    distractors = [
        SpawnedObject("distractor", None, body, world.label(body, "distractor").instance_id, 1.0, footprint)
        for body, footprint in blocks
    ]
    if robot is not None:
        world.label(robot.body, "robot")
    settle = config.settle_time + (HOLDER_SETTLE if config.tool_holder else 0.0)
    world.step(round(settle / config.world.time_step))
    return Scene(seed, config, world, table, objects, distractors, robot)


def _layout_spec(config: SceneConfig, name: str) -> ObjectSpec:
    """What stands on the table for a catalog object: the utensil holder for the config's
    ``tool_holder``, else the object itself."""
    return UTENSIL_HOLDER if name == config.tool_holder else CATALOG[name]


def _area(spec: ObjectSpec) -> float:
    """Bounding footprint area (m²) of an object at scale 1."""
    return spec.size[0] * spec.size[1]


def standing_in_holder(spec: ObjectSpec, scale: float) -> np.ndarray:
    """Pose (4×4) of a tool's frame in the utensil holder's frame when the tool stands in the slot
    head down: its x axis (handle to head) down, its z (thickness) along the holder's x, its tip
    1 mm above the slot's bottom, its thinner head near the middle of the slot."""
    tip = spec.bounds[1][0] * scale
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    pose[:3, 3] = [-0.004 * scale, 0.0, HOLDER_BOTTOM + tip + 0.001]
    return pose


def _recolor(world: World, rng: np.random.Generator, body: int, spec: ObjectSpec) -> None:
    """Give a body a random colour, each link jittered about it."""
    base = _random_color(rng)
    for link in range(-1, len(spec.parts) - 1):
        jitter = rng.uniform(-0.08, 0.08, 3)
        color = [*np.clip(np.asarray(base[:3]) + jitter, 0, 1).tolist(), 1.0]
        pb.changeVisualShape(body, link, rgbaColor=color, physicsClientId=world.client)


def _draw_pose(
    rng: np.random.Generator, config: SceneConfig, placed: list[tuple[np.ndarray, bool]], name: str
) -> tuple[float, tuple[float, float, float]]:
    """Draw a catalog object's scale and a free pose for it (:func:`_place`); for the
    ``tool_holder`` tool, a free pose for the holder it stands in."""
    scale = float(rng.uniform(*CATALOG[name].scale_range))
    spec = _layout_spec(config, name)
    size = 1.0 if spec is UTENSIL_HOLDER else scale  # the holder is not scaled
    lo, hi = spec.bounds
    offset = ((lo[0] + hi[0]) / 2 * size, (lo[1] + hi[1]) / 2 * size)
    length, width = spec.size[0] * size, spec.size[1] * size
    return scale, _place(rng, config, placed, length, width, name, offset, required=name in config.required)


def _place(
    rng: np.random.Generator,
    config: SceneConfig,
    placed: list[tuple[np.ndarray, bool]],
    length: float,
    width: float,
    name: str,
    offset: tuple[float, float] = (0.0, 0.0),
    required: bool = False,
) -> tuple[float, float, float]:
    """Draw a free pose (x, y, yaw) of an object frame in the reach rectangle (``reach_x`` ×
    ``reach_y``, or ``required_y_of`` / ``required_y`` for a ``required`` object) whose footprint (``length`` ×
    ``width`` centred at ``offset`` in the object frame) lies on the table clear of the footprints
    placed so far (by ``gap``, or ``required_gap`` where either is required); record the footprint."""
    y_range = (
        (dict(config.required_y_of).get(name) or config.required_y or config.reach_y) if required else config.reach_y
    )
    table_x0 = config.table_distance
    table_x1 = config.table_distance + TABLE_SIZE[1]
    margin = 0.01
    for _ in range(500):
        x = float(rng.uniform(*config.reach_x))
        y = float(rng.uniform(*y_range))
        yaw = float(rng.uniform(-math.pi, math.pi))
        cx = x + math.cos(yaw) * offset[0] - math.sin(yaw) * offset[1]
        cy = y + math.sin(yaw) * offset[0] + math.cos(yaw) * offset[1]
        quad = _corners(cx, cy, yaw, length, width)
        on_table = (
            quad[:, 0].min() > table_x0 + margin
            and quad[:, 0].max() < table_x1 - margin
            and np.abs(quad[:, 1]).max() < TABLE_SIZE[0] / 2 - margin
        )
        if on_table and not any(
            _overlap(quad, other, max(config.gap, config.required_gap) if required or req else config.gap)
            for other, req in placed
        ):
            placed.append((quad, required))
            return x, y, yaw
    raise RuntimeError(f"cannot place {name} without overlap: too many or too large objects for the reach area")
