"""Executor node: commands in, the simulated humanoid acting, its head camera and state out
(thin over :mod:`v2c_executor.executor`).

Owns a v2c_sim scene (table, ``num_objects`` objects, robot; ``seed``). ``objects``: catalog names,
comma-separated, the scene must hold; when ``objects_side`` (``right``, ``left`` or ``both``) is
given they stand on that hand's side of the table, with ``objects_gap`` m of room around each
(``objects_sides``, comma-separated, one per object, gives each its own side instead);
``tool_holder`` names one of them, a tool (spoon or knife) that stands head down in the utensil
holder, as the stir and cut primitives take it ("": every tool lies on the table). It
drives its robot through the executor core at ``control_rate`` Hz of simulated time, ``loop_period`` s of simulated time per timer tick
(the simulation runs as fast as the machine allows, at most in real time).

Subscribes ``/v2c/command`` (std_msgs/String; each one is parsed, mapped and queued, or refused
with a status and no motion) and ``/v2c/objects`` (visualization_msgs/MarkerArray from the vision
node: the only source of object poses).

Publishes ``/joint_states`` (every loop tick), ``/v2c/executor/status`` (diagnostic_msgs: state,
command, primitive, progress, result, reason, queued, object, target; on every change and once a second), and
the head camera at ``camera_rate`` Hz of simulated time: ``rgb`` (rgb8), ``depth`` (32FC1, m),
``instance`` and ``affordance`` (32SC1), ``camera_info``, ``pose`` (PoseStamped, the optical frame
in the world) with one stamp, plus the latched ``labels`` table (JSON).
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from v2c_common import topics
from v2c_common.image import numpy_to_image
from v2c_common.node_runner import StartupError, run_node
from v2c_common.status import ERROR, OK, WARN, make_status
from v2c_executor.executor import Executor, ExecutorConfig, Status
from v2c_executor.primitives import PrimitiveConfig
from v2c_executor.robots import default_spec
from v2c_executor.sim_plant import SimPlant
from v2c_executor.wbc.model import KinematicModel
from v2c_vision.markers import objects_from_markers

LEVELS = {"refused": WARN, "failed": ERROR}


class ExecutorNode(Node):
    """The executor with its simulated robot (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("v2c_executor")
        from robot_description import humanoid as H
        from v2c_sim.camera import Camera
        from v2c_sim.plant import PlantConfig
        from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y, SceneConfig, build_scene

        p = {
            "seed": self.declare_parameter("seed", 0).value,
            "num_objects": self.declare_parameter("num_objects", 5).value,
            "objects": self.declare_parameter("objects", "").value,
            "objects_side": self.declare_parameter("objects_side", "").value,
            "objects_sides": self.declare_parameter("objects_sides", "").value,
            "objects_gap": self.declare_parameter("objects_gap", HAND_ROOM).value,
            "tool_holder": self.declare_parameter("tool_holder", "").value,
            "control_rate": self.declare_parameter("control_rate", 500.0).value,
            "loop_period": self.declare_parameter("loop_period", 0.02).value,
            "camera_rate": self.declare_parameter("camera_rate", 10.0).value,
            "solver": self.declare_parameter("solver", "osqp").value,
            "hand_gain": self.declare_parameter("hand_gain", 20.0).value,
            "com_margin": self.declare_parameter("com_margin", 0.03).value,
            "reach": self.declare_parameter("reach", 1.0).value,
            "speed": self.declare_parameter("speed", PrimitiveConfig.speed).value,
            "servo_omega_dt": self.declare_parameter("servo_omega_dt", PlantConfig.omega_dt).value,
        }
        if p["camera_rate"] <= 0 or p["loop_period"] <= 0:
            raise StartupError("camera_rate and loop_period must be positive")
        try:
            config = ExecutorConfig(
                control_rate=p["control_rate"],
                wbc=replace(ExecutorConfig().wbc, solver=p["solver"], com_margin=p["com_margin"]),
                primitives=PrimitiveConfig(speed=p["speed"]),
                reach=p["reach"],
                hand_gain=p["hand_gain"],
            )
            # omega_dt bounds the explicit (waist, neck, finger) servos; legs and arms are implicit
            plant = PlantConfig(omega_dt=p["servo_omega_dt"])
            required = tuple(n.strip() for n in str(p["objects"]).split(",") if n.strip())
            side = str(p["objects_side"])
            sides = (
                [x.strip() for x in str(p["objects_sides"]).split(",")] if p["objects_sides"] else [""] * len(required)
            )
            if len(sides) != len(required):
                raise ValueError(f"objects_sides must give one side per object of {required}, got {sides}")
            for given in (side, *sides):
                if given and given not in HAND_SIDE_Y:
                    raise ValueError(f"a side must be empty or one of {', '.join(HAND_SIDE_Y)}, got {given!r}")
            scene_config = SceneConfig(
                num_objects=max(int(p["num_objects"]), len(required)),
                required=required,
                required_y=HAND_SIDE_Y.get(side),
                required_y_of=tuple((n, HAND_SIDE_Y[x]) for n, x in zip(required, sides, strict=True) if x),
                required_gap=float(p["objects_gap"]),
                tool_holder=str(p["tool_holder"]) or None,
                plant=plant,
            )
            self.scene = build_scene(int(p["seed"]), scene_config)
        except (ValueError, RuntimeError) as e:
            raise StartupError(str(e)) from e
        self.plant = self.scene.robot
        robot = KinematicModel(default_spec())
        self.core = Executor(robot, SimPlant(self.plant, robot), config)
        self.camera = Camera(self.scene.world)
        self.camera_frame = H.HEAD_CAMERA
        self.ticks_per_loop = max(1, round(p["loop_period"] * p["control_rate"]))
        self.camera_period = 1.0 / p["camera_rate"]
        self.next_frame = self.scene.world.time

        self.status_pub = self.create_publisher(DiagnosticArray, topics.EXECUTOR_STATUS, topics.RELIABLE_QOS)
        self.joint_pub = self.create_publisher(JointState, topics.JOINT_STATES, 10)
        self.image_pubs = {
            k: self.create_publisher(Image, t, topics.SENSOR_QOS)
            for k, t in (
                ("rgb", topics.ROBOT_RGB),
                ("depth", topics.ROBOT_DEPTH),
                ("instance", topics.ROBOT_INSTANCE),
                ("affordance", topics.ROBOT_AFFORDANCE),
            )
        }
        self.info_pub = self.create_publisher(CameraInfo, topics.ROBOT_CAMERA_INFO, topics.SENSOR_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, topics.ROBOT_CAMERA_POSE, topics.SENSOR_QOS)
        self.labels_pub = self.create_publisher(String, topics.ROBOT_LABELS, topics.LATCHED_QOS)
        self.create_subscription(String, topics.COMMAND, self._on_command, topics.RELIABLE_QOS)
        self.create_subscription(MarkerArray, topics.OBJECTS, self._on_objects, topics.RELIABLE_QOS)
        self._labels: dict | None = None
        self._last_status: dict[str, str] = {}
        self.create_timer(p["loop_period"], self._loop)
        self.create_timer(1.0, lambda: self._publish_status(self.core.status, force=True))
        self.get_logger().info(f"executor ready: scene seed {p['seed']}, objects {sorted(self.scene.objects)}")

    # -- inputs -------------------------------------------------------------------------------

    def _on_command(self, msg: String) -> None:
        status = self.core.submit(msg.data)
        if status.state == "refused":
            self.get_logger().warning(f"refused {status.command!r}: {status.reason}")
        self._publish_status(status, force=True)

    def _on_objects(self, msg: MarkerArray) -> None:
        self.core.set_objects(objects_from_markers(msg))

    # -- loop ---------------------------------------------------------------------------------

    def _loop(self) -> None:
        for _ in range(self.ticks_per_loop):
            self._publish_status(self.core.tick())
        stamp = self.get_clock().now().to_msg()
        js = self.plant.joint_state()
        msg = JointState(name=list(js.names), position=js.positions.tolist(), velocity=js.velocities.tolist())
        msg.effort = js.efforts.tolist()
        msg.header.stamp = stamp
        self.joint_pub.publish(msg)
        if self.scene.world.time >= self.next_frame:
            self.next_frame += self.camera_period
            self._publish_camera(stamp)

    def _publish_status(self, status: Status, force: bool = False) -> None:
        values = status.as_dict()
        if not force and values == self._last_status:
            return
        self._last_status = values
        self.status_pub.publish(make_status(self, "v2c_executor", status.state, values, LEVELS.get(status.state, OK)))

    def _publish_camera(self, stamp: object) -> None:
        pose = self.plant.frame_pose(self.camera_frame)
        frame = self.camera.render(pose)
        labels = {
            "instances": {str(k): v for k, v in frame.labels["instances"].items()},
            "affordances": {str(k): v for k, v in frame.labels["affordances"].items()},
        }
        if labels != self._labels:
            self._labels = labels
            self.labels_pub.publish(String(data=json.dumps({"stamp": [stamp.sec, stamp.nanosec], **labels})))
        arrays = {
            "rgb": (np.ascontiguousarray(frame.rgb), "rgb8"),
            "depth": (np.ascontiguousarray(frame.depth, dtype=np.float32), "32FC1"),
            "instance": (np.ascontiguousarray(frame.instance, dtype=np.int32), "32SC1"),
            "affordance": (np.ascontiguousarray(frame.affordance, dtype=np.int32), "32SC1"),
        }
        for key, (arr, encoding) in arrays.items():
            img = numpy_to_image(arr, encoding)
            img.header.stamp, img.header.frame_id = stamp, self.camera_frame
            self.image_pubs[key].publish(img)
        h, w = frame.depth.shape
        info = CameraInfo(width=w, height=h, distortion_model="plumb_bob", d=[0.0] * 5)
        info.header.stamp, info.header.frame_id = stamp, self.camera_frame
        info.k = frame.K.ravel().tolist()
        info.r = np.eye(3).ravel().tolist()
        info.p = np.hstack([frame.K, np.zeros((3, 1))]).ravel().tolist()
        self.info_pub.publish(info)
        ps = PoseStamped()
        ps.header.stamp, ps.header.frame_id = stamp, "world"
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in pose[:3, 3])
        quat = pin.Quaternion(pose[:3, :3])
        o = ps.pose.orientation
        o.x, o.y, o.z, o.w = float(quat.x), float(quat.y), float(quat.z), float(quat.w)
        self.pose_pub.publish(ps)

    def destroy_node(self) -> None:
        self.scene.close()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``v2c-executor``."""
    return run_node(ExecutorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
