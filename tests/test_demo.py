"""The README's main command: `v2c-demo` runs the watch-and-act loop with the nodes as separate
processes, prints each clip's predicted command, ground truth and executor outcome, and writes a video."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from v2c_common.processes import ros_env

DEMO = Path(sys.executable).parent / "v2c-demo"


@pytest.fixture(scope="module")
def untrained_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real but untrained translator model folder (its commands are meaningless)."""
    from v2c_translator.inference import Translator

    folder = tmp_path_factory.mktemp("model") / "untrained"
    Translator.create_untrained(folder, seed=3)
    return folder


def test_demo_runs_the_loop_and_writes_the_video(ros_domain: int, untrained_model: Path, tmp_path: Path) -> None:
    import imageio.v2 as imageio

    out = tmp_path / "out"
    cmd = [str(DEMO), "--task", "move-cup", "--seed", "1", "--model", str(untrained_model), "--out", str(out)]
    res = subprocess.run(
        [*cmd, "--domain-id", str(ros_domain)], env=ros_env(ros_domain), capture_output=True, text=True, timeout=450
    )
    text = res.stdout + res.stderr
    assert res.returncode == 0, text
    for exe in ("translator", "vision", "executor"):
        assert f"started `ros2 run v2c_{exe} {exe}` -> " in res.stdout
    assert "video_publisher" in res.stdout and "vision sees on /v2c/objects:" in res.stdout
    assert "UNTRAINED" in res.stdout  # an untrained model's output is never presented as a translation
    truths = re.findall(r"^ +ground truth: (.*)$", res.stdout, re.M)
    assert truths == ["righthand take cup", "righthand place cup"]
    predicted = re.findall(r"^ +predicted: +(.*?) +\[(exact match|differs from the ground truth)\]$", res.stdout, re.M)
    sent = re.findall(r"^  /v2c/command: '(.*)'$", res.stdout, re.M)
    assert len(predicted) == 2 and [p for p, _ in predicted if p != "-"] == sent
    for (p, verdict), truth in zip(predicted, truths, strict=True):
        assert (verdict == "exact match") == (p == truth)
    outcomes = re.findall(r"^ +executor: +(\S+)", res.stdout, re.M)
    assert len(outcomes) == 2 and all(o in ("ok", "failed", "refused", "dropped", "no") for o in outcomes)
    assert "loop ran in" in res.stdout
    video = out / "v2c_demo.mp4"
    with imageio.get_reader(video) as reader:
        assert reader.count_frames() > 20 and reader.get_data(0).shape == (320, 640, 3)
    assert (out / "demonstration" / "test.txt").is_file() and (out / "demo.json").is_file()


COMMITTED_MODEL = Path(__file__).resolve().parents[1] / "models" / "translator"


