"""The kitchen object catalog: names as they appear in commands, affordance parts, masses, sizes,
colours, grasp poses, and the generated URDF of each object (``urdf/objects/<name>.urdf``).

It is the one source of object geometry in v2c: the robot world spawns the objects of
:data:`CATALOG` from their URDFs, and the SIM-V2C human demonstrations
(``v2c_translator.dataset``) build every object of :data:`OBJECTS` from :func:`model_parts`.
:data:`OBJECTS` adds to :data:`CATALOG` the objects only the demonstrations show (cereal box,
bread, ...); they have no URDF (``urdf`` is ``None``).

Regenerate the committed object URDFs with ``python -m robot_description.catalog``.

Affordance ids (the values of the affordance label image) are the indices of ``AFFORDANCES``:
0 background, 1 contain, 2 cut, 3 display, 4 engine, 5 grasp, 6 hit, 7 pound, 8 support, 9 w-grasp
(IIT-AFF classes; ``w-grasp`` = wrap grasp).

Grasp poses give the pose of a hand's grasp frame (``robot_description.humanoid``: z out of the
palm towards the object, x along the fingers, y the fingers' flexion axis) in the object frame,
at scale 1 (multiply the position by the spawn scale).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robot_description.objects import (
    Part,
    Rgba,
    box,
    cylinder,
    horizontal_rod,
    object_robot,
    ring,
    side_handle,
    vessel,
)
from robot_description.urdf_gen import Robot, Shape, Vec3, rpy_from_matrix, rpy_matrix

AFFORDANCES: tuple[str, ...] = (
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
"""IIT-AFF affordance classes; the index is the id in affordance label images."""
AFFORDANCE_ID: dict[str, int] = {name: i for i, name in enumerate(AFFORDANCES)}
"""Affordance class → id."""

HANDS_ANY = ("righthand", "lefthand")
HANDS_ALL = ("righthand", "lefthand", "bothhand")


@dataclass(frozen=True)
class GraspPose:
    """A grasp of an object by one hand.

    Attributes:
        name: ``"side"``, ``"top"`` or ``"handle"``.
        part: the part the hand closes on.
        xyz: grasp frame origin in the object frame at scale 1 (m).
        rpy: grasp frame orientation in the object frame (rad, URDF roll-pitch-yaw).
        synergy: hand synergy (0 open .. 1 closed) that holds the object.
        yaw_symmetric: True when the object is symmetric about its z axis, so the grasp may be
            rotated about the object's z to suit the hand.
    """

    name: str
    part: str
    xyz: Vec3
    rpy: Vec3
    synergy: float
    yaw_symmetric: bool = False

    def matrix(self, scale: float = 1.0) -> np.ndarray:
        """The 4×4 pose of the grasp frame in the object frame, for an object spawned at ``scale``."""
        t = np.eye(4)
        t[:3, :3] = rpy_matrix(self.rpy)
        t[:3, 3] = np.asarray(self.xyz) * scale
        return t


@dataclass(frozen=True)
class ObjectSpec:
    """One catalog object.

    Attributes:
        name: canonical name, as the object words of a command (e.g. ``"milk box"``).
        command_names: every name commands may use for it (words of the v2c language).
        parts: part (URDF link) name → affordance class, in link order (root first).
        mass: total mass (kg).
        bounds: axis-aligned bounding box (min xyz, max xyz) of the model in its frame at scale 1 (m).
        scale_range: (min, max) uniform scale the scene generator may draw.
        grasps: the hand poses that grasp it.
        hands: the hand words that may grasp it (``righthand``/``lefthand``/``bothhand``).
        urdf: path of the generated URDF; ``None`` for the objects only demonstrations show.
        opening: radius of the free area inside its rim at scale 1 (m): the inside of an open
            container, the flat top of a plate; 0 when it has none.
        contents: what it holds, as commands name it: each names the object only as the whole
            phrase (``pour water`` pours from the bottle; a ``water can`` is not the bottle).
    """

    name: str
    command_names: tuple[str, ...]
    parts: dict[str, str]
    mass: float
    bounds: tuple[Vec3, Vec3]
    scale_range: tuple[float, float]
    grasps: tuple[GraspPose, ...]
    hands: tuple[str, ...]
    urdf: Path | None
    opening: float = 0.0
    contents: tuple[str, ...] = ()

    @property
    def size(self) -> Vec3:
        """Bounding box edge lengths (x, y, z) at scale 1 (m)."""
        lo, hi = self.bounds
        return tuple(round(h - lo_, 6) for lo_, h in zip(lo, hi, strict=True))  # type: ignore[return-value]

    @property
    def size_range(self) -> tuple[Vec3, Vec3]:
        """Smallest and largest bounding box the scene generator may spawn (m)."""
        lo, hi = self.scale_range
        return tuple(s * lo for s in self.size), tuple(s * hi for s in self.size)  # type: ignore[return-value]

    def affordance_ids(self) -> tuple[int, ...]:
        """Affordance id of each part, in link order (link index k → ``affordance_ids()[k]``)."""
        return tuple(AFFORDANCE_ID[a] for a in self.parts.values())


# --- grasp frame orientations (columns: grasp x, y, z in object coordinates) --------------------

_SIDE = rpy_from_matrix(np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
"""Approach along +x (from the object's -x side), flexion axis = object z (power grasp of an upright body)."""
_TOP_ALONG_X = rpy_from_matrix(np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
"""Approach from above (-z), flexion axis = object x (a handle lying along x)."""
_HANDLE_FROM_PLUS_X = rpy_from_matrix(np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]))
"""Approach along -x (from the +x side), flexion axis = object z (a vertical handle grip)."""


