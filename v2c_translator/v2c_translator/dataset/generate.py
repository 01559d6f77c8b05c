"""SIM-V2C generation: rendered human demonstrations labelled with IIT-V2C commands.

A corpus is a list of *videos*; each video is one scene (one scene seed: table, objects,
distractors, camera, lighting, demonstrator) in which several clips are performed one after the
other, each clip one fine-grained action. The clips of a video include minimal pairs (reach /
take / carry of one object, the same action with the other hand, pour vs transfer to one
container). Every clip is checked from the simulator state by :func:`audit_clip`; a clip that
fails is dropped and performed again with a fresh seed and its objects a little closer to the
acting hand; after ``max_attempts`` failures the command is given up and replaced by another
one the scene can show. Failures and replacements are counted and reported.

Layout written (IIT-V2C's)::

    <out>/train.txt val.txt test.txt    4-line records (clip id, START END frames inclusive, command),
                                        rewritten after every finished video
    <out>/videos/<video_id>.avi         MJPG, ``fps`` frames/s, clips as frame ranges
    <out>/meta/<clip_id>.json           per clip: seeds, objects, hand trajectories, object poses, audit
    <out>/meta/<video_id>.video.json    per video: its records and failure counts (written last:
                                        the video is complete; a resumed run skips it)
    <out>/settings.json                 seed and config (a resumed run must match them; a larger
                                        ``clips`` grows the corpus: its first videos stay as they are)
    <out>/generation.json               settings and totals (clips per split, failures, frames)

Units: metres, radians, seconds, frames at ``fps``. World: Z up, table centre at the origin,
the demonstrator at +Y facing -Y, the camera at -Y.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import cv2
import numpy as np

from v2c_common.annotations import Annotation, write_annotations
from v2c_common.seeding import derive_seed
from v2c_sim.human import (
    HANDS,
    Backdrop,
    BodyProportions,
    Camera,
    DemoStage,
    HumanDemonstrator,
    Part,
    idle_wander,
    min_jerk,
    wander_offset,
)
from v2c_sim.world import Lighting
from v2c_translator.dataset.catalog import CATALOG, CONTENT_RGBA, TASK_BY_TEXT, DemoObject, Task, task_weights

SPLITS: tuple[str, ...] = ("train", "val", "test")
"""Split names, as IIT-V2C's files."""

TABLE_TOP = 0.86
"""Height of the table top (m)."""
TABLE_SIZE = (1.3, 0.65)
"""Table top extent along x and y (m)."""
PERSON_Y = 0.40
"""Distance of the demonstrator's pelvis behind the table centre (m)."""

HAND_OF: dict[str, tuple[str, ...]] = {"righthand": ("right",), "lefthand": ("left",), "bothhand": ("right", "left")}
"""Demonstrator hands moved by each command hand word."""

DEFAULT_ANNOTATIONS = Path(__file__).resolve().parents[3].parent / "shared" / "iit_v2c" / "annotations_dev.txt"
"""Where the real IIT-V2C annotations (command frequencies) are found in this workspace."""


def data_root() -> Path:
    """``$V2C_DATA`` or ``~/.cache/v2c``: where datasets live (never in git)."""
    return Path(os.environ.get("V2C_DATA") or Path.home() / ".cache" / "v2c")


@dataclass(frozen=True)
class GeneratorConfig:
    """What a SIM-V2C corpus looks like, difficulty knobs included.

    Attributes:
        clips: clips in the corpus.
        clips_per_video: clips performed in one scene (one source video).
        width: frame width (px).
        height: frame height (px).
        fps: frame rate (frames/s).
        camera_yaw_deg: camera yaw jitter around the front view, ± (degrees).
        camera_pitch_deg: camera pitch jitter, ± (degrees).
        camera_distance: camera distance jitter, ± fraction.
        camera_fov_deg: vertical field of view (degrees). 38° frames the table top, the hands and
            the demonstrator's torso (the head is out of view); at 52° (the first corpora) the whole
            upper body showed and an object spanned ~10 px of the CNN's 224 px input: a linear probe
            on its features named the object no better than the majority class.
        camera_look_at: point the camera looks at, before jitter (m, world).
        light_jitter: 0 = fixed lighting, 1 = full range of light direction, colour and strength.
        colour_jitter: ± jitter of object colours (0..1 per channel).
        table_colours: pick table, wall and floor colours and wall tiling at random (else fixed ones).
        distractors: (min, max) extra objects on the table that no clip acts on.
        body_scale: ± fraction ``b`` of the demonstrator's body proportions: build (girth, the width
            and depth of torso, arms and legs) ± ``b``, with the shoulders ± ``b / 2`` following it;
            stature and arm length (relative to stature) ± ``b / 3`` each. The lengths get a third
            because they decide what the hands reach: at ``b = 0.3`` the demonstrator is 1.58 to
            1.93 m tall (the adult range) with arms 10 % shorter to 10 % longer, which still reaches
            the table band the objects stand in (a clip whose hand misses fails its audit and is
            performed again with the objects closer); ±30 % in length would make a 1.2 m child or
            a 2.3 m giant whose head leaves the frame. Girth changes no kinematics, so it takes the
            full range.
        speed: ± fraction of demonstrator speed (per clip).
        idle_s: (min, max) idle time before and after each action (s).
        trim_jitter: ± frames by which the annotated start and end miss the action's.
        idle_hand: amplitude (m) of the non-acting hand's motion.
        val_fraction: share of scenes in val.
        test_fraction: share of scenes in test. ``val_fraction + test_fraction`` may reach 1: a
            corpus only scored, never trained on (``--val-fraction 0 --test-fraction 1``, the
            ``hard`` test corpus), puts every scene in test.
        max_attempts: tries per clip before its video gives the clip up.
    """

    clips: int = 5400
    clips_per_video: int = 6
    width: int = 320
    height: int = 240
    fps: int = 15
    camera_yaw_deg: float = 15.0
    camera_pitch_deg: float = 10.0
    camera_distance: float = 0.2
    camera_fov_deg: float = 38.0
    camera_look_at: tuple[float, float, float] = (0.0, 0.10, 1.0)
    light_jitter: float = 1.0
    colour_jitter: float = 0.15
    table_colours: bool = True
    distractors: tuple[int, int] = (2, 6)
    body_scale: float = 0.3
    speed: float = 0.3
    idle_s: tuple[float, float] = (0.2, 1.0)
    trim_jitter: int = 3
    idle_hand: float = 0.015
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    max_attempts: int = 4

    def __post_init__(self) -> None:
        if self.clips < 1 or self.clips_per_video < 1:
            raise ValueError("clips and clips_per_video must be >= 1")
        if self.width < 32 or self.height < 32 or self.fps < 1:
            raise ValueError(f"bad frame format {self.width}x{self.height} at {self.fps} fps")
        if not 0 <= self.distractors[0] <= self.distractors[1] <= 8:
            raise ValueError(f"distractors must be 0 <= min <= max <= 8, got {self.distractors}")
        if not 0 <= self.idle_s[0] <= self.idle_s[1]:
            raise ValueError(f"idle_s must be 0 <= min <= max, got {self.idle_s}")
        if not 0 <= self.speed < 1 or not 0 <= self.body_scale <= 0.45:
            raise ValueError("speed must be in [0, 1) and body_scale in [0, 0.45]")
        if self.val_fraction < 0 or self.test_fraction < 0 or self.val_fraction + self.test_fraction > 1:
            raise ValueError("val_fraction and test_fraction must be >= 0 with a sum of at most 1")


PRESETS: dict[str, GeneratorConfig] = {
    "easy": GeneratorConfig(
        camera_yaw_deg=3.0,
        camera_pitch_deg=2.0,
        camera_distance=0.05,
        light_jitter=0.2,
        colour_jitter=0.03,
        table_colours=False,
        distractors=(0, 2),
        body_scale=0.03,
        speed=0.1,
        idle_s=(0.2, 0.4),
        trim_jitter=1,
        idle_hand=0.01,
    ),
    "standard": GeneratorConfig(),
    "hard": GeneratorConfig(
        camera_yaw_deg=20.0,
        camera_pitch_deg=12.0,
        camera_distance=0.25,
        distractors=(4, 7),
        colour_jitter=0.25,
        body_scale=0.36,
        speed=0.35,
        idle_s=(0.3, 1.5),
        trim_jitter=5,
        idle_hand=0.035,
    ),
}
"""Difficulty presets: ``standard`` has the knobs of the issue (±15° yaw, ±10° pitch, ±20 % distance,
2–6 distractors, ±30 % body proportions and speed; see :class:`GeneratorConfig` for how the
proportions are spread); ``hard`` goes further on every knob."""

_BEFORE_CAMERA_KNOBS = {"camera_fov_deg": 52.0, "camera_look_at": (0.0, 0.14, 1.1)}
"""The camera of corpora whose settings predate the ``camera_fov_deg`` / ``camera_look_at`` knobs."""