@pytest.mark.skipif(not (COMMITTED_MODEL / "config.json").is_file(), reason="no trained model in models/translator yet")
def test_demo_with_the_committed_model(ros_domain: int, tmp_path: Path) -> None:
    """The README's main command as a user runs it: the committed model, no --model."""
    out = tmp_path / "out"
    res = subprocess.run(
        [str(DEMO), "--task", "move-cup", "--seed", "2", "--out", str(out), "--domain-id", str(ros_domain)],
        env=ros_env(ros_domain),
        capture_output=True,
        text=True,
        timeout=450,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"translator model: {COMMITTED_MODEL}" in res.stdout and "UNTRAINED" not in res.stdout
    assert len(re.findall(r"^ +predicted: ", res.stdout, re.M)) == 2
    assert len(re.findall(r"^ +executor: ", res.stdout, re.M)) == 2
    assert (out / "v2c_demo.mp4").stat().st_size > 10_000


def test_demo_names_a_missing_model(tmp_path: Path) -> None:
    res = subprocess.run([str(DEMO), "--model", str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert f"no translator model at {tmp_path / 'nope'}" in res.stderr and "v2c-train" in res.stderr


def test_demo_stops_when_the_translator_cannot_load_its_model(
    ros_domain: int, untrained_model: Path, tmp_path: Path
) -> None:
    import shutil

    bad = tmp_path / "corrupt"
    shutil.copytree(untrained_model, bad)
    (bad / "model.pt").write_bytes(b"not a state dict")
    cmd = [str(DEMO), "--task", "reach-orange", "--model", str(bad), "--out", str(tmp_path / "out")]
    res = subprocess.run(
        [*cmd, "--domain-id", str(ros_domain)], env=ros_env(ros_domain), capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2, res.stdout + res.stderr
    assert "translator exited: error: cannot load the translator model" in res.stderr
    assert "ground truth:" not in res.stdout  # nothing is reported as translated


def test_demo_rejects_an_unknown_task(untrained_model: Path) -> None:
    cmd = [str(DEMO), "--task", "juggle", "--model", str(untrained_model)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "unknown task 'juggle'" in res.stderr


def test_loop_record_follows_the_executor() -> None:
    """Commands are matched to the executor's statuses in order; heartbeats repeat, never count twice."""
    from v2c_bringup.demo import LoopRecord

    rec = LoopRecord()
    rec.clips = {"a": {"message": "translated"}, "b": {"message": "translated"}, "c": {"message": "translated"}}
    for text in ("righthand take cup", "garbage", "righthand place cup"):
        rec.on_command(text)
    status = [
        {"state": "running", "command": "righthand take cup", "result": "", "queued": "1"},
        {"state": "refused", "command": "garbage", "result": "refused", "reason": "not actionable", "queued": "1"},
        {"state": "refused", "command": "garbage", "result": "refused", "reason": "not actionable", "queued": "1"},
        {"state": "running", "command": "righthand take cup", "result": "", "queued": "1"},
        {"state": "done", "command": "righthand take cup", "result": "ok", "queued": "0"},
        {"state": "done", "command": "righthand take cup", "result": "ok", "queued": "0"},  # heartbeat
    ]
    for v in status:
        rec.on_executor(v)
    assert [s.result for s in rec.steps] == ["ok", "refused", ""]
    assert not rec.settled(3)
    rec.on_executor({"state": "running", "command": "righthand place cup", "result": "", "queued": "0"})
    assert rec.running == 2 and rec.steps[2].started
    rec.on_executor(
        {"state": "failed", "command": "righthand place cup", "result": "failed", "reason": "x", "queued": "0"}
    )
    assert [s.result for s in rec.steps] == ["ok", "refused", "failed"] and rec.settled(3)


def test_loop_record_takes_a_command_that_fails_as_it_starts() -> None:
    """A cut with no knife in hand fails as it plans and never reports running (demo task
    cut-orange: it was reported dropped); a heartbeat of an earlier result resolves nothing."""
    from v2c_bringup.demo import LoopRecord

    rec = LoopRecord()
    for text in ("righthand take cup", "righthand cut fruit", "righthand take cup"):
        rec.on_command(text)
    rec.on_executor({"state": "running", "command": "righthand take cup", "result": "", "queued": "2"})
    ok = {"state": "done", "command": "righthand take cup", "result": "ok", "queued": "2"}
    rec.on_executor(ok)
    rec.on_executor(ok)  # heartbeat: the second take is still pending
    assert [s.result for s in rec.steps] == ["ok", "", ""]
    failed = {
        "state": "failed",
        "command": "righthand cut fruit",
        "result": "failed",
        "reason": "no knife",
        "queued": "1",
    }
    rec.on_executor(failed)
    rec.on_executor(failed)
    assert [s.result for s in rec.steps] == ["ok", "failed", ""] and rec.steps[1].reason == "no knife"


def test_demo_help() -> None:
    out = subprocess.run([str(DEMO), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--seed" in out.stdout and "--task" in out.stdout and "--composed" in out.stdout


def test_eval_dispatcher_lists_and_rejects() -> None:
    exe = Path(sys.executable).parent / "v2c-eval"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for sub in ("translation", "primitives", "vision", "watch-and-act"):
        assert sub in out.stdout
    bad = subprocess.run([str(exe), "bogus"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown evaluation 'bogus'" in bad.stderr


def test_watch_and_act_judges_an_episode(untrained_model: Path, tmp_path: Path) -> None:
    """One rendered single-command episode: translated (untrained: a translation failure), executed
    with the true command and judged by the simulator, tabled, written as JSON and a failure sheet;
    the rendered demonstration is removed."""
    exe = Path(sys.executable).parent / "v2c-eval"
    js, sheet, scratch = tmp_path / "wa.json", tmp_path / "failures.png", tmp_path / "tmp"
    scratch.mkdir()
    cmd = ["watch-and-act", "--episodes", "1", "--tasks", "0", "--model", str(untrained_model)]
    res = subprocess.run(
        [str(exe), *cmd, "--json", str(js), "--sheet", str(sheet)],
        capture_output=True,
        text=True,
        timeout=170,
        env=os.environ | {"TMPDIR": str(scratch)},
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert not list(scratch.glob("v2c-watch-and-act-*")), "the rendered demonstration was left behind"
    assert "| single command | 1 |" in res.stdout and "2–4-step" not in res.stdout
    (ep,) = json.loads(js.read_text())["episodes"]
    assert ep["kind"] == "single" and len(ep["truth"]) == len(ep["predicted"]) == 1
    assert not ep["exact"] and ep["failure"] == "translation"
    (step,) = ep["given_true"]
    assert step["command"] == ep["truth"][0] and step["result"] in ("ok", "failed", "refused", "timeout")
    assert not step["success"] or step["result"] == "ok"  # the simulator judges only completed commands
    assert sheet.is_file()


def test_watch_and_act_tables_and_classifies() -> None:
    from v2c_bringup.watch_and_act import Episode, StepOutcome, classify, summarise

    ok = StepOutcome("righthand take cup", "ok", "", True)
    unseen = StepOutcome("righthand take cup", "refused", "no cup seen", False)
    a = Episode("single", 1, 1, ["righthand take cup"], ["righthand take cup"], True, [ok], [ok])
    b = Episode("single", 2, 2, ["righthand take cup"], ["righthand take cup"], True, [unseen], [unseen])
    c = Episode("multi", 3, 3, ["a", "b"], ["a", "x"], False, [ok, ok], [ok, unseen])
    assert [classify(e) for e in (a, b, c)] == ["", "perception", "translation"]
    for e in (a, b, c):
        e.failure = classify(e)
    table = summarise([a, b, c])
    assert "| single command | 2 | 2/2 (100%) | 2/2 (100%) | 1/2 (50%) | 1/2 (50%) | 0 / 1 / 0 |" in table
    assert "| 2–4-step tasks | 1 | 0/1 (0%) | 0/1 (0%) | 1/1 (100%) | 0/1 (0%) | 1 / 0 / 0 |" in table
    d = Episode("single", 4, 4, ["righthand take cup"], ["righthand take egg"], False, failure="translation")
    assert "| single command | 1 | 0/1 (0%) | 0/1 (0%) | — | — | 1 / — / — |" in summarise([d])  # translated only
    # grounded in the robot's view, the command came out right where the decoder's alone did not
    e = Episode("single", 5, 5, ["righthand take cup"], ["righthand take cup"], True, [ok], [ok])
    e.decoded = ["righthand take bowl"]
    assert "| single command | 1 | 1/1 (100%) | 0/1 (0%) | 1/1 (100%) | 1/1 (100%) | 0 / 0 / 0 |" in summarise([e])


def test_watch_and_act_verdict_needs_the_acting_hand_to_hold_and_placing_to_let_go() -> None:
    """A take passes only while the acting hand's grasp holds the object above the table (the
    other hand holding it fails; a two-hand take needs both); a place or a transfer only once no
    hand holds it; a pour only into the container the true words name."""
    from v2c_bringup.watch_and_act import Observation, verdict

    def obs(height: float, *held_by: str, **kw: float | bool) -> Observation:
        return Observation(height=height, tilt_deg=kw.pop("tilt", 2.0), grasp_distance=0.01, held_by=held_by, **kw)

    right, left, both = ("right",), ("left",), ("right", "left")
    assert verdict("take", right, obs(0.12, "right"))[0]
    assert not verdict("take", right, obs(0.12, "left"))[0]  # the wrong hand took it
    assert not verdict("pour", left, obs(0.12))[0]  # up there but not held: falling
    assert not verdict("take", right, obs(0.02, "right"))[0]  # held, still on the table
    assert verdict("carry", both, obs(0.2, "left", "right"))[0]
    assert not verdict("carry", both, obs(0.2, "left"))[0]  # one of the two hands let go
    assert verdict("place", right, obs(0.005))[0]
    assert not verdict("place", right, obs(0.005, "right"))[0]  # still in the hand
    assert not verdict("place", right, obs(0.005, tilt=40.0))[0]  # toppled
    assert verdict("transfer", left, obs(0.03, target_offset=0.02, target_radius=0.06))[0]
    assert not verdict("transfer", left, obs(0.03, "left", target_offset=0.02, target_radius=0.06))[0]
    assert not verdict("transfer", left, obs(0.03, target_offset=0.09, target_radius=0.06))[0]
    assert verdict("pour", right, obs(0.15, "right"))[0]
    assert not verdict("pour", right, obs(0.15, "right", target_named=False))[0]  # into the wrong container
    ok, figures = verdict("reach", left, obs(0.0))
    assert ok and figures == {"grasp_distance": 0.01}


def test_watch_and_act_translate_only_runs_no_robot(untrained_model: Path, tmp_path: Path) -> None:
    """--translate-only: a 2–4-step task rendered and every clip translated, nothing executed."""
    exe = Path(sys.executable).parent / "v2c-eval"
    js = tmp_path / "wa.json"
    cmd = ["watch-and-act", "--episodes", "0", "--tasks", "1", "--translate-only", "--model", str(untrained_model)]
    res = subprocess.run([str(exe), *cmd, "--json", str(js)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "| 2–4-step tasks | 1 | 0/1 (0%) | 0/1 (0%) | — | — | 1 / — / — |" in res.stdout
    (ep,) = json.loads(js.read_text())["episodes"]
    assert ep["kind"] == "multi" and 2 <= len(ep["truth"]) == len(ep["predicted"]) == len(ep["decoded"]) <= 4
    assert ep["given_true"] == ep["end_to_end"] == [] and ep["failure"] == "translation"


def test_the_executor_table_is_set_for_the_tasks_objects_and_hand() -> None:
    from v2c_bringup.tasks import TASKS, executor_objects

    assert executor_objects(TASKS["pour-milk"]) == (("milk box", "cup"), "right")
    assert executor_objects(TASKS["move-fruit"]) == (("orange",), "left")  # the first fruit
    assert executor_objects(("bothhand take tray", "bothhand place tray")) == (("tray",), "both")
    objects, side = executor_objects(TASKS["serve-milk"])  # right and left hand: anywhere
    assert side == "" and set(objects) == {"milk box", "bowl", "orange"}


def test_a_tool_stands_in_the_holder_only_for_stirring_and_cutting() -> None:
    from v2c_bringup.tasks import TASKS, holder_tool

    assert holder_tool(TASKS["cut-orange"]) == "knife"
    assert holder_tool(("lefthand take spoon", "lefthand stir bowl")) == "spoon"
    assert holder_tool(("righthand take knife", "righthand place knife")) is None  # no stir or cut
    assert holder_tool(TASKS["pour-milk"]) is None


def test_a_task_of_both_hands_sets_each_object_on_its_hands_side() -> None:
    from v2c_bringup.tasks import TASKS, object_sides

    assert object_sides(TASKS["serve-milk"]) == {"milk box": "right", "bowl": "both", "orange": "left"}
    assert object_sides(TASKS["pour-milk"]) == {}  # one hand: executor_objects gives its side