def _side(part: str, radius: float, height: float, synergy: float = 0.8, symmetric: bool = True) -> GraspPose:
    return GraspPose("side", part, (-radius, 0.0, height), _SIDE, synergy, symmetric)


def _top(part: str, x: float, top: float, synergy: float = 0.9) -> GraspPose:
    return GraspPose("top", part, (x, 0.0, top), _TOP_ALONG_X, synergy)


def _handle(part: str, x: float, z: float, synergy: float = 0.9) -> GraspPose:
    return GraspPose("handle", part, (x, 0.0, z), _HANDLE_FROM_PLUS_X, synergy)


# --- colours ---------------------------------------------------------------------------------

WHITE = (0.92, 0.92, 0.9, 1.0)
STEEL = (0.7, 0.72, 0.75, 1.0)
DARK = (0.15, 0.15, 0.15, 1.0)
WOOD = (0.65, 0.45, 0.25, 1.0)


def _cup_parts(radius: float, height: float, wall: float, color: tuple[float, float, float, float]) -> tuple[Part, ...]:
    body = Part("body", "contain", vessel(radius, height, wall, 0.006), 0.2, color)
    handle = Part("handle", "grasp", side_handle(radius, 0.25 * height, 0.8 * height, 0.03), 0.04, color)
    return (body, handle)


def _bottle_parts(
    radius: float, body: float, neck_radius: float, neck: float, color: Rgba, neck_color: Rgba, mass: float
) -> tuple[Part, ...]:
    """An upright bottle: a ``body`` m tall cylinder and a ``neck`` m tall neck on it (the mouth on top)."""
    return (
        Part("body", "w-grasp", (cylinder(radius, body),), mass, color),
        Part("neck", "contain", (cylinder(neck_radius, neck, body),), 0.05, neck_color),
    )


def _carton(size: Vec3, color: Rgba, mass: float) -> Part:
    """A box standing on its bottom (x the longer side)."""
    return Part("body", "w-grasp", (box(*size),), mass, color)


