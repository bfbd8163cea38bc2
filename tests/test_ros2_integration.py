"""benchtalk on ROS 2 (issue 36), with real rclpy nodes in a network namespace that has only
loopback (DDS cannot leave it; every process also has ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST):
`benchtalk stack up --robot-driver ros2` (no benchtalk sim: the ROS 2 bridge drives a ROS 2
robot), the MuJoCo cell as that robot (services/sim/ros2_robot.py), and a ROS 2 node
(tests/ros2_client.py) that says the paper's dialogue 2 line by line as std_msgs/String."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from deploy import dialogues
from shared import ros2 as ros
from shared.scene import PAPER_SCENE, scene_state

ROOT = Path(__file__).resolve().parent.parent
ROS_PY = ROOT / ".venv-ros2" / "bin" / "python"
ENDPOINT = "tcp/127.0.0.1:7447"  # the namespace's own loopback
SERVICES = "language,spatial,motion,reasoning,ros2"
TOLERANCE = 0.005  # the driver's (services/ros2/core.py DriverConfig.tolerance)


def _why_not() -> str | None:
    if not ROS_PY.exists():
        return "no .venv-ros2 (deploy/setup.sh makes it)"
    if shutil.which("ip") is None:
        return "no ip command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root"
    return None


pytestmark = [
    pytest.mark.integration,
    pytest.mark.slow,
    pytest.mark.xdist_group("netns"),
    pytest.mark.skipif(_why_not() is not None, reason=_why_not() or ""),
    pytest.mark.timeout(600),
]


@pytest.fixture
def netns():
    name = "bt36" + secrets.token_hex(3)
    subprocess.run(["ip", "netns", "add", name], check=True)
    subprocess.run(["ip", "-n", name, "link", "set", "lo", "up"], check=True)
    links = subprocess.run(
        ["ip", "-n", name, "-o", "link"], check=True, capture_output=True, text=True
    ).stdout
    assert [ln.split(":")[1].strip() for ln in links.splitlines()] == ["lo"]
    yield name
    pids = subprocess.run(["ip", "netns", "pids", name], capture_output=True, text=True).stdout
    for pid in pids.split():
        try:
            os.kill(int(pid), 9)
        except ProcessLookupError:
            pass
    subprocess.run(["ip", "netns", "del", name], check=False)


def _env() -> dict[str, str]:
    return {
        **os.environ,
        **ros.DISCOVERY,
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl"),
    }


def _in(ns: str, *argv: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *argv]


def _up(ns: str, out: Path, only: str, *flags: str) -> None:
    """`stack up --detach` in the namespace, its services `only`, with `flags`."""
    done = subprocess.run(
        _in(
            ns,
            sys.executable,
            "-m",
            "deploy.cli",
            "stack",
            "up",
            "--detach",
            "--timeout",
            "240",
            *flags,
            "--connect",
            ENDPOINT,
            "--out",
            str(out),
            "--only",
            only,
        ),
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def _stack(ns: str, out: Path, *extra: str) -> None:
    """The stack with the ROS 2 robot as its driver; `extra`: services, or flags (-...)."""
    _up(
        ns,
        out,
        SERVICES + "".join(f",{e}" for e in extra if not e.startswith("-")),
        "--robot-driver",
        "ros2",
        *(e for e in extra if e.startswith("-")),
    )


def _down(ns: str, out: Path) -> None:
    subprocess.run(
        _in(ns, sys.executable, "-m", "deploy.cli", "stack", "down", "--out", str(out)),
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        timeout=120,
    )


def _talk(ns: str, lines: list[str], *flags: str) -> list[dict]:
    done = subprocess.run(
        _in(ns, str(ROS_PY), "-m", "tests.ros2_client", *flags, "--", *lines),
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=400,
    )
    events = [json.loads(ln) for ln in done.stdout.splitlines() if ln.startswith("{")]
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    return events


def _dialogue():
    return next(d for d in dialogues.load() if d.name == "dialogue-2")


def _objects_at(positions: dict[str, list[float]]):
    """The scene's objects where the sim robot says they are (its objects MarkerArray)."""
    scene = scene_state(PAPER_SCENE, source="test")
    return {
        o.id: o.__class__(
            **{
                **{f: getattr(o, f) for f in o.__struct_fields__},
                "position": tuple(positions[o.id]),
            }
        )
        if o.id in positions
        else o
        for o in scene.objects
    }


