"""The vision node in its own process: synthetic head-camera frames in, MarkerArray out."""

from __future__ import annotations

import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from v2c_common import topics
from v2c_common.image import numpy_to_image
from v2c_common.status import status_values
from v2c_vision import synthetic as sy
from v2c_vision.core import LabelTable
from v2c_vision.markers import objects_from_markers, rotation_to_quaternion

W, H = 320, 240
K = sy.intrinsics(W, H, 60.0)
T_CAM = sy.look_at([0.0, -0.7, 1.35], [0.1, 0.0, 0.8])
BOX = sy.Box(3, [0.0, 0.0, 0.85], sy.rot_z(30.0), [0.12, 0.07, 0.2], affordance=5, face_affordance={"+z": 8})
CUP = sy.Cylinder(5, [0.22, 0.05, 0.81], sy.rot_z(0.0), 0.04, 0.12, side_affordance=5, top_affordance=1)
FRAME = sy.render([BOX, CUP], K, T_CAM, W, H, ground_z=0.75)
LABELS = LabelTable({3: "milk box", 5: "cup"}, stamp=(1, 0))


class Camera:
    """Publishers of the head-camera topics on the probe node."""

    def __init__(self, probe):
        node = probe.node
        self.probe = probe
        self.images = {
            key: node.create_publisher(Image, topic, topics.STREAM_QOS)
            for key, topic in (
                ("rgb", topics.ROBOT_RGB),
                ("depth", topics.ROBOT_DEPTH),
                ("instance", topics.ROBOT_INSTANCE),
                ("affordance", topics.ROBOT_AFFORDANCE),
            )
        }
        self.info = node.create_publisher(CameraInfo, topics.ROBOT_CAMERA_INFO, topics.STREAM_QOS)
        self.pose = node.create_publisher(PoseStamped, topics.ROBOT_CAMERA_POSE, topics.STREAM_QOS)
        self.labels = node.create_publisher(String, topics.ROBOT_LABELS, topics.LATCHED_QOS)
        self.objects = probe.collect(MarkerArray, topics.OBJECTS, topics.RELIABLE_QOS)
        self.status = probe.collect(DiagnosticArray, topics.VISION_STATUS, topics.RELIABLE_QOS)
        pubs = [*self.images.values(), self.info, self.pose, self.labels]
        assert probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 30.0), (
            "vision never subscribed"
        )
        assert probe.spin_until(lambda: self.objects_pub_matched(), 30.0)
        self.labels.publish(String(data=LABELS.to_json()))

    def objects_pub_matched(self) -> bool:
        return self.probe.node.count_publishers(topics.OBJECTS) > 0

    def publish(self, sec: int, overrides: dict[str, Image] | None = None) -> None:
        stamp = Time(sec=sec, nanosec=0)
        msgs = {
            "rgb": numpy_to_image(FRAME.rgb, "rgb8"),
            "depth": numpy_to_image(FRAME.depth, "32FC1"),
            "instance": numpy_to_image(FRAME.instance, "32SC1"),
            "affordance": numpy_to_image(FRAME.affordance, "32SC1"),
        }
        msgs.update(overrides or {})
        info = CameraInfo(width=W, height=H, k=K.ravel().tolist())
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = T_CAM[:3, 3]
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = rotation_to_quaternion(T_CAM[:3, :3])
        for m in (*msgs.values(), info, pose):
            m.header.stamp = stamp
            m.header.frame_id = "head_camera_optical"
        pose.header.frame_id = "world"
        self.info.publish(info)
        for key, m in msgs.items():
            self.images[key].publish(m)
        self.pose.publish(pose)

    def publish_until(
        self, sec: int, condition, overrides: dict[str, Image] | None = None, timeout: float = 30.0
    ) -> bool:
        """Publish frame ``sec`` every 0.5 s until ``condition()`` holds (best effort: a reader that
        has only just matched may miss a sample; a repeat with the same stamp completes the set)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.publish(sec, overrides)
            if self.probe.spin_until(condition, 0.5):
                return True
        return False

    def answer(self, sec: int) -> MarkerArray | None:
        """The MarkerArray stamped ``sec``, if one came."""
        return next((m for m in self.objects if m.markers and m.markers[0].header.stamp.sec == sec), None)

    def frame(self, sec: int) -> MarkerArray:
        """Publish frame ``sec`` until it is answered; return the answer."""
        ok = self.publish_until(sec, lambda: self.answer(sec) is not None)
        assert ok, f"no /v2c/objects answer to frame {sec}; vision status: {self.latest_status()}"
        return self.answer(sec)

    def latest_status(self) -> dict[str, str]:
        return status_values(self.status[-1]) if self.status else {}


def test_frames_in_markers_out_with_stable_ids(start_node, probe) -> None:
    proc = start_node("v2c_vision", "vision", "--ros-args", "-p", "max_rate_hz:=0.0")
    cam = Camera(probe)
    arrays = [cam.frame(sec) for sec in (10, 11, 12)]
    ids = [sorted((m.ns, m.id) for m in a.markers[1:]) for a in arrays]
    assert ids[0] == ids[1] == ids[2]
    assert ("object", 3) in ids[0] and ("object", 5) in ids[0]
    objs = {o.name: o for o in objects_from_markers(arrays[-1])}
    assert set(objs) == {"milk box", "cup"}
    assert np.linalg.norm(objs["milk box"].position - BOX.position) < 2e-3
    assert np.linalg.norm(objs["cup"].position - np.array(CUP.position)) < 2e-3
    assert {p.affordance for p in objs["cup"].parts} == {"grasp", "contain"}
    assert arrays[-1].markers[0].header.frame_id == "world"

    # a plate between the camera and the box (a hand, for the camera): the box is remembered
    eye = T_CAM[:3, 3]
    plate = sy.Box(0, list(np.array(BOX.position) + 0.4 * (eye - BOX.position)), np.eye(3), [0.16, 0.05, 0.16])
    hidden = sy.render([CUP, plate], K, T_CAM, W, H, ground_z=0.75)
    overrides = {
        "rgb": numpy_to_image(hidden.rgb, "rgb8"),
        "depth": numpy_to_image(hidden.depth, "32FC1"),
        "instance": numpy_to_image(hidden.instance, "32SC1"),
        "affordance": numpy_to_image(hidden.affordance, "32SC1"),
    }
    assert cam.publish_until(13, lambda: cam.answer(13) is not None, overrides)
    kept = {o.name: o for o in objects_from_markers(cam.answer(13))}
    assert set(kept) == {"milk box", "cup"} and kept["milk box"].pixel_count == 0 and kept["cup"].pixel_count > 0
    np.testing.assert_allclose(kept["milk box"].position, objs["milk box"].position, atol=1e-6)
    assert proc.running()


def test_bad_frames_are_counted_and_the_node_keeps_running(start_node, probe) -> None:
    args = ("--ros-args", "-p", "max_rate_hz:=0.0", "-p", "status_period:=0.2")
    proc = start_node("v2c_vision", "vision", *args)
    cam = Camera(probe)
    cam.frame(20)
    # wrong encoding: the depth image as mono8
    mono = {"depth": numpy_to_image(np.zeros((H, W), np.uint8), "mono8")}
    assert cam.publish_until(21, lambda: int(cam.latest_status().get("bad_frames", 0)) >= 1, mono), cam.latest_status()
    assert "unsupported encoding 'mono8'" in cam.latest_status()["message"]
    # size mismatch between the images
    small = {"instance": numpy_to_image(np.zeros((H // 2, W), np.int32), "32SC1")}
    n_bad = int(cam.latest_status()["bad_frames"])
    assert cam.publish_until(22, lambda: int(cam.latest_status()["bad_frames"]) > n_bad, small), cam.latest_status()
    assert "sizes differ" in cam.latest_status()["message"]
    # a malformed label table
    cam.labels.publish(String(data="{not json"))
    assert probe.spin_until(lambda: cam.latest_status().get("bad_labels") == "1", 10.0)
    assert proc.running()
    # still working: the earlier good table stays in use
    answer = cam.frame(23)
    assert {o.name for o in objects_from_markers(answer)} == {"milk box", "cup"}
    assert probe.spin_until(lambda: int(cam.latest_status()["processed"]) >= 2, 5.0)
    assert cam.latest_status()["objects"] == "2"
    assert "dropped: depth: unsupported encoding 'mono8'" in proc.output()


def test_publishes_at_10_hz_or_more(start_node, probe) -> None:
    start_node("v2c_vision", "vision")
    cam = Camera(probe)
    cam.frame(30)
    n0 = len(cam.objects)
    t0 = time.monotonic()
    sec = 31
    while time.monotonic() - t0 < 2.0:  # frames at 20 Hz for 2 s
        cam.publish(sec)
        sec += 1
        probe.spin_until(lambda: False, 0.05)
    probe.spin_until(lambda: False, 0.3)
    rate = (len(cam.objects) - n0) / 2.0
    assert rate >= 10.0, f"{rate:.1f} Hz from {sec - 31} frames; vision status: {cam.latest_status()}"
