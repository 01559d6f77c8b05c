"""``v2c-eval watch-and-act``: rendered demonstrations → translator → vision → executor, judged by the simulator.

Each episode renders a fresh SIM-V2C demonstration (an unseen scene seed) of a single command or
of a 2–4-step task, translates every clip with the translator model (the node's core,
:class:`v2c_translator.inference.Translator`), and runs the commands on the simulated humanoid
in an executor scene holding the task's objects: once with the true commands (execution given the
true command) and once with the predicted ones (end to end; the same run when every prediction is
exact). Before each command the executor sees the scene only through its head camera (rendered,
then the vision core's ``detect_objects`` and, as in the vision node, :class:`v2c_vision.memory.ObjectMemory`
for what the arm hides); each command starts where the last ended. As the translator node does,
each clip's command is grounded in what the robot sees before its step (a command whose object
or target names nothing it sees is decoded again from that phrase on, among the names of the
objects it sees, :mod:`v2c_translator.grounding`; ``--no-ground``: the decoder's commands as they
are). The
simulator judges every step:

* reach: the acting hand within 3 cm of a grasp frame of the object;
* take, carry, hold: the object held by the acting hand (both, for bothhand; fixed to its
  palm by the simulator's grasp, which needs the fingers pinching it) at least 5 cm above the
  table when the command ends: the other hand holding it fails;
* place: the object resting on the table, upright (tilt < 15°), let go;
* pour: as take, and the target the executor poured into (its status's) is the one the true words name;
* transfer: the object inside the target's footprint, let go.

The object (and target) judged is the one the executor acted on (its status's ``object``) when the
true command's words name it: *fruit* names an orange, an apple and a lemon, and the scene may
hold more than one; else the first object the true words name, which the scene always holds.

A failed episode is classified by its first failing cause: ``translation`` (a prediction differs),
``perception`` (the executor refused for want of a seen object), ``execution`` (otherwise).
Prints a Markdown table, writes ``--json`` and a contact sheet of failures (``--sheet``).
``--translate-only`` renders and translates the same demonstrations without running the robot
(grounded in the robot's first view of its scene, for every step): the translation columns alone,
in a few seconds an episode, to compare translator models.

    v2c-eval watch-and-act [--episodes N] [--tasks M] [--seed S] [--model DIR] [--json PATH] [--sheet PNG]
                           [--translate-only] [--no-ground]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from v2c_bringup.tasks import (
    TaskError,
    check_commands,
    executor_objects,
    holder_tool,
    model_corpus_config,
    object_sides,
    render_demonstration,
)

SEED_OFFSET = 7_000_000
"""Demonstration scene seeds are ``SEED_OFFSET + --seed + episode``: not among SIM-V2C's (hashed) video seeds."""
SINGLE = (
    "righthand reach {o}",
    "lefthand reach {o}",
    "righthand take {o}",
    "lefthand take {o}",
    "righthand transfer {f} to {b}",
    "lefthand transfer {f} to {b}",
)
"""Single-command templates."""
MULTI = (
    ("righthand take {o}", "righthand place {o}"),
    ("lefthand take {o}", "lefthand place {o}"),
    ("righthand reach {o}", "righthand take {o}", "righthand place {o}"),
    ("righthand take milk box", "righthand pour milk to {c}", "righthand place milk box"),
    (
        "righthand take milk box",
        "righthand pour milk to {c}",
        "righthand place milk box",
        "lefthand transfer {f} to {b}",
    ),
)
"""Multi-step task templates (2–4 steps)."""
WORDS = {
    "o": ("cup", "milk bottle", "milk box", "fruit", "orange"),
    "f": ("fruit", "orange", "egg"),
    "b": ("bowl", "pan"),
    "c": ("cup", "bowl"),
}
"""What each template slot is drawn from: names both the demonstrator's and the executor's catalogs
know, in the words IIT-V2C's annotations use for them (../shared/iit_v2c: a taken or transferred
fruit is "fruit" 116 times and "orange" 3 times, "apple" twice and "lemon" never; a bottle is a
"milk bottle" or an "oil bottle", never a bare "bottle"). The executor's scene holds the first object a
word names (an orange for "fruit", :func:`v2c_bringup.tasks.executor_objects`)."""
TABLE_CLEARANCE = 0.05
"""Held objects must be this far above the table top (m)."""


