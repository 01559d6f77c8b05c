"""v2c-translate on a whole video or frames folder reads the clip as the node and v2c-features do:
the sampled frames through the CNN, the hand window tracked over every frame."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from v2c_translator import translate_cli
from v2c_translator.dataset.loader import ClipError, read_clip_frames, sample_uniform
from v2c_translator.hand_crop import hand_boxes
from v2c_translator.inference import Translator

N = 30


def reaching_arm(count: int = 48) -> np.ndarray:
    """``(count, 120, 160, 3)`` uint8 RGB: a still scene and an arm reaching down to the right,
    faster than the sampled frames can follow."""
    rng = np.random.default_rng(3)
    frames = np.repeat(rng.integers(0, 255, (1, 120, 160, 3), dtype=np.uint8), count, axis=0)
    for i, f in enumerate(frames):
        f[: 20 + 2 * i, 20 + 2 * i : 30 + 2 * i] = 250
    return frames


def write_folder(folder: Path, frames: np.ndarray) -> Path:
    folder.mkdir()
    for j, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{j:06d}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    return folder


def write_video(path: Path, frames: np.ndarray, fps: float = 15) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (frames.shape[2], frames.shape[1]))
    for f in frames:
        writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def test_a_folder_and_a_video_give_the_sampled_frames_and_windows_tracked_over_every_frame(tmp_path) -> None:
    frames = reaching_arm()
    picked = sample_uniform(len(frames), N)
    video = write_video(tmp_path / "clip.avi", frames)
    decoded = read_clip_frames(video, 0, len(frames) - 1)  # MJPG is lossy: what a reader of the video sees
    for path, truth in ((write_folder(tmp_path / "clip", frames), frames), (video, decoded)):
        got, count, boxes = translate_cli.read_sampled_frames(path, N, track=True)
        assert count == len(frames) and np.array_equal(got, truth[picked])
        assert np.array_equal(boxes, hand_boxes(truth)[picked])
        # what tracking the sampled frames alone gives instead (the bug this reader fixes)
        assert not np.array_equal(boxes, hand_boxes(truth[picked]))
        untracked, count, none = translate_cli.read_sampled_frames(path, N)
        assert none is None and count == len(frames) and np.array_equal(untracked, got)
    short, count, boxes = translate_cli.read_sampled_frames(tmp_path / "clip", 60, track=True)
    assert count == len(frames) == len(short) and np.array_equal(boxes, hand_boxes(frames))


def test_v2c_translate_gives_a_hand_model_the_command_of_the_whole_clip(tmp_path, capsys) -> None:
    """The features, command and confidence of a frames folder are those of the clip held whole."""
    model = tmp_path / "m"
    tr = Translator.create_untrained(model, extractor="efficientnet-lite0-grid3-hand", arch="cellattention", hidden=32)
    frames = reaching_arm()
    whole = tr.translate_frames(frames)
    folder = write_folder(tmp_path / "clip", frames)
    [(clip, feats, count, fps, truth)] = translate_cli.iter_clips(folder, tr)
    assert (clip, count, fps, truth) == ("clip", len(frames), None, None)
    np.testing.assert_allclose(feats, tr.clip_features(frames), atol=1e-5)
    sampled_alone = tr.clip_features(frames[sample_uniform(len(frames), N)])
    assert not np.allclose(feats, sampled_alone, atol=1e-3)  # the hand cells differ
    js = tmp_path / "out.json"
    assert translate_cli.main([str(folder), "--model", str(model), "--json", str(js), "--threads", "2"]) == 0
    clip, text, confidence = capsys.readouterr().out.strip().split("\t")
    assert (clip, text) == ("clip", whole.text) and float(confidence) == pytest.approx(whole.confidence, abs=1e-3)
    [record] = json.loads(js.read_text())
    assert record == {"clip": "clip", "command": whole.text, "confidence": pytest.approx(whole.confidence, abs=1e-4)}


def test_frames_of_different_sizes_are_a_clear_error(tmp_path, capsys) -> None:
    folder = write_folder(tmp_path / "clip", reaching_arm(8))
    cv2.imwrite(str(folder / "000009.png"), np.zeros((60, 80, 3), np.uint8))
    for track in (True, False):
        with pytest.raises(ClipError, match="differ in size"):
            translate_cli.read_sampled_frames(folder, N, track=track)
    with pytest.raises(ClipError, match="no frame images"):
        translate_cli.read_sampled_frames(write_folder(tmp_path / "empty", reaching_arm(0)), N)
    Translator.create_untrained(tmp_path / "m", hidden=32)
    assert translate_cli.main([str(folder), "--model", str(tmp_path / "m")]) == 1
    err = capsys.readouterr().err
    assert "differ in size" in err and err.count("\n") == 1


def test_a_duration_model_reads_a_video_at_the_rate_the_video_records(tmp_path, capsys) -> None:
    """A video's own frame rate reaches the model (a 30 fps clip of 48 frames is 24 frames of its
    15 fps corpus); a frames folder has none unless ``--fps`` gives it; ``--fps`` overrides."""
    model = tmp_path / "m"
    tr = Translator.create_untrained(model, arch="cellattention", extractor="efficientnet-lite0-grid3", hidden=32,
                                     duration=True, fps=15)  # fmt: skip
    frames = reaching_arm()
    video = write_video(tmp_path / "clip.avi", frames, fps=30)
    folder = write_folder(tmp_path / "clip", frames)
    assert translate_cli.video_fps(video) == pytest.approx(30.0) and translate_cli.video_fps(folder) is None
    [(_, feats, count, fps, _)] = translate_cli.iter_clips(video, tr)
    assert count == 48 and fps == pytest.approx(30.0)
    expected = tr.translate_features(feats, length=48, fps=30.0)
    assert translate_cli.main([str(video), "--model", str(model)]) == 0
    assert capsys.readouterr().out.split("\t")[1:] == [expected.text, f"{expected.confidence:.3f}\n"]
    [(_, folder_feats, _, none, _)] = translate_cli.iter_clips(folder, tr)
    assert none is None
    for argv, rate in (([], None), (["--fps", "30"], 30.0), (["--fps", "7.5"], 7.5)):
        assert translate_cli.main([str(folder), "--model", str(model), *argv]) == 0
        want = tr.translate_features(folder_feats, length=48, fps=rate)
        assert capsys.readouterr().out.split("\t")[1:] == [want.text, f"{want.confidence:.3f}\n"]
    with pytest.raises(SystemExit):
        translate_cli.main([str(folder), "--model", str(model), "--fps", "0"])
    assert "--fps must be a positive frame rate" in capsys.readouterr().err