def test_dialogue_two_from_a_ros2_node_runs_on_the_sim_as_ros2_robot(netns, tmp_path):
    d = _dialogue()
    out = tmp_path / "stack"
    _stack(netns, out, "ros2_robot", "--ros2-sim-robot")
    try:
        events = _talk(netns, [t.user for t in d.turns], "--robot")
    finally:
        _down(netns, out)
    replies = [e for e in events if "reply" in e]
    assert len(replies) == len(d.turns)
    for turn, r in zip(d.turns, replies):  # every reply as the paper prints it
        assert dialogues.reply_problem(turn, r["reply"]) is None, (turn.user, r["reply"])
    assert replies[-1]["reply"] == "I put Y16 into hole three."
    # the markers: the five candidates, then two
    assert len(replies[0]["candidates"]) == 5 and "Y16" in replies[0]["candidates"]
    assert sorted(replies[1]["candidates"]) == ["Y13", "Y16"]
    assert replies[2]["candidates"] == ["Y16"]  # the one left
    # the planned path: shown once Y16's pick is queued, longer with the place, gone after
    assert replies[1]["path"] == 0 < replies[2]["path"] < replies[3]["path"]
    assert replies[-1]["path"] == 0
    end = next(e["end"] for e in events if "end" in e)
    said_execute = next(e["t"] for e in events if e.get("said") == "Execute")
    trajs = end["trajectories"]
    # on execute, the steps arrive on the controller topic (none before it)
    assert len(trajs) >= 6 and all(t["t"] > said_execute for t in trajs)
    assert all(t["joints"] == ["j1", "j2", "j3", "j4", "j5", "j6"] for t in trajs)
    assert replies[-2]["trajectories"] == 0 and replies[-1]["trajectories"] == len(trajs)
    # each step reported done only once the joint states reached its end: the next step (and
    # the last reply) came only after the robot's /joint_states were there
    assert all(n is not None and n < TOLERANCE for n in end["nearest"]), end["nearest"]
    assert end["joint_states"] > 100
    problems = dialogues.end_problems(d, _objects_at(end["objects"]))
    assert problems == [], problems  # Y16 ends in hole three


def test_a_driver_that_stops_mid_step_fails_the_step_with_a_reply_naming_it(netns, tmp_path):
    d = _dialogue()
    out = tmp_path / "stack"
    _stack(netns, out)
    robot = subprocess.Popen(
        _in(netns, str(ROS_PY), "-m", "services.sim.ros2_robot", "--halt-in", "3"),
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "robot.log", "w"),
    )
    try:
        events = _talk(netns, [t.user for t in d.turns], "--robot")
    finally:
        robot.terminate()
        robot.wait(30)
        _down(netns, out)
    replies = [e["reply"] for e in events if "reply" in e]
    assert "protective stop" in (tmp_path / "robot.log").read_text()
    last = replies[-1]
    print(f"the halted execute's reply: {last}")
    # the third trajectory is step 2 of the pick, the descent onto Y16
    assert last.startswith(
        "I stopped: the robot stopped in step 2 (descend): its joint "
        "states have not changed for 2 s and "
    ), last
    end = next(e["end"] for e in events if "end" in e)
    # every step before the halted one was reached; the halted one never was
    assert all(n < TOLERANCE for n in end["nearest"][:-1]), end["nearest"]
    assert end["nearest"][-1] > TOLERANCE
    assert dialogues.end_problems(d, _objects_at(end["objects"]))  # Y16 is not in hole three


