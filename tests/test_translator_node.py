"""The translator node as its own process (started through the ament index, as `ros2 run` does):
the fixture bag headless against the offline `v2c-translate`, bad input, a flood, a short
640x480 stream, and a missing or corrupt model."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from v2c_common import topics
from v2c_common.image import numpy_to_image
from v2c_common.processes import ros_env
from v2c_common.status import status_values

FIXTURES = Path(__file__).resolve().parent / "fixtures"
BAG = FIXTURES / "translator_clips"
INDEX = json.loads((FIXTURES / "translator_clips.json").read_text())
COMMITTED_MODEL = Path(__file__).resolve().parents[1] / "models" / "translator"
BIN = Path(sys.prefix) / "bin"


@pytest.fixture(scope="module")
def untrained_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real but untrained model folder (seed 0, LSTM, EfficientNet-Lite0): deterministic outputs."""
    from v2c_translator.inference import Translator

    d = tmp_path_factory.mktemp("model") / "untrained"
    Translator.create_untrained(d)
    return d


def _start_translator(start_node, model: Path, *params: str):
    args = ["--ros-args", "-p", f"model_dir:={model}"]
    for p in params:
        args += ["-p", p]
    proc = start_node("v2c_translator", "translator", *args)
    assert proc.wait_for_output("translator ready", 120), proc.output()
    return proc


def _reports(statuses: list) -> list[dict[str, str]]:
    """Per-clip reports (not the 1 Hz ``ready`` heartbeats), in arrival order."""
    return [v for v in map(status_values, statuses) if v["message"] != "ready"]


def _wait_matched(probe, pubs: list) -> None:
    assert probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 30), (
        "translator never subscribed"
    )


def _warm_up(probe, sender, statuses: list) -> dict[str, str]:
    """Send frames until the translator has one (discovery completes on its side after ours), then
    end that clip and wait for its report, so that what the test sends next all arrives."""
    rng = np.random.default_rng(0)

    def received() -> bool:
        return any(int(status_values(a).get("total_received", "0")) > 0 for a in statuses)

    deadline = time.monotonic() + 30
    while not received() and time.monotonic() < deadline:
        sender.frame(numpy_to_image(_frame(rng), "rgb8"), rate=10.0)
    sender.clip_end("warm-up")
    assert probe.spin_until(lambda: any(r["clip"] == "warm-up" for r in _reports(statuses)), 30), "no warm-up report"
    (report,) = [r for r in _reports(statuses) if r["clip"] == "warm-up"]
    statuses.clear()
    return report


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


class _Sender:
    """Publishes frames and clip ends from the probe at a steady rate (the probe spins meanwhile)."""

    def __init__(self, probe):
        self.probe = probe
        self.image = probe.node.create_publisher(Image, topics.CAMERA_IMAGE, topics.STREAM_QOS)
        self.end = probe.node.create_publisher(Header, topics.CLIP_END, topics.RELIABLE_QOS)
        self.last = None
        self.t_next = time.monotonic()

    def frame(self, msg: Image, rate: float = 30.0) -> None:
        self.probe.spin_until(lambda: time.monotonic() >= self.t_next, 5.0)
        self.t_next = max(self.t_next + 1.0 / rate, time.monotonic() - 0.5)
        msg.header.stamp = self.probe.node.get_clock().now().to_msg()
        self.image.publish(msg)
        self.last = msg.header.stamp

    def clip_end(self, clip_id: str, stamped: bool = True) -> None:
        h = Header(frame_id=clip_id)
        if stamped and self.last is not None:
            h.stamp = self.last
        self.end.publish(h)


def _frame(rng: np.random.Generator, h: int = 120, w: int = 160) -> np.ndarray:
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


# ------------------------------------------------------------------------------------ headless bag


