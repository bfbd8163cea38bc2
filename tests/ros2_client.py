"""A ROS 2 node that talks to the cell (tests/test_ros2_integration.py; runs in .venv-ros2,
inside the test's network namespace): each line given is published as std_msgs/String on the
utterance topic once the previous one's reply came on the reply topic. It also listens to the
controller topic, /joint_states, the bridge's markers and the sim robot's objects.

Prints one JSON line per event on stdout: {"ready": ...}, {"said": line}, {"reply": text,
"trajectories": n, "candidates": [...]} and at the end {"end": {...}} with the trajectories
seen, the joint states seen, the candidates after each reply and the objects' last positions.

python -m tests.ros2_client [--timeout S] LINE...
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from typing import Any

from shared import ros2 as ros

Seen = dict[str, Any]
"""A JSON object of what the client saw (printed as it is)."""


def main(argv=None) -> int:
    from shared.ros2_node import localhost_only

    parser = argparse.ArgumentParser()
    parser.add_argument("lines", nargs="*")
    parser.add_argument("--timeout", type=float, default=180.0)
    parser.add_argument("--settle", type=float, default=2.0)
    parser.add_argument("--camera", action="store_true", help="wait for /camera's publisher too")
    parser.add_argument(
        "--robot",
        action="store_true",
        help="a ROS 2 robot drives: wait until its controller subscription is in the graph too",
    )
    args = parser.parse_args(argv)
    localhost_only()
    import rclpy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory
    from visualization_msgs.msg import MarkerArray

    rclpy.init()
    node = rclpy.create_node("benchtalk_test_client")
    replies: queue.Queue = queue.Queue()
    # what the end's JSON reports, gathered as the callbacks come
    trajectories: list[Seen] = []
    """Each trajectory on the controller topic: its joints, its points, when it came."""
    ends: list[tuple[float, ...]] = []
    candidates: list[str] = []
    path: list[int] = []
    """The path markers' points (one item, once the markers came)."""
    objects: dict[str, list[float]] = {}
    joint_states = [0]
    camera: Seen = {"colour": 0, "depth": 0, "info": 0, "encodings": [], "k": []}

    def on_traj(m) -> None:
        trajectories.append(
            {"joints": list(m.joint_names), "points": len(m.points), "t": time.time()}
        )
        ends.append(tuple(m.points[-1].positions) if m.points else ())

    def on_markers(m) -> None:
        candidates[:] = [mk.text for mk in m.markers if mk.ns == "candidates" and mk.action == 0]
        path[:] = [sum(len(mk.points) for mk in m.markers if mk.ns == "path" and mk.action == 0)]

    def on_objects(m) -> None:
        for mk in m.markers:
            if mk.action == 0:
                p = mk.pose.position
                objects[mk.text] = [p.x, p.y, p.z]

    states: list[tuple[float, dict[str, float]]] = []

    def on_js(m) -> None:  # when the robot published it (its stamp, the wall clock)
        joint_states[0] += 1
        at = m.header.stamp.sec + m.header.stamp.nanosec / 1e9
        states.append((at, dict(zip(m.name, m.position))))

    from sensor_msgs.msg import CameraInfo, Image

    colour_t, depth_t, info_t = ros.camera_topics("/camera")

    def on_image(kind: str):
        def got(m) -> None:
            camera[kind] += 1
            if m.encoding not in camera["encodings"]:
                camera["encodings"].append(m.encoding)
            camera["size"] = [m.width, m.height]

        return got

    def on_info(m) -> None:
        camera["info"] += 1
        camera["k"] = list(m.k)

    node.create_subscription(Image, colour_t, on_image("colour"), 2)
    node.create_subscription(Image, depth_t, on_image("depth"), 2)
    node.create_subscription(CameraInfo, info_t, on_info, 2)
    pub = node.create_publisher(String, ros.UTTERANCE_TOPIC, 10)
    node.create_subscription(String, ros.REPLY_TOPIC, lambda m: replies.put(m.data), 10)
    node.create_subscription(JointTrajectory, ros.CONTROLLER_TOPIC, on_traj, 10)
    node.create_subscription(JointState, ros.JOINT_STATES_TOPIC, on_js, 1000)  # keep them all
    node.create_subscription(MarkerArray, ros.MARKERS_TOPIC, on_markers, 10)
    node.create_subscription(MarkerArray, ros.OBJECTS_TOPIC, on_objects, 10)

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)

    def say(obj) -> None:
        print(json.dumps(obj), flush=True)

    deadline = time.monotonic() + 60
    while (
        pub.get_subscription_count() == 0
        or node.count_publishers(ros.REPLY_TOPIC) == 0
        or node.count_publishers(ros.JOINT_STATES_TOPIC) == 0
        or (args.camera and node.count_publishers(colour_t) == 0)
        # this client listens on the controller topic too: the robot's is the second
        or (args.robot and node.count_subscribers(ros.CONTROLLER_TOPIC) < 2)
    ):
        if time.monotonic() > deadline:
            say({"error": "no bridge (utterances, replies) or no robot (joint states) came"})
            return 1
        spin_for(0.1)
    spin_for(0.5)
    say({"ready": True})
    last_reply_at = time.time()
    for line in args.lines:
        pub.publish(String(data=line))
        say({"said": line, "t": time.time()})
        deadline = time.monotonic() + args.timeout
        text = None
        while text is None:
            try:
                text = replies.get_nowait()
            except queue.Empty:
                if time.monotonic() > deadline:
                    say({"error": f"no reply to {line!r} in {args.timeout:g} s"})
                    return 1
                rclpy.spin_once(node, timeout_sec=0.05)
        last_reply_at = time.time()
        spin_for(0.3)  # the markers of the reply
        say(
            {
                "reply": text,
                "t": time.time(),
                "trajectories": len(trajectories),
                "candidates": list(candidates),
                "path": path[0] if path else 0,
            }
        )
    spin_for(args.settle)
    # each trajectory's end: how near the joint states published (the robot's stamps) between
    # its arrival and the next one's (or the last reply's) came to it, radians (the largest
    # joint's error at the nearest state). Times are the wall clock, the robot's and ours.
    marks = [t["t"] for t in trajectories] + [last_reply_at]
    nearest: list[float | None] = []
    for i, t in enumerate(trajectories):
        names = t["joints"]
        window = [q for at, q in states if marks[i] <= at <= marks[i + 1]]
        errs = [
            max(abs(q[n] - e) for n, e in zip(names, ends[i]))
            for q in window
            if all(n in q for n in names)
        ]
        nearest.append(min(errs) if errs else None)
    seen = {
        "trajectories": trajectories,
        "joint_states": joint_states[0],
        "candidates": candidates,
        "objects": objects,
        "camera": camera,
        "ends": [list(e) for e in ends],
        "nearest": nearest,
    }
    if path:
        seen["path"] = path[0]
    say({"end": seen})
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