def config_from_settings(settings: dict) -> GeneratorConfig:
    """The :class:`GeneratorConfig` a corpus was generated with, from its ``settings.json``
    contents (as written by :func:`generate_corpus`, also kept in a trained model's config).

    Raises:
        ValueError: not SIM-V2C settings, or keys no config field has.
    """
    if settings.get("format") != "sim-v2c/1" or not isinstance(settings.get("config"), dict):
        raise ValueError("not SIM-V2C generator settings (format sim-v2c/1 with a config)")
    values = _BEFORE_CAMERA_KNOBS | settings["config"]
    known = {f.name for f in fields(GeneratorConfig)}
    if set(values) - known:
        raise ValueError(f"unknown generator settings {sorted(set(values) - known)}")
    return GeneratorConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


# ---------------------------------------------------------------------------------------------
# Corpus plan: videos, their commands, splits (pure, cheap, deterministic)


@dataclass(frozen=True)
class VideoPlan:
    """One source video to render.

    Attributes:
        index: its position in the corpus.
        video_id: IIT-V2C-style id ``S<scene>_cam01_S<scene>_<verb>``.
        seed: the scene seed (every random choice of the video derives from it).
        split: ``train``, ``val`` or ``test`` (by scene seed).
        commands: the commands of its clips, in order.
    """

    index: int
    video_id: str
    seed: int
    split: str
    commands: tuple[str, ...]

    def clip_id(self, k: int) -> str:
        """The id of clip ``k`` (1-based index, as IIT-V2C)."""
        return f"{self.video_id}_{k}"


def anchor_weights(annotation_path: Path, verb_floor: float = 0.02) -> dict[str, float]:
    """Sampling weights of the commands that start a video: their real IIT-V2C counts, with every
    shown verb topped up to at least ``verb_floor`` of the total (spread evenly over its commands),
    so verbs IIT-V2C rarely names with a showable object (push) still occur."""
    weights = dict(task_weights(annotation_path))
    total = sum(weights.values())
    by_verb: dict[str, list[str]] = {}
    for text in weights:
        by_verb.setdefault(TASK_BY_TEXT[text].command.verb or "", []).append(text)
    for texts in by_verb.values():
        have = sum(weights[t] for t in texts)
        if have < verb_floor * total:
            for t in texts:
                weights[t] += (verb_floor * total - have) / len(texts)
    return weights


def minimal_pairs(task: Task) -> list[str]:
    """Commands that differ from ``task``'s only in motion (reach/take/carry), in hand
    (lefthand/righthand) or in pour vs transfer to the same container; only showable ones."""
    c = task.command
    out: list[str] = []
    obj, hand, target = c.object_name, c.hand, c.target_name
    if c.verb in ("reach", "take", "carry"):
        out += [f"{hand} {v} {obj}" for v in ("reach", "take", "carry") if v != c.verb]
    if hand in ("righthand", "lefthand"):
        other = "lefthand" if hand == "righthand" else "righthand"
        out.append(" ".join((other, *c.words[1:])))
    if c.verb == "pour" and target:
        out += [
            t
            for t in (f"{hand} transfer {s} to {target}" for s in ("egg", "butter", "fruit", "orange"))
            if t in TASK_BY_TEXT
        ][:1]
    if c.verb == "transfer" and target:
        out += [
            t for t in (f"{hand} pour {s} to {target}" for s in ("milk", "water", "salt", "oil")) if t in TASK_BY_TEXT
        ][:1]
    return [t for t in out if t in TASK_BY_TEXT]


_HAND_X: dict[frozenset[str], tuple[float, float]] = {
    frozenset({"right"}): (-0.3, 0.1),
    frozenset({"left"}): (-0.1, 0.3),
    frozenset(HANDS): (-0.15, 0.15),
}
"""Table band (x range, m) within reach of each set of hands (the demonstrator's right is -x)."""

MAX_FOOTPRINT = 6
"""Most table room the objects the clips of one video act on may take (see :func:`_footprint`):
they must all fit within the demonstrator's reach."""


def _footprint(name: str) -> int:
    """Table room an object takes, in units of 8 cm of footprint circle radius (a cup 1, a plate 2, the pan 3)."""
    return math.ceil(sum(r for _, _, r in CATALOG[name].circles) / 0.08)


def _split_of(seed: int, config: GeneratorConfig) -> str:
    u = derive_seed(seed, "split") / 2.0**63
    if u < config.test_fraction:
        return "test"
    return "val" if u < config.test_fraction + config.val_fraction else "train"


def plan_corpus(config: GeneratorConfig, seed: int, annotation_path: Path = DEFAULT_ANNOTATIONS) -> list[VideoPlan]:
    """The videos of a corpus of ``config.clips`` clips: for each, a scene seed, a split and its
    commands (an anchor drawn by real IIT-V2C frequency, its minimal pairs, more anchors)."""
    weights = anchor_weights(annotation_path)
    texts = sorted(weights)
    p = np.array([weights[t] for t in texts])
    p /= p.sum()
    plans: list[VideoPlan] = []
    remaining = config.clips
    while remaining > 0:
        index = len(plans)
        video_seed = derive_seed(seed, "video", index)
        rng = np.random.default_rng(video_seed)
        n = min(config.clips_per_video, remaining)
        commands: list[str] = []
        objects: set[str] = set()
        while len(commands) < n:
            anchor = texts[int(rng.choice(len(texts), p=p))]
            for t in (anchor, *minimal_pairs(TASK_BY_TEXT[anchor])):
                more = objects | set(TASK_BY_TEXT[t].objects)
                if t not in commands and len(commands) < n and sum(_footprint(o) for o in more) <= MAX_FOOTPRINT:
                    commands.append(t)
                    objects = more
        verb = TASK_BY_TEXT[commands[0]].command.verb
        scene = f"S{index:05d}"
        plans.append(
            VideoPlan(
                index, f"{scene}_cam01_{scene}_{verb}", video_seed, _split_of(video_seed, config), tuple(commands)
            )
        )
        remaining -= n
    return plans


# ---------------------------------------------------------------------------------------------
# Scene: everything of a video that its clips share


@dataclass(frozen=True)
class PlacedObject:
    """An object of a scene.

    Attributes:
        name: catalog name (unique in a scene).
        xy: position on the table (m).
        yaw: heading (rad).
        rgba_shift: colour jitter added to every part (RGB).
        distractor: no clip acts on it.
    """

    name: str
    xy: tuple[float, float]
    yaw: float
    rgba_shift: tuple[float, float, float]
    distractor: bool

    @property
    def spec(self) -> DemoObject:
        """Its catalog entry."""
        return CATALOG[self.name]


@dataclass(frozen=True)
class Scene:
    """The shared setting of one video (all lengths m, angles rad).

    Attributes:
        seed: scene seed.
        objects: objects on the table.
        camera: the camera.
        light: the lighting.
        proportions: demonstrator body scale.
        person_rgba: demonstrator colours by link group.
        table_rgba: table colour.
        backdrop: back wall and floor.
    """

    seed: int
    objects: tuple[PlacedObject, ...]
    camera: Camera
    light: Lighting
    proportions: BodyProportions
    person_rgba: dict[str, tuple[float, ...]] = field(hash=False)
    table_rgba: tuple[float, float, float, float]
    backdrop: Backdrop

    def find(self, name: str) -> PlacedObject:
        """The non-distractor object named ``name``."""
        for o in self.objects:
            if o.name == name and not o.distractor:
                return o
        raise KeyError(f"scene {self.seed} has no {name!r}")


def _rgba(
    rng: np.random.Generator, base: tuple[float, float, float], spread: float
) -> tuple[float, float, float, float]:
    c = np.clip(np.asarray(base) + rng.uniform(-spread, spread, 3), 0.02, 0.98)
    return (*(round(float(v), 4) for v in c), 1.0)


Circle = tuple[float, float, float]
"""A footprint circle ``(x, y, radius)`` (m)."""


def _turned(spec: DemoObject, yaw: float) -> list[Circle]:
    """``spec``'s footprint circles turned by ``yaw`` (rad): offsets from its origin, world axes."""
    c, s = math.cos(yaw), math.sin(yaw)
    return [(c * x - s * y, s * x + c * y, r) for x, y, r in spec.circles]


def _free_spot(
    rng: np.random.Generator,
    circles: list[Circle],
    taken: list[Circle],
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    tries: int = 200,
    margin: float = 0.03,
) -> tuple[float, float] | None:
    """A random spot in the ranges where an object of footprint ``circles`` (offsets from the
    spot) keeps ``margin`` (m) from every ``taken`` circle; ``None`` if ``tries`` draws found none."""
    for _ in range(tries):
        x, y = rng.uniform(*x_range), rng.uniform(*y_range)
        if all(math.hypot(x + dx - tx, y + dy - ty) > r + tr + margin for dx, dy, r in circles for tx, ty, tr in taken):
            return float(x), float(y)
    return None