def _fruit(radius: float, mass: float, color: tuple[float, float, float, float]) -> Part:
    """A sphere on a small flat foot (a slightly squashed fruit that does not roll)."""
    foot = 0.004
    return Part(
        "body",
        "w-grasp",
        (Shape("sphere", (radius, 0.0, 0.0), (0.0, 0.0, radius + foot / 2)), cylinder(radius * 0.5, foot)),
        mass,
        color,
    )


@dataclass(frozen=True)
class _Model:
    """An object model before its URDF path is known."""

    name: str
    command_names: tuple[str, ...]
    parts: tuple[Part, ...]
    scale_range: tuple[float, float]
    grasps: tuple[GraspPose, ...]
    hands: tuple[str, ...] = HANDS_ANY
    opening: float = 0.0
    contents: tuple[str, ...] = ()


def _models() -> tuple[_Model, ...]:
    cup_r, cup_h = 0.04, 0.095
    mug_r, mug_h = 0.045, 0.105
    bowl_r, bowl_h = 0.075, 0.065
    pan_r, pan_h = 0.12, 0.05
    kettle_r, kettle_h = 0.075, 0.18
    return (
        _Model(
            "bottle",
            ("bottle",),
            _bottle_parts(0.035, 0.20, 0.015, 0.06, (0.2, 0.55, 0.3, 1.0), WHITE, 0.55),
            (0.9, 1.1),
            (_side("body", 0.035, 0.11),),
            contents=("water",),
        ),
        _Model(
            "cup",
            ("cup",),
            _cup_parts(cup_r, cup_h, 0.005, WHITE),
            (0.9, 1.1),
            (_side("body", cup_r, 0.05), _handle("handle", cup_r + 0.036, 0.5 * cup_h)),
            opening=cup_r - 0.005,
        ),
        _Model(
            "mug",
            ("mug", "cup"),
            _cup_parts(mug_r, mug_h, 0.006, (0.3, 0.35, 0.7, 1.0)),
            (0.9, 1.1),
            (_side("body", mug_r, 0.055), _handle("handle", mug_r + 0.036, 0.5 * mug_h)),
            opening=mug_r - 0.006,
        ),
        _Model(
            "glass",
            ("glass",),
            (Part("body", "contain", vessel(0.033, 0.12, 0.004, 0.008), 0.2, (0.75, 0.85, 0.9, 1.0)),),
            (0.9, 1.1),
            (_side("body", 0.033, 0.06),),
            opening=0.033 - 0.004,
        ),
        _Model(
            "bowl",
            ("bowl",),
            (
                Part("body", "contain", vessel(bowl_r, bowl_h - 0.008, 0.006, 0.008), 0.3, WHITE),
                Part("rim", "w-grasp", ring(bowl_r + 0.004, 0.008, 0.01, bowl_h - 0.008), 0.05, WHITE),
            ),
            (0.9, 1.15),
            (_side("rim", bowl_r + 0.004, bowl_h - 0.004, 0.7),),
            HANDS_ALL,
            opening=bowl_r - 0.006,
        ),
        _Model(
            "pan",
            ("pan",),
            (
                Part("body", "contain", vessel(pan_r, pan_h, 0.006, 0.006, 16), 0.8, DARK),
                Part("handle", "grasp", (horizontal_rod(0.012, 0.18, pan_r - 0.005, 0.04),), 0.2, DARK),
            ),
            (0.9, 1.1),
            (_top("handle", pan_r + 0.12, 0.052),),
            opening=pan_r - 0.006,
        ),
        _Model(
            "kettle",
            ("kettle",),
            (
                Part("body", "contain", vessel(kettle_r, kettle_h, 0.006, 0.008), 0.8, STEEL),
                Part("handle", "grasp", side_handle(-kettle_r, 0.06, 0.16, -0.045, 0.016), 0.12, DARK),
                Part(
                    "spout",
                    "contain",
                    (Shape("cylinder", (0.012, 0.09, 0.0), (kettle_r + 0.03, 0.0, 0.13), (0.0, 0.8, 0.0)),),
                    0.08,
                    STEEL,
                ),
            ),
            (0.9, 1.1),
            (GraspPose("handle", "handle", (-kettle_r - 0.053, 0.0, 0.11), _SIDE, 0.9),),
            opening=kettle_r - 0.006,
            contents=("coffee",),
        ),
        _Model(
            "knife",
            ("knife",),
            (
                Part("handle", "grasp", (box(0.10, 0.022, 0.018, -0.05),), 0.08, DARK),
                Part("blade", "cut", (box(0.14, 0.028, 0.004, 0.07),), 0.07, STEEL),
            ),
            (0.9, 1.1),
            (_top("handle", -0.05, 0.018),),
        ),
        _Model(
            "spoon",
            ("spoon",),
            (
                Part("handle", "grasp", (box(0.13, 0.014, 0.008, -0.065),), 0.03, STEEL),
                Part("head", "contain", (box(0.05, 0.036, 0.012, 0.025),), 0.02, STEEL),
            ),
            (0.9, 1.1),
            (_top("handle", -0.07, 0.008),),
        ),
        _Model(
            "spatula",
            ("spatula",),
            (
                Part("handle", "grasp", (box(0.15, 0.022, 0.016, -0.075),), 0.07, DARK),
                Part("head", "support", (box(0.09, 0.07, 0.004, 0.045),), 0.05, DARK),
            ),
            (0.9, 1.1),
            (_top("handle", -0.08, 0.016),),
        ),
        _Model(
            "plate",
            ("plate", "dish"),
            (
                Part("body", "support", (cylinder(0.12, 0.012),), 0.4, WHITE),
                Part("rim", "w-grasp", ring(0.12, 0.01, 0.015, 0.012, 16), 0.1, WHITE),
            ),
            (0.9, 1.1),
            (_side("rim", 0.12, 0.017, 0.6),),
            HANDS_ALL,
            opening=0.12 - 0.015,
        ),
        _Model(
            "milk box",
            ("milk box", "milk"),
            (
                Part("body", "w-grasp", (box(0.07, 0.07, 0.2),), 1.0, (0.95, 0.95, 0.97, 1.0)),
                Part("cap", "contain", (cylinder(0.013, 0.015, 0.2, 0.015),), 0.01, (0.2, 0.4, 0.9, 1.0)),
            ),
            (0.9, 1.1),
            (_side("body", 0.035, 0.11, 0.75, False),),
        ),
        _Model(
            "butter box",
            ("butter box", "butter"),
            (
                Part("body", "w-grasp", (box(0.12, 0.07, 0.045),), 0.25, (0.95, 0.85, 0.3, 1.0)),
                Part("lid", "grasp", (box(0.124, 0.074, 0.01, 0.0, 0.0, 0.045),), 0.02, (0.95, 0.9, 0.5, 1.0)),
            ),
            (0.9, 1.1),
            (_top("lid", 0.0, 0.055, 0.7),),
        ),
        _Model(
            "egg",
            ("egg",),
            (_fruit(0.022, 0.06, (0.95, 0.9, 0.8, 1.0)),),
            (0.9, 1.1),
            (_side("body", 0.022, 0.026, 0.6),),
        ),
        _Model(
            "orange",
            ("orange", "fruit"),
            (_fruit(0.037, 0.2, (1.0, 0.55, 0.05, 1.0)),),
            (0.9, 1.1),
            (_side("body", 0.037, 0.04, 0.7),),
        ),
        _Model(
            "apple",
            ("apple", "fruit"),
            (
                _fruit(0.036, 0.18, (0.8, 0.1, 0.1, 1.0)),
                Part("stem", "grasp", (cylinder(0.004, 0.015, 0.074),), 0.002, WOOD),
            ),
            (0.9, 1.1),
            (_side("body", 0.036, 0.04, 0.7),),
        ),
        _Model(
            "lemon",
            ("lemon", "fruit"),
            (_fruit(0.029, 0.12, (0.95, 0.9, 0.15, 1.0)),),
            (0.9, 1.1),
            (_side("body", 0.029, 0.031, 0.65),),
        ),
        _Model(
            "cutting board",
            ("cutting board", "chopping board", "board"),
            (
                Part("board", "support", (box(0.34, 0.22, 0.02),), 0.95, WOOD),
                Part("handle", "grasp", (box(0.06, 0.08, 0.02, 0.2),), 0.1, WOOD),
            ),
            (0.9, 1.05),
            (_top("handle", 0.2, 0.02, 0.5),),
        ),
        _Model(
            "tray",
            ("tray",),
            (
                Part("bottom", "support", (box(0.36, 0.26, 0.008),), 0.5, STEEL),
                Part(
                    "rim",
                    "w-grasp",
                    (
                        box(0.36, 0.01, 0.03, 0.0, 0.125, 0.008),
                        box(0.36, 0.01, 0.03, 0.0, -0.125, 0.008),
                        box(0.01, 0.24, 0.03, 0.175, 0.0, 0.008),
                        box(0.01, 0.24, 0.03, -0.175, 0.0, 0.008),
                    ),
                    0.2,
                    STEEL,
                ),
            ),
            (0.9, 1.05),
            (GraspPose("side", "rim", (-0.18, 0.0, 0.03), _SIDE, 0.6),),
            HANDS_ALL,
        ),
        _Model(
            "sponge",
            ("sponge",),
            (Part("body", "w-grasp", (box(0.09, 0.06, 0.03),), 0.02, (0.95, 0.85, 0.2, 1.0)),),
            (0.9, 1.1),
            (_top("body", 0.0, 0.03, 0.5),),
        ),
    )


