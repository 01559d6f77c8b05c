"""Pure core of the translator node (v2c_translator.clip_buffer): frames, segmentation, pipeline."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pytest

from v2c_common.image import image_to_numpy, numpy_to_image
from v2c_translator.clip_buffer import (
    CLIP_END,
    EMPTY,
    FAILED,
    FRAME,
    IDLE,
    MAX_LENGTH,
    OK_RESULT,
    TOO_SHORT,
    ClipConfig,
    ClipEnd,
    ClipResult,
    ClipSegmenter,
    FeaturePipeline,
    FrameError,
    describe,
    to_rgb8,
)

# ---------------------------------------------------------------------------------------- frames


def test_to_rgb8_colour_encodings_agree() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    alpha = np.full((5, 7, 1), 9, np.uint8)
    cases = {
        "rgb8": rgb,
        "bgr8": rgb[:, :, ::-1],
        "rgba8": np.concatenate([rgb, alpha], axis=2),
        "bgra8": np.concatenate([rgb[:, :, ::-1], alpha], axis=2),
    }
    for enc, arr in cases.items():
        out = to_rgb8(image_to_numpy(numpy_to_image(np.ascontiguousarray(arr), enc)), enc)
        assert out.shape == (5, 7, 3) and out.dtype == np.uint8 and out.flags.c_contiguous, enc
        np.testing.assert_array_equal(out, rgb, err_msg=enc)


def test_to_rgb8_mono_and_depth() -> None:
    mono = np.arange(12, dtype=np.uint8).reshape(3, 4)
    out = to_rgb8(mono, "mono8")
    assert out.shape == (3, 4, 3) and (out[:, :, 0] == mono).all() and (out[:, :, 2] == mono).all()
    depth = np.array([[1.0, 2.0], [np.nan, 3.0]], np.float32)
    grey = to_rgb8(depth, "32FC1")[:, :, 0]
    np.testing.assert_array_equal(grey, [[0, 128], [0, 255]])
    flat = to_rgb8(np.full((2, 2), 7, np.uint16), "16UC1")
    assert (flat == 0).all()
    assert (to_rgb8(np.full((2, 2), np.inf, np.float32), "32FC1") == 0).all()


def test_to_rgb8_rejects_unknown() -> None:
    with pytest.raises(FrameError, match="yuv422"):
        to_rgb8(np.zeros((2, 2, 2), np.uint8), "yuv422")
    with pytest.raises(FrameError, match="not a colour frame"):
        to_rgb8(np.zeros((2, 2), np.uint8), "rgb8")


def test_clip_config_validates() -> None:
    ClipConfig()
    for bad in (
        {"idle_gap_s": 0},
        {"max_clip_frames": 0},
        {"min_clip_frames": 0},
        {"min_clip_frames": 10, "max_clip_frames": 5},
        {"feature_batch": 0},
        {"queue_frames": 0},
        {"end_grace_s": -1},
        {"stall_s": 0},
    ):
        with pytest.raises(ValueError, match="ClipConfig"):
            ClipConfig(**bad)


# ----------------------------------------------------------------------------------- segmentation


def _ends(events: list) -> list[ClipEnd]:
    return [e for e in events if e != FRAME]


def test_clip_end_closes_clip() -> None:
    seg = ClipSegmenter(ClipConfig())
    for i in range(3):
        assert seg.on_frame(0.1 * i) == [FRAME]
    (end,) = seg.on_clip_end(0.3, "a")
    assert (end.clip_id, end.reason, end.frames, end.t_end) == ("a", CLIP_END, 3, 0.3)
    assert seg.open_frames == 0
    (empty,) = seg.on_clip_end(0.4, "b")
    assert (empty.clip_id, empty.frames) == ("b", 0)


def test_idle_gap_closes_clip_with_auto_ids() -> None:
    seg = ClipSegmenter(ClipConfig(idle_gap_s=0.5, stall_s=10.0))
    seg.on_frame(1.0)
    seg.on_frame(1.1)
    assert seg.tick(1.5) == []
    (end,) = seg.tick(1.6)
    assert (end.clip_id, end.reason, end.frames) == ("clip-1", IDLE, 2)
    assert seg.tick(5.0) == []  # nothing open
    seg.on_frame(6.0)
    assert seg.tick(6.6)[0].clip_id == "clip-2"


def test_no_idle_gap_is_judged_on_a_late_tick() -> None:
    """After a stall of the caller (its frames still queued) the first tick decides nothing."""
    seg = ClipSegmenter(ClipConfig(idle_gap_s=0.5, stall_s=0.1))
    seg.tick(0.0)
    seg.on_frame(0.05)
    assert seg.tick(0.08) == []
    assert seg.tick(1.0) == []  # 0.92 s since the last tick: stalled
    seg.on_frame(1.01)  # the queued frame, processed after the stall
    assert seg.tick(1.05) == []
    assert seg.tick(1.13) == [] and seg.tick(1.21) == [] and seg.tick(1.29) == [] and seg.tick(1.37) == []
    assert seg.tick(1.45) == [] and seg.tick(1.52)[0].reason == IDLE


def test_max_length_starts_new_clip_before_the_frame() -> None:
    seg = ClipSegmenter(ClipConfig(max_clip_frames=3, min_clip_frames=1))
    assert [seg.on_frame(i) for i in range(3)] == [[FRAME]] * 3
    events = seg.on_frame(3)
    assert events[1] == FRAME and events[0].reason == MAX_LENGTH and events[0].frames == 3
    assert seg.open_frames == 1


def test_clip_end_waits_for_late_frames_by_stamp() -> None:
    """A clip end stamped with the last frame's stamp waits for that frame; later frames start a new clip."""
    seg = ClipSegmenter(ClipConfig(end_grace_s=0.5, stall_s=10.0))
    seg.on_frame(0.0, stamp=10.0)
    seg.on_frame(0.1, stamp=10.1)
    assert seg.on_clip_end(0.15, "a", stamp=10.2) == []  # frame 10.2 not here yet
    events = seg.on_frame(0.2, stamp=10.2)
    assert events[0] == FRAME and events[1].clip_id == "a" and events[1].frames == 3
    # the next clip's first frame arrives before the clip end of a clip whose last frame was lost
    seg.on_frame(1.0, stamp=11.0)
    assert seg.on_clip_end(1.1, "b", stamp=11.1) == []
    events = seg.on_frame(1.2, stamp=11.2)  # stamped after the end: belongs to the next clip
    assert _ends(events)[0].clip_id == "b" and _ends(events)[0].frames == 1 and events[-1] == FRAME
    # grace runs out: the clip is closed under its own id
    assert seg.on_clip_end(1.3, "c", stamp=11.5) == []
    assert seg.tick(1.7) == []
    (end,) = seg.tick(1.81)
    assert (end.clip_id, end.frames) == ("c", 1)


