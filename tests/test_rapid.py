"""The RAPID module (issue 40): the gripper as a tool, the bench as a work object, confdata
from the checked joint solution, the opening the plan chose. Each module is read back
(services/motion/rapid.py's reader of its own subset) and checked against the plans it was
written from: every robtarget's TCP pose within 0.01 mm, its confdata the joint solution's
(and the one solution of that pose the controller may pick with that confdata), every
gripper step's opening and direction, the speeds, zones and the start; for the plans of every
committed recording and for seeded picks in the 5x5 tray."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rapidchecker.cli import check_file

from services.motion import rapid
from services.motion.config import MotionConfig
from services.motion.kinematics import TWO_PI, Arm
from services.motion.planner import Planner
from services.motion.plans import Plan, Step
from shared import messages as msgs
from shared.recording import read_recording
from shared.scene import scene_state, tray_scene
from tests.conftest import ROOT, moved_with

RECORDINGS = sorted((ROOT / "recordings").glob("*.mcap"))
PAPER = ROOT / "shared" / "scenes" / "paper.yaml"
POSITION_TOL = 1e-5
"""0.01 mm."""
ROTATION_TOL = 1e-6
"""Radians: the quaternion is written with seven decimals."""


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm()


@pytest.fixture(scope="module")
def planner(arm) -> Planner:
    return Planner(arm, MotionConfig())


# -- the check -----------------------------------------------------------------------------------
def _angle(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


JOINT_TOL = 1e-5
"""Radians: how close the joints a controller finds for a target as written must be to the
plan's (the pose's seven decimals move the solution by about 1e-6 rad). An axis this close to
the edge of a quadrant is in either one: a part at rest lies square (its yaw exactly the
scene's), so axis 6 of its top grasp is 0 to 1e-16 rad, and the solution of the written pose
lands on either side of the edge (-9e-7 rad in dialogue 3's recording)."""


def _in_conf(arm: Arm, q: np.ndarray, conf: tuple[int, ...]) -> bool:
    """Whether joints q are in configuration conf, the quadrants' edges within JOINT_TOL."""
    if rapid.confdata_of(arm, q)[3] != conf[3]:
        return False
    return all(
        cf in (rapid.quadrant(q[j] - JOINT_TOL), rapid.quadrant(q[j] + JOINT_TOL))
        for cf, j in zip(conf[:3], (0, 3, 5))
    )


def controller_solutions(
    arm: Arm, p: np.ndarray, r: np.ndarray, conf: tuple[int, ...]
) -> list[np.ndarray]:
    """Every joint solution of the TCP pose (p, r) (cell frame) within the joint limits, each
    axis 1, 4 and 6 turned by whole turns as far as the limits allow, whose confdata is
    `conf`: what a controller told to keep that configuration may move to."""
    pb, rb = arm.to_base(p, r)
    out = []
    for q in arm._branches(pb, rb):
        q = arm.refine(q, p, r)
        if q is None:
            continue
        turns = []
        for j in range(6):
            ks = range(-2, 3) if j in (0, 3, 5) else (0,)
            turns.append([q[j] + TWO_PI * k for k in ks])
        for q1 in turns[0]:
            for q4 in turns[3]:
                for q6 in turns[5]:
                    cand = np.array([q1, q[1], q[2], q4, q[4], q6])
                    if arm.within_limits(cand) and _in_conf(arm, cand, tuple(conf)):
                        out.append(cand)
    return out


def check_module(text: str, commands, start, arm: Arm) -> list[str]:
    """What in a module does not hold for the plans it was written from; empty when all does."""
    problems = [f"rapidchecker: {e}" for e in check_file(text)]
    m = rapid.read(text)
    tools, wobjs = m.data.get("tooldata", {}), m.data.get("wobjdata", {})
    if rapid.TOOL not in tools or rapid.WOBJ not in wobjs:
        return problems + ["no tooldata tGripper or wobjdata wBench"]
    tool = m.frame("tooldata", rapid.TOOL)
    if np.abs(tool[:3, 3] - arm.tool[:3, 3]).max() > POSITION_TOL:
        problems.append(f"tool TCP {tool[:3, 3]} is not the robot file's {arm.tool[:3, 3]}")
    if _angle(tool[:3, :3], arm.tool[:3, :3]) > ROTATION_TOL:
        problems.append("tool orientation is not the robot file's")
    mass = tools[rapid.TOOL][2][0]
    if not mass > 0:
        problems.append(f"tool mass {mass} is not positive")
    wobj = m.frame("wobjdata", rapid.WOBJ)
    if np.abs(wobj - np.linalg.inv(arm.base)).max() > POSITION_TOL:
        problems.append("the work object is not the cell's frame in the base frame")
    main = m.routines.get("main", [])
    names = [c.name for c in main]
    first_move = next(i for i, n in enumerate(names) if n.startswith("Move"))
    for conf in ("ConfJ", "ConfL"):
        if not any(c.name == conf and "On" in c.options for c in main[:first_move]):
            problems.append(f"no {conf}\\On before the first move")
    start_call = main[first_move]
    want_start = [round(math.degrees(v), 4) for v in start]
    got_start = m.data["jointtarget"][start_call.args[0]][0]
    if start_call.name != "MoveAbsJ" or np.abs(np.subtract(got_start, want_start)).max() > 1e-4:
        problems.append(f"the start {got_start} is not the plan's {want_start}")
    calls = [c for c in main[first_move + 1 :] if c.name in ("MoveJ", "MoveL", "Gripper")]
    steps = [(cid, k, st) for cid, plan in commands for k, st in enumerate(plan.steps)]
    if len(calls) != len(steps):
        return problems + [f"{len(calls)} moves and gripper calls for {len(steps)} plan steps"]
    speeds = m.data.get("speeddata", {})
    for i, ((cid, k, st), call) in enumerate(zip(steps, calls)):
        where = f"{cid} step {k} ({st.move.label}, line {call.line})"
        mv = st.move
        if st.gripper != "none":
            close = 1 if st.gripper == "close" else 0
            if call.name != "Gripper" or int(call.args[1]) != close:
                problems.append(f"{where}: {call.name} {call.args} is not gripper {st.gripper}")
            elif abs(float(call.args[0]) - st.opening * 1000.0) > 0.0005:
                problems.append(f"{where}: opening {call.args[0]} mm, planned {st.opening} m")
            continue
        if call.name != mv.kind:
            problems.append(f"{where}: {call.name} where the plan has {mv.kind}")
            continue
        if call.args[3] != rapid.TOOL or call.options.get("WObj") != rapid.WOBJ:
            problems.append(f"{where}: not with {rapid.TOOL}\\WObj:={rapid.WOBJ}")
        p_w, r_w, confdata = m.robtarget(call.args[0])
        p = wobj[:3, :3] @ p_w + wobj[:3, 3]
        r = wobj[:3, :3] @ r_w
        # the TCP of the joint solution the planner checked, and the pose the plan aimed at
        p_fk, r_fk = arm.to_base(*arm.fk(mv.joints))
        p_plan, r_plan = arm.to_base(np.array(mv.position), rapid._rot(mv.orientation))
        for what, pw, rw in (("joint solution's", p_fk, r_fk), ("plan's", p_plan, r_plan)):
            err = float(np.linalg.norm(p - pw))
            if err > POSITION_TOL:
                problems.append(f"{where}: TCP {err * 1000:.4f} mm from the {what}")
            if _angle(r, rw) > ROTATION_TOL:
                problems.append(f"{where}: TCP orientation off the {what}")
        want = rapid.confdata_of(arm, mv.joints)
        if confdata != want:
            problems.append(f"{where}: confdata {confdata}, the joint solution's is {want}")
        else:
            cell_p = arm.base[:3, :3] @ p + arm.base[:3, 3]
            cell_r = arm.base[:3, :3] @ r
            found = controller_solutions(arm, cell_p, cell_r, confdata)
            if len(found) != 1 or np.abs(found[0] - np.array(mv.joints)).max() > JOINT_TOL:
                problems.append(
                    f"{where}: confdata {confdata} picks {len(found)} solutions, not the plan's"
                )
        nxt = steps[i + 1][2] if i + 1 < len(steps) else None
        want_zone = "fine" if nxt is None or nxt.gripper != "none" else rapid.PASS_ZONE
        if call.args[2] != want_zone:
            problems.append(f"{where}: zone {call.args[2]}, expected {want_zone}")
        if mv.kind == "MoveJ":
            if abs(float(call.options.get("T", "nan")) - st.times[-1]) > 0.0005:
                problems.append(f"{where}: \\T {call.options.get('T')} s, planned {st.times[-1]}")
        else:
            speed = speeds.get(call.args[1])
            if speed is None or abs(speed[0] - mv.speed * 1000.0) > 0.0005:
                problems.append(f"{where}: speed {call.args[1]} {speed}, planned {mv.speed} m/s")
    return problems


# -- the convention ------------------------------------------------------------------------------
def test_quadrants_as_abb_numbers_them():
    deg = math.radians
    cases = {
        0.0: 0,
        89.99: 0,
        90.0: 1,
        179.0: 1,
        180.0: 2,
        359.0: 3,
        400.0: 4,
        -0.00001: 0,  # numerical noise at 0 (a top grasp's axis 4) is not quadrant -1
        -1.0: -1,
        -90.0: -1,
        -90.1: -2,
        -180.0: -2,
        -400.0: -5,
    }
    for d, want in cases.items():
        assert rapid.quadrant(deg(d)) == want, d
    # the manual's example [1,1,0,0]: axes 1 and 4 in 90..180 degrees, axis 6 in 0..90
    q = [deg(100), 0.0, 0.0, deg(120), deg(45), deg(30)]
    assert rapid.confdata_of(Arm(), q)[:3] == (1, 1, 0)


def test_the_eight_configurations_of_a_pose_have_the_eight_cfx(arm):
    """One TCP pose, the eight branches of the IRB 140's closed form (shoulder front/back,
    elbow up/down, wrist flip; joint limits not applied): cfx 0..7, one each, and each
    branch's bits are what ABB's table says of it."""
    r = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    for p in (np.array([0.25, 0.10, 0.45]), np.array([0.10, -0.20, 0.60])):
        branches = arm._branches(p, r)
        assert len(branches) == 8
        cfx = sorted(rapid.confdata_of(arm, q)[3] for q in branches)
        assert cfx == list(range(8)), cfx
        for q in branches:
            c = rapid.confdata_of(arm, q)[3]
            wc = arm.wrist_centre(q)
            forward = np.array([math.cos(q[0]), math.sin(q[0]), 0.0])
            assert bool(c & 4) == (float(wc @ forward) < 0)  # behind axis 1
            # behind the lower arm: the forearm bent back past the line of the lower arm
            assert bool(c & 2) == (math.cos(q[2]) < 0)
            assert bool(c & 1) == (q[4] < 0)  # axis 5 negative


def test_home_and_the_paper_poses_are_configuration_zero(arm):
    assert rapid.confdata_of(arm, arm.home) == (0, 0, 0, 0)
    q = np.array(arm.home)
    q[4] = -q[4]
    assert rapid.confdata_of(arm, q)[3] == 1


# -- the module and the reader -------------------------------------------------------------------
def _plan(planner, scene_path, pick, place):
    from services.motion.plans import World

    scene = scene_state(scene_path, source="test")
    world = World({o.id: o for o in scene.objects}, tuple(planner.arm.home))
    a = planner.pick(world, pick, "auto")
    assert isinstance(a, Plan), a
    b = planner.place(a.end, pick, place)
    assert isinstance(b, Plan), b
    return [("c1", a), ("c2", b)]


def test_the_dialogue_2_module_declares_tool_and_bench_and_reads_back(arm, planner):
    commands = _plan(planner, PAPER, "Y16", "H3")
    text = rapid.module("BenchtalkPlan", commands, arm.home, arm, "doGripper", "scene paper")
    assert check_file(text) == []
    assert check_module(text, commands, arm.home, arm) == []
    m = rapid.read(text)
    assert m.name == "BenchtalkPlan"
    tool = m.data["tooldata"]["tGripper"]
    assert tool[0] is True and tool[1][0] == [0.0, 0.0, 120.0]
    assert tool[2][0] == pytest.approx(0.9) and tool[2][1] == pytest.approx([0, 0, 37.222])
    assert m.data["wobjdata"]["wBench"][3] == [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]
    grips = [c for c in m.routines["main"] if c.name == "Gripper"]
    assert [c.args for c in grips] == [("50.000", "0"), ("40.000", "1"), ("50.000", "0")]
    gripper = [c.name for c in m.routines["Gripper"]]
    assert gripper == ["SetAO", "SetDO", "WaitDI"]
    assert m.routines["Gripper"][2].options == {"MaxTime": "nGripTime", "TimeFlag": "late"}
    moves = [c for c in m.routines["main"] if c.name.startswith("Move")]
    assert {c.args[3] for c in moves} == {"tGripper"} and {c.options["WObj"] for c in moves} == {
        "wBench"
    }
    assert "WaitTime" not in text


def test_the_check_catches_a_wrong_target_configuration_opening_and_tool(arm, planner):
    commands = _plan(planner, PAPER, "Y16", "H3")
    text = rapid.module("M", commands, arm.home, arm)
    line = next(x for x in text.splitlines() if "robtarget p2_descend" in x)
    moved = line.replace("[600.000,150.000,20.000]", "[600.000,150.000,20.020]")
    assert moved != line
    assert any(
        "TCP 0.0200 mm" in p
        for p in check_module(text.replace(line, moved), commands, arm.home, arm)
    )
    flipped = line.replace("[0,0,0,0]", "[0,0,0,1]")
    assert any(
        "confdata (0, 0, 0, 1)" in p
        for p in check_module(text.replace(line, flipped), commands, arm.home, arm)
    )
    wide = text.replace("Gripper 50.000, 0;", "Gripper 90.000, 0;", 1)
    assert any("opening 90.000 mm" in p for p in check_module(wide, commands, arm.home, arm))
    tcp = text.replace("[[0.000,0.000,120.000],[1.0000000", "[[0.000,0.000,0.000],[1.0000000")
    assert any("tool TCP" in p for p in check_module(tcp, commands, arm.home, arm))


def test_a_wrist_flipped_solution_gets_its_own_configuration(arm):
    """A target reached with axis 5 negative and axes 4 and 6 turned half a turn: confdata
    says so, and with it the controller has one solution: that one."""
    p, r = np.array([0.5, 0.1, 0.2]), np.diag([1.0, -1.0, -1.0])
    found, _ = arm.solutions(p, r, arm.home)
    confs = {rapid.confdata_of(arm, q): q for q in found}
    assert len(confs) == len(found) >= 2
    for conf, q in confs.items():
        got = controller_solutions(arm, *arm.fk(q), conf)
        assert len(got) == 1 and np.abs(got[0] - q).max() < 1e-6, conf
    assert any(c[3] & 1 for c in confs) and any(not c[3] & 1 for c in confs)


# -- every recording's plans ---------------------------------------------------------------------
def recorded_programs(path: Path):
    """Each execute of a recording: (the recorded module, start joints, [(id, Plan)]) made from
    what it recorded: the execute's moves (kinds, joints, speeds) and the trajectories the
    motion service sent for them (samples, times, gripper, opening). An execute that was
    halted is checked as far as it ran (its trajectories are the first of its moves) and
    left out: what it did not send cannot be rebuilt."""
    records = list(read_recording(path))
    results = [
        r.msg
        for r in records
        if r.key == msgs.MOTION_RESULT.key and isinstance(r.msg, msgs.MotionResult)
    ]
    queued = {qc.id: qc for result in results for qc in result.queue}
    out = []
    modules = [i for i, r in enumerate(records) if r.key == msgs.RAPID.key]
    for n, i in enumerate(modules):
        module = records[i].msg
        assert isinstance(module, msgs.RapidModule), path.name
        execute = next(
            r
            for r in results
            if r.action == "execute" and r.header.stamp_ns == module.header.stamp_ns
        )
        end = modules[n + 1] if n + 1 < len(modules) else len(records)
        trajs = [
            r.msg
            for r in records[i:end]
            if r.key == msgs.TRAJECTORY.key and isinstance(r.msg, msgs.JointTrajectory)
        ]
        halted = any(
            isinstance(r.msg, msgs.ExecutionEvent) and r.msg.status == "halted"
            for r in records[i:end]
        )
        if halted:  # stopped (recordings/stop.mcap): the moves after the halt were never sent
            assert 0 < len(trajs) < len(execute.moves), path.name
            for mv, t in zip(execute.moves, trajs):
                assert mv.label == t.label and t.positions[-1] == pytest.approx(mv.joints)
            continue
        assert len(trajs) == len(execute.moves), path.name
        commands: dict[str, list[Step]] = {}
        for mv, t in zip(execute.moves, trajs):
            assert mv.label == t.label and t.positions[-1] == pytest.approx(mv.joints), path.name
            commands.setdefault(t.command_id, []).append(
                Step(
                    mv,
                    tuple(t.positions),
                    tuple(t.times),
                    (),
                    gripper=t.gripper,
                    opening=t.opening,
                    object=t.object,
                )
            )
        plans = []
        for cid, steps in commands.items():
            qc = queued[cid]
            plans.append((cid, Plan(qc.action, qc.object, qc.target, qc.grasp, tuple(steps))))
        out.append((module, trajs[0].positions[0], plans))
    return out


@pytest.mark.parametrize("path", RECORDINGS, ids=lambda p: p.name)
def test_every_recorded_plan_reads_back_from_its_module(path, arm):
    programs = recorded_programs(path)
    assert programs or path.stem == "stop", path.name  # stop.mcap's one execute was halted
    for recorded, start, commands in programs:
        text = rapid.module(recorded.name, commands, start, arm)
        assert check_module(text, commands, start, arm) == [], recorded.name
        assert sum(len(p.steps) for _, p in commands) >= 4
        # The module the demo recorded names the same TCP targets (its format before
        # issue 40: the flange, tool0, in wobj0; after it, as above).
        old = rapid.read(recorded.text)
        new = rapid.read(text)
        old_tool = old.frame("tooldata", rapid.TOOL) if "tooldata" in old.data else np.eye(4)
        if "tooldata" in old.data:
            assert check_module(recorded.text, commands, start, arm) == [], recorded.name
        old_targets = list(old.data["robtarget"])
        new_targets = list(new.data["robtarget"])
        assert len(old_targets) == len(new_targets)
        wobj_old = old.frame("wobjdata", rapid.WOBJ) if "wobjdata" in old.data else np.eye(4)
        wobj_new = new.frame("wobjdata", rapid.WOBJ)
        for a, b in zip(old_targets, new_targets):
            pa, ra, _ = old.robtarget(a)
            pb, rb, _ = new.robtarget(b)
            ta, tb = np.eye(4), np.eye(4)
            ta[:3, :3], ta[:3, 3] = ra, pa
            tb[:3, :3], tb[:3, 3] = rb, pb
            tcp_old = wobj_old @ ta @ np.linalg.inv(old_tool) @ arm.tool
            tcp_new = wobj_new @ tb
            # the old module rounded to 0.01 mm
            assert np.abs(tcp_old[:3, 3] - tcp_new[:3, 3]).max() < 1e-5 + 5e-6, (a, b)


# -- seeded picks in the 5x5 tray ----------------------------------------------------------------
def test_seeded_tray_picks_read_back_from_their_modules(arm, planner):
    from services.motion.plans import World

    rng = np.random.default_rng(40)
    checked = openings = 0
    for seed in range(3):
        scene = tray_scene(seed=seed, jitter=0.003, turn=0.35)
        world = World({o.id: o for o in scene.objects}, tuple(arm.home))
        parts = [o.id for o in scene.objects if o.type == "manufacturing"]
        for oid in [parts[i] for i in rng.permutation(len(parts))][:3]:
            pick = planner.pick(world, oid, "auto")
            if not isinstance(pick, Plan):
                continue
            place = next(
                (
                    p
                    for t in ("conveyor_left", "conveyor_right", "workbench")
                    if isinstance(p := planner.place(pick.end, oid, t), Plan)
                ),
                None,
            )
            assert place is not None, (seed, oid)
            commands = [(f"s{seed}{oid}", pick), (f"s{seed}{oid}p", place)]
            text = rapid.module(f"Tray{seed}", commands, arm.home, arm)
            assert check_module(text, commands, arm.home, arm) == [], (seed, oid)
            checked += 1
            # the opening is the one the clutter needs, narrower than the gripper's stroke
            opened = pick.steps[1].opening
            assert opened < MotionConfig().gripper.max_opening
            openings += f"Gripper {opened * 1000:.3f}, 0;" in text
    assert checked >= 6 and openings == checked


def test_a_command_line_module_passes_and_reads_back(tmp_path, arm, planner):
    """`benchtalk motion plan --rapid` writes what the check reads back (the paper's scene)."""
    from deploy.cli import main

    out = tmp_path / "plan.mod"
    code = main(
        [
            "motion",
            "plan",
            "--scene",
            str(PAPER),
            "--pick",
            "Y16",
            "--place",
            "H3",
            "--json",
            "--rapid",
            str(out),
        ]
    )
    assert code == 0
    commands = _plan(planner, PAPER, "Y16", "H3")
    assert check_module(out.read_text(), commands, arm.home, arm) == []


def test_the_tool_load_is_the_descriptions_as_mujoco_weighs_it(arm):
    """The module's tool load, read off the MJCF without MuJoCo (the motion image has none),
    is MuJoCo's mass and centre of the flange body's subtree, fingers closed."""
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(arm.robot.description))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, arm.robot.flange)
    cog = d.xmat[b].reshape(3, 3).T @ (d.subtree_com[b] - d.xpos[b])
    mass, got, source = rapid.tool_load(arm)
    assert mass == pytest.approx(float(m.body_subtreemass[b]), abs=1e-12)
    assert got == pytest.approx(tuple(cog), abs=1e-12)
    assert "irb140.xml" in source


