"""``v2c-demo``: the README's main command, the whole watch-and-act loop.

1. renders a fresh human demonstration of a multi-step task (one clip per command) with the
   SIM-V2C generator into an IIT-V2C-layout folder;
2. starts the translator (with the committed model, or ``--model``), vision and executor nodes as
   separate processes the way ``ros2 run`` starts them (``--composed``: the three in this process);
   the executor builds its own seeded scene holding the task's objects on the acting hand's side;
3. plays the demonstration on ``/v2c/camera/image_raw`` with the video publisher (a clip end after
   each clip, each clip acknowledged by the translator before the next);
4. the translator publishes one command per clip on ``/v2c/command``, grounded in the objects the
   vision node publishes on ``/v2c/objects`` (:mod:`v2c_translator.grounding`); the executor runs
   them in order on the simulated humanoid, each from where the last ended, with those objects;
5. prints, clip by clip, the predicted command, the ground truth and the executor's outcome
   (``/v2c/executor/status``);
6. writes a video: the demonstration with the predicted commands as captions beside the robot's
   head-camera view (``/v2c/robot/camera/rgb``) while it performs them.

Exit status: 0 when the loop ran (whatever the model predicted), 1 when it stopped part way (a
node died, or did not answer in time), 2 when a piece is missing or broken before any clip was
translated (no or corrupt model, unknown task, a node that does not start, objects not seen).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from v2c_bringup.tasks import DEFAULT_TASK, SPLIT, TASKS, Demonstration, TaskError, executor_needs

NODES: tuple[tuple[str, str, str], ...] = (
    ("v2c_translator", "translator", "/v2c_translator"),
    ("v2c_vision", "vision", "/v2c_vision"),
    ("v2c_executor", "executor", "/v2c_executor"),
)
"""(package, executable, node name) of the nodes the loop runs."""
EXECUTOR_OBJECTS = 5
"""Catalog objects in the executor's scene (the task's and others)."""
ROBOT_FRAME_STEP = 2
"""Robot head-camera frames are kept at 1/ROBOT_FRAME_STEP of their size."""
SETTLED_S = 2.5
"""After the last command, the executor idle with an empty queue for this long ends the wait."""


@dataclass
class Step:
    """One command on ``/v2c/command`` and what the executor made of it.

    Attributes:
        text: the command.
        seen: when it was seen on the topic (monotonic s).
        started: the executor reported it running.
        result: ``ok``, ``failed``, ``refused`` or ``dropped`` (never reported); "" while pending.
        reason: the executor's reason.
        t_start: monotonic time it started running.
        t_end: monotonic time of its result.
    """

    text: str
    seen: float
    started: bool = False
    result: str = ""
    reason: str = ""
    t_start: float = 0.0
    t_end: float = 0.0

    def matches(self, text: str) -> bool:
        """Whether a status's command text is this command (refusals of unparsable text are cut to 80 characters)."""
        return text == self.text or (len(text) == 80 and self.text.startswith(text))


