"""The motion-based hand window: it follows the lowest part of what moves and holds still otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from v2c_translator.hand_crop import HandCropConfig, HandTracker, crop, hand_boxes

H, W = 240, 320


def arm_frames(tips: list[tuple[int, int]]) -> np.ndarray:
    """A grey background with a bright vertical 'arm' from the top edge down to each tip (x, y) px."""
    frames = np.full((len(tips), H, W, 3), 90, np.uint8)
    for f, (x, y) in zip(frames, tips, strict=True):
        f[: y + 1, x - 6 : x + 7] = 230
    return frames


def inside(box: np.ndarray, x: int, y: int) -> bool:
    x0, y0, s = box
    return x0 <= x < x0 + s and y0 <= y < y0 + s


def test_the_window_follows_the_moving_hand_end_and_holds_while_nothing_moves() -> None:
    tips = [(60 + 12 * i, 60 + 9 * i) for i in range(12)] + [(192, 159)] * 6  # reach, then rest
    boxes = hand_boxes(arm_frames(tips))
    side = round(HandCropConfig().side * H)
    assert boxes.shape == (18, 3) and (boxes[:, 2] == side).all()
    assert tuple(boxes[0]) == ((W - side) // 2, (H - side) // 2, side)  # nothing seen yet: the centre
    assert all(inside(b, *t) for b, t in zip(boxes[6:12], tips[6:12], strict=True))  # smoothing: a few frames late
    assert (boxes[12:] == boxes[12]).all() and inside(boxes[-1], *tips[-1])  # the hand stopped: so does the window
    assert (boxes[:, :2] >= 0).all() and (boxes[:, 0] + side <= W).all() and (boxes[:, 1] + side <= H).all()


def test_the_window_stays_inside_the_frame_and_a_reset_or_new_size_starts_over() -> None:
    tracker = HandTracker()
    for f in arm_frames([(315, 230), (316, 236), (317, 239)]):  # the hand at the frame's corner
        x0, y0, s = tracker.update(f)
    assert (x0 + s, y0 + s) == (W, H)
    tracker.reset()
    assert tracker.update(arm_frames([(20, 20)])[0])[:2] == ((W - s) // 2, (H - s) // 2)
    small = np.zeros((60, 80, 3), np.uint8)
    assert tracker.update(small) == (40 - 13, 30 - 13, 26)  # another size: a new clip, centred


def test_one_tracker_over_pieces_equals_one_over_the_whole_clip() -> None:
    frames = arm_frames([(100 + 5 * i, 80 + 4 * i) for i in range(10)])
    tracker = HandTracker()
    pieces = np.concatenate([tracker.boxes(frames[:3]), tracker.boxes(frames[3:4]), tracker.boxes(frames[4:])])
    assert np.array_equal(pieces, hand_boxes(frames))


def test_crop_cuts_and_resizes_each_window() -> None:
    frames = np.arange(2 * 8 * 8 * 3, dtype=np.uint8).reshape(2, 8, 8, 3)
    out = crop(frames, np.array([[0, 0, 4], [4, 2, 4]]), 4)
    assert out.shape == (2, 4, 4, 3) and np.array_equal(out[1], frames[1, 2:6, 4:8])
    assert crop(frames, np.array([[0, 0, 8], [0, 0, 8]]), 2).shape == (2, 2, 2, 3)


@pytest.mark.parametrize(
    "bad",
    [{"side": 0.0}, {"side": 1.5}, {"downsample": 0}, {"threshold": 255}, {"low_quantile": 1.0}, {"smoothing": -0.1}],
)
def test_bad_config_raises(bad: dict) -> None:
    with pytest.raises(ValueError):
        HandCropConfig(**bad)
