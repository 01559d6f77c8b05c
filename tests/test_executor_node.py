"""The executor node as a real process (found through the ament index): it stands the simulated
robot up, publishes joint states, status and the head camera, and refuses commands it cannot act
on with a status while the robot does not move."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String

from v2c_common import processes, topics
from v2c_common.status import status_values

PROFILE = Path(processes.__file__).parent / "config" / "fastdds.xml"


@pytest.fixture(autouse=True)
def fastrtps_profile(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fast DDS (Jazzy) reads ``FASTRTPS_DEFAULT_PROFILES_FILE``: the profile's large shared-memory
    segment lets 640×480 frames through (set before ``probe`` so both sides use it)."""
    assert PROFILE.is_file(), PROFILE
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(PROFILE))


def test_refuses_bad_commands_without_moving_and_streams_the_camera(start_node, probe) -> None:
    proc = start_node(
        "v2c_executor",
        "executor",
        "--ros-args",
        "-p",
        "seed:=4",
        "-p",
        "camera_rate:=5.0",
        "-p",
        "objects:=knife,apple",
        "-p",
        "objects_sides:=right,both",
        "-p",
        "tool_holder:=knife",
        env_extra={"FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE)},
    )
    node = probe.node
    statuses = probe.collect(DiagnosticArray, topics.EXECUTOR_STATUS, topics.RELIABLE_QOS)
    joints = probe.collect(JointState, topics.JOINT_STATES, 10)
    rgb = probe.collect(Image, topics.ROBOT_RGB, topics.SENSOR_QOS)
    depth = probe.collect(Image, topics.ROBOT_DEPTH, topics.SENSOR_QOS)
    info = probe.collect(CameraInfo, topics.ROBOT_CAMERA_INFO, topics.SENSOR_QOS)
    labels = probe.collect(String, topics.ROBOT_LABELS, topics.LATCHED_QOS)
    commands = node.create_publisher(String, topics.COMMAND, topics.RELIABLE_QOS)

    streaming = lambda: len(joints) >= 5 and rgb and depth and info and labels  # noqa: E731
    probe.spin_until(lambda: streaming() or not proc.running(), 60.0)
    assert streaming(), proc.output()
    assert rgb[-1].encoding == "rgb8" and (rgb[-1].width, rgb[-1].height) == (640, 480)
    assert depth[-1].encoding == "32FC1" and info[-1].k[0] > 0
    table = json.loads(labels[-1].data)
    assert "table" in table["instances"].values() and "grasp" in table["affordances"].values()
    assert {"knife", "apple", "utensil holder"} <= set(table["instances"].values()), table  # the knife stands in it
    assert probe.spin_until(lambda: commands.get_subscription_count() > 0, 30.0)

    before = np.array(joints[-1].position)
    bad = {
        "righthand take": "no object",
        "lefthand open cabinet": "no primitive for the verb 'open'",
        "garbage": "not actionable",
        "righthand fly cup": "unknown word",
    }
    for text in bad:
        commands.publish(String(data=text))

    def refused() -> dict[str, dict[str, str]]:
        out = {}
        for arr in statuses:
            v = status_values(arr)
            if v.get("state") == "refused":
                out[v["command"]] = v
        return out

    assert probe.spin_until(lambda: set(bad) <= set(refused()), 30.0), [status_values(a) for a in statuses[-5:]]
    for text, reason in bad.items():
        got = refused()[text]
        assert got["result"] == "refused" and got["reason"], got
        assert reason in got["reason"], got
    n = len(joints)
    assert probe.spin_until(lambda: len(joints) >= n + 25, 30.0)
    after = np.array(joints[-1].position)
    assert np.max(np.abs(after - before)) < 2e-3, "the robot moved on commands it refused"
    assert status_values(statuses[-1])["state"] in ("idle", "refused")
