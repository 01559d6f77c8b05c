"""The ``translator`` node: demonstration frames in, commands out on ``/v2c/command``.

A thin rclpy layer over :mod:`v2c_translator.clip_buffer`: each sensor_msgs/Image (any size, any
encoding of :mod:`v2c_common.image`) is converted to an RGB frame and queued for a worker thread
that computes CNN features in batches as frames arrive. A clip ends on ``/v2c/clip_end``
(std_msgs/Header, ``frame_id`` = clip id), after ``idle_gap_s`` without frames, or at
``max_clip_frames``; its features are then sampled to the model's n frames and decoded, the command
is published on ``/v2c/command`` (std_msgs/String) and a per-clip report on
``/v2c/translator/status`` (diagnostic_msgs/DiagnosticArray, message = outcome, values = clip,
frames, dropped, lost, bad_frames, latency_ms, command, confidence, ...). Bad images are counted
and reported, never fatal; frames dropped from the full CNN queue and frames DDS reports lost on
the way are counted per clip; a missing or corrupt model stops the node at start with a one-line
error (exit code 2).
A status with message ``ready``, the running totals and ``busy`` (a clip is open, queued or being
translated) is published once a second.

Commands are grounded in what the robot sees: the node keeps the names of the objects on the
vision node's ``/v2c/objects`` (visualization_msgs/MarkerArray), and a decoded command whose
object or target names none of them is re-decoded among those it sees
(:mod:`v2c_translator.grounding`; the clip's status then carries the decoder's own command as
``ungrounded``). Before the first objects message, or with ``grounding_enabled`` false, commands
are published as decoded.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys
import time
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String
from visualization_msgs.msg import MarkerArray

from v2c_common import topics
from v2c_common.image import ImageConversionError, image_to_numpy
from v2c_common.node_runner import StartupError, run_node
from v2c_common.status import ERROR, OK, WARN, make_status
from v2c_translator.clip_buffer import (
    EMPTY,
    FAILED,
    FRAME,
    OK_RESULT,
    ClipConfig,
    ClipEnd,
    ClipResult,
    ClipSegmenter,
    FeaturePipeline,
    FrameError,
    describe,
    to_rgb8,
)
from v2c_translator.grounding import GroundingConfig
from v2c_vision.markers import objects_from_markers

NODE_NAME = "v2c_translator"
IMAGE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=topics.SENSOR_QOS.reliability,
    durability=topics.SENSOR_QOS.durability,
)
"""Frames: the sensor-data QoS (best effort, volatile) with 50 frames of history instead of 5, so
that a busy moment of the executor (the CNN shares its cores) does not overwrite frames."""


def _malloc_trim() -> Any:
    """glibc's ``malloc_trim`` (None elsewhere): frames are ~1 MB buffers allocated in several threads;
    after a backlog the allocator keeps the freed memory in its arenas, and RSS would stay a step
    higher (up to the queue and DDS history sizes) unless it is handed back."""
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


MALLOC_TRIM = _malloc_trim()
TICK_S = 0.02
"""Period of the idle-gap check (s): clips end at most this much later than ``idle_gap_s``."""


@dataclass(frozen=True)
class TranslatorConfig:
    """Everything the node is configured with; each field is a ROS parameter of the same name.

    Attributes:
        model_dir: folder of a trained translator model ("" = ``$V2C_MODEL`` or the committed
            ``models/translator``, as ``v2c-translate``).
        device: torch device for the CNN and the decoder.
        runtime: what runs the CNN: ``onnxruntime`` (CPU only) or ``torch``; "" = ``$V2C_RUNTIME``,
            else ONNX Runtime on the CPU and PyTorch on other devices.
        n_frames: frames the clip's features are sampled to (0 = the model's own n; any other value
            must equal it, the encoder was trained for that length).
        beam_width: 1 = greedy decoding, more = beam search.
        stream_fps: the frame rate the demonstration frames were recorded at (frames/s); a model
            that reads each clip's duration is given it in frames at its corpus's rate
            (:meth:`~v2c_translator.inference.Translator.duration_frames`). 0 = the corpus's rate.
        respell: publish each command spelt as the model folder's ``spellings.json`` says (the
            spelling its training split uses most for the command's task,
            :data:`~v2c_translator.inference.SPELLINGS`); false = the decoder's own spelling.
        clip: segmentation, batching and queue settings.
        grounding: grounding each command in the objects the robot's vision reports on
            ``/v2c/objects`` (:mod:`v2c_translator.grounding`; parameters ``grounding_enabled``,
            ``grounding_beam``, ``grounding_min_ratio``). Until a first objects message arrives,
            commands are not grounded.
    """

    model_dir: str = ""
    device: str = "cpu"
    runtime: str = ""
    n_frames: int = 0
    beam_width: int = 1
    stream_fps: float = 0.0
    respell: bool = True
    clip: ClipConfig = field(default_factory=ClipConfig)
    grounding: GroundingConfig = field(default_factory=GroundingConfig)


def _int(lo: int, hi: int) -> dict[str, Any]:
    return {
        "type": ParameterType.PARAMETER_INTEGER,
        "integer_range": [IntegerRange(from_value=lo, to_value=hi, step=1)],
    }


def _float(lo: float, hi: float) -> dict[str, Any]:
    return {
        "type": ParameterType.PARAMETER_DOUBLE,
        "floating_point_range": [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
    }


_STR = {"type": ParameterType.PARAMETER_STRING}

PARAMETERS: dict[str, tuple[str, dict[str, Any]]] = {
    "model_dir": (
        "folder of the trained model (config, vocabulary, weights); empty = $V2C_MODEL or models/translator",
        _STR,
    ),
    "device": ("torch device, e.g. cpu or cuda", _STR),
    "runtime": ("what runs the CNN: onnxruntime or torch; empty = $V2C_RUNTIME, else onnxruntime on the CPU", _STR),
    "n_frames": ("frames each clip is sampled to; 0 = the model's own n", _int(0, 1000)),
    "beam_width": ("decoder beam width; 1 = greedy", _int(1, 20)),
    "stream_fps": (
        "frames/s the demonstration was recorded at (a duration model reads each clip's length at its corpus's rate); "
        "0 = the corpus's rate",
        _float(0.0, 1000.0),
    ),
    "respell": (
        "publish commands spelt as the model folder's spellings.json says (take milk -> take milk box); "
        "false = the decoder's own spelling",
        {"type": ParameterType.PARAMETER_BOOL},
    ),
    "idle_gap_s": ("a clip ends after this many seconds without frames", _float(0.05, 60.0)),
    "max_clip_frames": ("a clip ends when it holds this many frames", _int(2, 100000)),
    "min_clip_frames": ("clips with fewer frames are reported as too short, not translated", _int(1, 1000)),
    "feature_batch": ("at most this many frames per CNN call", _int(1, 256)),
    "queue_frames": ("frames waiting for the CNN beyond this are dropped and counted", _int(1, 10000)),
    "stall_s": (
        "a timer tick this many seconds late means the node was stalled: no idle gap is judged on it",
        _float(0.05, 10.0),
    ),
    "grounding_enabled": (
        "ground each command in the objects seen on /v2c/objects: words naming nothing seen are re-decoded among them",
        {"type": ParameterType.PARAMETER_BOOL},
    ),
    "grounding_beam": ("beam width of the grounded re-decoding", _int(1, 20)),
    "grounding_min_ratio": (
        "a grounded command replaces the decoder's only if at least this fraction as probable",
        _float(1e-9, 1.0),
    ),
    "end_grace_s": (
        "seconds to wait for a clip's last frames after a clip_end stamped later than them",
        _float(0.0, 10.0),
    ),
}
"""ROS parameter → (description, descriptor fields); the defaults come from :class:`TranslatorConfig`."""


GROUNDING_PREFIX = "grounding_"
"""ROS parameter prefix of the :class:`~v2c_translator.grounding.GroundingConfig` fields."""


def _defaults() -> dict[str, Any]:
    cfg = TranslatorConfig()
    return {
        **{f.name: getattr(cfg, f.name) for f in fields(cfg) if f.name not in ("clip", "grounding")},
        **{f.name: getattr(cfg.clip, f.name) for f in fields(cfg.clip)},
        **{GROUNDING_PREFIX + f.name: getattr(cfg.grounding, f.name) for f in fields(cfg.grounding)},
    }


def declare_config(node: Node) -> TranslatorConfig:
    """Declare every parameter with its descriptor and range; the resulting config.

    Raises:
        StartupError: a parameter override is out of range or inconsistent.
    """
    values: dict[str, Any] = {}
    for name, default in _defaults().items():
        desc, extra = PARAMETERS[name]
        descriptor = ParameterDescriptor(name=name, description=desc, read_only=True, **extra)
        try:
            values[name] = node.declare_parameter(
                name, float(default) if isinstance(default, float) else default, descriptor
            ).value
        except InvalidParameterValueException as e:
            raise StartupError(f"parameter {name}: {e}") from e
    clip_names = {f.name for f in fields(ClipConfig)}
    grounding = {k[len(GROUNDING_PREFIX) :]: v for k, v in values.items() if k.startswith(GROUNDING_PREFIX)}
    try:
        clip = ClipConfig(**{k: v for k, v in values.items() if k in clip_names})
        ground = GroundingConfig(**grounding)
    except ValueError as e:
        raise StartupError(str(e)) from e
    rest = {k: v for k, v in values.items() if k not in clip_names and not k.startswith(GROUNDING_PREFIX)}
    return TranslatorConfig(**rest, clip=clip, grounding=ground)


def load_translator(cfg: TranslatorConfig) -> Any:
    """The model of ``cfg`` (a :class:`v2c_translator.inference.Translator`).

    Raises:
        StartupError: the model is missing or corrupt, or ``n_frames`` disagrees with it.
    """
    from v2c_translator.inference import ModelLoadError, Translator
    from v2c_translator.translate_cli import default_model_dir

    model_dir = cfg.model_dir or str(default_model_dir())
    try:
        tr = Translator.load(model_dir, device=cfg.device, runtime=cfg.runtime or None)
    except ModelLoadError as e:
        raise StartupError(f"cannot load the translator model: {e}") from e
    if not cfg.respell:
        tr.spellings = {}
    if cfg.n_frames and cfg.n_frames != tr.n_frames:
        raise StartupError(f"n_frames={cfg.n_frames}, but the model in {model_dir} was trained with n={tr.n_frames}")
    try:  # loads and runs the CNN and the decoder now: a broken install fails at start, the first clip is not slow
        feats = tr.extract(np.zeros((cfg.clip.feature_batch, 64, 64, 3), np.uint8))
        tr.translate_features(feats, beam=cfg.beam_width)
    except Exception as e:  # torch and the weights packages raise many types
        raise StartupError(f"the model (feature extractor {tr.extractor_name!r}) does not run: {e}") from e
    return tr


class TranslatorNode(Node):
    """Subscribes to frames and clip ends, publishes commands and status (see the module doc).

    Callbacks run on one executor thread (:func:`v2c_common.node_runner.run_node`'s default), so
    the segmenter needs no lock; results come from the pipeline's worker thread.

    Raises:
        StartupError: a bad parameter, or a missing or corrupt model.
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.config = declare_config(self)
        self.translator = load_translator(self.config)
        self.segmenter = ClipSegmenter(self.config.clip)
        self.command_pub = self.create_publisher(String, topics.COMMAND, topics.RELIABLE_QOS)
        self.status_pub = self.create_publisher(DiagnosticArray, topics.TRANSLATOR_STATUS, topics.RELIABLE_QOS)
        beam, grounding, fps = self.config.beam_width, self.config.grounding, self.config.stream_fps or None
        self.seen: frozenset[str] | None = None  # the latest /v2c/objects names (None: none yet)
        self.bad_objects = 0
        self.clips_grounded = 0
        stream = self.translator.stream()  # follows the hand from frame to frame within a clip
        self.pipeline = FeaturePipeline(
            stream,
            lambda feats, frames: self.translator.translate_features(
                feats, beam=beam, seen=self.seen, grounding=grounding, length=frames, fps=fps
            ),
            self.config.clip,
            self._on_result,
            on_clip_end=stream.reset,
        )
        self.clips_translated = 0
        self.create_subscription(
            Image,
            topics.CAMERA_IMAGE,
            self._on_image,
            IMAGE_QOS,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_lost),
        )
        self.create_subscription(Header, topics.CLIP_END, self._on_clip_end, topics.RELIABLE_QOS)
        if grounding.enabled:
            self.create_subscription(MarkerArray, topics.OBJECTS, self._on_objects, topics.RELIABLE_QOS)
        self.create_timer(TICK_S, self._tick)
        self.create_timer(1.0, self._publish_heartbeat)
        c = self.config
        self.get_logger().info(
            f"translator ready: model n={self.translator.n_frames} D={self.translator.feature_dim}, beam {c.beam_width}, "
            f"idle gap {c.clip.idle_gap_s} s, clips {c.clip.min_clip_frames}..{c.clip.max_clip_frames} frames, "
            f"batch {c.clip.feature_batch}, queue {c.clip.queue_frames}, "
            + (f"stream {c.stream_fps:g} fps (model {self.translator.fps or 'unknown'}), " if c.stream_fps else "")
            + (
                f"grounded in {topics.OBJECTS} (beam {c.grounding.beam}, min ratio {c.grounding.min_ratio})"
                if c.grounding.enabled
                else "not grounded"
            )
        )

    # callbacks ----------------------------------------------------------------------------------

    def _feed(self, events: list[ClipEnd | str], frame: Any = None) -> None:
        for ev in events:
            if ev == FRAME:
                self.pipeline.put_frame(frame)
            else:
                self.pipeline.put_end(ev)

    def _on_image(self, msg: Image) -> None:
        try:
            frame = to_rgb8(image_to_numpy(msg), msg.encoding)
        except (ImageConversionError, FrameError) as e:
            self.pipeline.note_bad()
            self.get_logger().warning(f"bad frame ignored: {e}", throttle_duration_sec=1.0)
            return
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self._feed(self.segmenter.on_frame(time.monotonic(), stamp), frame)

    def _on_lost(self, info: Any) -> None:
        self.pipeline.note_lost(int(info.total_count_change))
        self.get_logger().warning(f"{info.total_count_change} frame(s) lost before arrival", throttle_duration_sec=1.0)

    def _on_clip_end(self, msg: Header) -> None:
        stamp = msg.stamp.sec + msg.stamp.nanosec * 1e-9
        self._feed(self.segmenter.on_clip_end(time.monotonic(), msg.frame_id or "clip", stamp))

    def _on_objects(self, msg: MarkerArray) -> None:
        try:
            self.seen = frozenset(o.name for o in objects_from_markers(msg))  # one reference swap: the worker reads it
        except ValueError as e:
            self.bad_objects += 1
            self.get_logger().warning(f"objects message ignored: {e}", throttle_duration_sec=1.0)

    def _tick(self) -> None:
        self._feed(self.segmenter.tick(time.monotonic()))

    # results (worker thread) --------------------------------------------------------------------

    def _on_result(self, r: ClipResult) -> None:
        if r.outcome == OK_RESULT:
            self.command_pub.publish(String(data=r.command))
            self.clips_translated += 1
            self.clips_grounded += bool(r.ungrounded)
            grounded = f", grounded: the decoder said '{r.ungrounded}'" if r.ungrounded else ""
            self.get_logger().info(
                f"clip {r.clip_id}: '{r.command}' (confidence {r.confidence:.2f}{grounded}, {r.frames} frames, "
                f"{r.dropped} dropped, {r.lost} lost, {r.latency_s * 1000:.0f} ms)"
            )
        elif r.outcome == FAILED:
            self.get_logger().error(f"clip {r.clip_id}: {r.error}")
        else:
            why = (
                "no frames"
                if r.outcome == EMPTY
                else f"{r.frames} frames < min_clip_frames={self.config.clip.min_clip_frames}"
            )
            self.get_logger().warning(f"clip {r.clip_id} not translated: {r.outcome} ({why}, {r.dropped} dropped)")
        level = (
            ERROR
            if r.outcome == FAILED
            else WARN
            if (r.outcome != OK_RESULT or r.dropped or r.bad_frames or r.lost)
            else OK
        )
        self.status_pub.publish(make_status(self, NODE_NAME, r.outcome, {**describe(r), **self._totals()}, level))
        if MALLOC_TRIM is not None:
            MALLOC_TRIM(0)

    def _totals(self) -> dict[str, Any]:
        s = self.pipeline.snapshot()
        return {
            "total_received": s.received,
            "total_dropped": s.dropped,
            "total_lost": s.lost,
            "total_bad_frames": s.bad,
            "total_clips": s.clips,
            "total_translated": self.clips_translated,
            "total_grounded": self.clips_grounded,
            "total_bad_objects": self.bad_objects,
            "seen_objects": "-" if self.seen is None else ",".join(sorted(self.seen)),
            "queued": s.queued,
        }

    def _publish_heartbeat(self) -> None:
        s = self.pipeline.snapshot()
        level = WARN if (s.dropped or s.bad or s.lost) else OK
        open_frames = self.segmenter.open_frames
        busy = bool(open_frames) or not self.pipeline.idle()  # a clip is open, queued or being translated
        values = {**self._totals(), "open_clip_frames": open_frames, "busy": busy}
        self.status_pub.publish(make_status(self, NODE_NAME, "ready", values, level))

    def close(self) -> None:
        """Stop the feature worker (called by the node runner before the node is destroyed)."""
        self.pipeline.close()


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``v2c-translator`` (``ros2 run v2c_translator translator``)."""
    return run_node(TranslatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
