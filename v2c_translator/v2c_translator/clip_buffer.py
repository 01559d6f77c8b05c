"""Pure core of the translator node: frame conversion, clip segmentation and a feature pipeline.

Nothing here imports rclpy. The node converts each sensor_msgs/Image to an array with
:func:`v2c_common.image.image_to_numpy`, turns it into an RGB frame with :func:`to_rgb8`, asks a
:class:`ClipSegmenter` where clips begin and end, and feeds frames and clip ends, in that order,
to a :class:`FeaturePipeline`. The pipeline's worker thread computes CNN features in batches as
frames arrive, so that when a clip ends only the last batch and the decoding are left; it hands
a :class:`ClipResult` per clip to a callback.

Times are seconds on a monotonic clock (``time.monotonic`` unless a test passes another);
``stamp`` values are the frames' header stamps in seconds (0 = unknown).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

# ----------------------------------------------------------------------------------------------
# frames


class FrameError(ValueError):
    """An image that cannot become an RGB frame; the message says why."""


def to_rgb8(arr: np.ndarray, encoding: str) -> np.ndarray:
    """An (H, W, 3) uint8 RGB frame from an array decoded from an Image of ``encoding``.

    Colour encodings keep their colours (``bgr8``/``bgra8`` are reordered, alpha is dropped);
    ``mono8`` is repeated over three channels; single-channel depth or label images
    (``32FC1``, ``16UC1``, ``32SC1``) are scaled min–max to 0..255 grey (non-finite values → 0).

    Args:
        arr: (H, W) or (H, W, C) as :func:`v2c_common.image.image_to_numpy` returns it.
        encoding: the Image's encoding.

    Raises:
        FrameError: an encoding or shape this function does not know.
    """
    if encoding == "rgb8":
        out = arr
    elif encoding == "bgr8":
        out = arr[:, :, ::-1]
    elif encoding == "rgba8":
        out = arr[:, :, :3]
    elif encoding == "bgra8":
        out = arr[:, :, 2::-1]
    elif encoding == "mono8":
        out = np.repeat(arr.reshape(arr.shape[0], arr.shape[1], 1), 3, axis=2)
    elif encoding in ("32FC1", "16UC1", "32SC1"):
        v = arr.astype(np.float64)
        finite = np.isfinite(v)
        if not finite.any():
            grey = np.zeros(v.shape, np.uint8)
        else:
            lo, hi = float(v[finite].min()), float(v[finite].max())
            scaled = (v - lo) * (255.0 / (hi - lo)) if hi > lo else np.zeros_like(v)
            grey = np.where(finite, scaled, 0.0).round().astype(np.uint8)
        out = np.repeat(grey[:, :, None], 3, axis=2)
    else:
        raise FrameError(f"encoding {encoding!r} cannot be turned into an RGB frame")
    if out.ndim != 3 or out.shape[2] != 3 or out.dtype != np.uint8:
        raise FrameError(f"{encoding} image of shape {arr.shape} and dtype {arr.dtype} is not a colour frame")
    return np.ascontiguousarray(out)


# ----------------------------------------------------------------------------------------------
# configuration


@dataclass(frozen=True)
class ClipConfig:
    """How frames are grouped into clips and how features are computed.

    Attributes:
        idle_gap_s: a clip ends when no frame arrived for this long (s).
        max_clip_frames: a clip ends when it holds this many frames (received, dropped included).
        min_clip_frames: clips with fewer frames with features are reported as too short, not translated.
        feature_batch: at most this many frames per CNN call.
        queue_frames: at most this many frames wait for the CNN; more are dropped and counted.
        end_grace_s: after a clip end stamped later than the newest frame, wait this long (s) for
            the clip's last frames (they travel on another topic and may arrive after it).
        stall_s: a :meth:`ClipSegmenter.tick` this much later (s) than the one before means the
            caller was stalled (frames may still wait in its queue): no idle gap is judged on it.
    """

    idle_gap_s: float = 0.5
    max_clip_frames: int = 450
    min_clip_frames: int = 5
    feature_batch: int = 8
    queue_frames: int = 64
    end_grace_s: float = 0.5
    stall_s: float = 0.1

    def __post_init__(self) -> None:
        checks = (
            (self.idle_gap_s > 0, "idle_gap_s must be > 0"),
            (self.max_clip_frames >= 1, "max_clip_frames must be >= 1"),
            (1 <= self.min_clip_frames <= self.max_clip_frames, "min_clip_frames must be in 1..max_clip_frames"),
            (self.feature_batch >= 1, "feature_batch must be >= 1"),
            (self.queue_frames >= 1, "queue_frames must be >= 1"),
            (self.end_grace_s >= 0, "end_grace_s must be >= 0"),
            (self.stall_s > 0, "stall_s must be > 0"),
        )
        for ok, why in checks:
            if not ok:
                raise ValueError(f"ClipConfig: {why}")


# ----------------------------------------------------------------------------------------------
# segmentation


CLIP_END, IDLE, MAX_LENGTH = "clip_end", "idle", "max_length"
"""Why a clip ended: an explicit ``/v2c/clip_end``, an idle gap, or the maximum length."""

FRAME = "frame"
"""Marker in :meth:`ClipSegmenter.on_frame`'s result: where the new frame goes in the sequence."""