def _demo_models() -> tuple[_Model, ...]:
    """Objects only the SIM-V2C demonstrations show (IIT-V2C names the robot world does not spawn).

    ``fruit``, IIT-V2C's most used object word, is a green round fruit of its own there, so that
    ``take fruit`` and ``take orange`` show different things; :func:`lookup` (the robot world)
    keeps ``fruit`` for the orange, apple and lemon.
    """

    def boxed(name: str, size: Vec3, color: Rgba, mass: float, synergy: float = 0.75) -> _Model:
        grasp = _side("body", size[0] / 2, 0.55 * size[2], synergy, False)
        return _Model(name, (name,), (_carton(size, color, mass),), (0.9, 1.1), (grasp,))

    def bottle(
        name: str, radius: float, body: float, neck: float, color: Rgba, neck_color: Rgba, contents: tuple[str, ...]
    ) -> _Model:
        parts = _bottle_parts(radius, body, radius * 0.45, neck, color, neck_color, 0.35)
        return _Model(name, (name,), parts, (0.9, 1.1), (_side("body", radius, 0.6 * body),), contents=contents)

    def fruit(name: str, radius: float, mass: float, color: Rgba) -> _Model:
        return _Model(name, (name,), (_fruit(radius, mass, color),), (0.9, 1.1), (_side("body", radius, radius),))

    return (
        bottle("milk bottle", 0.035, 0.144, 0.056, (0.97, 0.97, 0.97, 1.0), (0.2, 0.4, 0.9, 1.0), ()),
        bottle("oil bottle", 0.032, 0.158, 0.062, (0.9, 0.8, 0.2, 1.0), (0.9, 0.8, 0.2, 1.0), ("oil",)),
        _Model(
            "salt box",
            ("salt box", "salt"),
            (
                _carton((0.06, 0.04, 0.11), (0.2, 0.3, 0.8, 1.0), 0.2),
                Part("cap", "contain", (cylinder(0.01, 0.01, 0.11, 0.015),), 0.005, WHITE),
            ),
            (0.9, 1.1),
            (_side("body", 0.03, 0.06, 0.75, False),),
        ),
        _Model(
            "juicer",
            ("juicer",),
            (
                _carton((0.11, 0.11, 0.09), (0.95, 0.6, 0.1, 1.0), 0.4),
                Part("reamer", "contain", (cylinder(0.03, 0.025, 0.09),), 0.05, (1.0, 0.85, 0.5, 1.0)),
            ),
            (0.9, 1.1),
            (_side("body", 0.055, 0.05, 0.8, False),),
            HANDS_ALL,
        ),
        _Model(
            "cereal box",
            ("cereal box", "cereal"),
            (_carton((0.16, 0.06, 0.24), (0.9, 0.3, 0.15, 1.0), 0.35),),
            (0.9, 1.1),
            (_side("body", 0.08, 0.13, 0.75, False),),
            HANDS_ALL,
        ),
        boxed("butter", (0.08, 0.05, 0.03), (0.98, 0.88, 0.45, 1.0), 0.2),
        boxed("bread", (0.14, 0.09, 0.07), (0.75, 0.5, 0.25, 1.0), 0.2),
        boxed("cheese", (0.09, 0.06, 0.04), (0.98, 0.8, 0.2, 1.0), 0.2),
        _Model(
            "pancake",
            ("pancake",),
            (Part("body", "support", (cylinder(0.055, 0.012),), 0.08, (0.85, 0.65, 0.35, 1.0)),),
            (0.9, 1.1),
            (_top("body", 0.0, 0.012, 0.5),),
        ),
        fruit("tomato", 0.033, 0.1, (0.9, 0.15, 0.1, 1.0)),
        fruit("fruit", 0.04, 0.15, (0.55, 0.8, 0.2, 1.0)),
    )