def _offline(model: Path, tmp_path: Path, *args: str) -> list[dict[str, str]]:
    """The bag's clips as lossless PNG folders through the offline v2c-translate (its JSON records)."""
    from v2c_translator.bag import read_clips

    folders = []
    for clip_id, frames in read_clips(BAG):
        d = tmp_path / "frames" / clip_id
        if not d.is_dir():
            d.mkdir(parents=True)
            for i, f in enumerate(frames):
                cv2.imwrite(str(d / f"{i:05d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        folders.append(str(d))
    out = tmp_path / "offline.json"
    res = subprocess.run(
        [BIN / "v2c-translate", "--model", str(model), "--json", str(out), *args, *folders],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(out.read_text())


def _play_bag(probe, statuses: list, ros_domain: int, tr) -> list[dict[str, str]]:
    """Play the fixture bag into the running translator ``tr``; its per-clip reports."""
    n = len(INDEX["clips"])
    player = subprocess.Popen(
        [BIN / "v2c-bag", "play", str(BAG), "--wait-subscribers", "30", "--delay", "2"],
        env=ros_env(ros_domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        done = probe.spin_until(lambda: len(_reports(statuses)) >= n, 120)
        assert player.wait(60) == 0
    finally:
        if player.poll() is None:
            player.kill()
    reports = _reports(statuses)
    assert done, (reports, tr.output(), player.stdout.read())
    assert [r["clip"] for r in reports] == [c["clip"] for c in INDEX["clips"]]
    for r, c in zip(reports, INDEX["clips"], strict=True):
        assert r["outcome"] == "translated" and r["reason"] == "clip_end", r
        assert int(r["frames"]) == c["frames"] and r["dropped"] == "0" and r["bad_frames"] == "0", r
    return reports


def test_bag_through_translator_equals_offline_translate(
    start_node, probe, tmp_path, untrained_model, ros_domain
) -> None:
    """Every clip of the committed bag, played into the translator process, gives the command the
    offline v2c-translate gives for the same frames, and the one recorded in the fixture index."""
    from v2c_translator.inference import model_key

    model = COMMITTED_MODEL if (COMMITTED_MODEL / "config.json").is_file() else untrained_model
    key = model_key(model)
    assert key in INDEX["expected"], (
        f"no expected commands for {model} ({key}): run tests/fixtures/make_translator_bag.py --keep-bag --expect {model}"
    )
    expected = INDEX["expected"][key]
    clip_ids = [c["clip"] for c in INDEX["clips"]]
    offline = {r["clip"]: r["command"] for r in _offline(model, tmp_path)}
    assert list(offline) == clip_ids

    tr = _start_translator(start_node, model)
    commands = probe.collect(String, topics.COMMAND, topics.RELIABLE_QOS)
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    assert probe.spin_until(lambda: probe.node.count_publishers(topics.COMMAND) > 0, 30)
    reports = _play_bag(probe, statuses, ros_domain, tr)
    online = {r["clip"]: r["command"] for r in reports}
    assert all(r["ungrounded"] == "" for r in reports)  # no objects seen: nothing grounded
    assert probe.spin_until(lambda: len(commands) >= len(clip_ids), 10)
    assert [m.data for m in commands] == [online[c] for c in clip_ids]
    assert online == offline
    assert online == {c: expected[c] for c in clip_ids}
    assert tr.running()


def test_a_demonstration_recorded_at_another_rate_is_read_at_the_models_corpus_rate(
    start_node, probe, tmp_path, ros_domain
) -> None:
    """Told the frames were recorded at 30 fps (``stream_fps``), the node gives a model that reads
    durations each clip's length at its corpus's 15 fps: the bag's commands are those of the offline
    ``v2c-translate --fps 30``, and not all those of the clips read at 15 fps."""
    from v2c_translator.inference import Translator

    model = tmp_path / "duration"
    Translator.create_untrained(model, duration=True, fps=15)
    at_30 = {r["clip"]: r["command"] for r in _offline(model, tmp_path, "--fps", "30")}
    at_15 = {r["clip"]: r["command"] for r in _offline(model, tmp_path)}
    assert at_30 != at_15  # the rate changes what this model reads
    tr = _start_translator(start_node, model, "stream_fps:=30.0")
    assert tr.wait_for_output("stream 30 fps (model 15.0)", 5), tr.output()
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    reports = _play_bag(probe, statuses, ros_domain, tr)
    assert {r["clip"]: r["command"] for r in reports} == at_30


SEEN = ("spoon", "spatula", "bowl", "orange", "table")
"""What the grounding test's robot sees: the committed model's commands for two of the bag's clips
name something else (an egg, a kettle)."""


def test_commands_are_grounded_in_the_objects_the_vision_node_reports(start_node, probe, tmp_path, ros_domain) -> None:
    """With objects on /v2c/objects, a command naming none of them is re-decoded among them: the
    node publishes what the offline v2c-translate --objects gives, reports the decoder's own command
    as ``ungrounded``, and every command it publishes names only seen objects (or nothing)."""
    from visualization_msgs.msg import MarkerArray

    from v2c_translator.grounding import unseen
    from v2c_vision.core import DetectedObject
    from v2c_vision.markers import objects_to_markers

    offline = _offline(COMMITTED_MODEL, tmp_path, "--objects", ",".join(SEEN), "--min-ratio", "1e-9")
    grounded = [r for r in offline if r.get("ungrounded")]
    assert grounded, f"the committed model names only {SEEN} here: the test grounds nothing ({offline})"

    tr = _start_translator(start_node, COMMITTED_MODEL, "grounding_min_ratio:=1e-9")
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    pub = probe.node.create_publisher(MarkerArray, topics.OBJECTS, topics.RELIABLE_QOS)
    objects = [
        DetectedObject(k, name, "box", np.array([0.5, 0.1 * k, 1.0]), np.eye(3), np.full(3, 0.08), 1.0, 500)
        for k, name in enumerate(SEEN)
    ]

    def seen_by_node() -> bool:
        pub.publish(objects_to_markers(objects))
        return any(status_values(a).get("seen_objects") == ",".join(sorted(SEEN)) for a in statuses)

    assert probe.spin_until(seen_by_node, 30), tr.output()
    reports = _play_bag(probe, statuses, ros_domain, tr)
    assert [(r["command"], r["ungrounded"]) for r in reports] == [
        (r["command"], r.get("ungrounded", "")) for r in offline
    ]
    for r in reports:
        assert unseen(r["command"], SEEN) is None, r  # names only what the robot sees
    assert int(reports[-1]["total_grounded"]) == len(grounded)
    assert tr.running()


# -------------------------------------------------------------------------------------- robustness


def test_bad_input_is_reported_and_the_node_keeps_running(start_node, probe, untrained_model) -> None:
    tr = _start_translator(start_node, untrained_model, "max_clip_frames:=12", "min_clip_frames:=5", "idle_gap_s:=0.5")
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    s = _Sender(probe)
    _wait_matched(probe, [s.image, s.end])
    warm = _warm_up(probe, s, statuses)
    rng = np.random.default_rng(1)

    def wait_reports(n: int) -> list[dict[str, str]]:
        assert probe.spin_until(lambda: len(_reports(statuses)) >= n, 60), (_reports(statuses), tr.output())
        return _reports(statuses)

    # three broken images, then a clip end: an empty clip that reports them
    wrong = numpy_to_image(_frame(rng), "rgb8")
    wrong.encoding = "yuv422"
    short_data = numpy_to_image(_frame(rng), "rgb8")
    short_data.data = short_data.data[:-7]
    zero = Image(height=0, width=0, encoding="rgb8", step=0)
    for m in (wrong, short_data, zero):
        s.frame(m)
    # frames and clip ends travel on two topics: let the three reach the node (1 Hz totals) first
    assert probe.spin_until(lambda: any(status_values(a).get("total_bad_frames") == "3" for a in statuses), 10)
    s.clip_end("broken")
    r = wait_reports(1)[0]
    assert (r["clip"], r["outcome"], r["frames"], r["bad_frames"]) == ("broken", "empty", "0", "3")
    # a clip end with no frames at all
    s.clip_end("nothing")
    r = wait_reports(2)[1]
    assert (r["clip"], r["outcome"], r["bad_frames"]) == ("nothing", "empty", "0")
    # too short to translate
    for _ in range(3):
        s.frame(numpy_to_image(_frame(rng), "rgb8"))
    s.clip_end("short")
    r = wait_reports(3)[2]
    assert (r["clip"], r["outcome"], r["frames"], r["command"]) == ("short", "too_short", "3", "")
    # every encoding of the shared converter and several sizes in one clip: translated
    f = _frame(rng, 48, 64)
    depth = rng.random((30, 40)).astype(np.float32)
    msgs = [
        numpy_to_image(f, "rgb8"),
        numpy_to_image(np.ascontiguousarray(f[:, :, ::-1]), "bgr8"),
        numpy_to_image(np.dstack([f, np.full(f.shape[:2], 255, np.uint8)]), "rgba8"),
        numpy_to_image(np.ascontiguousarray(np.dstack([f[:, :, ::-1], f[:, :, :1]])), "bgra8"),
        numpy_to_image(f[:, :, 0].copy(), "mono8"),
        numpy_to_image(depth, "32FC1"),
        numpy_to_image((depth * 4000).astype(np.uint16), "16UC1"),
        numpy_to_image((depth * 9).astype(np.int32), "32SC1"),
        numpy_to_image(_frame(rng, 240, 320), "rgb8"),
    ]
    for m in msgs:
        s.frame(m)
    s.clip_end("mixed")
    r = wait_reports(4)[3]
    assert (r["clip"], r["outcome"], r["frames"], r["bad_frames"]) == ("mixed", "translated", "9", "0"), (
        r,
        tr.output(),
    )
    assert r["command"] and 0.0 <= float(r["confidence"]) <= 1.0 and float(r["latency_ms"]) >= 0.0
    # no clip end: max length (12) splits, then the idle gap ends the rest
    for _ in range(18):
        s.frame(numpy_to_image(_frame(rng), "rgb8"))
    a, b = wait_reports(6)[4:6]
    assert (a["reason"], a["frames"], a["outcome"]) == ("max_length", "12", "translated"), a
    assert (b["reason"], b["frames"], b["outcome"]) == ("idle", "6", "translated"), b
    assert a["clip"] != b["clip"] and a["clip"].startswith("clip-")
    assert b["total_bad_frames"] == "3"
    # counted from the warm-up report: a slow discovery can make the warm-up itself pass max length and
    # split, so the clips it translated are not known from its outcome alone
    assert int(b["total_translated"]) == int(warm["total_translated"]) + 3
    assert tr.running()


def _dataset(root: Path, n_clips: int, per_clip: int, h: int = 480, w: int = 640) -> Path:
    """An IIT-V2C-format clip list: one frames-folder video of a moving square, ``n_clips`` clips."""
    video = root / "videos" / "stream_vid"
    video.mkdir(parents=True)
    for i in range(n_clips * per_clip):
        f = np.full((h, w, 3), (40 + i % 50, 90, 160), np.uint8)
        x = (i * 7) % (w - 60)
        f[h // 3 : h // 3 + 60, x : x + 60] = (230, 200, 30)
        cv2.imwrite(str(video / f"{i:06d}.jpg"), f)
    records = [f"stream_vid_{c}\n{c * per_clip} {(c + 1) * per_clip - 1}\nrighthand take cup\n" for c in range(n_clips)]
    (root / "test.txt").write_text("\n".join(records) + "\n")
    return root


def _publish(start_node, source: Path, *args: str):
    return start_node("v2c_translator", "video_publisher", str(source), "--wait-subscribers", "60", *args)


def test_flood_drops_are_counted_and_latency_and_memory_stay_bounded(
    start_node, probe, tmp_path, untrained_model
) -> None:
    """300 fps of 640x480 frames into a translator with a 16-frame queue: frames are dropped and
    counted, every clip is still reported within a bounded time, and memory does not grow. (A quiet
    2-core machine kept up with 100 fps: nothing was dropped, and the test failed.)"""
    n_clips, per_clip = 6, 60
    ds = _dataset(tmp_path / "ds", n_clips, per_clip)
    tr = _start_translator(start_node, untrained_model, "queue_frames:=16")
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    pub = _publish(start_node, ds, "--rate", "300", "--max-rate", "300")
    assert probe.spin_until(lambda: len(_reports(statuses)) >= 1, 120), (tr.output(), pub.output())
    rss0 = _rss_mb(tr.pid)  # the ros_exec hand-off execs Python: same pid
    assert probe.spin_until(lambda: len(_reports(statuses)) >= n_clips, 120), (
        _reports(statuses),
        tr.output(),
        pub.output(),
    )
    reports = _reports(statuses)
    rss1 = _rss_mb(tr.pid)
    assert [r["clip"] for r in reports] == [f"stream_vid_{c}" for c in range(n_clips)]
    dropped = sum(int(r["dropped"]) for r in reports)
    frames = sum(int(r["frames"]) for r in reports)
    last = reports[-1]
    summary = (last, pub.output()[-600:])
    received, lost, sent = int(last["total_received"]), int(last["total_lost"]), n_clips * per_clip
    assert pub.proc.wait(30) == 0 and "done: 6 clips, 360 frames" in pub.output()
    # overload shows as frames dropped from the CNN queue and as frames DDS lost on the way: both counted
    assert dropped + lost > 0, summary
    assert int(last["total_dropped"]) == dropped and sum(int(r["lost"]) for r in reports) == lost
    assert frames + dropped == received
    assert 0.9 * sent <= received + lost <= sent, summary  # losses after the last frame received go unseen
    assert all(r["outcome"] in ("translated", "too_short") for r in reports)
    latencies = [float(r["latency_ms"]) for r in reports]
    # at a clip end at most the 16 queued frames and one batch are left, then one decode
    assert max(latencies) < 5000, latencies
    # bounded by the buffers: 16 queued frames + 50 in the DDS history, 0.9 MB each, plus 40 MB slack
    assert rss1 - rss0 < (16 + 50) * 0.92 + 40, (rss0, rss1)
    print(
        f"\nflood: {n_clips * per_clip} frames 640x480 at 300 fps, {int(last['total_received'])} received, "
        f"{frames} translated, {dropped} dropped, {last['total_lost']} lost, latency max {max(latencies):.0f} ms, RSS {rss0:.0f} -> {rss1:.0f} MB"
    )
    assert tr.running()


def test_short_640x480_stream_loses_nothing(start_node, probe, tmp_path, untrained_model) -> None:
    """20 s of 640x480 frames at 15 fps from the video publisher in 2 s clips: no frame lost at the
    translator, every clip translated, memory flat (the 5-minute version is bench/bench_translator_node.py)."""
    n_clips, per_clip = 10, 30
    ds = _dataset(tmp_path / "ds", n_clips, per_clip)
    tr = _start_translator(start_node, untrained_model)
    statuses = probe.collect(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
    commands = probe.collect(String, topics.COMMAND, topics.RELIABLE_QOS)
    assert probe.spin_until(lambda: probe.node.count_publishers(topics.COMMAND) > 0, 30)
    pub = _publish(start_node, ds, "--rate", "15")
    # RSS at every report; warm-up (torch, DDS pools, allocator arenas) takes the first ~10 s, and a
    # backlog of queued frames lifts RSS for a moment: a leak lifts the minimum, so compare minima
    rss: list[float] = []

    def sample() -> bool:
        while len(rss) < len(_reports(statuses)):
            rss.append(_rss_mb(tr.pid))
        return len(rss) >= n_clips

    assert probe.spin_until(sample, 90), (_reports(statuses), tr.output(), pub.output())
    reports = _reports(statuses)
    assert [r["clip"] for r in reports] == [f"stream_vid_{c}" for c in range(n_clips)]
    assert all((r["outcome"], r["frames"], r["dropped"]) == ("translated", str(per_clip), "0") for r in reports), (
        reports
    )
    assert probe.spin_until(lambda: len(commands) >= n_clips, 10)
    growth = min(rss[-3:]) - min(rss[3:6])
    assert growth < 50, rss
    lat = sorted(float(r["latency_ms"]) for r in reports)
    print(
        f"\nstream 640x480 15 fps: {n_clips * per_clip} frames, none lost, clip-end->command p50 "
        f"{lat[len(lat) // 2]:.0f} ms max {lat[-1]:.0f} ms, RSS after warm-up {min(rss[3:6]):.0f} MB, growth {growth:+.0f} MB"
    )
    assert pub.proc.wait(30) == 0 and "done: 10 clips, 300 frames" in pub.output()


# ------------------------------------------------------------------------------------------ startup


def _expect_startup_failure(start_node, *args: str) -> str:
    proc = start_node("v2c_translator", "translator", "--ros-args", *args)
    rc = proc.proc.wait(120)
    out = proc.output()
    assert rc == 2, out
    assert "Traceback" not in out, out
    errors = [line for line in out.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, out
    return errors[0]


def test_missing_or_corrupt_model_or_bad_parameter_exit_with_one_line(start_node, tmp_path, untrained_model) -> None:
    line = _expect_startup_failure(start_node, "-p", f"model_dir:={tmp_path / 'nope'}")
    assert "cannot load the translator model" in line and "no such model folder" in line
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    for f in untrained_model.iterdir():
        (corrupt / f.name).write_bytes(f.read_bytes())
    (corrupt / "model.pt").write_bytes(os.urandom(4096))
    line = _expect_startup_failure(start_node, "-p", f"model_dir:={corrupt}")
    assert "corrupt" in line and "model.pt" in line
    line = _expect_startup_failure(start_node, "-p", f"model_dir:={untrained_model}", "-p", "beam_width:=0")
    assert "beam_width" in line
    line = _expect_startup_failure(start_node, "-p", f"model_dir:={untrained_model}", "-p", "stream_fps:=-30.0")
    assert "stream_fps" in line
    line = _expect_startup_failure(start_node, "-p", f"model_dir:={untrained_model}", "-p", "n_frames:=12")
    assert "n_frames=12" in line and "n=30" in line