@dataclass
class StepOutcome:
    """One command executed and judged."""

    command: str
    result: str
    reason: str
    success: bool
    judge: dict[str, float] = field(default_factory=dict)


@dataclass
class Episode:
    """One demonstration evaluated end to end: ``predicted`` are the commands the robot was given
    (grounded in what it saw, :mod:`v2c_translator.grounding`, unless ``--no-ground``),
    ``decoded`` the decoder's own from the video alone; ``exact`` compares ``predicted``."""

    kind: str
    seed: int
    robot_seed: int
    truth: list[str]
    predicted: list[str] = field(default_factory=list)
    exact: bool = False
    given_true: list[StepOutcome] = field(default_factory=list)
    end_to_end: list[StepOutcome] = field(default_factory=list)
    failure: str = ""
    seconds: float = 0.0
    decoded: list[str] = field(default_factory=list)

    @property
    def true_ok(self) -> bool:
        return bool(self.given_true) and all(s.success for s in self.given_true)

    @property
    def e2e_ok(self) -> bool:
        return bool(self.end_to_end) and all(s.success for s in self.end_to_end)


def draw_task(rng: np.random.Generator, multi: bool) -> list[str]:
    """A task from the templates, its slots filled at random (checked against both catalogs)."""
    while True:
        templates = MULTI if multi else tuple((t,) for t in SINGLE)
        steps = templates[int(rng.integers(len(templates)))]
        fill = {k: str(rng.choice(v)) for k, v in WORDS.items()}
        commands = [s.format(**fill) for s in steps]
        try:
            check_commands(tuple(commands))
        except TaskError:
            continue
        return commands


@dataclass(frozen=True)
class Observation:
    """What the simulator shows of the judged object when a command ends."""

    height: float
    """The object's origin above the table top (m)."""
    tilt_deg: float
    """Its up axis from the world's vertical (degrees)."""
    grasp_distance: float
    """The acting hand's grasp point to the object's nearest grasp frame (m)."""
    held_by: tuple[str, ...]
    """The hands whose grasp constraints fix the object to their palms ("left", "right"; none: ())."""
    target_offset: float | None = None
    """Horizontal distance from the object to the target's centre (m); None without a target."""
    target_radius: float | None = None
    """Half the target's smaller footprint side (m)."""
    target_named: bool = True
    """The executor acted towards a target the true words name (False: it poured into another one).
    A pour needs it: the simulator does not follow the poured content; a transfer is judged by where
    the object lies."""


def verdict(verb: str, sides: tuple[str, ...], obs: Observation) -> tuple[bool, dict[str, float]]:
    """The simulator's verdict on one step of ``verb`` by the ``sides`` hands (one, or both for
    ``bothhand``; see the module doc), and the figures it rests on."""
    held = set(sides) <= set(obs.held_by)
    if verb == "reach":
        return obs.grasp_distance <= 0.03, {"grasp_distance": obs.grasp_distance}
    if verb == "place":
        figures = {"height": obs.height, "tilt_deg": obs.tilt_deg, "held": float(bool(obs.held_by))}
        return abs(obs.height) < 0.02 and obs.tilt_deg < 15.0 and not obs.held_by, figures
    if verb == "transfer" and obs.target_offset is not None and obs.target_radius is not None:
        figures = {"offset_from_target": obs.target_offset, "held": float(bool(obs.held_by))}
        return obs.target_offset < obs.target_radius and not obs.held_by, figures
    figures = {"height": obs.height, "held_by_acting_hand": float(held)}
    if verb == "pour":
        figures["target_named"] = float(obs.target_named)
        return obs.height >= TABLE_CLEARANCE and held and obs.target_named, figures
    return obs.height >= TABLE_CLEARANCE and held, figures