@dataclass
class LoopRecord:
    """Everything the loop observed on the topics.

    Attributes:
        clips: translator reports by clip id (status values).
        steps: commands in the order they were seen, with the executor's outcomes.
        robot_frames: (monotonic time, index of the running step or -1, RGB) of the head camera.
        objects: names of the objects the vision node reported last.
        last_executor: the latest executor status values and when they came.
    """

    clips: dict[str, dict[str, str]] = field(default_factory=dict)
    steps: list[Step] = field(default_factory=list)
    robot_frames: list[tuple[float, int, np.ndarray]] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    last_executor: tuple[float, dict[str, str]] = (0.0, {})
    running: int = -1

    def on_translator(self, values: dict[str, str]) -> None:
        """A translator status: keep per-clip reports (not the once-a-second ``ready`` heartbeat)."""
        if values.get("message") != "ready" and values.get("clip"):
            self.clips.setdefault(values["clip"], values)

    def on_command(self, text: str) -> None:
        """A command on ``/v2c/command``."""
        self.steps.append(Step(text, time.monotonic()))

    def on_executor(self, v: dict[str, str]) -> None:
        """An executor status: the first pending step it concerns changes state.

        Running marks the earliest unstarted step with that text; ok/failed resolve the earliest
        started one, or the earliest unstarted one when the status is new (a primitive that fails
        as it plans, e.g. a cut with no knife in hand, never reports running; a repeat of the last
        status is a heartbeat); refused resolves the earliest unstarted one (refusals come at
        submission or when grounding fails at the start)."""
        now = time.monotonic()
        repeat = v == self.last_executor[1]
        self.last_executor = (now, v)
        text, result = v.get("command", ""), v.get("result", "")
        pending = [s for s in self.steps if not s.result and s.matches(text)]
        if v.get("state") == "running":
            fresh = [s for s in pending if not s.started]
            if fresh and not any(s.started for s in pending):
                fresh[0].started, fresh[0].t_start = True, now
            for s in pending:
                if s.started:
                    self.running = self.steps.index(s)
                    break
        elif result in ("ok", "failed"):
            started = [s for s in pending if s.started] or ([] if repeat else pending[:1])
            if started:
                started[0].result, started[0].reason, started[0].t_end = result, v.get("reason", ""), now
                self.running = -1
        elif result == "refused":
            fresh = [s for s in pending if not s.started]
            if fresh:
                fresh[0].result, fresh[0].reason, fresh[0].t_end = result, v.get("reason", ""), now

    def settled(self, n_clips: int) -> bool:
        """Every clip reported and the command of every translated clip seen, and every command
        resolved, or the executor idle with an empty queue for :data:`SETTLED_S` after the last
        command (unresolved commands are then ``dropped``)."""
        from v2c_translator.clip_buffer import OK_RESULT

        translated = sum(c.get("message") == OK_RESULT for c in self.clips.values())
        if len(self.clips) < n_clips or len(self.steps) < translated:
            return False
        if all(s.result for s in self.steps):
            return True
        t, v = self.last_executor
        last_seen = max((s.seen for s in self.steps), default=0.0)
        idle = v.get("state") != "running" and v.get("queued") == "0"
        if idle and t - last_seen > SETTLED_S and not any(s.started and not s.result for s in self.steps):
            for s in self.steps:
                if not s.result:
                    s.result, s.reason = "dropped", "the executor never reported it (dropped after an earlier failure?)"
            return True
        return False


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="v2c-demo", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--seed", type=int, default=0, help="demo seed: the demonstration's scene and the robot's (default 0)"
    )
    p.add_argument(
        "--task", default=DEFAULT_TASK, help=f"task to demonstrate: {', '.join(TASKS)} (default {DEFAULT_TASK})"
    )
    p.add_argument("--composed", action="store_true", help="run translator, vision and executor in this process")
    p.add_argument("--out", type=Path, default=None, help="folder for the video, the demonstration and the node logs")
    p.add_argument(
        "--model", type=Path, default=None, help="translator model folder (default: $V2C_MODEL or models/translator)"
    )
    p.add_argument(
        "--preset",
        default=None,
        help="SIM-V2C difficulty preset of the demonstration (default: the settings of the corpus the model was trained on, else standard)",
    )
    p.add_argument("--video", default="v2c_demo.mp4", help="video file name in --out (.mp4 or .gif)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS domain (default: derived from the pid)")
    p.add_argument(
        "--timeout",
        type=float,
        default=420.0,
        help="seconds the whole loop may take (default 420: the three commands of pour-milk took 231 s with the 2 cores busy)",
    )
    return p.parse_args(argv)


def _model_problem(model_dir: Path) -> str | None:
    """Why ``model_dir`` is no translator model folder, or None."""
    from v2c_translator.inference import weights_files

    needed = [model_dir / "config.json", model_dir / "vocab.json", *weights_files(model_dir)]
    missing = [f.name for f in needed if not f.is_file()]
    if not model_dir.is_dir() or missing:
        what = "no such folder" if not model_dir.is_dir() else f"missing {', '.join(missing)}"
        return (
            f"no translator model at {model_dir} ({what}). Train one (`v2c-dataset generate`, `v2c-train`, see the "
            "README) into models/translator, or pass --model DIR (or set $V2C_MODEL); "
            "`python -c \"from v2c_translator.inference import Translator; Translator.create_untrained('DIR')\"` "
            "makes an untrained one whose commands are meaningless"
        )
    return None


def _ros_args(params: dict[str, object], node: str | None = None) -> list[str]:
    prefix = f"{node}:" if node else ""
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{prefix}{k}:={v}"]
    return out


