"""Multi-step tasks for the watch-and-act loop: a task is a list of clips, one command each.

A task's commands must be showable by the SIM-V2C demonstrator (:data:`v2c_translator.dataset.catalog.TASK_BY_TEXT`)
and mappable by the executor (:func:`v2c_executor.lexicon.map_command`), so the same words drive the
human's rendering and the robot's primitives. :func:`render_demonstration` renders a task with the
SIM-V2C generator into an IIT-V2C-layout folder (``test.txt`` + ``videos/``) that the video
publisher reads as a clip list; :func:`executor_objects` says what the executor's scene must hold
and on which side of the table (:func:`object_sides` per object, when the hands mix),
:func:`holder_tool` which tool stands in a utensil holder.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from v2c_translator.dataset.generate import GeneratorConfig

TASKS: dict[str, tuple[str, ...]] = {
    "pour-milk": ("righthand take milk box", "righthand pour milk to cup", "righthand place milk box"),
    "move-cup": ("righthand take cup", "righthand place cup"),
    "move-fruit": ("lefthand take fruit", "lefthand place fruit"),
    "reach-orange": ("righthand reach orange",),
    "fruit-to-bowl": ("righthand transfer orange to bowl",),
    "cut-orange": ("righthand take knife", "righthand cut orange"),
    "serve-milk": (
        "righthand take milk box",
        "righthand pour milk to bowl",
        "righthand place milk box",
        "lefthand transfer fruit to bowl",
    ),
}
"""Named tasks: the commands of their clips, in order."""
DEFAULT_TASK = "pour-milk"
SPLIT = "test"
"""The split the demonstration's clips are written to (what the video publisher reads)."""


class TaskError(ValueError):
    """A task the loop cannot run (unknown name, a command the demonstrator or the executor lacks)."""


@dataclass(frozen=True)
class DemoClip:
    """One rendered clip of a demonstration.

    Attributes:
        clip_id: IIT-V2C clip id (``<video id>_<k>``).
        start: first frame in the video (inclusive).
        end: last frame in the video (inclusive).
        command: the command the demonstrator performed (the ground truth).
    """

    clip_id: str
    start: int
    end: int
    command: str


@dataclass(frozen=True)
class Demonstration:
    """A rendered task.

    Attributes:
        root: the IIT-V2C-layout folder (``test.txt``, ``videos/<video_id>.avi``, ``meta/``).
        video: the video file holding every clip.
        clips: the clips in order.
        given_up: task commands the demonstrator failed to show (the generator replaced them).
        seed: the scene seed.
    """

    root: Path
    video: Path
    clips: tuple[DemoClip, ...]
    given_up: tuple[str, ...]
    seed: int

    @property
    def commands(self) -> tuple[str, ...]:
        """The ground-truth commands, clip by clip."""
        return tuple(c.command for c in self.clips)


def check_commands(commands: tuple[str, ...]) -> None:
    """Raise :class:`TaskError` unless every command can be shown by SIM-V2C and mapped by the executor."""
    from v2c_common.language import parse
    from v2c_executor.lexicon import Refusal, map_command
    from v2c_translator.dataset.catalog import TASK_BY_TEXT

    if not commands:
        raise TaskError("a task needs at least one command")
    for text in commands:
        if text not in TASK_BY_TEXT:
            raise TaskError(f"{text!r}: the SIM-V2C demonstrator cannot show it")
        try:
            map_command(parse(text))
        except Refusal as e:
            raise TaskError(f"{text!r}: the executor refuses it ({e})") from e


def task_commands(name: str) -> tuple[str, ...]:
    """The checked commands of task ``name`` (a key of :data:`TASKS`)."""
    if name not in TASKS:
        raise TaskError(f"unknown task {name!r} (known: {', '.join(TASKS)})")
    check_commands(TASKS[name])
    return TASKS[name]


def executor_needs(commands: tuple[str, ...]) -> list[tuple[str, ...]]:
    """For each object or target the commands name, the executor catalog objects that satisfy it
    (e.g. ``cup`` → ``("cup", "mug")``); a scene must hold one of each."""
    from v2c_common.language import parse
    from v2c_executor.lexicon import map_command

    needs: list[tuple[str, ...]] = []
    for text in commands:
        plan = map_command(parse(text))
        for names in (plan.objects, plan.targets):
            if names and names not in needs:
                needs.append(names)
    return needs