class NoRoomError(RuntimeError):
    """The objects a video's clips need do not fit within the demonstrator's reach."""


def build_scene(plan: VideoPlan, config: GeneratorConfig, tries: int = 10) -> Scene:
    """Draw the scene of ``plan`` from its seed: objects the clips need within reach of the hands
    that use them, distractors anywhere, camera, light and demonstrator jittered by ``config``.
    A layout with no room for a needed object is drawn again (from a derived seed), up to ``tries`` times.

    Raises:
        NoRoomError: no layout found.
    """
    for attempt in range(tries):
        try:
            return _draw_scene(plan, config, np.random.default_rng(derive_seed(plan.seed, "scene", attempt)))
        except NoRoomError:
            continue
    raise NoRoomError(f"scene {plan.video_id}: the objects its clips need do not fit on the table in {tries} layouts")


def _draw_scene(plan: VideoPlan, config: GeneratorConfig, rng: np.random.Generator) -> Scene:
    needed: list[str] = []
    sides: dict[str, set[str]] = {}
    for text in plan.commands:
        task = TASK_BY_TEXT[text]
        needed += [n for n in task.objects if n not in needed]
        for n in task.objects:
            sides.setdefault(n, set()).update(HAND_OF[task.command.hand or "righthand"])
    taken: list[tuple[float, float, float]] = []
    objects: list[PlacedObject] = []
    lo, hi = config.distractors
    distractor_names = [n for n in sorted(CATALOG) if n not in needed]
    n_distractors = int(rng.integers(lo, hi + 1))
    chosen = [distractor_names[int(i)] for i in rng.permutation(len(distractor_names))[:n_distractors]]
    for name in [*sorted(needed, key=lambda n: -CATALOG[n].radius), *chosen]:
        spec = CATALOG[name]
        distractor = name not in needed
        if distractor:
            xr, yr = (-0.55, 0.55), (-0.2, 0.22)
        else:  # within reach of the hands that act on it (the demonstrator's right is -x)
            xr, yr = _HAND_X[frozenset(sides[name])], (-0.02, 0.15)
        if spec.tool and not distractor:
            yr = (0.0, 0.08)
        yaw = float(rng.uniform(-0.3, 0.3)) if not spec.tool else 0.0
        circles = _turned(spec, yaw)
        spot = _free_spot(rng, circles, taken, xr, yr)
        if spot is None and distractor:
            continue
        for wider, margin in (
            ((xr, (-0.05, 0.18)), 0.03),
            (((-0.3, 0.3), (-0.05, 0.18)), 0.03),
            (((-0.3, 0.3), (-0.05, 0.18)), 0.005),
        ):
            spot = spot or _free_spot(rng, circles, taken, *wider, tries=1000, margin=margin)  # still within reach
        if spot is None:
            raise NoRoomError(f"scene {plan.video_id}: no room on the table for {name!r}")
        taken += [(spot[0] + dx, spot[1] + dy, r) for dx, dy, r in circles]
        shift = tuple(round(float(v), 4) for v in rng.uniform(-config.colour_jitter, config.colour_jitter, 3))
        objects.append(PlacedObject(name, spot, yaw, shift, distractor))  # type: ignore[arg-type]

    yaw = math.radians(rng.uniform(-config.camera_yaw_deg, config.camera_yaw_deg))
    pitch = math.radians(14.0 + rng.uniform(-config.camera_pitch_deg, config.camera_pitch_deg))
    dist = 1.2 * (1 + rng.uniform(-config.camera_distance, config.camera_distance))
    target = config.camera_look_at
    eye = (
        target[0] - dist * math.cos(pitch) * math.sin(yaw),
        target[1] - dist * math.cos(pitch) * math.cos(yaw),
        target[2] + dist * math.sin(pitch),
    )
    j = config.light_jitter
    light = Lighting(
        direction=(float(rng.uniform(-1, 1) * j), float(-0.6 - rng.uniform(0, 0.6) * j), 1.0),
        color=tuple(float(1 - rng.uniform(0, 0.15) * j) for _ in range(3)),  # type: ignore[arg-type]
        ambient=float(0.6 + rng.uniform(-0.2, 0.15) * j),
        diffuse=float(0.5 + rng.uniform(-0.2, 0.2) * j),
        specular=float(0.1 + rng.uniform(0, 0.2) * j),
    )
    b = config.body_scale
    height, arm, girth = (float(1 + rng.uniform(-f * b, f * b)) for f in (1 / 3, 1 / 3, 1.0))
    proportions = BodyProportions(
        height=round(height, 4), arm=round(arm, 4), shoulder=round(1 + (girth - 1) / 2, 4), girth=round(girth, 4)
    )
    skin = _rgba(rng, (0.85, 0.65, 0.5), 0.15)
    shirt = _rgba(rng, (0.5, 0.5, 0.5), 0.45)
    person = {"torso": shirt, "arms": shirt, "hands": skin, "head": skin, "legs": _rgba(rng, (0.25, 0.25, 0.35), 0.2)}
    if config.table_colours:
        table = _rgba(rng, (0.6, 0.5, 0.4), 0.3)
        backdrop = Backdrop(
            wall_rgba=_rgba(rng, (0.8, 0.8, 0.75), 0.2),
            floor_rgba=_rgba(rng, (0.45, 0.45, 0.45), 0.2),
            tile=round(float(rng.choice([0.0, rng.uniform(0.1, 0.3)])), 3),
            grout=round(float(rng.uniform(0.7, 0.9)), 3),
        )
    else:
        table, backdrop = (0.6, 0.45, 0.3, 1.0), Backdrop()
    camera = Camera(tuple(round(v, 5) for v in eye), target, config.camera_fov_deg, config.width, config.height)  # type: ignore[arg-type]
    return Scene(plan.seed, tuple(objects), camera, light, proportions, person, table, backdrop)


# ---------------------------------------------------------------------------------------------
# Clip scripts: per-frame hand targets and events