class ComposedNodes:
    """Translator, vision and executor nodes in this process on rclpy's default context,
    spun by one executor in a background thread (the translator's CNN has its own worker thread).

    Args:
        domain_id: ROS domain.
        params: node name → its parameters.
    """

    def __init__(self, domain_id: int, params: dict[str, dict[str, object]]) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from v2c_executor.node import ExecutorNode
        from v2c_translator.node import TranslatorNode
        from v2c_vision.node import VisionNode

        args = ["v2c-demo"]
        for node, p in params.items():
            args += _ros_args(p, node)
        rclpy.init(args=args, domain_id=domain_id)
        self.nodes: list[Any] = []
        try:
            for make in (TranslatorNode, VisionNode, ExecutorNode):
                self.nodes.append(make())
        except BaseException:
            self.close()
            raise
        self.executor = SingleThreadedExecutor()
        for n in self.nodes:
            self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        """Stop the nodes' workers and the spinning, destroy the nodes, shut rclpy's default context down."""
        import rclpy

        for n in self.nodes:
            close = getattr(n, "close", None)
            if callable(close):
                close()
        if getattr(self, "executor", None) is not None:
            for n in self.nodes:
                self.executor.remove_node(n)
            self.executor.shutdown()
            self.thread.join(10.0)
        for n in self.nodes:
            n.destroy_node()
        rclpy.try_shutdown()