PROBE = """
import sys, time, msgspec
from shared.service import open_bus
from shared.messages import SCENE_GET, SceneRequest
bus = open_bus("probe", sys.argv[1])
deadline = time.monotonic() + 120
while True:
    try:
        s = bus.request(SCENE_GET, SceneRequest(header=bus.header(SCENE_GET, 0)), 5)
        if s.objects:
            break
    except Exception as exc:
        if time.monotonic() > deadline:
            raise SystemExit(f"no perceived scene: {exc}")
        time.sleep(0.5)
print(msgspec.json.encode(s).decode())
bus.close()
"""


def _reference_scene():
    """The paper's scene as perception sees it through the sim's own camera (in memory)."""
    from services.perception.config import PerceptionConfig
    from services.perception.node import PerceptionNode
    from services.sim.config import SimConfig
    from services.sim.node import SimNode
    from shared.bus import MemoryBus
    from shared.camera import CameraSpec
    from shared.messages import SCENE_GET, SceneRequest

    hub = MemoryBus("sim")
    sim = SimNode(hub, SimConfig(camera=CameraSpec(rate_hz=0), perceive=True))
    perception = PerceptionNode(hub.endpoint("perception"), PerceptionConfig())
    perception._first_look = lambda: None  # the sim sends a frame as it starts (one thread)
    perception.activate()
    sim.activate()
    try:
        test = hub.endpoint("test")
        return test.request(SCENE_GET, SceneRequest(header=test.header(SCENE_GET, 0)), 30)
    finally:
        perception.close()
        sim.close()


def test_perception_through_a_ros2_camera_sees_what_the_sims_own_camera_shows(netns, tmp_path):
    import msgspec

    from shared.messages import SceneState

    out = tmp_path / "stack"
    _stack(
        netns,
        out,
        "perception",
        "ros2_robot",
        "--perceive",
        "--ros2-sim-robot",
        "--camera=ros2:/camera",
    )
    try:
        done = subprocess.run(
            _in(netns, sys.executable, "-c", PROBE, ENDPOINT),
            cwd=ROOT,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=200,
        )
    finally:
        _down(netns, out)
    assert done.returncode == 0, done.stderr[-3000:]
    seen = msgspec.json.decode(done.stdout.strip().splitlines()[-1], type=SceneState)
    assert seen.header.source == "perception"
    ref = _reference_scene()
    ours, theirs = {o.id: o for o in seen.objects}, {o.id: o for o in ref.objects}
    assert sum(o.type == "manufacturing" for o in ref.objects) == 18
    assert set(ours) == set(theirs)  # the same ids
    offs = {}
    for oid, o in ours.items():
        offs[oid] = max(abs(a - b) for a, b in zip(o.position, theirs[oid].position))
        assert offs[oid] <= 0.002, (oid, o.position, theirs[oid].position)
        assert o.properties == theirs[oid].properties
    print(
        f"perceived through ROS 2: {len(ours)} objects, the same ids; largest difference "
        f"{max(offs.values()) * 1000:.3f} mm"
    )