TABLE_SIZE: Vec3 = (1.2, 0.8, 0.95)
"""Table top (length x, depth y, height of the top surface) (m)."""
TABLE_TOP_THICKNESS = 0.04


def _table() -> _Model:
    lx, ly, h = TABLE_SIZE
    t = TABLE_TOP_THICKNESS
    leg = 0.05
    legs = tuple(
        box(leg, leg, h - t, sx * (lx / 2 - leg), sy * (ly / 2 - leg)) for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)
    )
    return _Model(
        "table",
        ("table",),
        (
            Part("top", "support", (box(lx, ly, t, 0.0, 0.0, h - t),), 25.0, WOOD),
            Part("legs", "background", legs, 8.0, (0.35, 0.25, 0.15, 1.0)),
        ),
        (1.0, 1.0),
        (),
        (),
    )


HOLDER_SLOT: Vec3 = (0.016, 0.04, 0.07)
"""Inside of the utensil holder's slot (m): across a standing tool's thickness (holder x), across
its width (holder y), depth (z). The spoon's head (36 × 12 mm) and the knife's blade (28 × 4 mm)
fit in it head down, their handles standing 10–17 cm out of it."""
HOLDER_WALL, HOLDER_BOTTOM = 0.012, 0.01
"""Wall and bottom thickness of the utensil holder (m)."""
HOLDER_TOOLS = ("spoon", "knife")
"""The catalog tools that stand in the utensil holder (the spatula's 7-cm head does not fit)."""