def observe(
    scene: Any, plant: Any, grasps: Any, side: str, obj: str, target: str | None, target_named: bool = True
) -> Observation:
    """Read an :class:`Observation` of ``obj`` (and ``target``) from the simulated scene, the
    robot ``plant`` and its grasp constraints ``grasps`` (:class:`v2c_sim.grasp.Grasps`); the
    grasp distance is the ``side`` hand's; ``target_named`` as in :class:`Observation`."""
    from robot_description.catalog import CATALOG
    from v2c_executor.evaluate import TABLE_TOP, grasp_distance

    pose = scene.object_pose(obj)
    body = scene.objects[obj].body
    hand = plant.frame_pose(f"{side}_grasp")[:3, 3]
    offset = radius = None
    if target is not None:
        offset = float(np.linalg.norm(pose[:2, 3] - scene.object_pose(target)[:2, 3]))
        radius = 0.5 * min(scene.objects[target].footprint)
    return Observation(
        height=float(pose[2, 3]) - TABLE_TOP,
        tilt_deg=float(np.degrees(np.arccos(np.clip(pose[2, 2], -1.0, 1.0)))),
        grasp_distance=grasp_distance(CATALOG[obj], scene.objects[obj].scale, pose, hand),
        held_by=tuple(s for s in ("left", "right") if grasps.held(s) == body),
        target_offset=offset,
        target_radius=radius,
        target_named=target_named,
    )


Choose = Callable[[int, frozenset[str]], str]
"""The command of step ``k`` of a task, given the catalog names of the objects the robot sees before it."""


class RobotTrial:
    """The executor scene of a task's true commands (a context manager): the humanoid in a
    scene holding the task's objects, its executor, and what its head camera sees."""

    def __init__(self, truth: Sequence[str], robot_seed: int):
        from v2c_sim.plant import PlantConfig
        from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y, SceneConfig

        required, side = executor_objects(tuple(truth))
        self.seed = robot_seed
        self.config = SceneConfig(
            num_objects=len(required) + 2,
            required=required,
            required_y=HAND_SIDE_Y.get(side),
            required_y_of=tuple((n, HAND_SIDE_Y[s]) for n, s in object_sides(tuple(truth)).items()),
            required_gap=HAND_ROOM,
            num_distractors=1,
            tool_holder=holder_tool(tuple(truth)),
            plant=PlantConfig(omega_dt=0.3),
        )

    def __enter__(self) -> RobotTrial:
        from v2c_executor.executor import Executor
        from v2c_executor.robots import default_spec
        from v2c_executor.sim_plant import SimPlant
        from v2c_executor.wbc.model import KinematicModel
        from v2c_sim.camera import Camera
        from v2c_sim.scene import build_scene
        from v2c_vision.memory import ObjectMemory

        self._scene_cm = build_scene(self.seed, self.config)
        self.scene = self._scene_cm.__enter__()
        self.plant = self.scene.robot
        self.sim = SimPlant(self.plant, KinematicModel(default_spec()))
        self.executor = Executor(self.sim.robot, self.sim)
        self.camera = Camera(self.scene.world)
        self.memory = ObjectMemory()  # as the vision node: what the arm hides after a step is not forgotten
        return self

    def __exit__(self, *exc: object) -> None:
        self._scene_cm.__exit__(*exc)

    def look(self) -> frozenset[str]:
        """Render the head camera, update the executor's objects as the vision node would; the
        catalog names of the objects it now knows."""
        from robot_description import humanoid as H
        from v2c_vision.core import detect_in_frame

        frame = self.camera.render(self.plant.frame_pose(H.HEAD_CAMERA))
        objects = self.memory.update_from_frame(detect_in_frame(frame), frame)
        self.executor.set_objects(objects)
        return frozenset(o.name for o in objects)

    def run(self, text: str, true_text: str, max_time: float) -> StepOutcome:
        """Execute ``text`` (at most ``max_time`` simulated seconds) and judge it as ``true_text``."""
        from v2c_common.language import parse
        from v2c_executor.lexicon import map_command

        ex, scene = self.executor, self.scene
        n_before = len(ex.history)
        ex.submit(text)
        t_end = scene.world.time + max_time
        while ex.busy and scene.world.time < t_end:
            ex.tick()
        status = ex.history[-1] if len(ex.history) > n_before else ex.status
        result = status.result or ("timeout" if ex.busy else status.state)
        plan = map_command(parse(true_text))
        # what the executor acted on, where the true words name it (fruit: the apple it took,
        # though an orange stands there too); else the first object they name (required: there)
        obj = next(n for n in (status.object, *plan.objects) if n in plan.objects and n in scene.objects)
        target = next((n for n in (status.target, *plan.targets) if n in plan.targets and n in scene.objects), None)
        named = not plan.targets or status.target in plan.targets  # poured into the cup the words name
        ok, judge = (
            verdict(
                plan.primitive,
                plan.sides,
                observe(scene, self.plant, self.sim.grasps, plan.sides[0], obj, target, named),
            )
            if result == "ok"
            else (False, {})
        )
        return StepOutcome(text, result, status.reason, ok, judge)

    def third_person(self) -> np.ndarray:
        """A 320×240 RGB view of the scene from beside the robot."""
        from v2c_sim.camera import Camera, CameraConfig, look_at

        view = Camera(self.scene.world, CameraConfig(width=320, height=240, fov_y_deg=50.0))
        return view.render(look_at(np.array([0.9, -2.1, 1.8]), np.array([0.35, 0.0, 1.1]))).rgb