@dataclass(frozen=True)
class ClipEnd:
    """A clip boundary decided by the segmenter.

    Attributes:
        clip_id: the id from ``/v2c/clip_end``, or ``clip-<n>`` for clips ended by idle gap or length.
        reason: :data:`CLIP_END`, :data:`IDLE` or :data:`MAX_LENGTH`.
        t_end: when the end was known (s, monotonic clock): latency is measured from here.
        frames: frames the segmenter counted in the clip (received, dropped ones included).
    """

    clip_id: str
    reason: str
    t_end: float
    frames: int


@dataclass
class _Pending:
    clip_id: str
    stamp: float
    deadline: float


class ClipSegmenter:
    """Decides where clips begin and end. Not thread-safe: call it from one thread.

    Args:
        config: the idle gap, maximum length and end grace.
    """

    def __init__(self, config: ClipConfig):
        self.config = config
        self._frames = 0
        self._last_time = 0.0
        self._last_stamp = 0.0
        self._pending: _Pending | None = None
        self._auto = 0
        self._last_tick: float | None = None

    @property
    def open_frames(self) -> int:
        """Frames in the clip being received."""
        return self._frames

    def _auto_id(self) -> str:
        self._auto += 1
        return f"clip-{self._auto}"

    def _close(self, clip_id: str, reason: str, now: float) -> ClipEnd:
        end = ClipEnd(clip_id, reason, now, self._frames)
        self._frames = 0
        self._pending = None
        return end

    def on_frame(self, now: float, stamp: float = 0.0) -> list[ClipEnd | str]:
        """A frame arrived at ``now`` with header stamp ``stamp`` (s, 0 = unknown).

        Returns:
            The sequence to feed the pipeline: :data:`FRAME` (this frame) and any clip ends, in
            order, e.g. ``[ClipEnd(...), FRAME]`` when this frame starts a new clip.
        """
        out: list[ClipEnd | str] = []
        pend = self._pending
        if pend is not None and stamp > pend.stamp:
            out.append(self._close(pend.clip_id, CLIP_END, now))
        elif self._frames >= self.config.max_clip_frames:
            out.append(
                self._close(pend.clip_id, CLIP_END, now) if pend else self._close(self._auto_id(), MAX_LENGTH, now)
            )
        self._frames += 1
        self._last_time, self._last_stamp = now, max(self._last_stamp, stamp)
        out.append(FRAME)
        pend = self._pending
        if pend is not None and stamp >= pend.stamp:
            out.append(self._close(pend.clip_id, CLIP_END, now))
        return out

    def on_clip_end(self, now: float, clip_id: str, stamp: float = 0.0) -> list[ClipEnd]:
        """``/v2c/clip_end`` arrived at ``now``; ``stamp`` is its header stamp (s), the stamp of the
        clip's last frame when the sender knows it (0 = unknown).

        A clip end stamped later than the newest frame waits up to ``end_grace_s`` for that frame.
        A clip end with no frames gives an empty clip (``frames == 0``), which the pipeline reports.
        """
        out: list[ClipEnd] = []
        if self._pending is not None:  # a second end before the first one's frames came
            out.append(self._close(self._pending.clip_id, CLIP_END, now))
        if self._frames and stamp > 0 and stamp > self._last_stamp:
            self._pending = _Pending(clip_id, stamp, now + self.config.end_grace_s)
            return out
        out.append(self._close(clip_id, CLIP_END, now))
        return out

    def tick(self, now: float) -> list[ClipEnd]:
        """Time passed: ends a clip whose grace ran out or that has been idle for ``idle_gap_s``.

        Call it regularly (much more often than ``stall_s``); a tick after a longer pause decides nothing.
        """
        stalled = self._last_tick is not None and now - self._last_tick > self.config.stall_s
        self._last_tick = now
        if stalled:
            return []
        pend = self._pending
        if pend is not None and now >= pend.deadline:
            return [self._close(pend.clip_id, CLIP_END, now)]
        if pend is None and self._frames and now - self._last_time >= self.config.idle_gap_s:
            return [self._close(self._auto_id(), IDLE, now)]
        return []


# ----------------------------------------------------------------------------------------------
# feature pipeline


class TranslationLike(Protocol):
    """What :meth:`v2c_translator.inference.Translator.translate_features` returns."""

    text: str
    confidence: float
    ungrounded: str


