"""The ROS 2 bridge on the bus: a thin adapter between the Zenoh bus and one rclpy node.

configure (__init__): the rclpy context and node, its publishers (reply, joint states or
  nothing, controller, gripper, markers) and subscriptions (utterances; /joint_states with
  --driver); the executor spins on a thread of its own.
activate: subscribe REPLY, SCENE, TRAJECTORY and (without --driver) JOINTS on the bus; with
  --driver, a 20 Hz tick that times the step out.
close: stop the tick and the executor, destroy the node, shut the context down.

Every ROS 2 callback hands its message to the bus's dispatcher thread (call_soon), where the
bus's own callbacks run too: the core (services/ros2/core.py) is only ever used on one thread.
The only clock here is the wall clock of the driver's step timing (now_ns), read on that thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import msgspec

from services.ros2 import core
from shared import ros2 as ros
from shared.bus import Bus, wall_ns
from shared.camera import CameraSpec
from shared.messages import (
    CAMERA_RGBD,
    JOINTS,
    QUEUE,
    REPLY,
    RGBD_GET,
    SCENE,
    SIM_EVENT,
    TEXT_IN,
    TRAJECTORY,
    JointState,
    JointTrajectory,
    QueueState,
    Reply,
    RgbdImage,
    RgbdRequest,
    SceneState,
    Utterance,
)
from shared.robot.spec import RobotSpec
from shared.ros2_node import (
    RosNode,
    camera_publishers,
    core_camera_info,
    core_image,
    core_joint_state,
    publish_camera,
    ros_joint_state,
    ros_markers,
    ros_trajectory,
    subscriptions_matched,
)

if TYPE_CHECKING:  # Pinocchio is imported only by a bridge that drives the robot
    from shared.robot.model import ArmModel

log = logging.getLogger(__name__)

CONTROLLER_WAIT_S = 10.0
"""Driving: how long a step waits for a controller to be matched on the controller topic
before it is sent anyway (and fails: its joint states do not change)."""


@dataclass(frozen=True)
class BridgeConfig:
    robot: RobotSpec
    driver: bool = False
    """The ROS 2 robot is the cell's arm (`stack up --robot-driver ros2`)."""
    utterance_topic: str = ros.UTTERANCE_TOPIC
    reply_topic: str = ros.REPLY_TOPIC
    controller_topic: str = ros.CONTROLLER_TOPIC
    gripper_topic: str = ros.GRIPPER_TOPIC
    joint_states_topic: str = ros.JOINT_STATES_TOPIC
    markers_topic: str = ros.MARKERS_TOPIC
    frame: str = ros.FRAME
    node_name: str = "benchtalk_bridge"
    camera_in: str | None = None
    """A ROS 2 camera's namespace: its frames go to perception (CAMERA_RGBD, RGBD_GET)."""
    camera_out: str | None = None
    """The namespace the sim's camera frames (CAMERA_RGBD) go out under, as Image+CameraInfo."""
    camera_position: tuple[float, float, float] = CameraSpec().position
    """The ROS 2 camera's optical centre in the robot base frame, metres (its calibration)."""
    camera_rotation: tuple[float, ...] = tuple(float(v) for v in CameraSpec().rotation.ravel())
    """Its optical frame -> the base frame, row-major 3x3."""
    driver_cfg: core.DriverConfig = core.DriverConfig()


