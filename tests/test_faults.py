"""Faults in the running loop, with real node processes: the translator killed (SIGKILL) and
restarted in the middle of a stream, and the executor killed while it runs a command and started
again. (A command from another node that does not parse is refused with a status while the robot
stays still: tests/test_executor_node.py.)"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from v2c_common import topics
from v2c_common.status import status_values

PER_CLIP = 24
"""Frames per clip (15 fps: 1.6 s a clip)."""


def _stream_dataset(root: Path) -> Path:
    """An IIT-V2C layout of moving-square frames (160×120): split ``test`` (clips ``a_0..a_7``) is
    the stream the translator dies in, split ``val`` (``b_0..b_3``) the one after its restart."""
    for split, video, n in (("test", "a", 8), ("val", "b", 4)):
        folder = root / "videos" / video
        folder.mkdir(parents=True)
        for i in range(n * PER_CLIP):
            f = np.full((120, 160, 3), (40 + i % 50, 90 if video == "a" else 150, 160), np.uint8)
            x = (i * 5) % 120
            f[40:80, x : x + 40] = (230, 200, 30)
            cv2.imwrite(str(folder / f"{i:06d}.png"), f)
        records = [f"{video}_{c}\n{c * PER_CLIP} {(c + 1) * PER_CLIP - 1}\nrighthand take cup\n" for c in range(n)]
        (root / f"{split}.txt").write_text("\n".join(records) + "\n")
    return root


def _reports(statuses: list) -> list[dict[str, str]]:
    """Per-clip translator reports (not the 1 Hz ``ready`` heartbeat), in arrival order."""
    return [v for v in map(status_values, statuses) if v["message"] != "ready" and v.get("clip")]


def test_translator_killed_mid_stream_restarts_and_the_next_clips_are_translated(start_node, probe, tmp_path) -> None:
    """SIGKILL the translator after its third clip while the camera keeps streaming, start it
    again, then stream more clips. The executor keeps running (same process), no clip is reported
    twice, every command is published once and handled once, and every clip after the restart is
    translated. (Frames sent while no translator runs are lost: the camera topic is a stream.)"""
    ds = _stream_dataset(tmp_path / "ds")
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    commands = probe.collect(String, topics.COMMAND, topics.RELIABLE_QOS)
    executor = start_node("v2c_executor", "executor", "--ros-args", "-p", "seed:=2", "-p", "camera_rate:=1.0")
    translator = start_node("v2c_translator", "translator")
    assert translator.wait_for_output("translator ready", 120), translator.output()
    assert executor.wait_for_output("executor ready", 120), executor.output()
    assert probe.spin_until(lambda: probe.node.count_subscribers(topics.COMMAND) > 0, 30)
    stream = ("--rate", "15", "--wait-subscribers", "60")
    first = start_node("v2c_translator", "video_publisher", str(ds), "--split", "test", *stream)
    assert probe.spin_until(lambda: len(_reports(statuses)) >= 3, 120), (translator.output(), first.output())
    translator.kill()
    probe.spin_until(lambda: False, 1.0)  # what the dead translator sent is delivered
    before = _reports(statuses)
    n_old = len(commands)
    # its translated clips' commands, and at most one more: the clip whose command it had
    # published but not yet reported when it was killed
    assert 0 <= n_old - sum(r["outcome"] == "translated" for r in before) <= 1, ([c.data for c in commands], before)

    statuses.clear()
    restarted = start_node("v2c_translator", "translator")
    assert restarted.wait_for_output("translator ready", 120), restarted.output()
    assert first.proc.wait(120) == 0, first.output()  # the first stream went on without a translator
    # the new translator may have caught the first stream's last clips: wait until it has reported
    # every clip it received (two heartbeats in a row, a second apart, say it is not busy), so
    # none of them arrives later
    ended = len(statuses)
    idle = lambda: [status_values(s).get("busy") for s in statuses[ended:]][-2:] == ["False", "False"]  # noqa: E731
    assert probe.spin_until(idle, 60), [status_values(s) for s in statuses]
    caught = _reports(statuses)
    assert all(r["clip"].startswith("a_") for r in caught), caught
    # the new translator's own running total counts them all: a report it published before the
    # probe's status subscription had matched its new publisher never reaches the probe (volatile
    # durability), while the command of that clip may (the command topic matched first)
    caught_total = int(status_values(statuses[-1])["total_translated"])
    assert sum(r["outcome"] == "translated" for r in caught) <= caught_total, (caught, caught_total)
    n_mid = n_old + caught_total
    assert probe.spin_until(lambda: len(commands) >= n_mid, 30), ([c.data for c in commands], n_mid)
    statuses.clear()
    second = start_node("v2c_translator", "video_publisher", str(ds), "--split", "val", *stream)
    assert probe.spin_until(lambda: len(_reports(statuses)) >= 4, 120), (restarted.output(), second.output())
    assert second.proc.wait(60) == 0, second.output()
    after = _reports(statuses)
    assert [(r["clip"], r["outcome"], int(r["frames"])) for r in after] == [
        (f"b_{c}", "translated", PER_CLIP) for c in range(4)
    ]
    assert probe.spin_until(lambda: len(commands) - n_mid >= 4, 30), [c.data for c in commands]
    assert len(commands) - n_mid == 4, [c.data for c in commands]

    logged = [
        line.split("]: clip ", 1)[1].split(":")[0]
        for t in (translator, restarted)
        for line in t.output().splitlines()
        if "]: clip " in line
    ]
    assert logged and not [c for c, n in Counter(logged).items() if n > 1], f"a clip was translated twice: {logged}"
    # the executor never saw the objects (no vision node): it refused each command, once, and never restarted
    assert executor.running() and executor.output().count("executor ready") == 1
    assert probe.spin_until(lambda: executor.output().count("refused '") >= len(commands), 30)
    assert executor.output().count("refused '") == len(commands), executor.output()[-2000:]


def test_executor_killed_while_running_comes_back_standing_with_an_empty_queue(start_node, probe) -> None:
    """Two commands queued from what the vision node sees; SIGKILL the executor while the first
    runs; a new executor stands the robot up as it was at the start, with an empty queue and an
    idle status, and does not run the commands of the one that died."""
    from v2c_vision.markers import objects_from_markers

    statuses = probe.collect(DiagnosticArray, topics.EXECUTOR_STATUS, topics.RELIABLE_QOS)
    joints = probe.collect(JointState, topics.JOINT_STATES, 10)
    objects = probe.collect(MarkerArray, topics.OBJECTS, topics.RELIABLE_QOS)
    params = ("--ros-args", "-p", "seed:=3", "-p", "camera_rate:=5.0")
    start_node("v2c_vision", "vision")
    executor = start_node("v2c_executor", "executor", *params)
    seen = lambda: objects and objects_from_markers(objects[-1])  # noqa: E731
    # the objects can arrive before the first joint state reaches the probe: wait for both
    assert probe.spin_until(lambda: (bool(seen()) and bool(joints)) or not executor.running(), 120), executor.output()
    standing = np.array(joints[0].position)
    names = sorted(o.name for o in seen() if o.name != "table")
    pub = probe.node.create_publisher(String, topics.COMMAND, topics.RELIABLE_QOS)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 30)
    trace = lambda: [(v["state"], v["queued"], v.get("command"), v.get("reason")) for v in map(status_values, statuses)]  # noqa: E731

    def outcome(text: str) -> str:
        """How ``text`` started: running, refused, or failed (e.g. blocked at once), else ""."""
        for v in map(status_values, statuses):
            if v.get("command") == text and v["state"] in ("running", "refused", "failed"):
                return v["state"]
        return ""

    # vision and the executor's perception can differ by an object for a frame, and a reach into
    # clutter is refused or fails before moving (blocked): the first command is one the robot
    # starts to carry out, the second is queued behind it
    for name in names:
        first = f"righthand reach {name}"
        pub.publish(String(data=first))
        assert probe.spin_until(lambda: outcome(first) != "", 60), trace()  # noqa: B023
        if outcome(first) == "running":
            break
    else:
        pytest.fail(f"the executor started none of the reaches: {trace()}")
    pub.publish(String(data=f"lefthand reach {names[-1] if names[-1] != name else names[0]}"))

    def running_with_queue() -> bool:
        return any(v["state"] == "running" and int(v["queued"]) >= 1 for v in map(status_values, statuses))

    assert probe.spin_until(running_with_queue, 60), trace()
    assert probe.spin_until(lambda: np.max(np.abs(np.array(joints[-1].position) - standing)) > 0.01, 30)
    executor.kill()
    killed = time.time()
    statuses.clear()
    joints.clear()

    again = start_node("v2c_executor", "executor", *params)
    assert again.wait_for_output("executor ready", 120), again.output()
    # a status the dead executor published just before the kill may still arrive: keep the new one's
    after = lambda: [s for s in statuses if s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec > killed]  # noqa: E731
    assert probe.spin_until(lambda: len(joints) >= 50 and len(after()) >= 3, 60), again.output()
    joints_after = [j for j in joints if j.header.stamp.sec + 1e-9 * j.header.stamp.nanosec > killed]
    values = [status_values(s) for s in after()]
    assert all(v["state"] == "idle" and v["queued"] == "0" for v in values), values
    assert not any(v.get("command") for v in values), values
    q = np.array([j.position for j in joints_after])
    assert np.max(np.abs(q[0] - standing)) < 1e-3, "the new executor did not start from the standing pose"
    assert np.max(np.abs(q - q[0])) < 2e-3, "the robot moved after the restart"