def _holder() -> _Model:
    """A utensil holder: a heavy block with one slot open at the top (a one-tool knife block),
    in which a tool stands head down, its handle up, as tools stand in a kitchen's holder."""
    sx, sy, depth = HOLDER_SLOT
    w, b = HOLDER_WALL, HOLDER_BOTTOM
    ox, oy = sx + 2 * w, sy + 2 * w
    walls = tuple(box(w, oy, depth, sign * (sx + w) / 2, 0.0, b) for sign in (-1.0, 1.0)) + tuple(
        box(sx, w, depth, 0.0, sign * (sy + w) / 2, b) for sign in (-1.0, 1.0)
    )
    return _Model(
        "utensil holder",
        ("utensil holder",),
        (Part("body", "contain", (box(ox, oy, b), *walls), 0.6, WHITE),),
        (1.0, 1.0),
        (),
        (),
    )


def urdf_dir() -> Path:
    """Folder of the generated object URDFs."""
    return Path(__file__).resolve().parent / "urdf" / "objects"


def _file_name(name: str) -> str:
    return name.replace(" ", "_") + ".urdf"


def _bounding_box(robot: Robot) -> tuple[Vec3, Vec3]:
    """Axis-aligned (min, max) corners of all shapes of a model (m), conservative for rotated shapes."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for link in robot.links:
        for s in link.shapes:
            a, b, c = s.size
            half = {"box": np.array([a, b, c]) / 2, "cylinder": np.array([a, a, b / 2]), "sphere": np.array([a, a, a])}[
                s.kind
            ]
            ext = np.abs(rpy_matrix(s.rpy)) @ half
            lo, hi = np.minimum(lo, np.asarray(s.xyz) - ext), np.maximum(hi, np.asarray(s.xyz) + ext)
    return tuple(round(float(v), 6) for v in lo), tuple(round(float(v), 6) for v in hi)  # type: ignore[return-value]


def _spec(model: _Model, urdf: bool = True) -> tuple[ObjectSpec, Robot]:
    robot = object_robot(model.name, model.parts)
    affordance = {p.name: p.affordance for p in model.parts}
    spec = ObjectSpec(
        name=model.name,
        command_names=model.command_names,
        # in URDF link order (the robot's canonical order), which is PyBullet's link numbering
        parts={link.name: affordance[link.name] for link in robot.links},
        mass=round(sum(p.mass for p in model.parts), 6),
        bounds=_bounding_box(robot),
        scale_range=model.scale_range,
        grasps=model.grasps,
        hands=model.hands,
        urdf=urdf_dir() / _file_name(model.name) if urdf else None,
        opening=model.opening,
        contents=model.contents,
    )
    return spec, robot


_BUILT = {m.name: _spec(m) for m in _models()}
_TABLE_BUILT = _spec(_table())
_HOLDER_BUILT = _spec(_holder())
_DEMO_BUILT = {m.name: _spec(m, urdf=False) for m in _demo_models()}
_PARTS = {m.name: m.parts for m in (*_models(), *_demo_models(), _table())}

CATALOG: dict[str, ObjectSpec] = {name: spec for name, (spec, _) in _BUILT.items()}
"""The robot world's graspable kitchen objects by canonical name (each with a URDF)."""
TABLE: ObjectSpec = _TABLE_BUILT[0]
"""The table (fixed in the world; its top is the ``support`` part at height ``TABLE_SIZE[2]``)."""
UTENSIL_HOLDER: ObjectSpec = _HOLDER_BUILT[0]
"""The utensil holder a tool may stand in (``v2c_sim.scene.SceneConfig.tool_holder``); not in
:data:`CATALOG` (no command takes it, and the default scenes and the demonstrations do not show it)."""
OBJECTS: dict[str, ObjectSpec] = {**CATALOG, **{name: spec for name, (spec, _) in _DEMO_BUILT.items()}}
"""Every kitchen object model by canonical name: :data:`CATALOG` and the objects only the SIM-V2C
demonstrations show (no URDF)."""


