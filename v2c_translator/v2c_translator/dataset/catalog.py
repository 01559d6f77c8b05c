"""What SIM-V2C demonstrates: the objects it shows and how the demonstrator handles them, the
contents it pours, and the commands the simulator can show, weighted by IIT-V2C.

Object geometry, colours, masses and names come from ``robot_description.catalog`` (the one
object catalog of v2c); this module only adds how a demonstration uses each object
(:data:`HANDLING`) and turns the models into :class:`v2c_sim.human.Part` primitives.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from robot_description import objects
from robot_description.catalog import OBJECTS, STIRRED_IN, model_parts
from robot_description.urdf_gen import rpy_from_matrix, rpy_matrix
from v2c_common.annotations import read_annotations
from v2c_common.language import Command, format_command, parse
from v2c_sim.human import Part

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Handling:
    """How the demonstrator handles one kind of object (demonstration data; its geometry,
    colours and names are ``robot_description.catalog``'s).

    Attributes:
        grip: where the palm goes: ``"front"``, on the side facing the demonstrator at ``at`` of the
            height; ``"top"``, just above it; ``"handle"``, on top of its ``handle`` part;
            ``"tool"``, above the handle of a utensil lying along x (its tip at +x).
        at: height of a ``"front"`` grip, as a fraction of the object's height.
        yaw: the model is turned by this (rad, about z) so that its handle faces the
            demonstrator (+y) or away from them.
        content: what it pours (``"milk"`` for the milk box); ``None`` if it pours nothing.
        tool: ``"stir"`` or ``"cut"`` for utensils, else ``None``.
        cuttable: whether a knife can cut it in two.
        big: whether it is carried with both hands (``bothhand``) as well.
        pushable: whether it slides (not rolls) when pushed.
    """

    grip: str = "front"
    at: float = 0.6
    yaw: float = 0.0
    content: str | None = None
    tool: str | None = None
    cuttable: bool = False
    big: bool = False
    pushable: bool = True


_BALL = Handling("top", cuttable=True, pushable=False)

HANDLING: dict[str, Handling] = {
    "cup": Handling(at=0.7),
    "bowl": Handling(at=0.7, big=True),
    "pan": Handling("handle", yaw=math.pi / 2, big=True),
    "plate": Handling(at=1.0, big=True),
    "milk box": Handling(content="milk"),
    "milk bottle": Handling(at=0.43, content="milk"),
    "bottle": Handling(at=0.43, content="water"),
    "oil bottle": Handling(at=0.43, content="oil"),
    "juicer": Handling(big=True),
    "salt box": Handling(content="salt"),
    "cereal box": Handling(content="cereal", big=True),
    "butter": Handling(cuttable=True),
    "butter box": Handling(),
    "bread": Handling(cuttable=True),
    "cheese": Handling(cuttable=True),
    "pancake": Handling("top", pushable=False),
    "fruit": _BALL,
    "orange": _BALL,
    "apple": _BALL,
    "tomato": _BALL,
    "lemon": _BALL,
    "egg": Handling("top", pushable=False),
    "knife": Handling("tool", tool="cut", pushable=False),
    "spoon": Handling("tool", tool="stir", pushable=False),
    "spatula": Handling("tool", tool="stir", pushable=False),
    "kettle": Handling("handle", yaw=-math.pi / 2, content="coffee", big=True),
}
"""The objects SIM-V2C shows (``robot_description.catalog.OBJECTS`` names) and how the
demonstrator handles each."""


@dataclass(frozen=True)
class DemoObject:
    """One kind of kitchen object as the demonstrations use it, in its demonstration frame: the
    ``robot_description`` model turned by :attr:`Handling.yaw` (origin at the centre of its bottom,
    z up, the side facing the demonstrator along +y). Sizes in metres, masses in kilograms.

    Attributes:
        name: its IIT-V2C words, e.g. ``"milk box"``.
        parts: its shape (colours are the model's; scenes recolour them).
        mass: kg.
        height: bottom-to-top height (m).
        radius: how far it reaches from its z axis, handles included (m).
        circles: its footprint on the table: circles ``(x, y, radius)`` in the object frame (m)
            that cover its body and every part sticking out of it (a pan's handle), for spacing objects.
        side: half its body's (first part's) width along x (m): the two-hand grasp points are at
            ``(±side, 0, grasp z)``.
        front: how far it reaches toward the demonstrator (+y, m): where a hand pushes it from.
        grasp: grasp point (palm) in the object frame (m).
        inner_radius: for pour/transfer targets, the usable inner radius (m); else 0.
        mouth: where the content leaves it, or a utensil's working tip, object frame (m).
        handling: how the demonstrator handles it.
    """

    name: str
    parts: tuple[Part, ...]
    mass: float
    height: float
    radius: float
    circles: tuple[tuple[float, float, float], ...]
    side: float
    front: float
    grasp: tuple[float, float, float]
    inner_radius: float
    mouth: tuple[float, float, float]
    handling: Handling

    @property
    def content(self) -> str | None:
        """What it pours, or ``None``."""
        return self.handling.content

    @property
    def tool(self) -> str | None:
        """``"stir"``/``"cut"`` for utensils, else ``None``."""
        return self.handling.tool

    @property
    def cuttable(self) -> bool:
        """Whether a knife can cut it in two."""
        return self.handling.cuttable

    @property
    def big(self) -> bool:
        """Whether it is carried with both hands as well."""
        return self.handling.big

    @property
    def pushable(self) -> bool:
        """Whether it slides when pushed."""
        return self.handling.pushable


def stage_parts(parts: tuple[objects.Part, ...], yaw: float = 0.0) -> tuple[Part, ...]:
    """The ``robot_description`` object ``parts`` as :class:`v2c_sim.human.Part` primitives with the
    parts' colours, turned by ``yaw`` (rad) about z."""
    turn = rpy_matrix((0.0, 0.0, yaw))
    out = []
    for part in parts:
        for shape in part.shapes:
            need = {"box": 3, "cylinder": 2, "sphere": 1}[shape.kind]
            xyz = tuple(float(v) for v in np.round(turn @ np.asarray(shape.xyz), 9))
            rpy = rpy_from_matrix(turn @ rpy_matrix(shape.rpy)) if yaw else shape.rpy
            out.append(Part(shape.kind, tuple(shape.size[:need]), xyz, tuple(float(v) for v in rpy), part.rgba))  # type: ignore[arg-type]
    return tuple(out)


def _extent(parts: tuple[Part, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned (min, max) corners of primitives (exact for boxes, conservative for tilted cylinders)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for p in parts:
        if p.kind == "box":
            half = np.asarray(p.size) / 2
        else:
            half = np.array([p.size[0], p.size[0], p.size[1] / 2 if p.kind == "cylinder" else p.size[0]])
        ext = np.abs(rpy_matrix(p.rpy)) @ half
        lo, hi = np.minimum(lo, np.asarray(p.xyz) - ext), np.maximum(hi, np.asarray(p.xyz) + ext)
    return lo, hi


def _corners_xy(p: Part) -> np.ndarray:
    """``(8, 2)`` xy of the corners of a primitive's box (a cylinder's or sphere's bounding box in its own frame)."""
    half = np.asarray(p.size) / 2 if p.kind == "box" else np.array([p.size[0], p.size[0], p.size[-1] / 2])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (np.asarray(p.xyz) + (signs * half) @ rpy_matrix(p.rpy).T)[:, :2]


def _distance_xy(parts: tuple[Part, ...], centre: tuple[float, float] = (0.0, 0.0)) -> float:
    """How far (m) the primitives reach, seen from above, from the vertical line through ``centre``."""
    out = 0.0
    for p in parts:
        if p.kind == "sphere" or (p.kind == "cylinder" and abs(rpy_matrix(p.rpy)[2, 2]) > 1 - 1e-9):
            out = max(out, float(np.hypot(p.xyz[0] - centre[0], p.xyz[1] - centre[1])) + p.size[0])
        else:
            out = max(out, float(np.linalg.norm(_corners_xy(p) - centre, axis=1).max()))
    return out


def _circle(parts: tuple[Part, ...]) -> tuple[float, float, float]:
    """A circle ``(x, y, radius)`` covering the primitives seen from above, centred on their extent."""
    lo, hi = _extent(parts)
    cx, cy = (float(v) for v in (lo[:2] + hi[:2]) / 2)
    return round(cx, 4) + 0.0, round(cy, 4) + 0.0, round(_distance_xy(parts, (cx, cy)), 4)


def _footprint(model: tuple[objects.Part, ...], yaw: float) -> tuple[tuple[float, float, float], ...]:
    """One circle per part (the first, the body, first), leaving out those inside another."""
    circles = [_circle(stage_parts((p,), yaw)) for p in model]
    inside = {
        i
        for i, (x, y, r) in enumerate(circles)
        for j, (x2, y2, r2) in enumerate(circles)
        if j != i and (j < i or (x2, y2, r2) != (x, y, r)) and np.hypot(x - x2, y - y2) + r <= r2 + 1e-9
    }
    return tuple(c for i, c in enumerate(circles) if i not in inside)


def _tip(shape: Part) -> np.ndarray:
    """The upper end of a primitive's axis (a cylinder's top face centre), object frame."""
    length = shape.size[1] if shape.kind == "cylinder" else shape.size[-1]
    axis = rpy_matrix(shape.rpy) @ np.array([0.0, 0.0, length / 2])
    return np.asarray(shape.xyz) + (axis if axis[2] >= 0 else -axis)


def _r3(v: np.ndarray | list[float]) -> tuple[float, float, float]:
    return tuple(round(float(x), 4) for x in v)  # type: ignore[return-value]


def demo_object(name: str) -> DemoObject:
    """The demonstration view of ``robot_description.catalog.OBJECTS[name]``."""
    spec, handling = OBJECTS[name], HANDLING[name]
    model = model_parts(name)
    parts = stage_parts(model, handling.yaw)
    _, hi = _extent(parts)
    body_lo, body_hi = _extent(stage_parts(model[:1], handling.yaw))
    height = float(hi[2])
    if handling.grip == "front":
        grasp = (0.0, float(body_hi[1]), handling.at * height)
    elif handling.grip == "top":
        grasp = (0.0, 0.0, height + 0.01)
    elif handling.grip == "handle":
        handle = stage_parts(tuple(p for p in model if p.name == "handle"), handling.yaw)
        h_lo, h_hi = _extent(handle)
        grasp = (float(h_lo[0] + h_hi[0]) / 2, float(h_lo[1] + h_hi[1]) / 2, float(h_hi[2]))
    else:  # a utensil: palm above the middle of the handle
        handle = _extent(stage_parts(tuple(p for p in model if p.name == "handle")))
        grasp = (float(handle[0][0] + handle[1][0]) / 2, 0.0, 0.03)
    if handling.tool:
        head = stage_parts(model[-1:])
        mouth = (float(hi[0]) - 0.01, 0.0, float(_extent(head)[0][2] + _extent(head)[1][2]) / 2)
    else:
        spouts = [p for p in model[1:] if p.affordance == "contain"]
        mouth = tuple(_tip(stage_parts(spouts[-1:], handling.yaw)[0])) if spouts else (0.0, 0.0, height)
    return DemoObject(
        name=name,
        parts=parts,
        mass=spec.mass,
        height=round(height, 4),
        radius=round(_distance_xy(parts), 4),
        circles=_footprint(model, handling.yaw),
        side=round(float(max(-body_lo[0], body_hi[0])), 4),
        front=round(float(hi[1]), 4),
        grasp=_r3(grasp),
        inner_radius=round(spec.opening - 0.006, 4) if spec.opening else 0.0,
        mouth=_r3(mouth),
        handling=handling,
    )


CATALOG: dict[str, DemoObject] = {name: demo_object(name) for name in HANDLING}
"""Every SIM-V2C object, by name."""

CONTENT_RGBA: dict[str, RGBA] = {
    "milk": (0.97, 0.97, 0.95, 1.0),
    "water": (0.35, 0.6, 0.95, 1.0),
    "oil": (0.95, 0.8, 0.15, 1.0),
    "coffee": (0.35, 0.2, 0.1, 1.0),
    "salt": (0.92, 0.92, 0.92, 1.0),
    "cereal": (0.85, 0.65, 0.3, 1.0),
    "egg": (0.98, 0.85, 0.2, 1.0),
    "chocolate": (0.3, 0.15, 0.05, 1.0),
}
"""Particle colour of each pourable or stirrable content."""

CONTENT_CARRIER: dict[str, str] = {
    "milk": "milk box",
    "water": "bottle",
    "oil": "oil bottle",
    "coffee": "kettle",
    "salt": "salt box",
    "cereal": "cereal box",
}
"""The object each pourable content comes from (``pour milk ...`` pours from the milk box); the
carrier's ``robot_description.catalog`` entry names it too, as a command name or a content
(``take milk`` takes the milk box, ``take water`` the bottle), so the robot reads the words as the
demonstrations show them."""

CONTAINERS: tuple[str, ...] = ("cup", "bowl", "pan")
"""Pour and stir targets (open containers)."""

TRANSFER_TARGETS: tuple[str, ...] = ("pan", "bowl", "plate")
"""Transfer targets."""

SHOWN_VERBS: tuple[str, ...] = ("reach", "take", "carry", "place", "pour", "transfer", "stir", "cut", "hold", "push")
"""The verbs SIM-V2C shows."""


@dataclass(frozen=True)
class Task:
    """One showable command and what the scene needs for it.

    Attributes:
        command: the parsed command.
        actor: catalog name of the object the hand(s) act on (the carrier for pour, the
            utensil for stir and cut).
        target: catalog name of the target container, or of the object cut, stirred in, ...; ``None`` if none.
        content: the particles' content (pour, stir), else ``None``.
    """

    command: Command
    actor: str
    target: str | None = None
    content: str | None = None

    @property
    def text(self) -> str:
        """The command text."""
        return format_command(self.command)

    @property
    def objects(self) -> tuple[str, ...]:
        """Catalog names the scene must hold."""
        return (self.actor,) if self.target is None else (self.actor, self.target)


def _task(
    hand: str,
    verb: str,
    obj: str,
    actor: str,
    target: str | None = None,
    to: str | None = None,
    content: str | None = None,
) -> Task:
    text = f"{hand} {verb} {obj}" + (f" to {to}" if to else "")
    return Task(parse(text), actor, target, content)


def _hands(big: bool) -> tuple[str, ...]:
    return ("righthand", "lefthand", "bothhand") if big else ("righthand", "lefthand")


def _enumerate_tasks() -> list[Task]:
    tasks: list[Task] = []
    for spec in CATALOG.values():
        names = [spec.name] + [c for c, carrier in CONTENT_CARRIER.items() if carrier == spec.name]
        for word in names:
            for hand in _hands(spec.big):
                for verb in ("reach", "take", "carry", "place", "hold"):
                    tasks.append(_task(hand, verb, word, spec.name))
                if spec.pushable and hand != "bothhand":
                    tasks.append(_task(hand, "push", word, spec.name))
    for hand in ("righthand", "lefthand"):
        for verb in ("reach", "take", "hold"):
            tasks.append(_task(hand, verb, "pan handle", "pan"))
    for content, carrier in CONTENT_CARRIER.items():
        for to in CONTAINERS:
            for hand in _hands(CATALOG[carrier].big):
                tasks.append(_task(hand, "pour", content, carrier, to, to, content))
    for spec in CATALOG.values():
        if spec.tool is None and not spec.content and spec.inner_radius == 0 and not spec.big:
            for to in TRANSFER_TARGETS:
                for hand in ("righthand", "lefthand", "bothhand"):
                    tasks.append(_task(hand, "transfer", spec.name, spec.name, to, to))
    for content, container in STIRRED_IN.items():  # the pancake is an object in the pan, the others particles
        for hand in ("righthand", "lefthand"):
            tool = "spatula" if container == "pan" else "spoon"
            tasks.append(_task(hand, "stir", content, tool, container, content=content))
    for spec in CATALOG.values():
        if spec.cuttable:
            for hand in ("righthand", "lefthand", "bothhand"):
                tasks.append(_task(hand, "cut", spec.name, "knife", spec.name))
    return tasks


TASKS: tuple[Task, ...] = tuple(_enumerate_tasks())
"""Every command SIM-V2C can show (text unique)."""

TASK_BY_TEXT: dict[str, Task] = {t.text: t for t in TASKS}
""":data:`TASKS` by command text."""


@cache
def task_weights(annotation_path: Path) -> dict[str, float]:
    """Each showable command's count among the real IIT-V2C annotations at ``annotation_path``
    (commands the simulator cannot show are left out; showable commands IIT-V2C never uses get 0)."""
    counts = Counter(a.command for a in read_annotations(annotation_path))
    return {text: float(counts.get(text, 0)) for text in TASK_BY_TEXT}