OK_RESULT, TOO_SHORT, EMPTY, FAILED = "translated", "too_short", "empty", "error"
""":attr:`ClipResult.outcome` values."""


@dataclass(frozen=True)
class ClipResult:
    """What became of one clip.

    Attributes:
        clip_id: the clip's id.
        outcome: :data:`OK_RESULT`, :data:`TOO_SHORT`, :data:`EMPTY` or :data:`FAILED`.
        reason: why the clip ended (:data:`CLIP_END`, :data:`IDLE`, :data:`MAX_LENGTH`).
        frames: frames with features (the ones the translation saw).
        dropped: frames of this clip dropped because the queue was full.
        bad_frames: images of this clip that could not be converted.
        lost: frames lost on the way while this clip was open (DDS message-lost events).
        latency_s: clip end → result ready (s).
        command: the decoded command ("" unless translated).
        confidence: the decoder's confidence in 0..1 (0 unless translated).
        error: what went wrong ("" unless failed).
        ungrounded: the decoder's own command when grounding in the robot's view replaced it
            (:mod:`v2c_translator.grounding`), else "".
    """

    clip_id: str
    outcome: str
    reason: str
    frames: int
    dropped: int
    bad_frames: int
    lost: int
    latency_s: float
    command: str = ""
    confidence: float = 0.0
    error: str = ""
    ungrounded: str = ""


@dataclass
class PipelineStats:
    """Counters since start (frames)."""

    received: int = 0
    dropped: int = 0
    lost: int = 0
    """Frames lost before they reached the node (reported by DDS)."""
    bad: int = 0
    processed: int = 0
    clips: int = 0
    queued: int = 0
    extract_s: float = 0.0
    """Total time spent in the CNN (s)."""


@dataclass
class _EndItem:
    end: ClipEnd
    dropped: int
    bad: int
    lost: int


@dataclass
class _Clip:
    features: list[np.ndarray] = field(default_factory=list)
    frames: int = 0
    error: str = ""


