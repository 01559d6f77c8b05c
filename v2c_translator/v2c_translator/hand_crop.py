"""Where the demonstrating hand is, from motion alone: a square crop window per frame.

A 3×3 grid of a whole 320×240 frame leaves a held or reached object ~10 px wide in the CNN's
last map, too little to name it. The hand is what moves, and it is the lowest part of what moves
(the person faces the camera across the table, arms reaching down and forward), so the window is
centred on the lowest quarter of the pixels that changed since the previous frame, smoothed over
time and held still while nothing moves. The crop then goes through the CNN at its own small input
size (:mod:`v2c_translator.features`, ``-hand`` extractors).

The tracker sees every frame of a clip in order (the translator node's stream, or all decoded
frames of a cached clip) and is reset between clips, so training and the node crop alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class HandCropConfig:
    """Motion-based hand window.

    Attributes:
        side: window side as a fraction of the frame height (104 px of 240).
        downsample: frames are compared at 1/downsample of their size (px per compared pixel).
        threshold: grey-level change (0–255) that counts a compared pixel as moving.
        min_pixels: fewest moving compared pixels that move the window.
        low_quantile: the window centres on the moving pixels below this quantile of their
            image rows (the hand end of a moving arm).
        smoothing: weight of the previous centre in each update (0: jump to the new one).
    """

    side: float = 104 / 240
    downsample: int = 4
    threshold: int = 12
    min_pixels: int = 6
    low_quantile: float = 0.75
    smoothing: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.side <= 1.0:
            raise ValueError(f"side must be in (0, 1], got {self.side}")
        if self.downsample < 1 or self.min_pixels < 1 or not 0 <= self.threshold < 255:
            raise ValueError("downsample and min_pixels must be >= 1, threshold in [0, 255)")
        if not 0.0 <= self.low_quantile < 1.0 or not 0.0 <= self.smoothing < 1.0:
            raise ValueError("low_quantile and smoothing must be in [0, 1)")


class HandTracker:
    """Frame by frame: the hand window ``(x0, y0, side)`` in px of each frame (see the module doc).

    The first frame of a clip (after :meth:`reset`, or a change of frame size) gets the window at
    the frame's centre.
    """

    def __init__(self, config: HandCropConfig | None = None):
        self.config = config or HandCropConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame and the centre (call between clips)."""
        self._prev: np.ndarray | None = None
        self._centre: np.ndarray | None = None
        self._shape: tuple[int, int] | None = None

    def update(self, frame: np.ndarray) -> tuple[int, int, int]:
        """The window of ``frame`` ``(H, W, 3)`` uint8 RGB: top-left corner and side, px, inside the frame."""
        c = self.config
        h, w = frame.shape[:2]
        if self._shape != (h, w):
            self.reset()
            self._shape = (h, w)
            self._centre = np.array([w / 2.0, h / 2.0])
        k = c.downsample
        grey = cv2.resize(
            cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), (max(1, w // k), max(1, h // k)), interpolation=cv2.INTER_AREA
        ).astype(np.int16)
        if self._prev is not None:
            rows, cols = np.nonzero(np.abs(grey - self._prev) > c.threshold)
            if len(rows) >= c.min_pixels:
                low = rows >= np.quantile(rows, c.low_quantile)
                seen = (np.array([cols[low].mean(), rows[low].mean()]) + 0.5) * k
                self._centre = c.smoothing * self._centre + (1.0 - c.smoothing) * seen
        self._prev = grey
        side = max(1, min(h, w, round(c.side * h)))
        x0 = int(np.clip(round(self._centre[0] - side / 2), 0, w - side))
        y0 = int(np.clip(round(self._centre[1] - side / 2), 0, h - side))
        return x0, y0, side

    def boxes(self, frames: np.ndarray) -> np.ndarray:
        """:meth:`update` over ``(T, H, W, 3)`` frames in order → ``(T, 3)`` int windows."""
        return np.array([self.update(f) for f in frames], dtype=np.int64).reshape(-1, 3)


def hand_boxes(frames: np.ndarray, config: HandCropConfig | None = None) -> np.ndarray:
    """The windows ``(T, 3)`` (x0, y0, side; px) of one whole clip's frames, from a fresh tracker."""
    return HandTracker(config).boxes(frames)


def crop(frames: np.ndarray, boxes: np.ndarray, size: int) -> np.ndarray:
    """Each frame's window, resized to ``size``×``size``: ``(T, H, W, 3)`` + ``(T, 3)`` → ``(T, size, size, 3)`` uint8."""
    out = np.empty((len(frames), size, size, 3), dtype=np.uint8)
    for i, (f, (x0, y0, s)) in enumerate(zip(frames, boxes, strict=True)):
        window = f[y0 : y0 + s, x0 : x0 + s]
        out[i] = window if s == size else cv2.resize(window, (size, size), interpolation=cv2.INTER_AREA)
    return out
