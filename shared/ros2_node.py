"""rclpy's side of benchtalk's ROS 2 message fields (shared/ros2.py): each dataclass copied
into rclpy's message object and back, and RosNode, one rclpy context with one node and its
executor thread. rclpy is imported only when one of these runs (in .venv-ros2), and every
context is made with DDS discovery on this machine only (localhost_only)."""

from __future__ import annotations

import logging
import os
import threading

from shared import ros2 as ros

log = logging.getLogger(__name__)


def localhost_only() -> None:
    """DDS discovers on this machine only: set before a context starts."""
    os.environ.update(ros.DISCOVERY)


def subscriptions_matched(node, pub) -> bool:
    """Every subscription on pub's topic that the ROS graph shows, of pub's message type and
    with a QoS that pub's can serve, is matched to pub, and there is one. Any one matched is
    not enough to send a message that must not be lost: a listener (a logger, `ros2 topic
    echo`) can be matched before the subscriber that acts on it."""
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    kind = pub.msg_type
    type_name = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
    servable = sum(
        s.topic_type == type_name
        and qos_check_compatible(pub.qos_profile, s.qos_profile)[0] != QoSCompatibility.ERROR
        for s in node.get_subscriptions_info_by_topic(pub.topic_name)
    )
    matched = pub.get_subscription_count()
    return matched > 0 and matched >= servable


def to_ros_time(stamp_ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def ros_trajectory(t: ros.RosTrajectory, stamp_ns: int = 0):
    """rclpy's JointTrajectory of the core's fields (stamp 0: start at once)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory as RosJT
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = RosJT()
    msg.header.stamp = to_ros_time(stamp_ns)
    msg.joint_names = list(t.joint_names)
    for positions, at in t.points:
        sec, nsec = ros.split_seconds(at)
        msg.points.append(
            JointTrajectoryPoint(
                positions=list(positions), time_from_start=Duration(sec=sec, nanosec=nsec)
            )
        )
    return msg


def ros_joint_state(js: ros.RosJointState):
    from sensor_msgs.msg import JointState as RosJS

    msg = RosJS()
    msg.header.stamp = to_ros_time(js.stamp_ns)
    msg.name = list(js.names)
    msg.position = [float(v) for v in js.positions]
    msg.velocity = [float(v) for v in js.velocities]
    return msg


def core_joint_state(msg) -> ros.RosJointState:
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return ros.RosJointState(tuple(msg.name), tuple(msg.position), tuple(msg.velocity), int(stamp))


def core_trajectory(msg) -> ros.RosTrajectory:
    return ros.RosTrajectory(
        tuple(msg.joint_names),
        tuple(
            (
                tuple(float(v) for v in p.positions),
                p.time_from_start.sec + p.time_from_start.nanosec / 1e9,
            )
            for p in msg.points
        ),
    )


def ros_image(img: ros.RosImage):
    from sensor_msgs.msg import Image

    msg = Image()
    msg.header.stamp = to_ros_time(img.stamp_ns)
    msg.header.frame_id = img.frame_id
    msg.width, msg.height, msg.encoding, msg.step = img.width, img.height, img.encoding, img.step
    msg.is_bigendian = 0
    msg.data = bytes(img.data)
    return msg


def core_image(msg) -> ros.RosImage:
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return ros.RosImage(
        msg.width, msg.height, msg.encoding, msg.step, bytes(msg.data), stamp, msg.header.frame_id
    )


def ros_camera_info(info: ros.RosCameraInfo):
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo()
    msg.header.stamp = to_ros_time(info.stamp_ns)
    msg.header.frame_id = info.frame_id
    msg.width, msg.height = info.width, info.height
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = [float(v) for v in info.k]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(v) for v in info.p]
    return msg


def core_camera_info(msg) -> ros.RosCameraInfo:
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return ros.RosCameraInfo(
        msg.width, msg.height, tuple(float(v) for v in msg.k), stamp, msg.header.frame_id
    )


def camera_publishers(node, namespace: str) -> tuple:
    """(colour, depth, camera info) publishers under a camera namespace (ros.camera_topics)."""
    from sensor_msgs.msg import CameraInfo, Image

    c, d, i = ros.camera_topics(namespace)
    return (
        node.create_publisher(Image, c, 2),
        node.create_publisher(Image, d, 2),
        node.create_publisher(CameraInfo, i, 2),
    )


def publish_camera(publishers: tuple, img) -> None:
    """A benchtalk RgbdImage out on camera_publishers' three topics."""
    colour, depth, info = ros.camera_out(img)
    to_colour, to_depth, to_info = publishers
    to_colour.publish(ros_image(colour))
    to_depth.publish(ros_image(depth))
    to_info.publish(ros_camera_info(info))


def ros_markers(markers: list[ros.RosMarker], frame: str, stamp_ns: int):
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for mk in markers:
        m = Marker()
        m.header.frame_id = frame
        m.header.stamp = to_ros_time(stamp_ns)
        m.ns, m.id, m.type, m.action = mk.ns, mk.id, mk.type, mk.action
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in mk.position)
        qx, qy, qz, qw = ros.yaw_quaternion(mk.yaw)
        m.pose.orientation.x, m.pose.orientation.y = qx, qy
        m.pose.orientation.z, m.pose.orientation.w = qz, qw
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in mk.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in mk.color)
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in mk.points]
        m.text = mk.text
        arr.markers.append(m)
    return arr


class RosNode:
    """The rclpy context, one node and its executor thread (shared by the bridge and the sim
    as a ROS 2 robot)."""

    def __init__(self, name: str):
        localhost_only()
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"{name}-spin", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception as exc:  # the context shut down under it
            log.info("executor stopped reason=%s", exc)

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=2.0)
        except Exception:
            pass
        self.node.destroy_node()
        if self.context.ok():
            self.rclpy.shutdown(context=self.context)
        self._thread.join(3.0)


def missing_rclpy() -> str | None:
    """Why rclpy cannot be used from this Python (None: it can): the ROS 2 processes run in
    .venv-ros2 (deploy/setup.sh)."""
    import importlib.util
    import sys

    if importlib.util.find_spec("rclpy") is None:
        return (
            f"rclpy is not installed for {sys.executable}; run this with .venv-ros2/bin/python "
            "(./deploy/setup.sh makes it)"
        )
    return None