def test_clip_end_with_unknown_stamp_or_older_stamp_closes_at_once() -> None:
    seg = ClipSegmenter(ClipConfig())
    seg.on_frame(0.0, stamp=5.0)
    assert seg.on_clip_end(0.1, "a", stamp=4.0)[0].frames == 1
    seg.on_frame(0.2, stamp=6.0)
    assert seg.on_clip_end(0.3, "b")[0].frames == 1


def test_second_clip_end_flushes_a_pending_one() -> None:
    seg = ClipSegmenter(ClipConfig())
    seg.on_frame(0.0, stamp=1.0)
    assert seg.on_clip_end(0.1, "a", stamp=2.0) == []
    ends = seg.on_clip_end(0.2, "b")
    assert [(e.clip_id, e.frames) for e in ends] == [("a", 1), ("b", 0)]


# ------------------------------------------------------------------------------------- pipeline


@dataclass
class _Tr:
    text: str
    confidence: float
    ungrounded: str = ""


def _extract(frames: np.ndarray) -> np.ndarray:
    """Feature = mean pixel value of each frame (D = 1)."""
    return frames.reshape(len(frames), -1).mean(axis=1, keepdims=True).astype(np.float32)


def _translate(feats: np.ndarray, frames: int) -> _Tr:
    assert frames >= len(feats)
    return _Tr(f"n{len(feats)} sum{int(feats.sum())}", 0.5)


class _Collect:
    def __init__(self) -> None:
        self.results: list[ClipResult] = []
        self.cond = threading.Condition()

    def __call__(self, r: ClipResult) -> None:
        with self.cond:
            self.results.append(r)
            self.cond.notify_all()

    def wait(self, n: int, timeout: float = 10.0) -> list[ClipResult]:
        with self.cond:
            assert self.cond.wait_for(lambda: len(self.results) >= n, timeout), self.results
            return list(self.results)