def execute(
    choose: Choose, truth: Sequence[str], robot_seed: int, max_time: float
) -> tuple[list[StepOutcome], np.ndarray, list[frozenset[str]]]:
    """Run the commands ``choose`` gives one after the other in the executor scene of ``truth``'s
    objects (:class:`RobotTrial`); each step judged against the step of ``truth`` it stands for.
    Returns the outcomes, a third-person view of the final state, and what the robot saw before
    each step (a step that times out ends the run: the rest would start from an unknown state)."""
    outcomes: list[StepOutcome] = []
    seen: list[frozenset[str]] = []
    with RobotTrial(truth, robot_seed) as trial:
        for k, true_text in enumerate(truth):
            seen.append(trial.look())
            outcomes.append(trial.run(choose(k, seen[-1]), true_text, max_time))
            if trial.executor.busy:
                break
        third = trial.third_person()
    return outcomes, third, seen


def first_view(truth: Sequence[str], robot_seed: int) -> frozenset[str]:
    """What the robot sees before the first command of ``truth`` (its scene built, nothing run)."""
    with RobotTrial(truth, robot_seed) as trial:
        return trial.look()


def classify(ep: Episode) -> str:
    """The first failing cause of an unsuccessful episode ("" if it succeeded end to end)."""
    if ep.e2e_ok:
        return ""
    if not ep.exact:
        return "translation"
    first = next((s for s in ep.given_true if not s.success), None)
    if first is not None and first.result == "refused" and " seen" in first.reason:
        return "perception"
    return "execution"