class FeaturePipeline:
    """A worker thread that computes features as frames arrive and translates each clip at its end.

    ``put_frame``/``put_end``/``note_bad`` never block (they are called from ROS callbacks).
    Frames beyond ``config.queue_frames`` waiting for the CNN are dropped and counted; clip ends
    are never dropped. Results are handed to ``on_result`` from the worker thread, in clip order.

    Args:
        extract: frames (T, H, W, 3) uint8 RGB → features (T, D) float32.
        translate: features (T, D) of a whole clip and its frame count (T and the frames dropped
            from it, as the segmenter counted them) → an object with ``text`` and ``confidence``.
        config: batch size, queue bound and minimum clip length.
        on_result: receives each :class:`ClipResult`.
        clock: monotonic time in seconds.
        on_clip_end: called on the worker thread after each clip, before the next clip's frames
            reach ``extract`` (e.g. :meth:`v2c_translator.features.FeatureStream.reset`).
    """

    def __init__(
        self,
        extract: Callable[[np.ndarray], np.ndarray],
        translate: Callable[[np.ndarray, int], TranslationLike],
        config: ClipConfig,
        on_result: Callable[[ClipResult], None],
        clock: Callable[[], float] = time.monotonic,
        on_clip_end: Callable[[], None] | None = None,
    ):
        self._extract, self._translate = extract, translate
        self._on_clip_end = on_clip_end
        self.config = config
        self._on_result = on_result
        self._clock = clock
        self._queue: deque[np.ndarray | _EndItem] = deque()
        self._cond = threading.Condition()
        self._queued_frames = 0
        self._clip_dropped = 0
        self._clip_bad = 0
        self._clip_lost = 0
        self._closed = False
        self._busy = False
        self.stats = PipelineStats()
        self._thread = threading.Thread(target=self._run, name="v2c-features", daemon=True)
        self._thread.start()

    # producer side -----------------------------------------------------------------------------

    def put_frame(self, frame: np.ndarray) -> bool:
        """Queue an (H, W, 3) uint8 RGB frame; False (and counted) if the queue is full."""
        with self._cond:
            self.stats.received += 1
            if self._queued_frames >= self.config.queue_frames:
                self.stats.dropped += 1
                self._clip_dropped += 1
                return False
            self._queue.append(frame)
            self._queued_frames += 1
            self.stats.queued = self._queued_frames
            self._cond.notify()
            return True

    def note_lost(self, n: int) -> None:
        """Count ``n`` frames of the current clip lost before they reached the node (DDS message-lost events)."""
        with self._cond:
            self.stats.lost += n
            self._clip_lost += n

    def note_bad(self) -> None:
        """Count an image of the current clip that could not be converted."""
        with self._cond:
            self.stats.bad += 1
            self._clip_bad += 1

    def put_end(self, end: ClipEnd) -> None:
        """Queue a clip end after the frames already queued."""
        with self._cond:
            self._queue.append(_EndItem(end, self._clip_dropped, self._clip_bad, self._clip_lost))
            self._clip_dropped = self._clip_bad = self._clip_lost = 0
            self._cond.notify()

    def snapshot(self) -> PipelineStats:
        """A copy of the counters, taken under the lock."""
        with self._cond:
            return replace(self.stats)

    def idle(self) -> bool:
        """True when nothing is queued or being worked on."""
        with self._cond:
            return not self._queue and not self._busy

    def close(self, timeout: float = 5.0) -> None:
        """Stop the worker after the items already queued (waits at most ``timeout`` s)."""
        with self._cond:
            self._closed = True
            self._cond.notify()
        self._thread.join(timeout)

    # worker side -------------------------------------------------------------------------------

    def _take(self) -> tuple[list[np.ndarray], _EndItem | None] | None:
        """Frames of one shape (at most a batch) and/or the clip end after them; None when closed."""
        with self._cond:
            self._busy = False
            while not self._queue:
                if self._closed:
                    return None
                self._cond.wait()
            self._busy = True
            frames: list[np.ndarray] = []
            while self._queue and len(frames) < self.config.feature_batch:
                head = self._queue[0]
                if isinstance(head, _EndItem):
                    break
                if frames and head.shape != frames[0].shape:
                    break
                frames.append(self._queue.popleft())
            end = self._queue.popleft() if self._queue and isinstance(self._queue[0], _EndItem) else None
            self._queued_frames -= len(frames)
            self.stats.queued = self._queued_frames
            return frames, end

    def _run(self) -> None:
        clip = _Clip()
        while (item := self._take()) is not None:
            frames, end = item
            if frames:
                self._features(clip, frames)
            if end is not None:
                self._finish(clip, end)
                clip = _Clip()
                if self._on_clip_end is not None:
                    self._on_clip_end()

    def _features(self, clip: _Clip, frames: list[np.ndarray]) -> None:
        t0 = self._clock()
        try:
            feats = np.asarray(self._extract(np.stack(frames)), dtype=np.float32)
            if feats.ndim != 2 or feats.shape[0] != len(frames):
                raise ValueError(f"extractor returned shape {feats.shape} for {len(frames)} frames")
        except Exception as e:  # the node must survive any failure of the model; the clip reports it
            clip.error = clip.error or f"feature extraction failed: {type(e).__name__}: {e}"
            return
        finally:
            with self._cond:
                self.stats.extract_s += self._clock() - t0
        clip.features.append(feats)
        clip.frames += len(frames)
        with self._cond:
            self.stats.processed += len(frames)

    def _finish(self, clip: _Clip, item: _EndItem) -> None:
        end = item.end
        common = {
            "clip_id": end.clip_id,
            "reason": end.reason,
            "frames": clip.frames,
            "dropped": item.dropped,
            "bad_frames": item.bad,
            "lost": item.lost,
        }
        text, conf, err, ungrounded = "", 0.0, clip.error, ""
        if err:
            outcome = FAILED
        elif end.frames == 0 and clip.frames == 0:
            outcome = EMPTY
        elif clip.frames < self.config.min_clip_frames:
            outcome = TOO_SHORT
        else:
            try:
                tr = self._translate(np.concatenate(clip.features, axis=0), max(end.frames, clip.frames))
                text, conf, outcome = str(tr.text), float(tr.confidence), OK_RESULT
                ungrounded = str(tr.ungrounded)
            except Exception as e:  # reported on the status topic; the node keeps running
                outcome, err = FAILED, f"translation failed: {type(e).__name__}: {e}"
        result = ClipResult(
            **common,
            outcome=outcome,
            latency_s=self._clock() - end.t_end,
            command=text,
            confidence=conf,
            error=err,
            ungrounded=ungrounded,
        )
        with self._cond:
            self.stats.clips += 1
        try:
            self._on_result(result)
        except Exception as e:  # a failing publisher must not stop the worker
            print(f"v2c translator: result callback failed for clip {end.clip_id}: {e}", flush=True)


def describe(result: ClipResult) -> dict[str, Any]:
    """The status key/values of a clip result (latency in ms)."""
    return {
        "clip": result.clip_id,
        "outcome": result.outcome,
        "reason": result.reason,
        "frames": result.frames,
        "dropped": result.dropped,
        "bad_frames": result.bad_frames,
        "lost": result.lost,
        "latency_ms": f"{result.latency_s * 1000.0:.1f}",
        "command": result.command,
        "confidence": f"{result.confidence:.4f}",
        "error": result.error,
        "ungrounded": result.ungrounded,
    }