def executor_objects(commands: tuple[str, ...]) -> tuple[tuple[str, ...], str]:
    """What the executor's scene must hold for ``commands``: the first catalog object of each of
    :func:`executor_needs`, and the hand side (``v2c_sim.scene.HAND_SIDE_Y`` key) to place them
    on: the one hand every command uses (``both`` for bothhand), or "" (anywhere) when they mix."""
    from v2c_common.language import parse
    from v2c_executor.lexicon import map_command

    required = tuple(dict.fromkeys(names[0] for names in executor_needs(commands)))
    sides = {map_command(parse(text)).sides for text in commands}
    side = ""
    if len(sides) == 1:
        (only,) = sides
        side = only[0] if len(only) == 1 else "both"
    return required, side


def object_sides(commands: tuple[str, ...]) -> dict[str, str]:
    """For a task whose commands use different hands (:func:`executor_objects` gives no side):
    each required object's table strip (``v2c_sim.scene.HAND_SIDE_Y`` key), that of the hand
    whose commands name it, ``both`` when both hands' do; {} when one hand does every command."""
    from v2c_common.language import parse
    from v2c_executor.lexicon import map_command

    if executor_objects(commands)[1]:
        return {}
    hands: dict[str, set[str]] = {}
    for text in commands:
        plan = map_command(parse(text))
        for names in (plan.objects, plan.targets):
            if names:
                hands.setdefault(names[0], set()).update(plan.sides)
    return {name: next(iter(h)) if len(h) == 1 else "both" for name, h in hands.items()}


def holder_tool(commands: tuple[str, ...]) -> str | None:
    """The tool of ``commands`` that should stand head down in the executor scene's utensil holder
    (``v2c_sim.scene.SceneConfig.tool_holder``): the first required object (:func:`executor_objects`)
    that the holder takes, when a command stirs or cuts; else None."""
    from v2c_common.language import parse
    from v2c_executor.evaluate import TOOL_VERBS
    from v2c_executor.lexicon import map_command
    from v2c_sim.scene import HOLDER_TOOLS

    if not any(map_command(parse(text)).primitive in TOOL_VERBS for text in commands):
        return None
    return next((n for n in executor_objects(commands)[0] if n in HOLDER_TOOLS), None)


def model_corpus_config(model_dir: Path) -> GeneratorConfig | None:
    """The generator settings of the SIM-V2C corpus a translator model was trained on (kept in
    its ``config.json``), or None (another dataset, or an untrained model): demonstrations rendered
    with them look like the clips the model learnt from."""
    from v2c_translator.dataset.generate import config_from_settings

    try:
        settings = json.loads((model_dir / "config.json").read_text())["dataset"]["settings"]
        return config_from_settings(settings)
    except (OSError, KeyError, TypeError, ValueError):
        return None


def render_demonstration(
    commands: tuple[str, ...], seed: int, out: Path, preset: str | GeneratorConfig = "standard"
) -> Demonstration:
    """Render the human demonstrator performing ``commands`` in one SIM-V2C scene (seed ``seed``),
    one clip per command, into ``out`` in the IIT-V2C layout (split :data:`SPLIT`), with the
    generator settings ``preset`` (a preset name or a config, e.g. :func:`model_corpus_config`).

    A command the demonstrator fails to show ``max_attempts`` times is replaced by the generator
    with another one its scene can show; :attr:`Demonstration.given_up` lists those.
    """
    from v2c_common.language import parse
    from v2c_translator.dataset.generate import PRESETS, VideoPlan, render_video, write_index

    config = PRESETS[preset] if isinstance(preset, str) else preset
    verb = parse(commands[0]).verb
    video_id = f"D{seed:05d}_cam01_D{seed:05d}_{verb}"
    plan = VideoPlan(0, video_id, seed, SPLIT, tuple(commands))
    video = render_video(plan, config, out)
    write_index(out, [video], {"format": "sim-v2c/1", "seed": seed, "config": asdict(config), "task": list(commands)})
    clips = tuple(DemoClip(r["clip_id"], r["start"], r["end"], r["command"]) for r in video["records"])
    return Demonstration(out, out / "videos" / f"{video_id}.avi", clips, tuple(video["dropped"]), seed)
