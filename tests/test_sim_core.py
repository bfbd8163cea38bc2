"""The sim core with real MuJoCo physics: scripted picks and places, holes, failures, speed
limits, stamps and bit-for-bit determinism."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from services.sim.cell import build_cell
from services.sim.config import SimConfig
from services.sim.core import SimCore
from services.sim.script import ArmIK, pick_and_place, place_pose, top_grasp
from shared import robot
from shared.bus import Stamper
from shared.messages import (
    JOINTS,
    SCENE,
    SIM_EVENT,
    Header,
    JointTrajectory,
    SceneEdit,
    encode,
)
from shared.scene import PAPER_SCENE, load_scene

SCENE_FILE = load_scene(PAPER_SCENE)
CELL = build_cell(SCENE_FILE)
T0 = 1_700_000_000_000_000_000


def new_core() -> SimCore:
    return SimCore(CELL, SimConfig(), Stamper("sim"))


def run(core: SimCore, trajs):
    """Submit and run each trajectory in turn; returns every output and the events."""
    out = []
    for traj in trajs:
        out += core.submit(traj)
        out += core.run_until_idle()
    events = [m for topic, m in out if topic is SIM_EVENT]
    return out, events


def restamp(trajs, stamp_ns):
    return [
        msgspec.structs.replace(
            t, header=Header(stamp_ns=stamp_ns + i * 10**9, seq=i, source="test")
        )
        for i, t in enumerate(trajs)
    ]


def traj(names=robot.JOINTS, times=(), positions=(), **kw) -> JointTrajectory:
    fields = dict(
        command_id="c", step=0, label="test", names=names, times=times, positions=positions
    )
    fields.update(kw)
    return JointTrajectory(header=Header(stamp_ns=T0, seq=0, source="test"), **fields)


def test_scripted_pick_from_the_bench_and_place_on_a_conveyor():
    core = new_core()
    oid = "G11"
    start = np.array(SCENE_FILE.get(oid).position)
    trajs = restamp(pick_and_place(core, SCENE_FILE, oid, "conveyor_left"), T0)
    target, _, _ = place_pose(SCENE_FILE, oid, "conveyor_left")
    out, events = run(core, trajs)
    assert [e.status for e in events] == ["step_done"] * 6, [e.detail for e in events]
    end, rot = core.object_pose(oid)
    assert np.linalg.norm(end - np.array(target)) < 0.01
    assert rot[2, 2] > 0.99  # upright
    assert np.linalg.norm(end[:2] - start[:2]) > 0.3  # really carried
    # It moved with the gripper: held and lifted while the arm carried it.
    joints = [m for topic, m in out if topic is JOINTS]
    held = [j for j in joints if j.holding == oid]
    assert held and max(j.tcp[2] for j in held) > 0.1
    # The scene state says where it is now; the others stayed where they were.
    state = [m for topic, m in out if topic is SCENE][-1]
    assert state is core.scene_state
    now = {o.id: o for o in state.objects}
    np.testing.assert_allclose(now[oid].position, end, atol=1e-3)  # the re-publish threshold
    for o in SCENE_FILE.objects:
        if o.type == "manufacturing" and o.id != oid:
            assert np.linalg.norm(np.array(now[o.id].position) - o.position) < 0.003, o.id


def _hole_drop(oid: str, hole: str):
    core = new_core()
    trajs = pick_and_place(core, SCENE_FILE, oid, hole)
    _, events = run(core, trajs)
    pos, rot = core.object_pose(oid)
    return events, pos, rot


@pytest.mark.parametrize("oid,hole", [("R21", "H2"), ("R19", "H1")])
def test_an_object_dropped_into_a_hole_of_its_shape_sits_in_it(oid, hole):
    events, pos, rot = _hole_drop(oid, hole)
    assert [e.status for e in events] == ["step_done"] * 6, [e.detail for e in events]
    h = SCENE_FILE.get(hole)
    bottom = h.position[2] - h.size[2] / 2
    assert np.linalg.norm(pos[:2] - np.array(h.position[:2])) < 0.006
    assert pos[2] == pytest.approx(bottom + SCENE_FILE.get(oid).size[2] / 2, abs=0.002)
    assert rot[2, 2] > 0.999


def test_a_cube_does_not_go_into_a_round_hole():
    events, pos, _ = _hole_drop("R21", "H1")
    assert [e.status for e in events[:4]] == ["step_done"] * 4
    assert events[4].status == "failed" and "cm from where it should be" in events[4].detail
    assert events[5].status == "failed" and events[5].detail.startswith("skipped")
    cassette = SCENE_FILE.get("cassette")
    rim = cassette.position[2] + cassette.size[2] / 2
    assert pos[2] > rim + 0.015  # resting on the rim, not in the hole


def test_the_same_inputs_give_the_same_poses_bit_for_bit():
    results = []
    for _ in range(2):
        core = new_core()
        trajs = restamp(pick_and_place(core, SCENE_FILE, "B15", "conveyor_right"), T0)
        out, _ = run(core, trajs)
        results.append(
            (
                core.data.qpos.tobytes(),
                core.data.qvel.tobytes(),
                [(topic.key, encode(m)) for topic, m in out],
            )
        )
    assert results[0][0] == results[1][0]
    assert results[0][1] == results[1][1]
    assert results[0][2] == results[1][2]


def test_parts_at_rest_sleep_and_the_arm_wakes_the_one_it_pushes():
    """The cell's MJCF enables MuJoCo's sleeping (services/sim/cell.py): a part at rest is not
    simulated until something touches it. The arm, fingers closed, sweeps through G24: G24
    wakes, is pushed along, and sleeps again once still; every other part stays where it was,
    bit for bit. A part moved by a scene edit wakes and falls."""
    from services.sim.edits import apply_edit

    core = new_core()
    parts = [o.id for o in SCENE_FILE.objects if o.type == "manufacturing"]

    def awake(oid: str) -> bool:
        return bool(core.data.body_awake[core._body[oid]])

    assert not any(awake(p) for p in parts)  # settled at start-up: all asleep
    ik, q, qs = ArmIK(), robot.HOME, []
    for p in [(0.7, 0.08, 0.10), (0.7, 0.08, 0.025), (0.7, -0.04, 0.025), (0.7, -0.04, 0.10)]:
        q = ik.solve(top_grasp(p, math.pi / 2), q)  # fingers along y: one leads the sweep
        qs.append(tuple(q))
    before = {p: core.object_pose(p)[0] for p in parts}
    moves = [traj(step=k, times=(1.0,), positions=(qk,)) for k, qk in enumerate(qs)]
    moves[0] = msgspec.structs.replace(moves[0], gripper="close")
    _, events = run(core, moves[:3])
    assert [e.status for e in events] == ["step_done"] * 3, [e.detail for e in events]
    assert awake("G24")
    pushed = core.object_pose("G24")[0] - before["G24"]
    assert pushed[1] < -0.03 and abs(pushed[0]) < 0.02  # along the sweep, 3 cm at least
    _, events = run(core, moves[3:])  # up and away: G24 comes to rest
    assert events[-1].status == "step_done" and not awake("G24")
    for p in parts:
        if p != "G24":
            assert np.array_equal(core.object_pose(p)[0], before[p]), p
            assert not awake(p), p

    z = float(before["Y28"][2])
    for k, y in ((4, 0.08), (5, -0.08)):  # the first edit recompiles the model (all awake)
        assert k == 4 or not awake("Y28")  # the second finds it asleep
        up = (0.30, y, z + 0.008)  # put down 8 mm above the bench (edits allow 1 cm)
        head = Header(stamp_ns=T0, seq=k, source="test")
        result, _ = apply_edit(core, SceneEdit(header=head, action="move", id="Y28", position=up))
        assert result.ok, result.reason
        run(core, [traj(step=k, times=(0.5,), positions=(robot.HOME,))])
        assert core.object_pose("Y28")[0][2] == pytest.approx(z, abs=0.001)  # it fell


def test_stamps_are_the_trajectory_stamp_plus_simulated_time():
    core = new_core()
    home = np.array(robot.HOME)
    goal = home + np.array([0.3, 0.1, -0.1, 0.0, 0.0, 0.2])
    t = traj(times=(1.0,), positions=(tuple(goal),))
    out, events = run(core, [t])
    joints = [m for topic, m in out if topic is JOINTS]
    stamps = [j.header.stamp_ns for j in joints]
    assert stamps[0] >= T0 and stamps == sorted(stamps)
    period = int(round(1e9 / SimConfig().joint_rate_hz))
    steps = np.diff([s for s in stamps[:-1]])
    assert set(steps.tolist()) == {period}
    assert events[0].header.stamp_ns >= T0 + 10**9
    assert events[0].header.stamp_ns < T0 + 10**9 + int(SimConfig().reach_timeout_s * 1e9)
    np.testing.assert_allclose(core.arm_q(), goal, atol=SimConfig().arm_tolerance)
    # A later trajectory stamped earlier never makes stamps go backwards.
    early = msgspec.structs.replace(
        traj(times=(0.5,), positions=(tuple(home),), step=1),
        header=Header(stamp_ns=T0 - 10**9, seq=1, source="test"),
    )
    out2, _ = run(core, [early])
    assert min(m.header.stamp_ns for _, m in out2) >= events[0].header.stamp_ns


def test_speed_limits_are_kept():
    core = new_core()
    home = np.array(robot.HOME)
    goal = home + np.array([2.0, 0.0, 0.0, 0.0, 0.0, 3.0])
    t = traj(times=(0.2,), positions=(tuple(goal),))  # asks for 10 and 15 rad/s
    out, events = run(core, [t])
    assert events[0].status == "step_done" and "slowed" in events[0].detail
    peak = np.zeros(6)
    for topic, m in out:
        if topic is JOINTS:
            peak = np.maximum(peak, np.abs(m.velocities))
    assert np.all(peak <= np.array(robot.MAX_SPEED) * 1.1), peak
    assert peak[0] > 0.8 * robot.MAX_SPEED[0]  # but it did move at about its top speed
    np.testing.assert_allclose(core.arm_q(), goal, atol=SimConfig().arm_tolerance)


def test_a_jump_with_no_duration_moves_at_the_speed_limits():
    core = new_core()
    goal = np.array(robot.HOME) + np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, events = run(core, [traj(times=(0.0,), positions=(tuple(goal),))])
    assert events[0].status == "step_done" and "no duration given" in events[0].detail
    np.testing.assert_allclose(core.arm_q(), goal, atol=SimConfig().arm_tolerance)


@pytest.mark.parametrize(
    "kwargs,words",
    [
        (dict(names=("j1", "j7"), times=(1.0,), positions=((0.0, 0.0),)), "unknown joint 'j7'"),
        (
            dict(times=(1.0,), positions=((0.0, 2.5, 0.0, 0.0, 0.0, 0.0),)),
            "j2 = 2.5000 rad at point 0 is outside",
        ),
        (dict(times=(1.0, 0.5), positions=((0,) * 6, (0,) * 6)), "times must increase"),
        (dict(times=(1.0,), positions=()), "1 times but 0 positions"),
        (dict(times=(1.0,), positions=((0.0, 0.0),)), "point 0 has 2 values for 6 joints"),
        (dict(times=(float("nan"),), positions=((0,) * 6,)), "not a finite"),
        (dict(gripper="close", object="nothing_like_it"), "unknown object 'nothing_like_it'"),
        (dict(gripper="open", expect=(0.5, 0.0, 0.02)), "expect is given but no object"),
        (dict(names=("j1", "j1"), times=(1.0,), positions=((0.0, 0.0),)), "named twice"),
    ],
)
def test_bad_trajectories_are_refused_with_a_reason(kwargs, words):
    core = new_core()
    before = core.data.qpos.copy()
    out = core.submit(traj(**kwargs))
    assert not core.busy
    (event,) = [m for topic, m in out if topic is SIM_EVENT]
    assert event.status == "failed" and words in event.detail
    np.testing.assert_array_equal(core.data.qpos, before)
    # The core goes on working.
    out, events = run(core, [traj(command_id="next", times=(0.5,), positions=(robot.HOME,))])
    assert events[0].status == "step_done"


def test_closing_on_nothing_fails_and_later_steps_are_skipped():
    core = new_core()
    _, events = run(
        core,
        [
            traj(gripper="close", object="G11", step=0),
            traj(times=(0.5,), positions=(robot.HOME,), step=1),
        ],
    )
    assert events[0].status == "failed" and "closed on nothing" in events[0].detail
    assert events[1].status == "failed" and "skipped" in events[1].detail
    assert core.gripper_opening() < 0.001


def test_a_blocked_arm_fails_its_step():
    core = new_core()
    # The tcp 6 cm below the bench top, at a bare spot of the bench.
    down = ArmIK().solve(top_grasp((0.45, 0.2, -0.06), 0.0), robot.HOME)
    _, events = run(core, [traj(times=(1.5,), positions=(tuple(down),))])
    assert events[0].status == "failed" and "did not reach" in events[0].detail


def test_a_duplicate_trajectory_is_not_run_twice():
    core = new_core()
    t = traj(times=(0.5,), positions=(robot.HOME,))
    _, first = run(core, [t])
    time_after = core.sim_time
    out = core.submit(t)
    assert not core.busy and core.sim_time == time_after
    assert [m for _, m in out] == first


def test_the_gripper_opens_as_far_as_it_is_asked_and_no_further():
    core = new_core()
    run(core, [traj(gripper="close", step=0)])
    for k, opening in enumerate((0.05, 0.03, 0.07), start=1):
        _, events = run(core, [traj(gripper="open", opening=opening, step=k)])
        assert events[0].status == "step_done"
        assert core.gripper_opening() == pytest.approx(opening, abs=5e-4)
    _, events = run(core, [traj(gripper="open", opening=0.12, step=9, command_id="wide")])
    assert events[0].status == "failed" and "outside the gripper's range" in events[0].detail
    assert core.gripper_opening() == pytest.approx(0.07, abs=5e-4)


def test_the_gripper_opens_and_closes_within_its_range():
    core = new_core()
    assert core.gripper_opening() == pytest.approx(robot.GRIPPER_OPENING[1], abs=1e-3)
    run(core, [traj(gripper="close", step=0)])
    assert core.gripper_opening() == pytest.approx(0.0, abs=1e-3)
    run(core, [traj(gripper="open", step=1)])
    assert core.gripper_opening() == pytest.approx(robot.GRIPPER_OPENING[1], abs=1e-3)
    assert math.isclose(core.joint_state.gripper, core.gripper_opening())


def test_a_halt_stops_the_arm_at_the_next_control_step_and_the_step_runs_on_from_there():
    """Issue 39: 'stop' halts the arm at the next control step (position control holds it
    there); the halted step is not its last event: sent again from where it stopped, it
    runs to its end."""
    core = new_core()
    q0 = core.arm_q()
    goal = tuple(float(v) for v in q0 + np.array([0.6, 0.3, -0.2, 0.0, 0.3, 0.0]))
    move = traj(command_id="m", times=(2.0,), positions=(goal,))
    core.submit(move)
    dt = core.config.timestep
    start = core.sim_time
    out = core.advance(0.8)
    assert not [e for t, e in out if t is SIM_EVENT]
    before = core.sim_time
    out = core.halt("m", 0)  # between slices: takes effect at the next control step
    assert out == []
    out = core.advance(0.5)
    events = [e for t, e in out if t is SIM_EVENT]
    assert [e.status for e in events] == ["halted"]
    halted = events[0]
    # it stopped at the first control step after the halt: sim time and stamp say so
    ran = before - start
    assert round(ran * 1e9) <= halted.header.stamp_ns - T0 <= round((ran + 1.5 * dt) * 1e9)
    assert 0.7 <= halted.at_s <= 0.8 + dt
    assert not core.busy
    q_halt = core.arm_q()
    core.advance(0.5)  # nothing runs: the arm stays where it stopped
    assert np.abs(core.arm_q() - q_halt).max() < 2e-3
    assert not np.allclose(q_halt, goal, atol=0.05)
    rest = traj(command_id="m", times=(2.0 - halted.at_s,), positions=(goal,))
    out = core.submit(rest) + core.run_until_idle()
    events = [e for t, e in out if t is SIM_EVENT]
    assert [e.status for e in events] == ["step_done"], [e.detail for e in events]
    assert np.abs(core.arm_q() - np.array(goal)).max() < 0.01


def test_a_halt_for_a_step_that_is_not_running_drops_what_is_queued():
    core = new_core()
    q0 = tuple(float(v) for v in core.arm_q())
    core.submit(traj(command_id="a", times=(0.5,), positions=(q0,)))
    core.submit(traj(command_id="b", times=(0.5,), positions=(q0,)))
    out = core.halt("b", 0)
    assert [(e.command_id, e.status) for t, e in out if t is SIM_EVENT] == [("b", "halted")]
    out = core.run_until_idle()
    assert [(e.command_id, e.status) for t, e in out if t is SIM_EVENT] == [("a", "step_done")]
