"""Vision node: head-camera frames in, object poses and part frames out (thin over :mod:`v2c_vision.core`).

Subscribes (sensor-data QoS unless noted):

* ``/v2c/robot/camera/{rgb,depth,instance,affordance}`` (sensor_msgs/Image: rgb8/bgr8(/a),
  32FC1 metres or 16UC1 millimetres, 32SC1, 32SC1) and ``/v2c/robot/camera/pose``
  (geometry_msgs/PoseStamped, the optical frame in the world), synchronised by exact header stamp;
* ``/v2c/robot/camera/camera_info`` (sensor_msgs/CameraInfo): the latest one is used;
* ``/v2c/robot/camera/labels`` (std_msgs/String JSON, transient local): label tables; a frame
  uses the newest table whose ``stamp`` is not after the frame's.

Publishes ``/v2c/objects`` (visualization_msgs/MarkerArray, reliable; see :mod:`v2c_vision.markers`)
for every processed frame: the objects it shows and, with ``remember_hidden`` (default on), those
seen before that it hides (:mod:`v2c_vision.memory`: visibility 0, pixel count 0; forgotten when
the label table's objects change), and ``/v2c/vision/status`` (diagnostic_msgs/DiagnosticArray) once per
``status_period``. Bad frames (unsupported encodings, sizes that disagree, bad pose) are logged,
counted and skipped.
"""

from __future__ import annotations

import bisect
import sys
import time
from typing import Any

import cv2
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from v2c_common import topics
from v2c_common.image import ImageConversionError, image_to_numpy
from v2c_common.node_runner import StartupError, run_node
from v2c_common.status import OK, WARN, make_status
from v2c_vision.core import LabelTable, LabelTableError, VisionConfig, VisionInputError, detect_objects
from v2c_vision.markers import MAX_PARTS, objects_to_markers, quaternion_to_rotation
from v2c_vision.memory import MemoryConfig, ObjectMemory
from v2c_vision.sync import ExactSync, Stamp

STREAMS = ("rgb", "depth", "instance", "affordance", "pose")
"""The streams synchronised by exact stamp."""
MAX_LABEL_TABLES = 8
"""Label tables kept (newest last)."""


class FrameError(ValueError):
    """A synchronised set of messages that cannot be turned into core inputs."""


