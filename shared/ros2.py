"""benchtalk's messages and the fields of ROS 2 messages, for every part of benchtalk that
speaks ROS 2 (services/ros2's bridge, services/sim/ros2_robot.py's sim as a ROS 2 robot). Pure:
no rclpy, no clock; ROS messages are small dataclasses of their fields here (RosJointState,
RosTrajectory, RosImage, RosCameraInfo, RosMarker), copied into rclpy's message objects by
shared/ros2_node.py.

Conventions kept: the robot base frame (metres, x away, y left, z up; markers in FRAME);
joint positions in radians, finger joints in metres (each finger's travel from the centre);
the gripper command is the opening between the pads in metres, 0 closes; ROS puts pixel
centres at integer coordinates and benchtalk (shared/camera.py) at +0.5, so cx and cy differ
by half a pixel between a CameraInfo and benchtalk's CameraInfo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.messages import CameraInfo, Header, JointTrajectory, RgbdImage, SceneObject
from shared.vectors import vec3

DISCOVERY = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
"""The environment of every ROS 2 process benchtalk starts: DDS discovers on this machine only
(shared.ros2_node.localhost_only sets it in-process; `stack up` gives it to its children)."""

UTTERANCE_TOPIC = "/benchtalk/utterance"
REPLY_TOPIC = "/benchtalk/reply"
CONTROLLER_TOPIC = "/joint_trajectory_controller/joint_trajectory"
GRIPPER_TOPIC = "/gripper_controller/commands"
JOINT_STATES_TOPIC = "/joint_states"
MARKERS_TOPIC = "/benchtalk/markers"
FRAME = "base_link"
"""The robot base frame of every marker (benchtalk's frame: metres, x away, y left, z up)."""
OBJECTS_TOPIC = "/benchtalk_sim/objects"
"""The sim as a ROS 2 robot: its objects where physics put them (the truth)."""


@dataclass(frozen=True)
class RosJointState:
    """sensor_msgs/JointState's fields (stamp in nanoseconds)."""

    names: tuple[str, ...]
    positions: tuple[float, ...]
    velocities: tuple[float, ...] = ()
    stamp_ns: int = 0


@dataclass(frozen=True)
class RosTrajectory:
    """trajectory_msgs/JointTrajectory's fields: joint names and (positions, time_from_start
    in seconds) per point."""

    joint_names: tuple[str, ...]
    points: tuple[tuple[tuple[float, ...], float], ...]


def split_seconds(t: float) -> tuple[int, int]:
    """builtin_interfaces/Duration's (sec, nanosec) of `t` seconds (t >= 0)."""
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def trajectory_in(
    msg: RosTrajectory, command_id: str, step: int, header: Header
) -> JointTrajectory:
    """A ROS 2 JointTrajectory as a benchtalk step (the sim as a ROS 2 robot runs it)."""
    return JointTrajectory(
        header=header,
        command_id=command_id,
        step=step,
        label="ros2 trajectory",
        names=tuple(msg.joint_names),
        times=tuple(t for _, t in msg.points),
        positions=tuple(p for p, _ in msg.points),
    )


def gripper_in(opening: float, command_id: str, step: int, header: Header) -> JointTrajectory:
    """A gripper command as a benchtalk gripper step with no arm motion: 0 (or less) closes,
    more opens the fingers to that opening (metres)."""
    close = opening <= 0.0
    return JointTrajectory(
        header=header,
        command_id=command_id,
        step=step,
        label="ros2 gripper",
        names=(),
        times=(),
        positions=(),
        gripper="close" if close else "open",
        opening=None if close else float(opening),
    )


# -- markers for RViz ---------------------------------------------------------------------------

CUBE, SPHERE, CYLINDER, LINE_STRIP = 1, 2, 3, 4
"""visualization_msgs/Marker types."""
ADD, DELETE, DELETEALL = 0, 2, 3

COLORS = {
    "red": (0.85, 0.1, 0.1),
    "green": (0.1, 0.7, 0.2),
    "blue": (0.15, 0.3, 0.9),
    "yellow": (0.95, 0.85, 0.1),
    "white": (0.95, 0.95, 0.95),
    "black": (0.1, 0.1, 0.1),
    "gray": (0.5, 0.5, 0.5),
    "grey": (0.5, 0.5, 0.5),
    "orange": (1.0, 0.55, 0.0),
}


@dataclass(frozen=True)
class RosMarker:
    """visualization_msgs/Marker's fields used here (metres, the robot base frame)."""

    ns: str
    id: int
    type: int
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    points: tuple[tuple[float, float, float], ...] = ()
    text: str = ""
    action: int = ADD


def object_markers(objects: tuple[SceneObject, ...], ns: str = "objects") -> list[RosMarker]:
    out = [RosMarker(ns, 0, CUBE, action=DELETEALL)]
    for i, o in enumerate(sorted(objects, key=lambda o: o.id), start=1):
        shape = str(o.properties.get("shape", ""))
        kind = CYLINDER if shape in ("cylindrical", "round") else CUBE
        rgb = COLORS.get(str(o.properties.get("color", "")).lower(), (0.6, 0.6, 0.6))
        alpha = 0.4 if o.type in ("conveyor", "workbench", "cassette", "hole") else 1.0
        out.append(
            RosMarker(
                ns,
                i,
                kind,
                vec3(o.position),
                o.yaw,
                vec3(max(s, 1e-3) for s in o.size),
                (*rgb, alpha),
                text=o.id,
            )
        )
    return out


def candidate_markers(
    candidates: tuple[str, ...], objects: dict[str, SceneObject], ns: str = "candidates"
) -> list[RosMarker]:
    """A sphere over each current candidate (the reply's), named by its id."""
    out = [RosMarker(ns, 0, SPHERE, action=DELETEALL)]
    for i, oid in enumerate(candidates, start=1):
        o = objects.get(oid)
        if o is None:
            continue
        top = (o.position[0], o.position[1], o.position[2] + o.size[2] / 2 + 0.02)
        out.append(
            RosMarker(ns, i, SPHERE, top, scale=(0.015,) * 3, color=(1.0, 0.0, 1.0, 1.0), text=oid)
        )
    return out


def path_marker(points: tuple[tuple[float, float, float], ...], ns: str = "path") -> RosMarker:
    """The planned path of the tool centre point (the queued commands') as one line strip;
    none queued: the strip is deleted."""
    if len(points) < 2:
        return RosMarker(ns, 1, LINE_STRIP, action=DELETE)
    return RosMarker(
        ns, 1, LINE_STRIP, scale=(0.004, 0.0, 0.0), color=(0.0, 0.8, 1.0, 1.0), points=points
    )


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `yaw` about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


# -- the camera: sensor_msgs/Image + CameraInfo <-> RgbdImage ------------------------------------

COLOR_ENCODINGS = {
    "rgb8": (3, (0, 1, 2)),
    "bgr8": (3, (2, 1, 0)),
    "rgba8": (4, (0, 1, 2)),
    "bgra8": (4, (2, 1, 0)),
}
"""Colour encodings taken in: bytes a pixel, and where its r, g, b are."""
CAMERA_FRAME = "camera_color_optical_frame"


@dataclass(frozen=True)
class RosImage:
    """sensor_msgs/Image's fields."""

    width: int
    height: int
    encoding: str
    step: int
    data: bytes
    stamp_ns: int = 0
    frame_id: str = CAMERA_FRAME


@dataclass(frozen=True)
class RosCameraInfo:
    """sensor_msgs/CameraInfo's fields used here: the size and K (row-major 3x3; ROS's pixel
    centres are at integer coordinates, benchtalk's at +0.5: cx, cy differ by half a pixel)."""

    width: int
    height: int
    k: tuple[float, ...]
    stamp_ns: int = 0
    frame_id: str = CAMERA_FRAME

    @property
    def p(self) -> tuple[float, ...]:
        k = self.k
        return (k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0)


def camera_out(img: RgbdImage) -> tuple[RosImage, RosImage, RosCameraInfo]:
    """A frame of the sim's camera as colour (rgb8), depth (32FC1, metres) and CameraInfo."""
    i, ns = img.info, img.header.stamp_ns
    colour = RosImage(i.width, i.height, "rgb8", i.width * 3, img.rgb, ns)
    depth = RosImage(i.width, i.height, "32FC1", i.width * 4, img.depth, ns)
    k = (i.fx, 0.0, i.cx - 0.5, 0.0, i.fy, i.cy - 0.5, 0.0, 0.0, 1.0)
    return colour, depth, RosCameraInfo(i.width, i.height, k, ns)


def _rows(img: RosImage, pixel: int) -> bytes:
    """The image's pixels without row padding; ValueError when the bytes do not fit."""
    row = img.width * pixel
    if img.step < row or len(img.data) < img.step * (img.height - 1) + row:
        raise ValueError(
            f"{img.encoding} image {img.width}x{img.height} with step {img.step} has "
            f"{len(img.data)} bytes"
        )
    if img.step == row:
        return bytes(img.data[: row * img.height])
    return b"".join(img.data[r * img.step : r * img.step + row] for r in range(img.height))


def camera_in(
    colour: RosImage,
    depth: RosImage,
    info: RosCameraInfo,
    position: tuple[float, float, float],
    rotation: tuple[float, ...],
    header: Header,
) -> RgbdImage:
    """A ROS 2 camera's colour and (aligned) depth frame with its CameraInfo as benchtalk's
    RgbdImage; the pose (optical frame in the robot base frame) is the camera's calibration.
    Depth 32FC1 (metres, NaN and inf as nothing) or 16UC1 (millimetres). ValueError says why
    a frame cannot be taken."""
    import numpy as np

    if colour.encoding not in COLOR_ENCODINGS:
        raise ValueError(
            f"colour encoding {colour.encoding!r}: one of {', '.join(COLOR_ENCODINGS)}"
        )
    if (colour.width, colour.height) != (depth.width, depth.height) or (
        colour.width,
        colour.height,
    ) != (info.width, info.height):
        raise ValueError(
            f"colour {colour.width}x{colour.height}, depth {depth.width}x{depth.height} and "
            f"camera info {info.width}x{info.height} differ: align the depth to the colour"
        )
    if len(info.k) != 9 or info.k[0] <= 0 or info.k[4] <= 0:
        raise ValueError("the camera info has no intrinsics (K)")
    n, order = COLOR_ENCODINGS[colour.encoding]
    rgb = np.frombuffer(_rows(colour, n), np.uint8).reshape(colour.height, colour.width, n)
    rgb = np.ascontiguousarray(rgb[..., list(order)])
    if depth.encoding == "32FC1":
        d = np.frombuffer(_rows(depth, 4), "<f4").reshape(depth.height, depth.width).copy()
        d[~np.isfinite(d)] = 0.0
    elif depth.encoding == "16UC1":
        d = np.frombuffer(_rows(depth, 2), "<u2").reshape(depth.height, depth.width)
        d = d.astype(np.float32) / 1000.0
    else:
        raise ValueError(f"depth encoding {depth.encoding!r}: 32FC1 (metres) or 16UC1 (mm)")
    k = info.k
    cam = CameraInfo(
        width=info.width,
        height=info.height,
        fx=float(k[0]),
        fy=float(k[4]),
        cx=float(k[2]) + 0.5,
        cy=float(k[5]) + 0.5,
        position=vec3(position),
        rotation=tuple(float(v) for v in rotation),
    )
    return RgbdImage(header=header, info=cam, rgb=rgb.tobytes(), depth=d.astype("<f4").tobytes())


@dataclass
class FramePairs:
    """The latest colour, depth and camera info; a colour and a depth frame make a pair when
    their stamps are within `skew_ns` (a driver stamps an aligned pair alike)."""

    skew_ns: int = 50_000_000
    colour: RosImage | None = None
    depth: RosImage | None = None
    info: RosCameraInfo | None = None

    def add(self, msg) -> tuple[RosImage, RosImage, RosCameraInfo] | None:
        if isinstance(msg, RosCameraInfo):
            self.info = msg
            return None
        if msg.encoding in COLOR_ENCODINGS:
            self.colour = msg
        else:
            self.depth = msg
        c, d = self.colour, self.depth
        if (
            c is None
            or d is None
            or self.info is None
            or abs(c.stamp_ns - d.stamp_ns) > self.skew_ns
        ):
            return None
        self.colour = self.depth = None
        return c, d, self.info


def camera_topics(namespace: str) -> tuple[str, str, str]:
    """A camera driver's colour, aligned depth and camera info topics under `namespace` (the
    names of the RealSense ROS 2 wrapper with align_depth on)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return (
        f"{ns}/color/image_raw",
        f"{ns}/aligned_depth_to_color/image_raw",
        f"{ns}/color/camera_info",
    )