class BridgeNode:
    def __init__(self, bus: Bus, cfg: BridgeConfig, scene: SceneState | None = None):
        self.bus = bus
        self.cfg = cfg
        robot = cfg.robot
        self.arm = tuple(robot.joints)
        self.fingers = tuple(robot.gripper.joints)
        self.max_opening = float(robot.gripper.opening[1])
        self.driver = (
            core.Driver(
                self.arm,
                self.fingers,
                self.max_opening,
                lambda _ns: bus.header(SIM_EVENT, wall_ns()),
                cfg.driver_cfg,
            )
            if cfg.driver
            else None
        )
        self._soon = getattr(bus, "call_soon", None) or (lambda fn, *a: fn(*a))
        self.turn = 0
        self.objects: dict = {o.id: o for o in scene.objects} if scene is not None else {}
        self.candidates: tuple[str, ...] = ()
        self.path: tuple[tuple[float, float, float], ...] = ()
        self.kinematics: ArmModel | None = None
        if cfg.driver:  # the tool centre point of the joint states (perception masks the arm)
            from shared.robot.model import arm_model

            self.kinematics = arm_model(robot)
        self._handles: list = []
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        self._held: deque[tuple[JointTrajectory, float]] = deque()
        """Driving: trajectories not yet given to the driver, in order (_release_held)."""

        from sensor_msgs.msg import JointState as RosJS
        from std_msgs.msg import Float64MultiArray, String
        from trajectory_msgs.msg import JointTrajectory as RosJT
        from visualization_msgs.msg import MarkerArray

        self.ros = RosNode(cfg.node_name)
        n = self.ros.node
        self.String, self.Float64MultiArray = String, Float64MultiArray
        self.pub_reply = n.create_publisher(String, cfg.reply_topic, 10)
        self.pub_traj = n.create_publisher(RosJT, cfg.controller_topic, 10)
        self.pub_gripper = n.create_publisher(Float64MultiArray, cfg.gripper_topic, 10)
        self.pub_markers = n.create_publisher(MarkerArray, cfg.markers_topic, 10)
        self.pub_joints = (
            None if cfg.driver else n.create_publisher(RosJS, cfg.joint_states_topic, 10)
        )
        n.create_subscription(
            String, cfg.utterance_topic, lambda m: self._soon(self.on_ros_utterance, m.data), 10
        )
        self.pairs = ros.FramePairs()
        self.frame: RgbdImage | None = None
        self.frames = 0
        self.pub_camera: tuple[Any, Any, Any] | None = None
        """The camera's colour, depth and CameraInfo publishers (with camera_out)."""
        if cfg.camera_out:
            self.pub_camera = camera_publishers(n, cfg.camera_out)
        if cfg.camera_in:
            from sensor_msgs.msg import CameraInfo, Image

            c, d, i = ros.camera_topics(cfg.camera_in)
            n.create_subscription(
                Image, c, lambda m: self._soon(self.on_ros_camera, core_image(m)), 2
            )
            n.create_subscription(
                Image, d, lambda m: self._soon(self.on_ros_camera, core_image(m)), 2
            )
            n.create_subscription(
                CameraInfo, i, lambda m: self._soon(self.on_ros_camera, core_camera_info(m)), 2
            )
        if cfg.driver:
            n.create_subscription(
                RosJS,
                cfg.joint_states_topic,
                lambda m: self._soon(self.on_ros_joints, core_joint_state(m)),
                50,
            )

    # -- lifecycle ---------------------------------------------------------------------------

    def activate(self) -> None:
        b = self.bus
        self._handles = [
            b.subscribe(REPLY, self.on_reply),
            b.subscribe(SCENE, self.on_scene),
            b.subscribe(TRAJECTORY, self.on_trajectory),
            b.subscribe(QUEUE, self.on_queue),
        ]
        if self.cfg.camera_out:
            self._handles.append(b.subscribe(CAMERA_RGBD, self.on_rgbd))
        if self.cfg.camera_in:
            self._handles.append(b.serve(RGBD_GET, self.on_rgbd_get))
        if self.driver is None:
            self._handles.append(b.subscribe(JOINTS, self.on_joints))
        else:
            self._ticker = threading.Thread(
                target=self._tick_loop, args=(self.driver,), name="ros2-tick", daemon=True
            )
            self._ticker.start()
        self.ros.start()
        log.info(
            "ros2 bridge active driver=%s utterances=%s replies=%s controller=%s gripper=%s "
            "joint_states=%s markers=%s",
            self.cfg.driver,
            self.cfg.utterance_topic,
            self.cfg.reply_topic,
            self.cfg.controller_topic,
            self.cfg.gripper_topic,
            self.cfg.joint_states_topic,
            self.cfg.markers_topic,
        )

    def close(self) -> None:
        self._stop.set()
        for h in self._handles:
            h.close()
        self._handles = []
        self.ros.close()

    # -- from ROS 2 --------------------------------------------------------------------------

    def on_ros_utterance(self, data: str) -> None:
        text, problem = core.utterance_text(data)
        if problem:
            log.info("utterance refused reason=%s", problem)
            self.pub_reply.publish(self.String(data=problem))
            return
        self.turn += 1
        stamp = wall_ns()
        log.info("utterance turn=%d text=%r", self.turn, text)
        self.bus.publish(
            TEXT_IN,
            Utterance(header=self.bus.header(TEXT_IN, stamp), text=text, turn=self.turn),
        )

    def on_ros_joints(self, msg: ros.RosJointState) -> None:
        driver, kinematics = self.driver, self.kinematics
        if driver is None or kinematics is None:  # subscribed with --driver, which has both
            return
        js = core.joint_state_in(msg, self.arm, self.fingers, self.bus.header(JOINTS, wall_ns()))
        if js is not None:
            tcp = _tcp(kinematics, js.positions)
            self.bus.publish(JOINTS, msgspec.structs.replace(js, tcp=tcp))
        self._act(driver.on_joints(msg, time.monotonic_ns()))

    def on_ros_camera(self, msg) -> None:
        pair = self.pairs.add(msg)
        if pair is None:
            return
        colour, depth, info = pair
        try:
            frame = ros.camera_in(
                colour,
                depth,
                info,
                self.cfg.camera_position,
                self.cfg.camera_rotation,
                self.bus.header(CAMERA_RGBD, colour.stamp_ns or wall_ns()),
            )
        except ValueError as exc:
            log.warning("camera frame dropped reason=%s", exc)
            return
        self.frame = frame
        self.frames += 1
        if self.frames == 1:
            log.info("first camera frame width=%d height=%d", info.width, info.height)
        self.bus.publish(CAMERA_RGBD, frame)

    # -- from the bus ------------------------------------------------------------------------

    def on_rgbd(self, img: RgbdImage) -> None:
        if img.error or self.pub_camera is None:
            return
        publish_camera(self.pub_camera, img)

    def on_rgbd_get(self, _req: RgbdRequest) -> RgbdImage:
        if self.frame is None:
            raise RuntimeError(f"no frame from the ROS 2 camera {self.cfg.camera_in} yet")
        return self.frame

    def on_reply(self, reply: Reply) -> None:
        if reply.kind == "scene":  # an edit's reply, not a turn's
            return
        # turns count on from the last one said on the bus (by any front end): another
        # front end's turn numbers are never reused, nor the reasoner's command ids of them
        self.turn = max(self.turn, reply.turn)
        self.pub_reply.publish(self.String(data=core.reply_text(reply)))
        if tuple(reply.candidates) != self.candidates:  # a turn's candidates, or none left
            self.candidates = tuple(reply.candidates)
            self._publish_markers(reply.header.stamp_ns)

    def on_scene(self, scene: SceneState) -> None:
        self.objects = {o.id: o for o in scene.objects}
        self._publish_markers(scene.header.stamp_ns)

    def on_queue(self, q: QueueState) -> None:
        path = tuple(p for c in q.commands for p in c.tcp_path)
        if path != self.path:
            self.path = path
            self._publish_markers(q.header.stamp_ns)

    def on_joints(self, js: JointState) -> None:
        if self.pub_joints is None:  # subscribed without --driver, which publishes them
            return
        self.pub_joints.publish(ros_joint_state(core.joint_state_out(js, self.fingers)))

    def on_trajectory(self, traj: JointTrajectory) -> None:
        log.info(
            "step command=%s step=%d label=%s points=%d gripper=%s",
            traj.command_id,
            traj.step,
            traj.label,
            len(traj.times),
            traj.gripper,
        )
        if self.driver is not None:
            self._held.append((traj, time.monotonic()))
            self._release_held(self.driver)
            if self._held:  # it is held too, last
                log.warning("no controller on %s yet; the step waits", self.cfg.controller_topic)
            return
        # the sim runs it: mirrored on ROS 2 (the trajectory, then its gripper command)
        if traj.positions:
            self.pub_traj.publish(ros_trajectory(core.trajectory_out(traj)))
        cmd = core.gripper_out(traj, self.max_opening)
        if cmd is not None:
            self.pub_gripper.publish(self.Float64MultiArray(data=[cmd]))

    # -- internals ---------------------------------------------------------------------------

    def _tick_loop(self, driver: core.Driver) -> None:
        while not self._stop.wait(0.05):
            self._soon(self._tick, driver)

    def _tick(self, driver: core.Driver) -> None:
        if self._held:
            self._release_held(driver)
        self._act(driver.on_tick(time.monotonic_ns()))

    def _release_held(self, driver: core.Driver) -> None:
        """The held trajectories to the driver, in order. One that moves the arm waits for a
        controller matched on the controller topic (DDS discovery may be under way, and a
        trajectory published before is lost: subscriptions_matched), at most CONTROLLER_WAIT_S:
        the driver then fails the step, its joint states unchanged."""
        while self._held:
            traj, since = self._held[0]
            waited = time.monotonic() - since
            held = traj.positions and not subscriptions_matched(self.ros.node, self.pub_traj)
            if held and waited < CONTROLLER_WAIT_S:
                return
            if waited >= CONTROLLER_WAIT_S:
                log.warning("no controller on %s after %.0f s", self.cfg.controller_topic, waited)
            self._held.popleft()
            self._act(driver.on_trajectory(traj, time.monotonic_ns()))

    def _act(self, actions) -> None:
        for kind, value in actions:
            if kind == "trajectory":
                self.pub_traj.publish(ros_trajectory(value))
            elif kind == "gripper":
                self.pub_gripper.publish(self.Float64MultiArray(data=[float(value)]))
            elif kind == "event":
                ev = value
                log.info(
                    "step end command=%s step=%d status=%s detail=%s",
                    ev.command_id,
                    ev.step,
                    ev.status,
                    ev.detail,
                )
                self.bus.publish(SIM_EVENT, ev)

    def _publish_markers(self, stamp_ns: int) -> None:
        markers = ros.object_markers(tuple(self.objects.values()))
        markers += ros.candidate_markers(self.candidates, self.objects)
        markers.append(ros.path_marker(self.path))
        self.pub_markers.publish(ros_markers(markers, self.cfg.frame, stamp_ns))


def _tcp(am: ArmModel, q: Sequence[float]) -> tuple[float, float, float]:
    """The tool centre point at joints q (metres; the model's forward kinematics)."""
    import numpy as np
    import pinocchio as pin

    pin.forwardKinematics(am.model, am.data, np.asarray(q, dtype=float))
    m = pin.updateFramePlacement(am.model, am.data, am.tcp)
    x, y, z = (float(v) for v in m.translation)
    return (x, y, z)