def model_parts(name: str) -> tuple[Part, ...]:
    """The parts of object ``name`` (any of :data:`OBJECTS`, or ``"table"``): shapes in the object
    frame at scale 1 and default colours, root first, for whoever builds it from primitives.

    Raises:
        KeyError: no object model has that name.
    """
    if name not in _PARTS:
        raise KeyError(f"no object model is called {name!r}; known: {sorted(_PARTS)}")
    return _PARTS[name]


def lookup(words: str) -> ObjectSpec:
    """The catalog object a command calls ``words`` (canonical or alternative name, e.g. ``"milk"``,
    or its content, ``"water"``).

    Raises:
        KeyError: no object has that name.
    """
    for spec in (*CATALOG.values(), TABLE):
        if words == spec.name:
            return spec
    for spec in (*CATALOG.values(), TABLE):
        if words in spec.command_names or words in spec.contents:
            return spec
    raise KeyError(f"no catalog object is called {words!r}; known: {sorted(CATALOG)}")


def _objects_by_command_name() -> dict[str, tuple[str, ...]]:
    out: dict[str, tuple[str, ...]] = {}
    for spec in (*CATALOG.values(), TABLE):
        for name in (*spec.command_names, *spec.contents):
            out[name] = (*out.get(name, ()), spec.name)
    return out


