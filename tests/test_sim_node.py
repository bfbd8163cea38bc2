"""The sim node through the in-memory bus (same encode/decode path as the wire), with real
MuJoCo and real offscreen rendering."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from services.sim.config import ConfigError, SimConfig
from services.sim.core import SimCore
from services.sim.node import SimNode
from services.sim.script import pick_and_place
from shared.bus import MemoryBus
from shared.messages import (
    HALT,
    JOINTS,
    RENDER,
    SCENE,
    SCENE_GET,
    SIM_EVENT,
    TRAJECTORY,
    Halt,
    RenderRequest,
    SceneRequest,
)
from shared.scene import PAPER_SCENE, load_scene


@pytest.fixture
def wired():
    hub = MemoryBus("sim")
    node = SimNode(hub, SimConfig())
    test = hub.endpoint("test")
    got: dict[str, list] = {SCENE.key: [], JOINTS.key: [], SIM_EVENT.key: []}
    for topic in (SCENE, JOINTS, SIM_EVENT):
        test.subscribe(topic, got[topic.key].append)
    node.activate()
    yield node, test, got
    node.close()


def decode_png(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            width, height = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + width * 3)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(height, width, 3)


def test_start_publishes_the_scene_and_joints(wired):
    node, test, got = wired
    (scene,) = got[SCENE.key]
    assert scene.scene == "paper-figure-5"
    assert {o.id for o in scene.objects} == {o.id for o in load_scene(PAPER_SCENE).objects}
    assert scene.header.stamp_ns == 0 and scene.header.source == "sim"
    assert got[JOINTS.key][0].names == ("j1", "j2", "j3", "j4", "j5", "j6")
    reply = test.request(SCENE_GET, SceneRequest(header=test.header(SCENE_GET, 0)))
    assert reply == scene


def test_a_pick_and_place_over_the_bus_changes_the_scene(wired):
    node, test, got = wired
    scene = load_scene(PAPER_SCENE)
    planner = SimCore(node.cell, SimConfig(), test.stamper)  # only to read the start pose
    for traj in pick_and_place(planner, scene, "Y23", "conveyor_right"):
        test.publish(TRAJECTORY, traj)
    events = got[SIM_EVENT.key]
    assert [e.status for e in events] == ["step_done"] * 6
    latest = got[SCENE.key][-1]
    moved = {o.id: o for o in latest.objects}["Y23"]
    target = scene.get("conveyor_right")
    assert np.linalg.norm(np.array(moved.position[:2]) - target.position[:2]) < 0.01
    reply = test.request(SCENE_GET, SceneRequest(header=test.header(SCENE_GET, 0)))
    assert reply == latest
    assert reply.header.stamp_ns > 0


def test_render_returns_a_png_of_the_cell(wired):
    node, test, _ = wired
    image = test.request(
        RENDER, RenderRequest(header=test.header(RENDER, 0), width=320, height=240), timeout=60
    )
    assert image.error == "" and (image.width, image.height) == (320, 240)
    rgb = decode_png(image.png)
    assert rgb.shape == (240, 320, 3)
    # The robot's orange is in the picture, and the picture is not one flat colour.
    orange = (rgb[..., 0] > 180) & (rgb[..., 1] > 60) & (rgb[..., 1] < 150) & (rgb[..., 2] < 60)
    assert orange.sum() > 200
    assert rgb.std() > 20


@pytest.mark.parametrize(
    "request_kwargs,words",
    [
        (dict(camera="ceiling"), "unknown camera 'ceiling'"),
        (dict(width=0, height=480), "outside"),
        (dict(width=10_000, height=480), "outside"),
    ],
)
def test_bad_render_requests_get_a_reason(wired, request_kwargs, words):
    node, test, _ = wired
    image = test.request(
        RENDER, RenderRequest(header=test.header(RENDER, 0), **request_kwargs), timeout=60
    )
    assert image.png == b"" and words in image.error


def test_bad_config_is_refused_at_start(tmp_path):
    with pytest.raises(ConfigError, match="scene file not found"):
        SimConfig(scene=tmp_path / "nope.yaml").check()
    with pytest.raises(ConfigError, match="timestep"):
        SimConfig(timestep=0.5).check()


def _first_move(node, test):
    scene = load_scene(PAPER_SCENE)
    planner = SimCore(node.cell, SimConfig(), test.stamper)  # only to read the start pose
    return pick_and_place(planner, scene, "Y23", "conveyor_right")[0]


def test_a_live_run_halted_mid_move_then_driven_on_its_clock_halts_at_the_same_step():
    """Replay's clock (deploy/replay_check.py): the physics runs only as far as asked, and a
    halt sent early takes hold at the stamp the recording's halted event carries; one sent
    after its stamp, or for a step never halted there, at once."""

    def run(driven_to: int | None, halt_after: int, halted=None):
        hub = MemoryBus("sim")
        node = SimNode(hub, SimConfig())
        test = hub.endpoint("test")
        events: list = []
        joints: list = []
        test.subscribe(SIM_EVENT, events.append)
        test.subscribe(JOINTS, joints.append)
        node.activate()
        node.drive(halted or {})
        traj = _first_move(node, test)
        test.publish(TRAJECTORY, traj)
        assert events == [] and node.core.busy  # driven: nothing runs on its own
        node.run_to(halt_after)
        assert joints[-1].header.seq == halt_after  # stopped right at that joint state
        test.publish(HALT, Halt(header=test.header(HALT, 0), command_id=traj.command_id, step=0))
        node.run_to(driven_to)
        node.close()
        return [e for e in events if e.status == "halted"], joints

    (early,), _ = run(None, 5)  # as a live run would: the halt takes hold at once
    (later,), live = run(None, 9)
    assert later.header.stamp_ns > early.header.stamp_ns and later.at_s > early.at_s
    # the halt heard at joint state 5, the recording's halt at joint state 9's stamp
    (replayed,), joints = run(None, 5, {(later.command_id, later.step): [later.header.stamp_ns]})
    assert replayed == later
    assert [j.positions for j in joints] == [j.positions for j in live]
    # a halt heard after the stamp it should have taken hold at takes hold at once
    (late,), _ = run(None, 9, {(early.command_id, early.step): [early.header.stamp_ns]})
    assert late.header.stamp_ns == later.header.stamp_ns