def test_beside_the_sim_the_bridge_mirrors_joint_states_and_steps_on_ros2(netns, tmp_path):
    """`stack up --ros2-bridge`: benchtalk's sim is the arm, ROS 2 sees what it does."""
    d = _dialogue()
    out = tmp_path / "stack"
    # the same stack as the others, with the sim in place of the ROS 2 robot
    _up(netns, out, SERVICES + ",sim", "--ros2-bridge")
    try:
        events = _talk(netns, ["   ", *(t.user for t in d.turns)])
    finally:
        _down(netns, out)
    replies = [e for e in events if "reply" in e]
    refused = replies.pop(0)  # an empty utterance gets a reply saying so, and no turn
    assert refused["reply"] == "I heard an empty utterance on the utterance topic: say some words."
    assert len(replies) == len(d.turns)
    for turn, r in zip(d.turns, replies):
        assert dialogues.reply_problem(turn, r["reply"]) is None, (turn.user, r["reply"])
    assert replies[-1]["reply"] == "I put Y16 into hole three."
    assert len(replies[0]["candidates"]) == 5 and sorted(replies[1]["candidates"]) == ["Y13", "Y16"]
    end = next(e["end"] for e in events if "end" in e)
    said_execute = next(e["t"] for e in events if e.get("said") == "Execute")
    assert len(end["trajectories"]) >= 6
    assert all(t["t"] > said_execute for t in end["trajectories"])
    assert end["joint_states"] > 10  # the sim's JOINTS, as sensor_msgs/JointState


def test_beside_the_perceiving_sim_its_camera_goes_out_as_image_and_camera_info(netns, tmp_path):
    """`stack up --ros2-bridge --perceive`: the sim's RGB-D frames on ROS 2 under /camera."""
    out = tmp_path / "stack"
    _up(netns, out, "sim,perception,ros2", "--ros2-bridge", "--perceive")
    try:
        events = _talk(netns, [], "--camera", "--settle", "4")
    finally:
        _down(netns, out)
    cam = next(e["end"] for e in events if "end" in e)["camera"]
    assert cam["colour"] >= 2 and cam["depth"] >= 2 and cam["info"] >= 2, cam  # 1 Hz
    assert sorted(cam["encodings"]) == ["32FC1", "rgb8"] and cam["size"] == [640, 480]
    from shared.camera import CameraSpec

    spec = CameraSpec()
    assert cam["k"] == pytest.approx(
        [spec.fx, 0, spec.cx - 0.5, 0, spec.fy, spec.cy - 0.5, 0, 0, 1]
    )


MATCHED = """
import json, sys, time
from shared.ros2_node import localhost_only, subscriptions_matched
localhost_only()
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

TOPIC = "/joint_trajectory_controller/joint_trajectory"
nodes = []

def node(name):  # a participant of its own, as another process's would be
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(n)
    nodes.append((n, ex, ctx))
    return n

def settle(until, seconds=30.0):
    end = time.monotonic() + seconds
    while not until():
        if time.monotonic() > end:
            raise SystemExit("the graph did not settle")
        for _n, ex, _c in nodes:
            ex.spin_once(timeout_sec=0.01)

bridge = node("bridge")
pub = bridge.create_publisher(JointTrajectory, TOPIC, 10)
seen = {"none": subscriptions_matched(bridge, pub)}
# a subscription our volatile publisher cannot serve, and one of another type: never matched
node("latched").create_subscription(
    JointTrajectory, TOPIC, print, QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
)
node("other_type").create_subscription(String, TOPIC, print, 10)
settle(lambda: len(bridge.get_subscriptions_info_by_topic(TOPIC)) == 2)
seen["unservable"] = subscriptions_matched(bridge, pub)
node("controller").create_subscription(JointTrajectory, TOPIC, print, 10)
settle(lambda: pub.get_subscription_count() == 1)
seen["controller"] = subscriptions_matched(bridge, pub)
print(json.dumps(seen))
"""


def test_a_subscription_the_bridge_cannot_serve_does_not_hold_a_step(netns):
    """The bridge sends a step once every subscription the graph shows on the controller topic
    that it can serve is matched, so that a listener matched before the controller does not let
    a step go out to be lost (that order of discovery is not one a test can force; the
    dialogues above run with the tests' client listening there). One it can never serve
    (another durability, another type) is never matched and must not hold a step 10 s."""
    done = subprocess.run(
        _in(netns, str(ROS_PY), "-c", MATCHED),
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    seen = json.loads(done.stdout.splitlines()[-1])
    assert seen == {"none": False, "unservable": False, "controller": True}