def _frame(v: int, shape: tuple[int, int] = (4, 4)) -> np.ndarray:
    return np.full((*shape, 3), v, np.uint8)


def test_pipeline_translates_each_clip_in_order_with_mixed_sizes() -> None:
    got = _Collect()
    batches: list[int] = []

    def extract(frames: np.ndarray) -> np.ndarray:
        batches.append(len(frames))
        return _extract(frames)

    pipe = FeaturePipeline(extract, _translate, ClipConfig(feature_batch=4, min_clip_frames=2), got)
    try:
        for v in range(1, 11):
            assert pipe.put_frame(_frame(v, (4, 4) if v % 3 else (6, 2)))
        pipe.put_end(ClipEnd("a", CLIP_END, 0.0, 10))
        for v in (100, 100, 100):
            pipe.put_frame(_frame(v))
        pipe.put_end(ClipEnd("b", IDLE, 0.0, 3))
        a, b = got.wait(2)
    finally:
        pipe.close()
    assert (a.clip_id, a.outcome, a.frames, a.command) == ("a", OK_RESULT, 10, "n10 sum55")
    assert (b.clip_id, b.reason, b.command, b.confidence) == ("b", IDLE, "n3 sum300", 0.5)
    assert max(batches) <= 4 and sum(batches) == 13
    st = pipe.snapshot()
    assert (st.received, st.processed, st.dropped, st.clips, st.queued) == (13, 13, 0, 2, 0)
    assert a.latency_s >= 0


def test_pipeline_resets_per_clip_state_between_clips() -> None:
    """A stateful extractor (the hand tracker's) sees each clip start fresh: ``on_clip_end`` runs
    after a clip's last frames and before the next clip's first."""
    got = _Collect()
    log: list[str] = []

    def extract(frames: np.ndarray) -> np.ndarray:
        log.extend(f"f{int(f[0, 0, 0])}" for f in frames)
        return _extract(frames)

    pipe = FeaturePipeline(
        extract, _translate, ClipConfig(feature_batch=2, min_clip_frames=1), got, on_clip_end=lambda: log.append("|")
    )
    try:
        for v in (1, 2, 3):
            pipe.put_frame(_frame(v))
        pipe.put_end(ClipEnd("a", CLIP_END, 0.0, 3))
        pipe.put_frame(_frame(4))
        pipe.put_end(ClipEnd("b", CLIP_END, 0.0, 1))
        got.wait(2)
    finally:
        pipe.close()
    assert log == ["f1", "f2", "f3", "|", "f4", "|"]


def test_pipeline_reports_empty_and_too_short() -> None:
    got = _Collect()
    pipe = FeaturePipeline(_extract, _translate, ClipConfig(min_clip_frames=3), got)
    try:
        pipe.put_end(ClipEnd("none", CLIP_END, 0.0, 0))
        pipe.put_frame(_frame(1))
        pipe.note_bad()
        pipe.note_lost(2)
        pipe.put_end(ClipEnd("short", CLIP_END, 0.0, 1))
        empty, short = got.wait(2)
    finally:
        pipe.close()
    assert (empty.outcome, empty.frames, empty.command) == (EMPTY, 0, "")
    assert (short.outcome, short.frames, short.bad_frames, short.lost) == (TOO_SHORT, 1, 1, 2)
    assert (pipe.snapshot().lost, empty.lost) == (2, 0)


def test_pipeline_drops_when_queue_full_and_counts_per_clip() -> None:
    got = _Collect()
    gate = threading.Event()

    def slow_extract(frames: np.ndarray) -> np.ndarray:
        gate.wait(10)
        return _extract(frames)

    counts: list[int] = []

    def translate(feats: np.ndarray, frames: int) -> _Tr:
        counts.append(frames)
        return _translate(feats, frames)

    pipe = FeaturePipeline(slow_extract, translate, ClipConfig(queue_frames=5, feature_batch=1, min_clip_frames=1), got)
    try:
        accepted = [pipe.put_frame(_frame(1)) for _ in range(20)]
        # the worker holds at most one frame while blocked; the queue holds 5 more at most
        assert 5 <= sum(accepted) <= 6
        pipe.put_end(ClipEnd("flood", CLIP_END, 0.0, 20))
        gate.set()
        (r,) = got.wait(1)
        assert r.frames == sum(accepted) and r.dropped == 20 - sum(accepted) and r.outcome == OK_RESULT
        assert counts == [20]  # the clip lasted 20 frames, the dropped ones included
        pipe.put_frame(_frame(2))
        pipe.put_end(ClipEnd("next", CLIP_END, 0.0, 1))
        assert got.wait(2)[1].dropped == 0  # drops are counted for the clip they happened in
    finally:
        pipe.close()
    assert pipe.snapshot().dropped == 20 - sum(accepted)