def run_loop(
    demo: Demonstration,
    model_dir: Path,
    executor_params: dict[str, object],
    domain: int,
    logs: Path,
    timeout: float,
    composed: bool = False,
) -> tuple[LoopRecord, str]:
    """Run the nodes on ``demo`` (the executor node's scene ``executor_params``: seed, num_objects,
    objects, objects_side, objects_sides, tool_holder; node logs in ``logs``): returns what
    was observed and "", or the record so far and why the loop did not complete."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import Image
    from std_msgs.msg import String
    from tqdm import tqdm
    from visualization_msgs.msg import MarkerArray

    from v2c_bringup.graph import GraphProbe
    from v2c_common import topics
    from v2c_common.image import image_to_numpy
    from v2c_common.processes import NodeProcess, ros_env
    from v2c_common.status import status_values
    from v2c_vision.markers import objects_from_markers

    env = ros_env(domain)
    os.environ.update(env)  # this process's probe needs the Fast DDS profile (large frames) too
    params = {
        "v2c_translator": {"model_dir": str(model_dir)},
        "v2c_executor": executor_params,
    }
    by_exe = {"translator": params["v2c_translator"], "executor": params["v2c_executor"], "vision": {}}
    procs: list[NodeProcess] = []
    composed_nodes: ComposedNodes | None = None
    record = LoopRecord()
    deadline = time.monotonic() + timeout
    needs = executor_needs(demo.commands)
    try:
        if composed:
            from v2c_common.node_runner import StartupError

            print("  starting translator, vision and executor composed in this process")
            try:
                composed_nodes = ComposedNodes(domain, params)
            except StartupError as e:
                return record, f"a node could not start: {e}"
        else:
            for pkg, exe, _ in NODES:
                proc = NodeProcess(
                    pkg, exe, _ros_args(by_exe[exe]) if by_exe[exe] else (), env=env, log_path=logs / f"{exe}.log"
                )
                procs.append(proc)
                print(f"  started `ros2 run {pkg} {exe}` -> {proc.path} (pid {proc.pid})")
        with GraphProbe(domain, "v2c_demo") as probe:
            node = probe.node
            names = [n for _, _, n in NODES]
            nodes = list(procs)  # the video publisher joins procs later and exits by itself

            def gone() -> str:
                """Which node processes exited, with their last line."""
                dead = [p for p in nodes if not p.running()]
                return "; ".join(f"{p.path.name} exited: {(p.output().strip().splitlines() or [''])[-1]}" for p in dead)

            t0 = time.monotonic()
            if not probe.spin_until(lambda: set(names) <= probe.node_names() or bool(gone()), deadline - t0):
                return record, f"nodes did not come up: {sorted(set(names) - probe.node_names())}"
            if gone():
                return record, gone()
            print(f"  graph up in {time.monotonic() - t0:.1f} s: {', '.join(names)}")

            def on_objects(msg: MarkerArray) -> None:
                record.objects = sorted({o.name for o in objects_from_markers(msg)})

            def on_rgb(msg: Image) -> None:
                rgb = image_to_numpy(msg)[::ROBOT_FRAME_STEP, ::ROBOT_FRAME_STEP, :3].copy()
                record.robot_frames.append((time.monotonic(), record.running, rgb))

            node.create_subscription(MarkerArray, topics.OBJECTS, on_objects, topics.RELIABLE_QOS)
            node.create_subscription(
                DiagnosticArray,
                topics.TRANSLATOR_STATUS,
                lambda m: record.on_translator(status_values(m)),
                topics.RELIABLE_QOS,
            )
            node.create_subscription(String, topics.COMMAND, lambda m: record.on_command(m.data), topics.RELIABLE_QOS)
            node.create_subscription(
                DiagnosticArray,
                topics.EXECUTOR_STATUS,
                lambda m: record.on_executor(status_values(m)),
                topics.RELIABLE_QOS,
            )
            node.create_subscription(Image, topics.ROBOT_RGB, on_rgb, topics.SENSOR_QOS)

            def sees_all() -> bool:
                return all(set(n) & set(record.objects) for n in needs)

            if not probe.spin_until(sees_all, deadline - time.monotonic()):
                return record, f"the vision node did not report {needs} on {topics.OBJECTS} (last: {record.objects})"
            print(f"  vision sees on {topics.OBJECTS}: {', '.join(record.objects)}")
            player = NodeProcess(
                "v2c_translator",
                "video_publisher",
                [str(demo.root), "--split", SPLIT, "--mode", "ack", "--ack-timeout", "60"],
                env=env,
                log_path=logs / "video_publisher.log",
            )
            procs.append(player)
            print(
                f"  started `ros2 run v2c_translator video_publisher {demo.root} --split {SPLIT} --mode ack` (pid {player.pid})"
            )
            n = len(demo.clips)
            with tqdm(total=2 * n, desc="clips translated + commands done", unit="step", file=sys.stderr) as bar:

                def progress() -> bool:
                    done = len(record.clips) + sum(bool(s.result) for s in record.steps)
                    if done != bar.n:
                        bar.update(done - bar.n)
                    return record.settled(n) or bool(gone())

                finished = probe.spin_until(progress, deadline - time.monotonic())
            if gone():
                return record, gone()
            if not finished:
                missing = [c.clip_id for c in demo.clips if c.clip_id not in record.clips]
                pending = [s.text for s in record.steps if not s.result]
                return (
                    record,
                    f"timed out after {timeout:.0f} s: clips not translated {missing}, commands pending {pending}",
                )
        return record, ""
    finally:
        for proc in procs:
            proc.stop()
        if composed_nodes is not None:
            composed_nodes.close()


def print_report(demo: Demonstration, record: LoopRecord) -> dict[str, Any]:
    """Print, clip by clip, prediction, ground truth and outcome; returns the figures."""
    from v2c_translator.clip_buffer import OK_RESULT

    ok_steps = iter(record.steps)
    rows = []
    for k, clip in enumerate(demo.clips, 1):
        rep = record.clips.get(clip.clip_id, {})
        predicted = rep.get("command", "") if rep.get("message") == OK_RESULT else ""
        step = next(ok_steps, None) if predicted else None
        outcome = f"{step.result}" + (f" ({step.reason})" if step.reason else "") if step else "no command sent"
        if step and step.result in ("ok", "failed") and step.t_end > step.t_start > 0:
            outcome += f" in {step.t_end - step.t_start:.1f} s"
        match = bool(predicted) and predicted == clip.command
        print(
            f"  clip {k}/{len(demo.clips)} {clip.clip_id} ({clip.end - clip.start + 1} frames, translator: {rep.get('message', 'no report')})"
        )
        print(f"    ground truth: {clip.command}")
        print(f"    predicted:    {predicted or '-'}   [{'exact match' if match else 'differs from the ground truth'}]")
        if rep.get("ungrounded"):
            print(f"    grounded:     the decoder said '{rep['ungrounded']}', which names nothing the robot sees")
        print(f"    executor:     {outcome}")
        rows.append(
            {
                "clip": clip.clip_id,
                "truth": clip.command,
                "predicted": predicted,
                "ungrounded": rep.get("ungrounded", ""),
                "exact_match": match,
                "result": step.result if step else "",
                "reason": step.reason if step else "",
                "step": record.steps.index(step) if step else -1,
            }
        )
    n = len(rows)
    figures = {
        "clips": n,
        "exact_match": sum(r["exact_match"] for r in rows),
        "executed_ok": sum(r["result"] == "ok" for r in rows),
        "end_to_end": sum(r["exact_match"] and r["result"] == "ok" for r in rows),
        "rows": rows,
    }
    print(
        f"  translation exact match {figures['exact_match']}/{n}, executor ok {figures['executed_ok']}/{n}, "
        f"end to end (exact and ok) {figures['end_to_end']}/{n}"
    )
    return figures


def main(argv: list[str] | None = None) -> int:
    """Run the demo; see the module docstring for the exit status."""
    args = _parse_args(argv)
    from v2c_bringup.tasks import (
        executor_objects,
        holder_tool,
        model_corpus_config,
        object_sides,
        render_demonstration,
        task_commands,
    )
    from v2c_translator.translate_cli import default_model_dir

    t0 = time.monotonic()
    model_dir = (args.model or default_model_dir()).resolve()
    problem = _model_problem(model_dir)
    if problem:
        print(f"v2c-demo: {problem}", file=sys.stderr)
        return 2
    try:
        commands = task_commands(args.task)
    except TaskError as e:
        print(f"v2c-demo: {e}", file=sys.stderr)
        return 2
    trained = json.loads((model_dir / "config.json").read_text()).get("trained", True)
    out = (args.out or Path(tempfile.mkdtemp(prefix="v2c-demo-"))).resolve()
    out.mkdir(parents=True, exist_ok=True)
    domain = args.domain_id if args.domain_id is not None else 1 + os.getpid() % 100
    print(
        f"v2c-demo: task {args.task!r} ({len(commands)} clips), seed {args.seed}, ROS domain {domain}, output in {out}"
    )
    print(f"  translator model: {model_dir}")
    if not trained:
        print("  NOTE: this model is UNTRAINED (random weights): its commands are meaningless, not translations")

    t = time.monotonic()
    look = args.preset or model_corpus_config(model_dir) or "standard"
    if not args.preset:
        print(
            f"  demonstration rendered {'like the model training corpus' if look != 'standard' else 'with the standard preset'}"
        )
    demo = render_demonstration(commands, args.seed, out / "demonstration", look)
    print(f"  rendered the human demonstration: {len(demo.clips)} clips, {demo.video} ({time.monotonic() - t:.1f} s)")
    for c in demo.given_up:
        print(f"  NOTE: the demonstrator could not show {c!r}; the generator replaced it")
    robot_seed = args.seed
    scene_objects, side = executor_objects(demo.commands)
    sides = object_sides(demo.commands)
    where = f" on the {side} hand's side" if side else "".join(f", the {n} on the {s} side" for n, s in sides.items())
    print(
        f"  executor scene seed {robot_seed}: {EXECUTOR_OBJECTS} objects, {', '.join(scene_objects)} among them{where}"
    )

    record, failure = run_loop(
        demo,
        model_dir,
        {"seed": robot_seed, "num_objects": EXECUTOR_OBJECTS, "objects": ",".join(scene_objects)}
        | ({"objects_side": side} if side else {})
        | ({"objects_sides": ",".join(sides[n] for n in scene_objects)} if sides else {})
        | ({"tool_holder": tool} if (tool := holder_tool(demo.commands)) else {}),
        domain,
        out,
        args.timeout - (time.monotonic() - t0),
        args.composed,
    )
    if failure and not record.clips:  # a piece of the loop is missing or broken: nothing to report
        print(f"v2c-demo: {failure} (node logs in {out})", file=sys.stderr)
        return 2
    for s in record.steps:
        print(f"  /v2c/command: {s.text!r}")
    figures = print_report(demo, record)
    figures.update(task=args.task, seed=args.seed, robot_seed=robot_seed, model=str(model_dir), trained=trained)
    from v2c_bringup.demo_video import write_demo_video

    video = out / args.video
    note = "" if trained else "translator model UNTRAINED (random weights)"
    n_frames = write_demo_video(video, demo, record, figures["rows"], note)
    print(f"  video: {video} ({n_frames} frames; left: the demonstration, right: the robot's head camera)")
    figures["video"] = str(video)
    (out / "demo.json").write_text(json.dumps(figures, indent=2) + "\n")
    if failure:
        print(f"v2c-demo: the loop did not complete: {failure} (node logs in {out})", file=sys.stderr)
        return 1
    print(f"v2c-demo: loop ran in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