def test_a_base_moved_in_the_cell_puts_the_bench_frame_in_the_work_object(tmp_path):
    """The IRB 140 stood 0.15 m along x, 0.1 m to the right and turned 20 degrees, with the
    scene moved the same way: the work object is the cell's frame in the base frame, the
    robtargets are the cell-frame TCP poses, and the module reads back as planned; the joints,
    so the configurations, are those at the origin."""
    import yaml

    from services.motion.plans import World

    data = yaml.safe_load((ROOT / "shared" / "robot" / "irb140.yaml").read_text())
    data["description"] = str(ROOT / "shared" / "robot" / "irb140.xml")
    data["base"] = {"position": [0.15, -0.1, 0.0], "yaw_deg": 20}
    path = tmp_path / "moved.yaml"
    path.write_text(yaml.safe_dump(data))
    at_origin, moved = Arm(), Arm(path)
    t = moved.base
    shift = moved_with(t, moved.robot.base_yaw)

    paper = scene_state(PAPER, source="test")
    runs = []
    for arm, objects in ((at_origin, paper.objects), (moved, [shift(o) for o in paper.objects])):
        planner = Planner(arm, MotionConfig())
        a = planner.pick(World({o.id: o for o in objects}, tuple(arm.home)), "Y16", "top")
        assert isinstance(a, Plan), a
        b = planner.place(a.end, "Y16", "H3")
        assert isinstance(b, Plan), b
        commands = [("c1", a), ("c2", b)]
        text = rapid.module("Moved", commands, arm.home, arm)
        assert check_module(text, commands, arm.home, arm) == []
        runs.append(rapid.read(text))
    origin, shifted = runs
    uframe = shifted.frame("wobjdata", rapid.WOBJ)
    np.testing.assert_allclose(uframe, np.linalg.inv(t), atol=1e-6)
    assert not np.allclose(uframe, np.eye(4))
    for a, b in zip(origin.data["robtarget"].values(), shifted.data["robtarget"].values()):
        assert a[2] == b[2]  # the same joints, the same configuration
        pa = np.array(a[0]) / 1000.0
        np.testing.assert_allclose(np.array(b[0]) / 1000.0, t[:3, :3] @ pa + t[:3, 3], atol=2e-6)


def test_the_reader_says_what_it_does_not_read():
    with pytest.raises(rapid.RapidReadError, match="line 2: not a data declaration"):
        rapid.read("MODULE M\n  garbage\nENDMODULE\n")
    m = rapid.read(
        "MODULE M\n  PROC main()\n    MoveL p1, v100, fine, tool0;\n  ENDPROC\nENDMODULE\n"
    )
    assert m.routines["main"][0].args == ("p1", "v100", "fine", "tool0")
    with pytest.raises(rapid.RapidReadError, match="no robtarget p1"):
        m.robtarget("p1")
    with pytest.raises(rapid.RapidReadError, match="no tooldata tGripper"):
        m.frame("tooldata", "tGripper")