def test_pipeline_survives_model_failures() -> None:
    got = _Collect()

    def extract(frames: np.ndarray) -> np.ndarray:
        if (frames == 13).any():
            raise RuntimeError("boom")
        return _extract(frames)

    def translate(feats: np.ndarray, frames: int) -> _Tr:
        if len(feats) == 7:
            raise ValueError("bad clip")
        return _translate(feats, frames)

    pipe = FeaturePipeline(extract, translate, ClipConfig(min_clip_frames=1, feature_batch=2), got)
    try:
        for v in (1, 13, 2):
            pipe.put_frame(_frame(v))
        pipe.put_end(ClipEnd("x", CLIP_END, 0.0, 3))
        for _ in range(7):
            pipe.put_frame(_frame(1))
        pipe.put_end(ClipEnd("y", CLIP_END, 0.0, 7))
        pipe.put_frame(_frame(3))
        pipe.put_end(ClipEnd("z", CLIP_END, 0.0, 1))
        x, y, z = got.wait(3)
    finally:
        pipe.close()
    assert x.outcome == FAILED and "feature extraction failed: RuntimeError: boom" in x.error
    assert y.outcome == FAILED and "translation failed: ValueError: bad clip" in y.error
    assert z.outcome == OK_RESULT and z.command == "n1 sum3"


def test_pipeline_rejects_wrong_feature_shapes() -> None:
    got = _Collect()
    pipe = FeaturePipeline(lambda f: np.zeros((1, 3), np.float32), _translate, ClipConfig(min_clip_frames=1), got)
    try:
        pipe.put_frame(_frame(1))
        pipe.put_frame(_frame(1))
        pipe.put_end(ClipEnd("w", CLIP_END, 0.0, 2))
        (r,) = got.wait(1)
    finally:
        pipe.close()
    assert r.outcome == FAILED and "shape (1, 3) for 2 frames" in r.error


def test_pipeline_latency_uses_the_clock() -> None:
    got = _Collect()
    now = [100.0]

    def extract(frames: np.ndarray) -> np.ndarray:
        now[0] += 0.25
        return _extract(frames)

    pipe = FeaturePipeline(extract, _translate, ClipConfig(min_clip_frames=1), got, clock=lambda: now[0])
    try:
        pipe.put_frame(_frame(1))
        pipe.put_end(ClipEnd("t", CLIP_END, 100.0, 1))
        (r,) = got.wait(1)
    finally:
        pipe.close()
    assert r.latency_s == pytest.approx(0.25)
    assert pipe.snapshot().extract_s == pytest.approx(0.25)
    d = describe(r)
    assert d["latency_ms"] == "250.0" and d["clip"] == "t" and d["command"] == "n1 sum1"


def test_the_respell_parameter_chooses_the_folders_spelling_or_the_decoders(tmp_path) -> None:
    """``respell`` (default true) keeps the model folder's ``spellings.json`` table; false
    publishes the decoder's own spelling."""
    import json

    from v2c_translator.inference import SPELLINGS, Translator
    from v2c_translator.node import TranslatorConfig, load_translator

    d = tmp_path / "m"
    own = Translator.create_untrained(d, hidden=16)
    clip = np.random.default_rng(1).random((10, own.feature_dim), dtype=np.float32)
    decoded = own.translate_features(clip).text
    (d / SPELLINGS).write_text(json.dumps({"respell": {decoded: "lefthand take milk box"}}))
    assert load_translator(TranslatorConfig(model_dir=str(d))).translate_features(clip).text == "lefthand take milk box"
    assert load_translator(TranslatorConfig(model_dir=str(d), respell=False)).translate_features(clip).text == decoded