def summarise(episodes: list[Episode]) -> str:
    """Markdown table: one row per kind (single command, multi-step), rates in %; "—" in the
    execution columns of a kind whose episodes were only translated (``--translate-only``). The
    decoder's own exact match is beside the commands the robot was given (grounded)."""
    rows = [
        "| episodes | n | translation exact match | the decoder alone | execution given true command | end to end "
        "| failures: translation / perception / execution |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for kind in ("single", "multi"):
        eps = [e for e in episodes if e.kind == kind]
        if not eps:
            continue
        n = len(eps)
        causes = [e.failure for e in eps]

        def pct(k: int, n: int = n) -> str:
            return f"{k}/{n} ({100 * k / n:.0f}%)"

        ran = any(e.given_true for e in eps)
        rows.append(
            f"| {'single command' if kind == 'single' else '2–4-step tasks'} | {n} | {pct(sum(e.exact for e in eps))} | "
            f"{pct(sum((e.decoded or e.predicted) == e.truth for e in eps))} | "
            f"{pct(sum(e.true_ok for e in eps)) if ran else '—'} | {pct(sum(e.e2e_ok for e in eps)) if ran else '—'} | "
            f"{causes.count('translation')} / {causes.count('perception') if ran else '—'} / "
            f"{causes.count('execution') if ran else '—'} |"
        )
    return "\n".join(rows)


def contact_sheet(path: Path, tiles: list[tuple[np.ndarray, np.ndarray, np.ndarray, str]], cols: int = 2) -> None:
    """A PNG of failures: per episode a middle frame of the first wrongly translated (or first)
    clip, the robot's final state given the true commands and given the predicted ones
    (third-person renders, 320×240), captioned."""
    import cv2

    cells = []
    for human, given_true, e2e, caption in tiles:
        h = cv2.resize(human, (320, 240))
        cell = np.vstack([np.hstack([h, given_true, e2e]), np.full((40, 960, 3), 24, np.uint8)])
        for i, line in enumerate((caption[:120], caption[120:240])):
            cv2.putText(cell, line, (6, 256 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
        cells.append(cell)
    while len(cells) % cols:
        cells.append(np.zeros_like(cells[0]))
    grid = np.vstack([np.hstack(cells[i : i + cols]) for i in range(0, len(cells), cols)])
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))


def _write(
    args: argparse.Namespace,
    model_dir: Path,
    episodes: list[Episode],
    planned: int,
    tiles: list[tuple[np.ndarray, np.ndarray, np.ndarray, str]],
) -> None:
    """Write ``--markdown``, ``--json`` and ``--sheet`` (the failures' ``tiles``) for the episodes
    done so far (of ``planned``)."""
    seeds = f"seeds {SEED_OFFSET + args.seed}..{SEED_OFFSET + args.seed + planned - 1}"
    done = "" if len(episodes) == planned else f" ({len(episodes)} of {planned} episodes done)"
    if args.markdown:
        header = f"# v2c-eval watch-and-act\n\nmodel {model_dir}, {seeds}{done}\n\n"
        args.markdown.write_text(header + summarise(episodes) + "\n")
    if args.json:
        doc = {"model": str(model_dir), "planned": planned, "episodes": [asdict(e) for e in episodes]}
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    if args.sheet and tiles:
        contact_sheet(args.sheet, tiles)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``v2c-eval watch-and-act``."""
    ap = argparse.ArgumentParser(prog="v2c-eval watch-and-act", description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100, help="single-command episodes (default 100)")
    ap.add_argument("--tasks", type=int, default=None, help="2–4-step task episodes (default: episodes / 3)")
    ap.add_argument("--seed", type=int, default=0, help="first episode seed")
    ap.add_argument(
        "--model", type=Path, default=None, help="translator model (default: $V2C_MODEL or models/translator)"
    )
    ap.add_argument("--max-time", type=float, default=30.0, help="simulated seconds per command (default 30)")
    ap.add_argument("--json", type=Path, help="write every episode to this JSON file")
    ap.add_argument("--markdown", type=Path, help="write the table to this Markdown file")
    ap.add_argument("--sheet", type=Path, help="contact sheet of failures (PNG)")
    ap.add_argument(
        "--translate-only",
        action="store_true",
        help="render and translate the demonstrations, do not run the robot (the translation column only)",
    )
    ap.add_argument(
        "--no-ground",
        action="store_true",
        help="publish the decoder's commands as they are, not grounded in what the robot sees",
    )
    args = ap.parse_args(argv)
    n_multi = args.episodes // 3 if args.tasks is None else args.tasks
    if args.episodes < 0 or n_multi < 0 or args.episodes + n_multi == 0:
        print("v2c-eval watch-and-act: need at least one episode", file=sys.stderr)
        return 2
    from tqdm import tqdm

    from v2c_bringup.demo import _model_problem
    from v2c_translator.dataset.loader import read_clip_frames
    from v2c_translator.grounding import GroundingConfig
    from v2c_translator.inference import Translator
    from v2c_translator.translate_cli import default_model_dir

    model_dir = (args.model or default_model_dir()).resolve()
    problem = _model_problem(model_dir)
    if problem:
        print(f"v2c-eval watch-and-act: {problem}", file=sys.stderr)
        return 2
    translator = Translator.load(model_dir)
    grounding = GroundingConfig(enabled=not args.no_ground)
    if not translator.config.get("trained", True):
        print(f"NOTE: {model_dir} is an UNTRAINED model: its commands are meaningless", file=sys.stderr)
    look = model_corpus_config(model_dir) or "standard"  # demonstrations like the model's training clips
    episodes: list[Episode] = []
    tiles: list[tuple[np.ndarray, np.ndarray, np.ndarray, str]] = []
    kinds = ["single"] * args.episodes + ["multi"] * n_multi
    with tempfile.TemporaryDirectory(prefix="v2c-watch-and-act-") as tmp:  # the rendered clips, read then gone
        work = Path(tmp)
        for k, kind in enumerate(tqdm(kinds, desc="episodes", file=sys.stderr)):
            t0 = time.perf_counter()
            seed = SEED_OFFSET + args.seed + k
            truth = draw_task(np.random.default_rng(seed), kind == "multi")
            demo = render_demonstration(tuple(truth), seed, work / f"episode_{k}", look)
            truth = list(demo.commands)  # the generator may have replaced a command it could not show
            ep = Episode(kind, seed, seed, truth)
            clips = [read_clip_frames(demo.video, c.start, c.end) for c in demo.clips]
            feats = [translator.clip_features(f) for f in clips]
            counts = [len(f) for f in clips]  # the sampled frames' features, and how long each clip is
            ep.decoded = [translator.translate_features(f, length=n).text for f, n in zip(feats, counts, strict=True)]

            def translate(
                i: int, seen: frozenset[str], feats: list[np.ndarray] = feats, counts: list[int] = counts
            ) -> str:
                return translator.translate_features(feats[i], seen=seen, grounding=grounding, length=counts[i]).text

            if args.translate_only:  # grounded in the robot's first view, for every step
                seen0 = first_view(truth, seed) if grounding.enabled else frozenset()
                ep.predicted = [translate(i, seen0) for i in range(len(truth))]
                ep.exact = ep.predicted == truth
                ep.failure = "" if ep.exact else "translation"
            else:
                ep.given_true, third_true, seen_true = execute(lambda i, _, t=truth: t[i], truth, seed, args.max_time)
                # what the translator says in the states the true commands lead to: where that is the
                # truth at every step, the end-to-end run would be this same run (deterministic)
                guess = [translate(i, seen_true[min(i, len(seen_true) - 1)]) for i in range(len(truth))]
                if guess == truth:
                    ep.predicted, ep.end_to_end, third_e2e = guess, ep.given_true, third_true
                else:
                    said: list[str] = []

                    def live(i: int, seen: frozenset[str], said: list[str] = said) -> str:
                        said.append(translate(i, seen))
                        return said[-1]

                    ep.end_to_end, third_e2e, seen_e2e = execute(live, truth, seed, args.max_time)
                    ep.predicted = said + [translate(i, seen_e2e[-1]) for i in range(len(said), len(truth))]
                ep.exact = ep.predicted == truth
                ep.failure = classify(ep)
                if ep.failure and args.sheet:
                    bad = next((i for i, (p, t) in enumerate(zip(ep.predicted, truth, strict=True)) if p != t), 0)
                    frames = clips[bad]
                    results = ", ".join(s.result for s in ep.given_true)
                    why = f"{ep.failure}: truth '{truth[bad]}' predicted '{ep.predicted[bad]}'; given truth: {results}"
                    tiles.append((frames[len(frames) // 2], third_true, third_e2e, why))
            ep.seconds = time.perf_counter() - t0
            episodes.append(ep)
            outcome = "" if args.translate_only else f" -> {'OK' if ep.e2e_ok else 'fail (' + ep.failure + ')'}"
            tqdm.write(
                f"{kind} seed {seed}: truth {truth} predicted {ep.predicted}{outcome} ({ep.seconds:.0f} s)",
                file=sys.stderr,
            )
            _write(args, model_dir, episodes, len(kinds), tiles)  # after every episode: a stopped run keeps what it did
    print(summarise(episodes))
    if args.sheet and tiles:
        print(f"contact sheet of {len(tiles)} failure(s): {args.sheet}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