OBJECTS_BY_COMMAND_NAME: dict[str, tuple[str, ...]] = _objects_by_command_name()
"""Every name commands use for a robot-world object (and the table) → the objects it names, e.g.
``milk`` → ``("milk box",)``, ``fruit`` → ``("apple", "orange", "lemon")``, ``water`` (its
content) → ``("bottle",)``."""
CONTENT_NAMES: frozenset[str] = frozenset(c for spec in CATALOG.values() for c in spec.contents)
"""The contents of :data:`OBJECTS_BY_COMMAND_NAME` (each names its object only as a whole phrase)."""


STIR_VERBS: tuple[str, ...] = ("stir", "mix", "scramble")
"""The verbs that stir (the executor's ``stir`` primitive): their object may be a content."""
STIRRED_IN: dict[str, str] = {
    "milk": "cup",
    "coffee": "cup",
    "chocolate": "cup",
    "cereal": "bowl",
    "egg": "bowl",
    "pancake": "pan",
}
"""Contents a command stirs (``righthand stir coffee``) → the container they are stirred in, as
the SIM-V2C demonstrations show it: a stir verb's object words name that container, not the
object the content comes from (``coffee`` is the kettle's when poured, the cup's when stirred)."""


def objects_named(words: tuple[str, ...], verb: str | None = None) -> tuple[str, ...]:
    """Robot-world objects (:data:`CATALOG` and the table) that a command's object or target words
    name: the whole phrase (``milk box``, ``fruit``), else the last of its words that names one
    (``pan handle`` → pan, ``milk cap`` → milk box: the object the part belongs to); empty if none.
    A content names its carrier only as the whole phrase (``water`` → the bottle; ``water can``
    → none). With a stir verb (:data:`STIR_VERBS`), a content's words name the containers it is
    stirred in (:data:`STIRRED_IN`: ``stir coffee`` → the cup and the mug)."""
    phrase = " ".join(words)
    if verb in STIR_VERBS and phrase in STIRRED_IN:
        return OBJECTS_BY_COMMAND_NAME[STIRRED_IN[phrase]]
    for key in (phrase, *(w for w in reversed(words) if w not in CONTENT_NAMES)):
        if key in OBJECTS_BY_COMMAND_NAME:
            return OBJECTS_BY_COMMAND_NAME[key]
    return ()


def generate_urdfs() -> dict[Path, str]:
    """URDF text of every catalog object and the table, by output path."""
    return {spec.urdf: robot.xml() for spec, robot in (*_BUILT.values(), _TABLE_BUILT)}


def generate_holder_urdf() -> tuple[Path, str]:
    """(path, URDF text) of the utensil holder (:data:`UTENSIL_HOLDER`)."""
    spec, robot = _HOLDER_BUILT
    return spec.urdf, robot.xml()


def main() -> None:
    """Write every object URDF (run ``python -m robot_description.catalog``)."""
    out = urdf_dir()
    out.mkdir(parents=True, exist_ok=True)
    texts = generate_urdfs()
    texts.update([generate_holder_urdf()])
    for path, text in texts.items():
        path.write_text(text)
    print(f"wrote {len(texts)} object URDFs to {out}")


if __name__ == "__main__":
    main()