def frame_arrays(msgs: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rgb uint8, depth float32 m, instance int32, affordance int32, T_world_cam 4x4) of one synchronised set.

    Raises:
        FrameError: an unsupported encoding or an image that does not convert.
    """
    try:
        rgb_msg, depth_msg = msgs["rgb"], msgs["depth"]
        rgb = image_to_numpy(rgb_msg)
        if rgb_msg.encoding not in ("rgb8", "bgr8", "rgba8", "bgra8"):
            raise FrameError(f"rgb: unsupported encoding {rgb_msg.encoding!r} (rgb8, bgr8, rgba8, bgra8)")
        rgb = rgb[..., 2::-1] if rgb_msg.encoding.startswith("bgr") else rgb[..., :3]
        depth = image_to_numpy(depth_msg)
        if depth_msg.encoding == "16UC1":
            depth = depth.astype(np.float32) / 1000.0
        elif depth_msg.encoding != "32FC1":
            raise FrameError(f"depth: unsupported encoding {depth_msg.encoding!r} (32FC1 metres, 16UC1 millimetres)")
        labels = []
        for key in ("instance", "affordance"):
            if msgs[key].encoding != "32SC1":
                raise FrameError(f"{key}: unsupported encoding {msgs[key].encoding!r} (32SC1)")
            labels.append(image_to_numpy(msgs[key]))
    except ImageConversionError as e:
        raise FrameError(str(e)) from None
    p, o = msgs["pose"].pose.position, msgs["pose"].pose.orientation
    q = np.array([o.x, o.y, o.z, o.w])
    if not (np.all(np.isfinite(q)) and abs(np.linalg.norm(q) - 1.0) < 1e-3):
        raise FrameError(f"camera pose orientation is not a unit quaternion: {q.tolist()}")
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*q)
    T[:3, 3] = (p.x, p.y, p.z)
    return rgb, depth, labels[0], labels[1], T


def _stamp(header: Any) -> Stamp:
    return (int(header.stamp.sec), int(header.stamp.nanosec))


class VisionNode(Node):
    """The ``v2c_vision`` node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("v2c_vision")
        cfg = VisionConfig()

        def param(name: str, default: Any, text: str, rng: Any = None) -> Any:
            d = ParameterDescriptor(description=text)
            if isinstance(rng, IntegerRange):
                d.integer_range = [rng]
            elif isinstance(rng, FloatingPointRange):
                d.floating_point_range = [rng]
            return self.declare_parameter(name, default, d).value

        min_pixels = param(
            "min_pixels",
            cfg.min_pixels,
            "objects with fewer valid-depth pixels are not reported",
            IntegerRange(from_value=1, to_value=10_000_000, step=1),
        )
        min_part = param(
            "min_part_pixels",
            cfg.min_part_pixels,
            "affordance regions with fewer pixels get no frame",
            IntegerRange(from_value=1, to_value=10_000_000, step=1),
        )
        self.max_rate = param(
            "max_rate_hz",
            30.0,
            "most /v2c/objects messages per second (0: every frame)",
            FloatingPointRange(from_value=0.0, to_value=1000.0, step=0.0),
        )
        self.frame_id = param("frame_id", "world", "frame of the camera pose and of the published markers")
        queue = param(
            "sync_queue_size",
            10,
            "incomplete stamps kept while waiting for the other streams",
            IntegerRange(from_value=1, to_value=1000, step=1),
        )
        period = param(
            "status_period",
            1.0,
            "seconds between status messages",
            FloatingPointRange(from_value=0.05, to_value=60.0, step=0.0),
        )
        remember = param("remember_hidden", True, "also publish objects seen before that the frame hides")
        margin = param(
            "memory_margin",
            MemoryConfig.margin,
            "a surface this much nearer than a remembered object's point hides it (m)",
            FloatingPointRange(from_value=0.001, to_value=1.0, step=0.0),
        )
        try:
            self.config = VisionConfig(min_pixels=min_pixels, min_part_pixels=min_part, max_parts_per_object=MAX_PARTS)
            self.memory = ObjectMemory(MemoryConfig(margin=margin)) if remember else None
        except (TypeError, ValueError) as e:
            raise StartupError(f"bad vision parameters: {e}") from None
        self._memory_instances: dict[int, str] = {}
        self.sync = ExactSync(STREAMS, queue)
        self.K: np.ndarray | None = None
        self.tables: list[LabelTable] = []
        self.counts = {
            k: 0
            for k in (
                "frames",
                "processed",
                "objects",
                "remembered",
                "bad_frames",
                "skipped_rate",
                "no_camera_info",
                "no_labels",
                "bad_labels",
            )
        }
        self.last_error = ""
        self.last_ms = 0.0
        self.last_publish = -float("inf")
        self._last_log: dict[str, float] = {}

        self.objects_pub = self.create_publisher(MarkerArray, topics.OBJECTS, topics.RELIABLE_QOS)
        self.status_pub = self.create_publisher(DiagnosticArray, topics.VISION_STATUS, topics.RELIABLE_QOS)
        for key, topic in (
            ("rgb", topics.ROBOT_RGB),
            ("depth", topics.ROBOT_DEPTH),
            ("instance", topics.ROBOT_INSTANCE),
            ("affordance", topics.ROBOT_AFFORDANCE),
        ):
            self.create_subscription(Image, topic, lambda m, k=key: self._on_stream(k, m), topics.SENSOR_QOS)
        self.create_subscription(
            PoseStamped, topics.ROBOT_CAMERA_POSE, lambda m: self._on_stream("pose", m), topics.SENSOR_QOS
        )
        self.create_subscription(CameraInfo, topics.ROBOT_CAMERA_INFO, self._on_info, topics.SENSOR_QOS)
        self.create_subscription(String, topics.ROBOT_LABELS, self._on_labels, topics.LATCHED_QOS)
        self.create_timer(period, self._publish_status)
        self.get_logger().info(f"vision ready: min_pixels={min_pixels}, max_rate_hz={self.max_rate}")

    def _bad(self, counter: str, reason: str) -> None:
        """Count a bad or unusable input and log it (at most every 2 s per counter)."""
        self.counts[counter] += 1
        self.last_error = reason
        now = time.monotonic()
        if now - self._last_log.get(counter, -float("inf")) >= 2.0:
            self._last_log[counter] = now
            self.get_logger().warning(reason)

    def _on_info(self, msg: CameraInfo) -> None:
        K = np.array(msg.k, float).reshape(3, 3)
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            self._bad("bad_frames", f"camera_info has no intrinsics: k={list(msg.k)}")
            return
        self.K = K

    def _on_labels(self, msg: String) -> None:
        try:
            table = LabelTable.from_json(msg.data)
        except LabelTableError as e:
            self._bad("bad_labels", str(e))
            return
        stamps = [t.stamp for t in self.tables]
        i = bisect.bisect_right(stamps, table.stamp)
        if i > 0 and stamps[i - 1] == table.stamp:
            self.tables[i - 1] = table
        else:
            self.tables.insert(i, table)
        del self.tables[:-MAX_LABEL_TABLES]

    def _table_for(self, stamp: Stamp) -> LabelTable | None:
        i = bisect.bisect_right([t.stamp for t in self.tables], stamp)
        return self.tables[i - 1] if i > 0 else None

    def _on_stream(self, key: str, msg: Any) -> None:
        stamp = _stamp(msg.header)
        msgs = self.sync.add(key, stamp, msg)
        if msgs is not None:
            self.counts["frames"] += 1
            self._process(stamp, msgs)

    def _process(self, stamp: Stamp, msgs: dict[str, Any]) -> None:
        now = time.monotonic()
        if self.max_rate > 0 and now - self.last_publish < 1.0 / self.max_rate:
            self.counts["skipped_rate"] += 1
            return
        if self.K is None:
            self._bad("no_camera_info", "frame dropped: no camera_info received yet")
            return
        table = self._table_for(stamp)
        if table is None:
            self._bad("no_labels", f"frame {stamp} dropped: no label table stamped at or before it")
            return
        try:
            rgb, depth, inst, aff, T = frame_arrays(msgs)
            objects = detect_objects(rgb, depth, inst, aff, self.K, T, table, self.config)
        except (FrameError, VisionInputError) as e:
            self._bad("bad_frames", f"frame {stamp} dropped: {e}")
            return
        if self.memory is not None:
            if dict(table.instances) != self._memory_instances:  # another scene: its ids mean other objects
                self.memory.clear()
                self._memory_instances = dict(table.instances)
            n_seen = len(objects)
            objects = self.memory.update(objects, depth, self.K, T)
            self.counts["remembered"] = len(objects) - n_seen
        self.objects_pub.publish(objects_to_markers(objects, self.frame_id, msgs["depth"].header.stamp))
        self.last_publish = now
        self.last_ms = (time.monotonic() - now) * 1000.0
        self.counts["processed"] += 1
        self.counts["objects"] = len(objects)

    def _publish_status(self) -> None:
        bad = self.counts["bad_frames"] + self.counts["bad_labels"]
        if self.counts["processed"] == 0:
            message = "waiting for frames" if not bad else f"no good frame yet: {self.last_error}"
        else:
            message = "ok" if not bad else f"ok; last error: {self.last_error}"
        values = {
            **self.counts,
            "dropped_frames": self.sync.dropped,
            "pending": self.sync.pending,
            "label_tables": len(self.tables),
            "processing_ms": f"{self.last_ms:.1f}",
        }
        self.status_pub.publish(make_status(self, "v2c_vision", message, values, WARN if bad else OK))


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``v2c-vision``. OpenCV runs on one thread: the core is sized for one
    core (bench/bench_vision.py), and the node shares the machine with the other nodes."""
    cv2.setNumThreads(1)
    return run_node(VisionNode, argv)


if __name__ == "__main__":
    sys.exit(main())