def _quat_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1 + rot[0, 0] + rot[1, 1] + rot[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + rot[0, 0] - rot[1, 1] - rot[2, 2])) / 2, rot[2, 1] - rot[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - rot[0, 0] + rot[1, 1] - rot[2, 2])) / 2, rot[0, 2] - rot[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - rot[0, 0] - rot[1, 1] + rot[2, 2])) / 2, rot[1, 0] - rot[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def _matrix_from_quat(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _rot_z(yaw: float) -> np.ndarray:
    return _axis_angle(np.array([0.0, 0.0, 1.0]), yaw)


@dataclass
class Script:
    """Per-frame plan of one clip: hand targets (world, m) and events, built segment by segment.

    ``tool_target[f]`` (when set) asks for the held object's mouth/tip at that world point: the
    hand target is then derived from the grasp, so pouring and stirring place the mouth exactly.
    """

    fps: float
    speed: float
    hands: dict[str, list[np.ndarray]]
    tilt: list[float] = field(default_factory=list)
    tool_target: list[np.ndarray | None] = field(default_factory=list)
    events: dict[int, list[tuple]] = field(default_factory=dict)
    phase: dict[str, tuple[int, int]] = field(default_factory=dict)

    @property
    def frames(self) -> int:
        """Frames planned so far."""
        return len(next(iter(self.hands.values())))

    def _n(self, seconds: float) -> int:
        return max(2, round(seconds * self.fps / self.speed))

    def move(
        self,
        targets: dict[str, np.ndarray],
        seconds: float,
        tilt: float | None = None,
        tool: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        """Move the listed hands to ``targets`` along minimum-jerk paths in ``seconds`` (at unit
        speed); unlisted hands hold. ``tilt`` ramps the held object's tilt to that angle (rad);
        ``tool(s)`` (s in 0..1) places the held object's mouth instead of the hand."""
        n = self._n(seconds)
        s = min_jerk(np.arange(1, n + 1) / n)
        t0 = self.tilt[-1] if self.tilt else 0.0
        for hand, path in self.hands.items():
            start = path[-1]
            end = targets.get(hand, start)
            path.extend(start + (end - start) * si for si in s)
        t1 = t0 if tilt is None else tilt
        self.tilt.extend(t0 + (t1 - t0) * si for si in s)
        self.tool_target.extend((tool(float(si)) if tool else None) for si in s)

    def hold(self, seconds: float, tremor: float = 0.0, rng: np.random.Generator | None = None) -> None:
        """Keep every hand still (plus ``tremor`` m of smooth jitter) for ``seconds``."""
        n = self._n(seconds)
        for path in self.hands.values():
            p = path[-1]
            if tremor and rng is not None:
                params = idle_wander(rng, tremor)
                path.extend(p + wander_offset(params, i / self.fps) for i in range(1, n + 1))
            else:
                path.extend(p.copy() for _ in range(n))
        self.tilt.extend([self.tilt[-1] if self.tilt else 0.0] * n)
        last = self.tool_target[-1] if self.tool_target else None
        self.tool_target.extend([last] * n)

    def path(self, points: list[np.ndarray], seconds: float) -> None:
        """Move the held object's mouth/tip through ``points`` (world, m) at constant pace in ``seconds``."""
        n = self._n(seconds)
        pts = np.asarray(points)
        u = np.linspace(0, len(pts) - 1, n + 1)[1:]
        for path in self.hands.values():
            path.extend(path[-1].copy() for _ in range(n))
        self.tilt.extend([self.tilt[-1] if self.tilt else 0.0] * n)
        for ui in u:
            i = min(int(ui), len(pts) - 2)
            self.tool_target.append(pts[i] + (pts[i + 1] - pts[i]) * (ui - i))

    def event(self, *event: object) -> None:
        """Schedule an event at the last planned frame."""
        self.events.setdefault(self.frames - 1, []).append(event)

    def mark(self, name: str, start: int) -> None:
        """Name the frames ``start..now`` (e.g. ``"pour"``) for the audit."""
        self.phase[name] = (start, self.frames - 1)


# ---------------------------------------------------------------------------------------------
# Simulation of one clip


@dataclass
class _Held:
    body: int
    hands: tuple[str, ...]
    offset: np.ndarray  # object position minus grip midpoint, in the object frame at grasp
    rot0: np.ndarray  # object rotation at grasp
    tilt_axis: np.ndarray
    slide_z: float | None = None  # pushing: the object keeps this height


@dataclass
class ClipResult:
    """A performed clip: its frames, metadata and audit."""

    frames: list[np.ndarray]
    action: tuple[int, int]
    meta: dict
    audit: dict
    ok: bool


class _World:
    """The PyBullet stage of one clip attempt, with the scene's objects."""

    def __init__(self, scene: Scene, moved: dict[str, tuple[float, float]] | None = None):
        self.moved = moved or {}
        self.stage = DemoStage()
        s = self.stage
        s.add_body(
            [Part("box", (TABLE_SIZE[0], TABLE_SIZE[1], TABLE_TOP), rgba=scene.table_rgba)], (0, 0, TABLE_TOP / 2)
        )
        s.add_body([Part("box", (5.0, 5.0, 0.02))], (0, 0, -0.01), visible=False)  # drawn by the backdrop
        self.human: HumanDemonstrator = s.add_human(
            (0.0, PERSON_Y + 0.04 * (scene.proportions.height - 1), 1.0 * scene.proportions.height),
            proportions=scene.proportions,
            rgba=scene.person_rgba,
        )
        self.bodies: dict[str, int] = {}
        self.specs: dict[str, DemoObject] = {}
        for o in scene.objects:
            x, y = self.moved.get(o.name, o.xy)
            self.add(o.name, o.spec, (x, y, TABLE_TOP + 0.001), _rot_z(o.yaw), o.rgba_shift)
        self.particles: list[int] = []

    def add(
        self,
        key: str,
        spec: DemoObject,
        pos: tuple[float, float, float],
        rot: np.ndarray,
        shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
        parts: tuple[Part, ...] | None = None,
    ) -> int:
        parts = tuple(
            replace(p, rgba=(*np.clip(np.asarray(p.rgba[:3]) + shift, 0.02, 0.98).tolist(), 1.0))
            for p in (parts or spec.parts)
        )
        body = self.stage.add_body(parts, pos, _quat_from_matrix(rot), mass=spec.mass)
        self.bodies[key] = body
        self.specs[key] = spec
        return body

    def pose(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = self.stage.pose(self.bodies[key])
        return pos, _matrix_from_quat(quat)

    def footprint(self, key: str) -> list[Circle]:
        """The footprint circles of object ``key`` where it is now (world, m)."""
        pos, rot = self.pose(key)
        return [
            (pos[0] + dx, pos[1] + dy, r) for dx, dy, r in _turned(self.specs[key], math.atan2(rot[1, 0], rot[0, 0]))
        ]

    def point(self, key: str, local: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        pos, rot = self.pose(key)
        return pos + rot @ np.asarray(local, dtype=float)

    def grasp_points(self, key: str, hands: tuple[str, ...], handle: bool = False) -> dict[str, np.ndarray]:
        spec = self.specs[key]
        if len(hands) == 1 or handle:
            return {h: self.point(key, spec.grasp) for h in hands}
        z = spec.grasp[2]
        return {
            "right": self.point(key, (-spec.side - 0.01, 0.0, z)),
            "left": self.point(key, (spec.side + 0.01, 0.0, z)),
        }


def _above(p: np.ndarray, dz: float) -> np.ndarray:
    return p + np.array([0.0, 0.0, dz])


def _tool_rotation(spec: DemoObject) -> np.ndarray:
    """How a utensil is held: the stirring tools tip down (slightly toward the body), the knife
    blade vertical and pointing away from the demonstrator."""
    if spec.tool == "cut":
        return _rot_z(-math.pi / 2) @ _axis_angle(np.array([1.0, 0, 0]), math.pi / 2)
    return _axis_angle(np.array([1.0, 0.0, 0.0]), -0.25) @ _axis_angle(np.array([0.0, 1.0, 0.0]), math.pi / 2 - 0.1)


class ClipSimulator:
    """Performs one command in a fresh world built from a scene, renders it and audits it.

    Args:
        scene: the video's scene.
        config: the generator config.
    """

    def __init__(self, scene: Scene, config: GeneratorConfig):
        self.scene = scene
        self.config = config

    # -- planning ------------------------------------------------------------------------------
    def _plan(
        self, w: _World, task: Task, rng: np.random.Generator, script: Script, rest: dict[str, np.ndarray]
    ) -> None:
        c = task.command
        verb, hands = c.verb, HAND_OF[c.hand or "righthand"]
        key = task.actor
        spec = w.specs[key]
        handle = c.object_name == "pan handle"
        grasp = w.grasp_points(key, hands, handle)
        lift = float(rng.uniform(0.12, 0.18))

        def approach(pre: float = 0.07) -> None:
            script.move({h: _above(g, pre) for h, g in grasp.items()}, float(rng.uniform(0.7, 1.0)))
            script.move({h: g.copy() for h, g in grasp.items()}, float(rng.uniform(0.35, 0.5)))

        if verb == "reach":
            stop = {h: _above(g, float(rng.uniform(0.005, 0.025))) for h, g in grasp.items()}
            script.move({h: _above(g, 0.08) for h, g in grasp.items()}, float(rng.uniform(0.7, 1.0)))
            script.move(stop, float(rng.uniform(0.3, 0.5)))
            script.hold(0.2)
        elif verb in ("take", "carry", "transfer", "pour"):
            approach()
            script.event("grasp", key, hands)
            script.hold(0.15)
            script.move({h: _above(g, lift) for h, g in grasp.items()}, float(rng.uniform(0.5, 0.8)))
            if verb == "carry":
                pos, _ = w.pose(key)
                dx = float(rng.uniform(0.2, 0.3)) * (1 if pos[0] < 0 else -1)
                dy = float(rng.uniform(-0.08, 0.02))
                script.move(
                    {h: _above(g, lift + 0.03) + np.array([dx, dy, 0]) for h, g in grasp.items()},
                    float(rng.uniform(0.9, 1.3)),
                )
            elif verb == "transfer":
                tpos, _ = w.pose(task.target or "")
                tspec = w.specs[task.target or ""]
                drop = TABLE_TOP + tspec.height + 0.02
                centre = {h: g - w.pose(key)[0] for h, g in grasp.items()}  # grasp relative to object origin
                above = {
                    h: np.array([tpos[0], tpos[1], drop + 0.06]) + centre[h] * [1, 1, 0] + [0, 0, spec.grasp[2]]
                    for h in hands
                }
                script.move(above, float(rng.uniform(0.9, 1.2)))
                script.move({h: p - [0, 0, 0.06] for h, p in above.items()}, 0.4)
                script.event("release", key)
                script.hold(0.2)
                script.move({h: rest[h] for h in hands}, float(rng.uniform(0.7, 1.0)))
            elif verb == "pour":
                self._plan_pour(w, task, rng, script, key, spec)
        elif verb == "place":
            pos, rot = w.pose(key)
            others = [c for k in w.bodies if k != key for c in w.footprint(k)]
            circles = _turned(spec, math.atan2(rot[1, 0], rot[0, 0]))
            found = _free_spot(rng, circles, others, _HAND_X[frozenset(hands)], (-0.02, 0.15))
            spot = np.array(found if found is not None else pos[:2])
            script.event("grasp", key, hands)  # starts in hand (set up by _setup)
            down = {
                h: np.array([spot[0], spot[1], 0.0]) + (g - pos) * [1, 1, 0] + [0, 0, TABLE_TOP + 0.004 + spec.grasp[2]]
                for h, g in grasp.items()
            }
            script.move({h: _above(p, 0.06) for h, p in down.items()}, float(rng.uniform(0.8, 1.1)))
            script.move(down, 0.45)
            script.event("release", key)
            script.hold(0.2)
            script.move({h: _above(p, 0.08) for h, p in down.items()}, 0.4)
            script.move({h: rest[h] for h in hands}, float(rng.uniform(0.6, 0.9)))
        elif verb == "hold":
            approach()
            script.event("touch", key, hands)
            script.hold(float(rng.uniform(1.2, 2.0)), tremor=0.003, rng=rng)
        elif verb == "push":
            pos, _ = w.pose(key)
            back = pos + np.array([0.0, spec.front + 0.025, 0.03])
            script.move({hands[0]: _above(back, 0.08)}, float(rng.uniform(0.7, 1.0)))
            script.move({hands[0]: back}, 0.4)
            script.event("slide", key, hands, back)
            dist = float(rng.uniform(0.1, 0.15))
            script.move({hands[0]: back - np.array([0.0, dist, 0.0])}, float(rng.uniform(0.8, 1.1)))
            script.event("release", key)
            script.move({hands[0]: rest[hands[0]]}, float(rng.uniform(0.6, 0.9)))
        elif verb == "stir":
            self._plan_stir(w, task, rng, script, key)
        elif verb == "cut":
            self._plan_cut(w, task, rng, script, key, hands)
        else:
            raise ValueError(f"verb {verb!r} is not shown by SIM-V2C")

    def _plan_pour(
        self, w: _World, task: Task, rng: np.random.Generator, script: Script, key: str, spec: DemoObject
    ) -> None:
        tpos, _ = w.pose(task.target or "")
        tspec = w.specs[task.target or ""]
        spos, _ = w.pose(key)
        side = np.array([spos[0] - tpos[0], spos[1] - tpos[1], 0.0])
        side = side / (np.linalg.norm(side) + 1e-9) if np.linalg.norm(side) > 1e-6 else np.array([-1.0, 0.0, 0.0])
        mouth_at = np.array([tpos[0], tpos[1], TABLE_TOP + tspec.height + 0.09]) + side * 0.25 * tspec.inner_radius
        tilt = float(rng.uniform(1.75, 2.0))
        pre = mouth_at + side * 0.08 + [0, 0, 0.04]
        script.move({}, float(rng.uniform(0.9, 1.2)), tool=lambda s: pre)
        script.move({}, float(rng.uniform(0.7, 0.9)), tilt=tilt, tool=lambda s: pre + (mouth_at - pre) * s)
        script.event("emit", key, task.content)
        script.hold(float(rng.uniform(1.1, 1.5)))
        script.event("stop", key)
        script.move({}, 0.7, tilt=0.0, tool=lambda s: mouth_at + (pre - mouth_at) * s)
        script.hold(0.6)  # particles settle

    def _plan_stir(self, w: _World, task: Task, rng: np.random.Generator, script: Script, key: str) -> None:
        cpos, _ = w.pose(task.target or "")
        cspec = w.specs[task.target or ""]
        centre = np.array([cpos[0], cpos[1], TABLE_TOP + 0.022])
        r = 0.5 * cspec.inner_radius
        above = _above(centre, cspec.height + 0.06)
        script.event("grasp", key, HAND_OF[task.command.hand or "righthand"])
        script.move({}, float(rng.uniform(0.8, 1.1)), tool=lambda s: above)
        entry = centre + np.array([r, 0.0, 0.0])
        script.move({}, 0.6, tool=lambda s: above + (entry - above) * s)
        turns = float(rng.uniform(2.0, 3.0))
        phase = np.linspace(0, 2 * np.pi * turns, int(24 * turns))
        begin = script.frames - 1
        script.path(
            [centre + r * np.array([math.cos(a), math.sin(a), 0.0]) for a in phase],
            turns * float(rng.uniform(0.8, 1.1)),
        )
        script.mark("stir", begin)
        end = script.tool_target[-1]
        assert end is not None
        script.move({}, 0.6, tool=lambda s: end + (above - end) * s)

    def _plan_cut(
        self, w: _World, task: Task, rng: np.random.Generator, script: Script, key: str, hands: tuple[str, ...]
    ) -> None:
        target = task.target or ""
        opos, _ = w.pose(target)
        ospec = w.specs[target]
        script.event("grasp", key, hands[:1])
        if len(hands) == 2:  # the left hand steadies the object
            steady = w.point(target, (ospec.side + 0.02, 0.0, ospec.height + 0.01))
            script.move({"left": _above(steady, 0.06)}, 0.8)
            script.move({"left": steady}, 0.4)
        tip_y = opos[1] - 0.06
        top = np.array([opos[0], tip_y, TABLE_TOP + ospec.height + 0.05])
        script.move({}, float(rng.uniform(0.8, 1.1)), tool=lambda s: top)
        strokes = int(rng.integers(2, 4))
        pts = []
        for i in range(strokes * 2 + 1):
            z = TABLE_TOP + ospec.height + 0.01 - (ospec.height + 0.003) * i / (strokes * 2)
            pts.append(np.array([opos[0], tip_y + (0.025 if i % 2 else -0.015), z]))
        script.path([top, *pts], 0.5 * len(pts))
        last = script.tool_target[-1]
        assert last is not None
        script.move({}, 0.6, tool=lambda s: last + (top - last) * s)
        if len(hands) == 2:
            script.move({"left": _above(steady, 0.06)}, 0.4, tool=lambda s: top)

    def _setup(self, w: _World, task: Task, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """Clip-specific start state (objects in hand, contents in containers); returns the start
        hand targets."""
        human = w.human
        rest = {h: human.grip_position(h) for h in HANDS}
        c = task.command
        hands = HAND_OF[c.hand or "righthand"]
        start = dict(rest)
        if c.verb == "stir" and task.content != "pancake":
            cpos, _ = w.pose(task.target or "")
            r_in = w.specs[task.target or ""].inner_radius
            pts = [
                np.array([cpos[0] + dx, cpos[1] + dy, TABLE_TOP + 0.02 + 0.016 * layer])
                for layer in range(2)
                for dx in np.linspace(-0.5, 0.5, 4) * r_in
                for dy in np.linspace(-0.5, 0.5, 4) * r_in
            ]
            w.particles += w.stage.add_particles(np.array(pts), 0.007, CONTENT_RGBA[task.content or "milk"])
        if c.verb == "stir" and task.content == "pancake":
            ppos, _ = w.pose("pan")
            w.add("pancake@pan", CATALOG["pancake"], (ppos[0], ppos[1], TABLE_TOP + 0.01), np.eye(3))
        if c.verb in ("stir", "cut"):
            h = hands[0]
            start[h] = rest[h] + np.array([0.0, 0.0, 0.08])
            spec = w.specs[task.actor]
            rot = _tool_rotation(spec)
            w.stage.set_pose(w.bodies[task.actor], start[h] - rot @ np.asarray(spec.grasp), _quat_from_matrix(rot))
            w.stage.hold(w.bodies[task.actor])
        if c.verb == "place":  # the object starts in the hand(s), in front of the chest
            pos, rot = w.pose(task.actor)
            grasp = w.grasp_points(task.actor, hands)
            mid = np.mean([rest[h] for h in hands], axis=0) + rng.uniform([-0.04, -0.1, 0.0], [0.04, -0.04, 0.06])
            shift = mid - np.mean(list(grasp.values()), axis=0)
            w.stage.set_pose(w.bodies[task.actor], pos + shift, _quat_from_matrix(rot))
            w.stage.hold(w.bodies[task.actor])
            for h, g in grasp.items():
                start[h] = g + shift
        w.stage.step(0.3)  # let everything settle before the clip starts
        return start

    # -- execution -----------------------------------------------------------------------------
    def run(self, task: Task, seed: int, attempt: int = 0) -> ClipResult:
        """Perform ``task`` in a fresh world from ``seed``; render, record and audit it.

        From the second ``attempt`` on, the objects the task acts on start ``0.3 * attempt`` of the
        way closer to where the acting hand works best (a retry after a failed audit)."""
        cfg = self.config
        rng = np.random.default_rng(seed)
        speed = float(1 + rng.uniform(-cfg.speed, cfg.speed))
        w = _World(self.scene, self._closer(task, attempt))
        try:
            return self._run(w, task, rng, speed, seed)
        finally:
            w.stage.close()

    def _closer(self, task: Task, attempt: int) -> dict[str, tuple[float, float]]:
        if not attempt:
            return {}
        hands = HAND_OF[task.command.hand or "righthand"]
        sweet = np.array([{("right",): -0.12, ("left",): 0.12}.get(hands, 0.0), 0.06])
        pull = min(0.3 * attempt, 0.9)
        moved = {n: np.asarray(self.scene.find(n).xy) * (1 - pull) + pull * sweet for n in task.objects}
        if len(moved) == 2:  # keep actor and target apart
            (ka, a), (kb, b) = moved.items()
            gap = CATALOG[ka].radius + CATALOG[kb].radius + 0.03
            d = np.linalg.norm(a - b)
            if d < gap:
                u = (a - b) / d if d > 1e-6 else np.array([1.0, 0.0])
                mid = (a + b) / 2
                moved = {ka: mid + u * gap / 2, kb: mid - u * gap / 2}
        return {k: (round(float(v[0]), 4), round(float(v[1]), 4)) for k, v in moved.items()}

    def _run(self, w: _World, task: Task, rng: np.random.Generator, speed: float, seed: int) -> ClipResult:
        cfg, human, stage = self.config, w.human, w.stage
        fps = cfg.fps
        rest = {h: human.grip_position(h) for h in HANDS}
        start = self._setup(w, task, rng)
        for _ in range(3):
            human.solve_ik(start, iterations=20)
        acting = HAND_OF[task.command.hand or "righthand"]
        script = Script(float(fps), speed, {h: [start[h]] for h in acting}, [0.0], [None])
        idle_before = float(rng.uniform(*cfg.idle_s))
        script.hold(idle_before)
        action_start = script.frames
        self._plan(w, task, rng, script, rest)
        action_end = script.frames - 1
        script.hold(float(rng.uniform(*cfg.idle_s)) + 0.2)
        wander = {h: idle_wander(rng, cfg.idle_hand) for h in HANDS}
        initial = {k: w.pose(k) for k in w.bodies}
        held: dict[str, _Held] = {}
        emit: tuple[str, str] | None = None
        log: dict = {"grip": {h: [] for h in HANDS}, "actor": [], "tool_tip": [], "grasped": {}, "split": None}
        frames: list[np.ndarray] = []
        for f in range(script.frames):
            t = f / fps
            targets = {h: (start[h] + wander_offset(wander[h], t)) for h in HANDS if h not in acting}
            tool_goal = script.tool_target[f]
            held_tool = next(iter(held.values()), None)
            for h in acting:
                targets[h] = script.hands[h][f]
            if tool_goal is not None and held_tool is not None:
                rot = _axis_angle(held_tool.tilt_axis, script.tilt[f]) @ held_tool.rot0
                mouth = w.specs[_key_of(w, held_tool.body)].mouth
                grip = tool_goal - rot @ (held_tool.offset + np.asarray(mouth))
                for h in held_tool.hands:
                    targets[h] = grip
            human.solve_ik(targets, iterations=8)
            for ev in script.events.get(f, []):
                self._event(w, ev, held, log, task, rng)
                if ev[0] == "emit":
                    emit = (ev[1], ev[2])
                elif ev[0] == "stop":
                    emit = None
            for hd in held.values():
                grip = np.mean([human.grip_position(h) for h in hd.hands], axis=0)
                rot = _axis_angle(hd.tilt_axis, script.tilt[f]) @ hd.rot0
                pos = grip + rot @ hd.offset
                if hd.slide_z is not None:
                    pos[2] = hd.slide_z
                stage.set_pose(hd.body, pos, _quat_from_matrix(rot))
            if emit is not None and emit[0] in held:
                mouth = w.point(emit[0], w.specs[emit[0]].mouth)
                jitter = rng.uniform(-0.004, 0.004, (2, 3))
                w.particles += stage.add_particles(mouth + jitter, 0.0065, CONTENT_RGBA[emit[1]])
            if task.command.verb == "cut" and log["split"] is None and task.actor in held:
                self._maybe_cut(w, task, log)
            stage.step(1.0 / fps)
            for h in HANDS:
                log["grip"][h].append(human.grip_position(h).round(4).tolist())
            actor_key = task.actor if task.actor in w.bodies else None
            if actor_key:
                p, r = w.pose(actor_key)
                log["actor"].append([*p.round(4).tolist(), *_quat_from_matrix(r).round(4).tolist()])
            if task.command.verb in ("stir", "cut") and task.actor in w.bodies:
                log["tool_tip"].append(w.point(task.actor, w.specs[task.actor].mouth).round(4).tolist())
            frames.append(stage.render(self.scene.camera, self.scene.light, self.scene.backdrop))
        final = {k: w.pose(k) for k in w.bodies}
        audit = audit_clip(task, w, initial, final, held, log, script, (action_start, action_end))
        jitter = cfg.trim_jitter
        a0 = int(np.clip(action_start + rng.integers(-jitter, jitter + 1), 0, script.frames - 1))
        a1 = int(np.clip(action_end + rng.integers(-jitter, jitter + 1), a0 + 1, script.frames - 1))
        meta = {
            "command": task.text,
            "clip_seed": seed,
            "moved_objects": w.moved,
            "speed": round(speed, 4),
            "idle_before_s": round(idle_before, 3),
            "action_frames": [action_start, action_end],
            "annotated_frames": [a0, a1],
            "rendered_frames": script.frames,
            "objects": [
                {
                    "key": k,
                    "name": w.specs[k].name,
                    "role": "actor" if k == task.actor else "target" if k == task.target else "other",
                    "initial_pose": _pose_json(initial[k]) if k in initial else None,
                    "final_pose": _pose_json(final[k]),
                }
                for k in sorted(w.bodies)
            ],
            "hand_trajectories": log["grip"],
            "actor_trajectory": log["actor"],
            "particles": len(w.particles),
        }
        return ClipResult(frames, (a0, a1), meta, audit, bool(audit["ok"]))

    def _event(
        self, w: _World, ev: tuple, held: dict[str, _Held], log: dict, task: Task, rng: np.random.Generator
    ) -> None:
        kind = ev[0]
        human = w.human
        if kind in ("grasp", "slide", "touch"):
            key, hands = ev[1], ev[2]
            points = (
                w.grasp_points(key, hands, task.command.object_name == "pan handle")
                if kind != "slide"
                else {hands[0]: ev[3]}
            )
            errors = {h: float(np.linalg.norm(human.grip_position(h) - points[h])) for h in hands}
            log["grasped"][key] = {"errors": errors, "kind": kind}
            if max(errors.values()) > 0.04 or kind == "touch":
                return  # the hand missed: nothing is grasped (the audit will fail the clip)
            pos, rot = w.pose(key)
            grip = np.mean([human.grip_position(h) for h in hands], axis=0)
            pos_rel = rot.T @ (pos - grip)
            axis = (
                np.cross([0.0, 0.0, 1.0], self._pour_side(w, task, pos))
                if task.command.verb == "pour"
                else np.array([1.0, 0.0, 0.0])
            )
            axis = -axis if task.command.verb == "pour" else axis
            w.stage.hold(w.bodies[key])
            held[key] = _Held(
                w.bodies[key], hands, pos_rel, rot, axis / np.linalg.norm(axis), pos[2] if kind == "slide" else None
            )
        elif kind == "release":
            hd = held.pop(ev[1], None)
            if hd is not None:
                w.stage.release(hd.body)

    def _pour_side(self, w: _World, task: Task, spos: np.ndarray) -> np.ndarray:
        tpos, _ = w.pose(task.target or "")
        side = np.array([spos[0] - tpos[0], spos[1] - tpos[1], 0.0])
        return side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([-1.0, 0.0, 0.0])

    def _maybe_cut(self, w: _World, task: Task, log: dict) -> None:
        target = task.target or ""
        tip = w.point(task.actor, w.specs[task.actor].mouth)
        pos, rot = w.pose(target)
        spec = w.specs[target]
        local = rot.T @ (tip - pos)
        if (
            local[2] < spec.height * 0.45
            and abs(local[0]) < spec.side * 0.7
            and -spec.radius - 0.09 < local[1] < spec.radius
        ):
            w.stage.remove(w.bodies.pop(target))
            del w.specs[target]
            for i, sign in enumerate((-1.0, 1.0)):
                w.add(
                    f"{target}/piece{i + 1}",
                    spec,
                    tuple(pos + rot @ [sign * (spec.side * 0.5 + 0.012), 0.0, 0.0]),
                    rot,
                    parts=_half_parts(spec, sign),
                )  # type: ignore[arg-type]
            log["split"] = [round(float(v), 4) for v in tip]


def _key_of(w: _World, body: int) -> str:
    return next(k for k, b in w.bodies.items() if b == body)


def _half_parts(spec: DemoObject, sign: float) -> tuple[Part, ...]:
    """One half of a cut object (the flesh face toward the cut lighter), in its own frame."""
    base = spec.parts[0]
    flesh = (*np.clip(np.asarray(base.rgba[:3]) * 0.4 + 0.6, 0, 1).tolist(), 1.0)
    if base.kind == "sphere":
        r = base.size[0]
        return (
            Part("sphere", (r * 0.85,), (sign * r * 0.1, 0.0, r * 0.85), rgba=base.rgba),
            Part("cylinder", (r * 0.8, 0.004), (-sign * r * 0.6, 0.0, r * 0.85), (0.0, math.pi / 2, 0.0), flesh),
        )
    sx, sy, sz = base.size
    return (
        Part("box", (sx / 2 - 0.004, sy, sz), (0.0, 0.0, sz / 2), rgba=base.rgba),
        Part("box", (0.003, sy * 0.96, sz * 0.96), (-sign * (sx / 4 - 0.002), 0.0, sz / 2), rgba=flesh),
    )


def _pose_json(pose: tuple[np.ndarray, np.ndarray]) -> list[float]:
    pos, rot = pose
    return [*np.round(pos, 4).tolist(), *np.round(_quat_from_matrix(rot), 4).tolist()]


# ---------------------------------------------------------------------------------------------
# Label audit


def _reach_out(points: list[list[float]], a: int, b: int) -> float:
    """How far (m) a hand got from where it was at frame ``a``, over frames ``a..b``."""
    p = np.asarray(points[a : b + 1])
    return float(np.linalg.norm(p - p[0], axis=1).max()) if len(p) else 0.0


def audit_clip(
    task: Task,
    w: _World,
    initial: dict[str, tuple[np.ndarray, np.ndarray]],
    final: dict[str, tuple[np.ndarray, np.ndarray]],
    held: dict[str, _Held],
    log: dict,
    script: Script,
    action: tuple[int, int],
) -> dict:
    """Check from the simulator state that the clip shows its command.

    Per verb: take/carry: the object is held by the named hand(s) and off the table (carry: and
    moved >= 12 cm); place: held at the start, released, resting upright on the table; pour: at least half
    the particles in the named container; transfer: the object in the container; reach: the hand
    within 5 cm of the object, the object not lifted; hold: the hand on the object, which did not
    move; push: the object slid >= 6 cm and stays on the table; stir: the tip inside the container
    for >= 80 % of the stirring and >= 1.5 turns; cut: the object is in two pieces. For every verb
    the hand that moved is the commanded one: each commanded hand got >= 5 cm from where it
    started and, for one hand, the other hand less than half as far.

    Returns:
        ``{"ok": bool, "checks": {name: bool}, "values": {name: float}}``.
    """
    c = task.command
    verb, hands = c.verb, HAND_OF[c.hand or "righthand"]
    a0, a1 = action
    checks: dict[str, bool] = {}
    values: dict[str, float] = {}
    paths = {h: _reach_out(log["grip"][h], a0, a1) for h in HANDS}
    values.update({f"moved_{h}": round(v, 4) for h, v in paths.items()})
    checks["commanded_hand_moved"] = all(paths[h] >= 0.05 for h in hands)
    if len(hands) == 1:
        other = "left" if hands[0] == "right" else "right"
        checks["other_hand_moved_less"] = paths[other] < 0.5 * paths[hands[0]]
    key = task.actor
    on_table = TABLE_TOP + 0.012

    def bottom(k: str) -> float:
        return float(final[k][0][2])

    if verb in ("take", "carry"):
        hd = held.get(key)
        checks["held_by_named_hand"] = hd is not None and set(hd.hands) == set(hands)
        values["lift"] = round(bottom(key) - TABLE_TOP, 4)
        checks["off_table"] = bottom(key) > TABLE_TOP + 0.03
        if verb == "carry":
            moved = float(np.linalg.norm((final[key][0] - initial[key][0])[:2]))
            values["carried"] = round(moved, 4)
            checks["carried_away"] = moved >= 0.12
    elif verb == "place":
        up = float(final[key][1][2, 2])
        checks["was_held"] = key in log["grasped"] and max(log["grasped"][key]["errors"].values()) <= 0.04
        checks["released"] = key not in held
        checks["rests_on_table"] = bottom(key) < on_table and bottom(key) > TABLE_TOP - 0.01
        checks["upright"] = up > math.cos(math.radians(20))
        values["height_above_table"] = round(bottom(key) - TABLE_TOP, 4)
    elif verb == "pour":
        tpos, trot = final[task.target or ""]
        tspec = CATALOG[task.target or ""]
        pts = w.stage.positions(w.particles) if w.particles else np.zeros((0, 3))
        local = (pts - tpos) @ trot
        inside = (
            (np.hypot(local[:, 0], local[:, 1]) < tspec.inner_radius + 0.004)
            & (local[:, 2] > -0.005)
            & (local[:, 2] < tspec.height + 0.03)
        )
        frac = float(inside.mean()) if len(pts) else 0.0
        values.update(particles=len(pts), in_container=round(frac, 3))
        checks["particles_emitted"] = len(pts) >= 10
        checks["half_in_container"] = frac >= 0.5
    elif verb == "transfer":
        tpos, trot = final[task.target or ""]
        tspec = CATALOG[task.target or ""]
        local = trot.T @ (final[key][0] - tpos)
        values["offset_from_centre"] = round(float(np.hypot(local[0], local[1])), 4)
        checks["released"] = key not in held
        checks["in_container"] = bool(
            np.hypot(local[0], local[1]) < tspec.inner_radius and -0.01 < local[2] < tspec.height + 0.02
        )
    elif verb == "reach":
        points = w.grasp_points(key, hands, c.object_name == "pan handle")
        dist = max(float(np.linalg.norm(np.asarray(log["grip"][h][a1]) - points[h])) for h in hands)
        values["hand_to_object"] = round(dist, 4)
        checks["hand_within_5cm"] = dist <= 0.05
        checks["not_lifted"] = bottom(key) - initial[key][0][2] < 0.01 and key not in held
    elif verb == "hold":
        info = log["grasped"].get(key, {"errors": {"x": 1.0}})
        values["grip_error"] = round(max(info["errors"].values()), 4)
        checks["hand_on_object"] = max(info["errors"].values()) <= 0.04
        checks["object_still"] = float(np.linalg.norm(final[key][0] - initial[key][0])) < 0.02
    elif verb == "push":
        moved = initial[key][0][1] - final[key][0][1]
        values["pushed"] = round(float(moved), 4)
        checks["slid_6cm"] = moved >= 0.06
        checks["stays_on_table"] = abs(bottom(key) - initial[key][0][2]) < 0.01 and key not in held
    elif verb == "stir":
        b0, b1 = script.phase["stir"]
        cpos, _ = initial[task.target or ""]
        tspec = CATALOG[task.target or ""]
        tips = np.asarray(log["tool_tip"][b0 : b1 + 1])
        rel = tips - cpos
        inside = (np.hypot(rel[:, 0], rel[:, 1]) < tspec.inner_radius) & (rel[:, 2] < tspec.height)
        angle = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        turns = float(abs(angle[-1] - angle[0]) / (2 * np.pi)) if len(angle) else 0.0
        values.update(tip_inside=round(float(inside.mean()), 3), turns=round(turns, 2))
        checks["tool_held"] = key in held
        checks["tip_in_container"] = float(inside.mean()) >= 0.8
        checks["stirred_1_5_turns"] = turns >= 1.5
    elif verb == "cut":
        checks["knife_held"] = key in held
        checks["object_in_two"] = log["split"] is not None
    checks = {k: bool(v) for k, v in checks.items()}  # plain bools and floats: the audit goes to JSON
    return {"ok": all(checks.values()), "checks": checks, "values": {k: float(v) for k, v in values.items()}}


# ---------------------------------------------------------------------------------------------
# Writing a corpus


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")  # one per process: a straggler never shares it
    tmp.write_text(text)
    tmp.replace(path)


@contextmanager
def corpus_lock(out: Path) -> Iterator[None]:
    """Hold the corpus folder ``out`` for one generator; a second one on the same folder (a job
    started twice) is refused instead of racing the first for the same files.

    The lock is an exclusive ``flock`` on the folder itself (no lock file joins the corpus); the
    kernel releases it when the holder ends, however it ends.

    Raises:
        RuntimeError: another process holds ``out``.
    """
    fd = os.open(out, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RuntimeError(
                f"{out}: another v2c-dataset generate is writing this corpus; wait for it to end or use another --out"
            ) from None
        yield
    finally:
        os.close(fd)


def _remove_stale_temporaries(out: Path) -> None:
    """Delete the half-written files a stopped run left (``*.partial-<pid>.avi``, ``*.<pid>.tmp``);
    their videos are rendered again. Called with :func:`corpus_lock` held."""
    for stale in [*out.glob("videos/*.partial*.avi"), *out.glob("*.tmp"), *out.glob("meta/*.tmp")]:
        stale.unlink(missing_ok=True)


def render_video(plan: VideoPlan, config: GeneratorConfig, out: Path) -> dict:
    """Render every clip of ``plan`` into ``<out>/videos/<video_id>.avi`` and write its metadata;
    failed clips are performed again (up to ``config.max_attempts``); a command given up is
    replaced by another one the scene's objects can show (drawn from the scene seed), so the
    video keeps its number of clips.

    Returns:
        The video record (also written to ``<out>/meta/<video_id>.video.json``): its annotations,
        failures per verb, frames rendered.
    """
    scene = build_scene(plan, config)
    sim = ClipSimulator(scene, config)
    (out / "videos").mkdir(parents=True, exist_ok=True)
    (out / "meta").mkdir(parents=True, exist_ok=True)
    tmp_video = out / "videos" / f"{plan.video_id}.partial-{os.getpid()}.avi"
    writer = cv2.VideoWriter(
        str(tmp_video), cv2.VideoWriter_fourcc(*"MJPG"), float(config.fps), (config.width, config.height)
    )
    if not writer.isOpened():
        raise RuntimeError(f"{tmp_video}: cannot open an MJPG video writer")
    records: list[dict] = []
    failures: Counter[str] = Counter()
    dropped: list[str] = []
    rendered = 0
    cursor = 0
    k = 0
    queue = list(plan.commands)
    present = {o.name for o in scene.objects if not o.distractor}
    try:
        while queue:
            text = queue.pop(0)
            task = TASK_BY_TEXT[text]
            result = None
            for attempt in range(config.max_attempts):
                result = sim.run(task, derive_seed(plan.seed, "clip", text, attempt), attempt)
                rendered += len(result.frames)
                if result.ok:
                    break
                failures[task.command.verb or "?"] += 1
            assert result is not None
            if not result.ok:
                dropped.append(text)
                used = {*plan.commands, *dropped, *(r["command"] for r in records)}
                spare = [t for t in sorted(TASK_BY_TEXT) if t not in used and set(TASK_BY_TEXT[t].objects) <= present]
                if spare and len(dropped) <= len(plan.commands):
                    pick = np.random.default_rng(derive_seed(plan.seed, "replace", len(dropped)))
                    queue.append(spare[int(pick.integers(len(spare)))])
                continue
            k += 1
            clip_id = plan.clip_id(k)
            for frame in result.frames:
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            start, end = cursor + result.action[0], cursor + result.action[1]
            meta = {
                "clip_id": clip_id,
                "video_id": plan.video_id,
                "split": plan.split,
                "scene_seed": plan.seed,
                "start": start,
                "end": end,
                "video_offset": cursor,
                "fps": config.fps,
                "camera": asdict(scene.camera),
                "light": asdict(scene.light),
                "proportions": asdict(scene.proportions),
                **result.meta,
                "audit": result.audit,
            }
            _atomic_write(out / "meta" / f"{clip_id}.json", json.dumps(meta, sort_keys=True) + "\n")
            records.append({"clip_id": clip_id, "start": start, "end": end, "command": text})
            cursor += len(result.frames)
    finally:
        writer.release()
    tmp_video.replace(out / "videos" / f"{plan.video_id}.avi")
    video = {
        "video_id": plan.video_id,
        "index": plan.index,
        "split": plan.split,
        "seed": plan.seed,
        "records": records,
        "failures": dict(sorted(failures.items())),
        "dropped": dropped,
        "frames": cursor,
        "rendered_frames": rendered,
    }
    _atomic_write(out / "meta" / f"{plan.video_id}.video.json", json.dumps(video, sort_keys=True) + "\n")
    return video


def _render_job(args: tuple[VideoPlan, GeneratorConfig, str]) -> dict:
    plan, config, out = args
    return render_video(plan, config, Path(out))


def video_done(out: Path, plan: VideoPlan) -> dict | None:
    """The video record of ``plan`` if it was completely written before (resume), else ``None``."""
    marker = out / "meta" / f"{plan.video_id}.video.json"
    if not marker.is_file() or not (out / "videos" / f"{plan.video_id}.avi").is_file():
        return None
    return json.loads(marker.read_text())


def _check_growth(before: dict, settings: dict, plans: list[VideoPlan], annotation_path: Path, out: Path) -> None:
    """Allow ``out``'s corpus (settings ``before``) to grow into the one of ``settings`` and ``plans``.

    A corpus's first videos do not depend on its clip count (each video draws from its own seed),
    so a corpus with the same seed and config but fewer clips is a prefix of the larger one, as
    long as its last video is complete: then growing it renders only the new videos and gives the
    files a fresh run of the larger corpus gives.

    Raises:
        ValueError: another seed or config, fewer clips, or a last video that is cut short.
    """
    other = {**before, "config": {**before.get("config", {}), "clips": settings["config"]["clips"]}}
    if json.dumps(other, sort_keys=True) != json.dumps(settings, sort_keys=True):
        raise ValueError(f"{out}: holds a corpus with other settings ({out / 'settings.json'}); use another --out")
    old_clips = int(before["config"]["clips"])
    if old_clips > settings["config"]["clips"]:
        raise ValueError(f"{out}: holds {old_clips} clips; a corpus can grow, not shrink; use another --out")
    old = plan_corpus(config_from_settings(before), int(before["seed"]), annotation_path)
    if [p.commands for p in old] != [p.commands for p in plans[: len(old)]]:
        raise ValueError(
            f"{out}: its {old_clips} clips end in a video cut short (not a multiple of clips_per_video), "
            "so it is not a prefix of the larger corpus; use another --out"
        )


def generate_corpus(
    config: GeneratorConfig,
    seed: int,
    out: Path,
    workers: int = 1,
    annotation_path: Path = DEFAULT_ANNOTATIONS,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Generate (or finish, after an interruption) a SIM-V2C corpus in ``out``.

    Args:
        config: what to generate.
        seed: corpus seed; the same seed gives identical files.
        out: output folder.
        workers: processes rendering videos in parallel.
        annotation_path: real IIT-V2C annotations whose command frequencies are followed.
        progress: called with the number of clips of each finished video.

    Returns:
        The summary written to ``<out>/generation.json`` (clips per split, failures per verb ...).

    Raises:
        ValueError: ``out`` holds a corpus generated with another seed or config (it may hold the
            same corpus with fewer clips: that one grows, see :func:`_check_growth`).
        RuntimeError: another generator is writing ``out`` (:func:`corpus_lock`).
    """
    out.mkdir(parents=True, exist_ok=True)
    with corpus_lock(out):
        _remove_stale_temporaries(out)
        return _generate_locked(config, seed, out, workers, annotation_path, progress)


def _generate_locked(
    config: GeneratorConfig,
    seed: int,
    out: Path,
    workers: int,
    annotation_path: Path,
    progress: Callable[[int], None] | None,
) -> dict:
    """:func:`generate_corpus`'s work, with ``out`` held."""
    settings = {"format": "sim-v2c/1", "seed": seed, "config": asdict(config)}
    settings_path = out / "settings.json"
    text = json.dumps(settings, sort_keys=True) + "\n"
    plans = plan_corpus(config, seed, annotation_path)
    if settings_path.exists() and settings_path.read_text() != text:
        _check_growth(json.loads(settings_path.read_text()), settings, plans, annotation_path, out)
    _atomic_write(settings_path, text)
    videos: dict[int, dict] = {}
    todo = []
    for plan in plans:
        done = video_done(out, plan)
        if done is not None:
            videos[plan.index] = done
            if progress:
                progress(len(plan.commands))
        else:
            todo.append(plan)
    jobs = [(p, config, str(out)) for p in todo]

    def finished(video: dict) -> None:  # the index always lists every finished video
        videos[video["index"]] = video
        write_index(out, [videos[i] for i in sorted(videos)], settings)
        if progress:
            progress(len(video["records"]))

    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            for video in pool.imap_unordered(_render_job, jobs):
                finished(video)
    else:
        for job in jobs:
            finished(_render_job(job))
    return write_index(out, [videos[i] for i in sorted(videos)], settings)


def write_index(out: Path, videos: list[dict], settings: dict) -> dict:
    """Write ``train.txt``/``val.txt``/``test.txt`` and ``generation.json`` from the video records."""
    by_split: dict[str, list[Annotation]] = {s: [] for s in SPLITS}
    failures: Counter[str] = Counter()
    dropped = 0
    for v in videos:
        by_split[v["split"]] += [Annotation(r["clip_id"], r["start"], r["end"], r["command"]) for r in v["records"]]
        failures.update(v["failures"])
        dropped += len(v["dropped"])
    for split, records in by_split.items():
        write_annotations(out / f"{split}.txt", records)
    summary = {
        **settings,
        "videos": len(videos),
        "clips": {s: len(r) for s, r in by_split.items()},
        "failed_attempts": dict(sorted(failures.items())),
        "failed_attempts_total": sum(failures.values()),
        "given_up_commands": dropped,
        "frames": sum(v["frames"] for v in videos),
        "rendered_frames": sum(v["rendered_frames"] for v in videos),
    }
    _atomic_write(out / "generation.json", json.dumps(summary, sort_keys=True, indent=1) + "\n")
    return summary


def iter_clip_meta(out: Path) -> Iterator[dict]:
    """Every per-clip metadata record of a corpus, in clip-id order."""
    for path in sorted((out / "meta").glob("*.json")):
        if not path.name.endswith(".video.json"):
            yield json.loads(path.read_text())
