"""The simulated cell: MuJoCo physics driven by joint trajectories, as a pure core.

In: JointTrajectory messages (`submit`), and how much simulated time to run (`advance`).
Out: (topic, message) pairs: JointState at a fixed simulated rate while executing, an
ExecutionEvent (step_done | failed) per trajectory, and a SceneState whenever an object moved.

Rules kept:
- Fixed timestep, no clock: the same trajectories give the same poses bit for bit. Output
  stamps are the trajectory's stamp (never earlier than the last output's) plus simulated
  time since that trajectory started; before any trajectory, stamps are 0.
- Position control within the datasheet speed limits: a segment that asks for more is
  slowed (time-scaled, the path is kept) and the step's detail says so.
- One step = move along the trajectory, reach its last point, then the gripper command.
  A step fails (with a reason) when the trajectory is malformed or outside the joint limits,
  the arm cannot reach its end (blocked), a held object was dropped on the way, the gripper
  closed on nothing while an object was named, or a released object ends more than
  `release_tolerance` from `expect`. After a failed step, later steps of the same command
  are refused ("skipped"), so a pipelined plan never goes on without its object.
- A Halt ('stop', spoken or the page's STOP) of the step under way ends it at the next
  control step with a halted event (at_s: how far into it); then the arm brakes on its
  servos' damping, raised `brake_damping` times, and is held still (from the speed limits it
  is still within 30 ms of sim time, tests/test_stop.py), with a joint state at the control
  step it came to rest; a trajectory sent meanwhile runs once it is.
- A repeated trajectory (same command_id and step) never runs twice: queued or running, it is
  ignored (its event will come); finished, its event is sent again, the same message.
- With `checkpointing` on, the end of every step leaves a `checkpoint` (SimMemory: the whole
  MuJoCo integration state, the events so far, the last scene and joint states); `restore`
  takes one back, so a restarted sim goes on from the end of its last finished step, the
  gripper still squeezing what it held. A step cut short by the restart is lost; its
  trajectory, sent again, runs from that same state as it would have the first time.
- The gripper is position-controlled: an open goes to the trajectory's `opening` (each finger
  to half of it; fully open when none is given), no wider, and a finger that meets something
  on its way pushes it (40 N at most, the actuator's force limit): nothing is made to pass
  through. A close squeezes (target 0) until the fingers stop on the object.
- Parts at rest sleep (MuJoCo's sleeping, enabled in the cell's MJCF): a part still for 10
  steps is not simulated, and costs no contacts, until something awake touches it (the arm,
  a falling part) or an edit moves it; a pushed part wakes, moves, and sleeps again once
  still. With its parts asleep a step of the paper's cell costs about a ninth of one with all
  of them awake (tests/bench/bench_sim.py), a step of a replayed session's moves about a
  quarter; parts no one touches stay where they are, bit for bit. MuJoCo's integration state
  does not hold who sleeps: a restored checkpoint starts with every part awake (they sleep
  again 10 steps on).
- Grasping is by friction: the fingers squeeze with a force-limited position actuator and
  the object is held by contact friction alone (elliptic cones, impratio 10, stiff finger
  contacts with torsional friction). No weld: friction held every object of the paper's cell
  (all 18, to both conveyors, scripted at the full speed limits: worst placement 3.8 mm off),
  and a weld would hide a bad grasp.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import msgspec
import mujoco
import numpy as np

from services.sim.cell import Cell, mj_name
from services.sim.config import SimConfig
from shared.bus import Stamper
from shared.messages import (
    JOINTS,
    SCENE,
    SIM_EVENT,
    ExecutionEvent,
    Header,
    JointState,
    JointTrajectory,
    Message,
    SceneObject,
    SceneState,
    Topic,
)
from shared.vectors import vec3

log = logging.getLogger(__name__)

Output = tuple[Topic, Message]

MOVED_M = 5e-4
"""An object moved when its centre moved more than this (metres) or turned > MOVED_RAD."""
MOVED_RAD = 5e-3
STILL_SPEED = 2e-3
"""Fingers / objects count as still below this speed (m/s, rad/s)."""
STILL_FOR_S = 0.06
HALTED_SPEED = 0.05
"""A halted arm is still when no joint turns faster than this (rad/s): the speed below which
a step's end counts as reached (_execute)."""


class TrajectoryError(ValueError):
    pass


STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""Everything mj_step reads: positions, velocities, actuator state, controls, warm start."""
KEEP_EVENTS = 256
"""Step events the sim keeps, in memory and in a checkpoint (the latest): a step sent again is a
recent one. It kept them all in memory (the soak, deploy/soak.py: 20,000 turns)."""


class SimMemory(msgspec.Struct, kw_only=True):
    """The sim at the end of a step, as a restarted sim takes it back.

    physics: mj_getState(STATE_SPEC) of the cell (MuJoCo's order and units).
    target: the arm's joint targets, radians. steps: physics steps since the cell was built.
    base_ns, base_steps, last_ns: the stamping of outputs (see SimCore._stamp).
    seqs: the stamper's sequence numbers per key.
    """

    scene: str
    physics: tuple[float, ...]
    target: tuple[float, ...]
    holding: str | None
    steps: int
    base_ns: int
    base_steps: int
    last_ns: int
    events: tuple[ExecutionEvent, ...]
    failed: tuple[str, ...]
    scene_state: SceneState
    joint_state: JointState
    seqs: dict[str, int] = {}
    objects: tuple[SceneObject, ...] = ()
    """The cell's objects when scene edits changed them (services/sim/edits.py), in the
    model's order; empty: the cell is the scene file's."""


@dataclass(frozen=True)
class Plan:
    """A trajectory as it will run: times from the step's start (seconds) and full arm targets."""

    traj: JointTrajectory
    times: np.ndarray
    points: np.ndarray
    slowed: float
    """Total duration after speed limiting / as asked (1.0: not slowed)."""


def _interp(plan: Plan, t: float) -> np.ndarray:
    i = int(np.searchsorted(plan.times, t, side="right")) - 1
    if i >= len(plan.times) - 1:
        return plan.points[-1].copy()
    w = (t - plan.times[i]) / (plan.times[i + 1] - plan.times[i])
    return plan.points[i] + w * (plan.points[i + 1] - plan.points[i])


def _yaw(xmat: np.ndarray) -> float:
    r = xmat.reshape(3, 3)
    return math.atan2(r[1, 0], r[0, 0])


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


class SimCore:
    def __init__(self, cell: Cell, config: SimConfig, stamper: Stamper):
        self.cell = cell
        self.config = config
        self.stamper = stamper
        self.robot = cell.robot
        """The robot file the cell's arm was built from (joints, limits, gripper)."""
        assert cell.arm is not None
        self.joint_names = cell.arm.joints
        self._lower = np.array(self.robot.lower)
        self._upper = np.array(self.robot.upper)
        self._vmax = np.array(self.robot.max_speed)
        self.model = cell.model()
        self.model.opt.timestep = config.timestep
        self.data = mujoco.MjData(self.model)
        self.dt_ns = int(round(config.timestep * 1e9))
        self._index()
        self.edited: dict[str, str] = {}
        """Parts a scene edit took away or moved (services/sim/edits.py), for a step's reason."""
        self._joint_every = max(1, int(round(1.0 / (config.joint_rate_hz * config.timestep))))

        self.target = np.array(self.robot.home, dtype=float)
        self.data.qpos[self._arm_q] = self.target
        self.data.qpos[self._finger_q] = self.robot.gripper.travel
        self.data.ctrl[self._arm_u] = self.target
        self.data.ctrl[self._finger_u] = self.robot.gripper.travel
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0
        for _ in range(int(round(config.settle_s / config.timestep))):
            self._step()

        self.holding: str | None = None
        self.foreign_names = False
        """Object names in trajectories are another's (perception's ids): see _execute."""
        self._base_ns = 0
        self._base_steps = self.steps
        self._last_ns = 0
        self._queue: deque[JointTrajectory] = deque()
        self._queued: set[tuple[str, int]] = set()
        self._job: Iterator[list[Output] | None] | None = None
        self._running: tuple[str, int] | None = None
        self._events: dict[tuple[str, int], ExecutionEvent] = {}
        self._failed: set[str] = set()
        self.scene_state = self._make_scene()
        self.joint_state = self._make_joints()
        self.checkpointing = False
        self.checkpoint: SimMemory | None = None
        self._halt: tuple[str, int] | None = None
        """A Halt for the step under way: the arm stops at the next control step."""
        self.halted_s = 0.0
        """How long the last halt took to still the arm (simulated seconds, _brake)."""

    def _index(self) -> None:
        """Ids and addresses in the model (again after a scene edit recompiles it)."""
        m = self.model
        arm = self.cell.arm
        assert arm is not None  # build_cell includes the robot file's arm
        self._arm_q = np.array([m.joint(n).qposadr[0] for n in arm.joints])
        self._arm_v = np.array([m.joint(n).dofadr[0] for n in arm.joints])
        self._finger_q = np.array([m.joint(n).qposadr[0] for n in arm.fingers])
        self._finger_v = np.array([m.joint(n).dofadr[0] for n in arm.fingers])
        self._arm_u = np.array([m.actuator(n).id for n in arm.joints])
        self._finger_u = np.array([m.actuator(n).id for n in arm.fingers])
        # every geom of a finger's body touches for that finger
        finger_body = {int(m.joint(n).bodyid[0]): n for n in arm.fingers}
        self._finger_geoms = {
            g: finger_body[int(m.geom_bodyid[g])]
            for g in range(m.ngeom)
            if int(m.geom_bodyid[g]) in finger_body
        }
        self._tcp_site = m.site(arm.tcp_site).id
        self.objects = {f.id: f for f in self.cell.free}
        self._body = {oid: m.body(mj_name(oid)).id for oid in self.objects}
        self._geom = {oid: m.geom(mj_name(oid)).id for oid in self.objects}
        self._geom_object = {g: oid for oid, g in self._geom.items()}

    # -- public ---------------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        return self._job is not None or bool(self._queue)

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the cell was built."""
        return self.steps * self.dt_ns / 1e9

    @property
    def now_ns(self) -> int:
        """The stamp an output made now would carry."""
        return max(self._stamp(), self._last_ns)

    def start_outputs(self) -> list[Output]:
        return [(SCENE, self.scene_state), (JOINTS, self.joint_state)]

    def submit(self, traj: JointTrajectory) -> list[Output]:
        """Queue a trajectory; a malformed one is refused at once with a failed event."""
        key = (traj.command_id, traj.step)
        if key in self._events:
            log.info("duplicate trajectory command=%s step=%d: re-sending its event", *key)
            return [(SIM_EVENT, self._events[key])]
        if key in self._queued or key == self._running:
            log.info("duplicate trajectory command=%s step=%d: already queued or running", *key)
            return []
        try:
            self._validate(traj)
        except TrajectoryError as exc:
            return self._finish(traj, False, str(exc))
        self._queue.append(traj)
        self._queued.add(key)
        return []

    def halt(self, command_id: str, step: int) -> list[Output]:
        """'stop': the step (command_id, step) stops at the next control step; what is
        queued after it is dropped. A halt for a step that is not running or queued is
        ignored (it ended already: its event says how)."""
        key = (command_id, step)
        if key == self._running:
            self._halt = key
        elif key in self._queued:  # not started: it never runs, and reports halted at 0
            self._queue = deque(t for t in self._queue if (t.command_id, t.step) != key)
            self._queued.discard(key)
            self._halt = None
            return [(SIM_EVENT, self._halted_event(command_id, step, 0.0, "before it started"))]
        self._queue.clear()
        self._queued.clear()
        return []

    def _halted_event(self, command_id: str, step: int, at_s: float, detail: str):
        return ExecutionEvent(
            header=self._header(SIM_EVENT),
            command_id=command_id,
            status="halted",
            step=step,
            detail=detail,
            at_s=float(at_s),  # never numpy's: the bus encodes only Python floats
        )

    def _halted(self, traj: JointTrajectory, plan: Plan, t: float) -> list[Output]:
        """The arm stops where it is now (its target: here, then braked on the servos'
        damping, _brake; position control holds it there); the step's event, sent at once,
        says how far into its trajectory (in the times motion sent). Not kept
        as the step's event: the same step, sent again from there, runs."""
        self._halt = None
        self._running = None  # the same step, sent again while the arm brakes, runs after it
        self.target = self.data.qpos[self._arm_q].copy()  # braking: see _brake
        self.data.ctrl[self._arm_u] = self.target
        at = t / plan.slowed if math.isfinite(plan.slowed) and plan.slowed > 0 else t
        at = min(max(at, 0.0), float(traj.times[-1]) if traj.times else 0.0)
        log.info("step halted command=%s step=%d at=%.3f s", traj.command_id, traj.step, at)
        out = self._state_outputs()
        out.append(
            (
                SIM_EVENT,
                self._halted_event(
                    traj.command_id, traj.step, at, f"halted {at:.2f} s into {traj.label}"
                ),
            )
        )
        return out

    def _brake(self) -> Iterator[list[Output] | None]:
        """After a halt (issue 33's braking, a category 2 stop): while a joint still turns
        faster than HALTED_SPEED its target is where it is at each control step, so the
        servos' damping alone slows it (a fixed target would pull it on and make it swing about
        it), that damping raised `brake_damping` times for the stop (the drive braking, bounded
        by its force range); then the target stays put and the servos hold it there with their
        own gains. A JointState goes out at the control step the arm came to rest (off the
        joint rate's grid: the stop's end, exactly). The sim stays busy until the arm has been
        still for STILL_FOR_S (a trajectory sent meanwhile waits), and `halted_s` says how
        long it took, from the halt to the first control step the arm was still (simulated
        seconds)."""
        dt = self.config.timestep
        started = self.sim_time
        if self.holding is None:  # nothing in the fingers: they stop too (a squeeze goes on)
            self.data.ctrl[self._finger_u] = self.data.qpos[self._finger_q]
        kv = self.model.actuator_biasprm[self._arm_u, 2].copy()

        def speed() -> float:
            return float(np.abs(self.data.qvel[self._arm_v]).max())

        still = 1 if speed() < HALTED_SPEED else 0  # still at the halt: its joint state is out
        since, braking = started, still == 0
        need = max(1, int(round(STILL_FOR_S / dt)))
        self.model.actuator_biasprm[self._arm_u, 2] = kv * self.config.brake_damping
        try:
            for _ in range(int(round(self.config.reach_timeout_s / dt)) + 1):
                if still >= need:
                    break
                self._step()
                got = self._joints_if_due()
                if braking:
                    self.target = self.data.qpos[self._arm_q].copy()
                    self.data.ctrl[self._arm_u] = self.target
                if speed() < HALTED_SPEED:
                    if still == 0:  # at rest from here (or again, after a swing)
                        since = self.sim_time
                        if braking:
                            braking = False
                            self.model.actuator_biasprm[self._arm_u, 2] = kv
                        if got is None:
                            self.joint_state = self._make_joints()
                            got = [(JOINTS, self.joint_state)]
                    still += 1
                else:
                    still = 0
                yield got
        finally:  # the servos' own damping again, however the braking ended
            self.model.actuator_biasprm[self._arm_u, 2] = kv
        self.halted_s = since - started
        log.info("arm still %.0f ms after the halt", self.halted_s * 1000)
        yield self._state_outputs()

    def _state_outputs(self) -> list[Output]:
        """The joint state now, and the scene state when it changed (both kept as the last)."""
        self.joint_state = self._make_joints()
        out: list[Output] = [(JOINTS, self.joint_state)]
        if self._scene_changed():
            self.scene_state = self._make_scene()
            out.append((SCENE, self.scene_state))
        return out

    def advance(self, budget_s: float) -> list[Output]:
        """Run queued work for up to `budget_s` simulated seconds; returns what it produced."""
        out: list[Output] = []
        steps_left = max(1, int(math.ceil(budget_s / self.config.timestep)))
        while steps_left > 0:
            if self._job is None:
                if not self._queue:
                    break
                traj = self._queue.popleft()
                self._queued.discard((traj.command_id, traj.step))
                self._running = (traj.command_id, traj.step)
                self._job = self._execute(traj)
            try:
                produced = next(self._job)
            except StopIteration:
                self._job = None
                self._running = None
                continue
            if produced:
                out.extend(produced)
            steps_left -= 1
        return out

    def run_until_idle(self, max_s: float = 3600.0) -> list[Output]:
        """Everything queued, to the end (tests, CLI, benchmarks)."""
        out: list[Output] = []
        start = self.sim_time
        while self.busy and self.sim_time - start < max_s:
            out += self.advance(1.0)
        return out

    def object_pose(self, oid: str) -> tuple[np.ndarray, np.ndarray]:
        """Current centre (metres) and rotation matrix of a free object."""
        b = self._body[oid]
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self._arm_q].copy()

    def gripper_opening(self) -> float:
        return float(self.data.qpos[self._finger_q].sum())

    # -- validation and planning ------------------------------------------------------------

    def _validate(self, traj: JointTrajectory) -> None:
        names = traj.names
        if len(set(names)) != len(names):
            raise TrajectoryError("a joint is named twice in names")
        unknown = [n for n in names if n not in self.joint_names]
        if unknown:
            raise TrajectoryError(
                f"unknown joint {unknown[0]!r}; joints are {', '.join(self.joint_names)}"
            )
        if len(traj.times) != len(traj.positions):
            raise TrajectoryError(f"{len(traj.times)} times but {len(traj.positions)} positions")
        if len(traj.times) > self.config.max_points:
            raise TrajectoryError(f"{len(traj.times)} points: at most {self.config.max_points}")
        if traj.times and not names:
            raise TrajectoryError("positions given but no joint names")
        previous = -math.inf
        index = {n: self.joint_names.index(n) for n in names}
        for i, (t, point) in enumerate(zip(traj.times, traj.positions)):
            if not math.isfinite(t) or t < 0:
                raise TrajectoryError(f"time {t} at point {i} is not a finite, non-negative number")
            if t <= previous:
                raise TrajectoryError(f"times must increase: point {i} at {t} s")
            previous = t
            if len(point) != len(names):
                raise TrajectoryError(f"point {i} has {len(point)} values for {len(names)} joints")
            for name, value in zip(names, point):
                j = index[name]
                if not math.isfinite(value):
                    raise TrajectoryError(f"{name} at point {i} is not a finite number")
                if not self._lower[j] - 1e-9 <= value <= self._upper[j] + 1e-9:
                    raise TrajectoryError(
                        f"{name} = {value:.4f} rad at point {i} is outside its limits "
                        f"{self._lower[j]:.4f} .. {self._upper[j]:.4f}"
                    )
        if traj.object is not None and traj.object not in self.objects and not self.foreign_names:
            raise TrajectoryError(
                f"unknown object {traj.object!r}: not a manufacturing object of this cell"
            )
        if traj.opening is not None and (
            not math.isfinite(traj.opening)
            or not 0.0 <= traj.opening <= self.robot.gripper.opening[1] + 1e-9
        ):
            raise TrajectoryError(
                f"opening {traj.opening} m outside the gripper's range "
                f"0 .. {self.robot.gripper.opening[1]:g} m"
            )
        if traj.expect is not None:
            if traj.object is None:
                raise TrajectoryError("expect is given but no object")
            if not all(math.isfinite(v) for v in traj.expect):
                raise TrajectoryError("expect must be three finite numbers (metres)")

    def _plan(self, traj: JointTrajectory) -> Plan:
        start = self.target.copy()
        points = [start]
        times = [0.0]
        cols = [self.joint_names.index(n) for n in traj.names]
        for t, p in zip(traj.times, traj.positions):
            q = points[-1].copy()
            q[cols] = p
            points.append(np.clip(q, self._lower, self._upper))
            times.append(float(t))
        asked = times[-1]
        out_t = [0.0]
        out_p = [points[0]]
        for i in range(1, len(points)):
            need = float(np.max(np.abs(points[i] - out_p[-1]) / self._vmax))
            dt = max(times[i] - times[i - 1], need)
            if dt <= 0.0:
                continue  # a repeated point at time 0
            out_t.append(out_t[-1] + dt)
            out_p.append(points[i])
        total = out_t[-1]
        slowed = total / asked if asked > 0 else (1.0 if total == 0 else math.inf)
        return Plan(traj, np.array(out_t), np.array(out_p), slowed)

    # -- execution --------------------------------------------------------------------------

    def _step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        self.steps += 1

    def _stamp(self) -> int:
        return self._base_ns + (self.steps - self._base_steps) * self.dt_ns

    def _header(self, topic: Topic) -> Header:
        ns = self.now_ns
        self._last_ns = ns
        return self.stamper.header(topic.key, ns)

    def _execute(self, traj: JointTrajectory) -> Iterator[list[Output] | None]:
        self._base_ns = max(traj.header.stamp_ns, self._last_ns)
        self._base_steps = self.steps
        if traj.command_id in self._failed:
            yield self._finish(traj, False, "skipped: an earlier step of this command failed")
            return
        plan = self._plan(traj)
        held = self.holding
        dt = self.config.timestep
        n = int(math.ceil(plan.times[-1] / dt - 1e-9))
        for k in range(1, n + 1):
            if self._halt is not None:  # 'stop': at this control step, where it is now
                yield self._halted(traj, plan, (k - 1) * dt)
                yield from self._brake()
                return
            t = min(k * dt, plan.times[-1])
            self.target = _interp(plan, t)
            self.data.ctrl[self._arm_u] = self.target
            self._step()
            yield self._joints_if_due()
        self.target = plan.points[-1].copy()
        self.data.ctrl[self._arm_u] = self.target
        reached = False
        for _ in range(int(round(self.config.reach_timeout_s / dt)) + 1):
            if self._halt is not None:  # settling on the end: it stops there
                yield self._halted(traj, plan, plan.times[-1])
                yield from self._brake()
                return
            err = np.abs(self.data.qpos[self._arm_q] - self.target)
            if (
                err.max() < self.config.arm_tolerance
                and np.abs(self.data.qvel[self._arm_v]).max() < 0.05
            ):
                reached = True
                break
            self._step()
            yield self._joints_if_due()
        if not reached:
            j = int(np.argmax(err))
            yield self._finish(
                traj,
                False,
                f"the arm did not reach the end of the trajectory: "
                f"{self.joint_names[j]} is {err[j]:.4f} rad off (blocked?)",
            )
            return
        if held is not None and not self._gripped(held):
            self.holding = None
            how = self.edited.get(held) or "slipped out of the gripper"
            yield self._finish(traj, False, f"{held} {how} during the move")
            return

        detail = ""
        if math.isinf(plan.slowed):
            detail = "no duration given: moved at the speed limits"
        elif plan.slowed > 1.0 + 1e-9:
            detail = f"slowed to the speed limits (x{plan.slowed:.2f})"
        # With foreign names (perception's ids, which may well spell one of the cell's own),
        # a name is whatever the fingers close on or hold.
        named = traj.object if traj.object in self.objects and not self.foreign_names else None
        if traj.gripper == "close":
            self.data.ctrl[self._finger_u] = 0.0
            yield from self._wait_fingers()
            if named is not None:
                if not self._gripped(named):
                    yield self._finish(
                        traj,
                        False,
                        f"the gripper closed on nothing: {named} is not between the fingers",
                    )
                    return
                self.holding = named
            else:
                self.holding = next((o for o in self.objects if self._gripped(o)), None)
                if self.holding is None and traj.object is not None:
                    yield self._finish(
                        traj,
                        False,
                        f"the gripper closed on nothing: no object "
                        f"is between the fingers ({traj.object} expected)",
                    )
                    return
        elif traj.gripper == "open":
            released = named or self.holding
            self.data.ctrl[self._finger_u] = self._travel(traj.opening)
            yield from self._wait_fingers()
            self.holding = None
            if released is not None:
                yield from self._wait_rest(released)
                if traj.expect is not None and released in self._body:
                    pos, _ = self.object_pose(released)
                    off = float(np.linalg.norm(pos - np.array(traj.expect)))
                    if off > self.config.release_tolerance:
                        yield self._finish(
                            traj,
                            False,
                            f"{released} ended {off * 100:.1f} cm from where it should be "
                            f"(at {pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f})",
                        )
                        return
        yield self._finish(traj, True, detail)

    def _travel(self, opening: float | None) -> float:
        """Each finger's target for an open: half the asked opening (position control, so
        the fingers go no wider than asked), or fully open when none is asked."""
        travel = self.robot.gripper.travel
        if opening is None:
            return travel
        return min(max(opening / 2, 0.0), travel)

    def _wait_fingers(self) -> Iterator[list[Output] | None]:
        dt = self.config.timestep
        still = 0
        need = int(round(STILL_FOR_S / dt))
        for _ in range(int(round(self.config.gripper_timeout_s / dt))):
            self._step()
            yield self._joints_if_due()
            still = still + 1 if np.abs(self.data.qvel[self._finger_v]).max() < STILL_SPEED else 0
            if still >= need:
                return

    def _wait_rest(self, oid: str) -> Iterator[list[Output] | None]:
        dt = self.config.timestep
        still = 0
        need = int(round(STILL_FOR_S / dt))
        for _ in range(int(round(self.config.rest_timeout_s / dt))):
            self._step()
            yield self._joints_if_due()
            if oid not in self._body:  # taken away by a scene edit while it settled
                return
            speed = np.abs(self.data.cvel[self._body[oid]]).max()
            still = still + 1 if speed < STILL_SPEED * 5 else 0
            if still >= need:
                return

    def _gripped(self, oid: str) -> bool:
        """Both fingers touch the object."""
        geom = self._geom.get(oid)
        if geom is None:  # taken away by a scene edit
            return False
        touching = set()
        c = self.data.contact
        ncon = self.data.ncon
        for g1, g2 in zip(c.geom1[:ncon], c.geom2[:ncon]):
            if g1 == geom and g2 in self._finger_geoms:
                touching.add(self._finger_geoms[g2])
            elif g2 == geom and g1 in self._finger_geoms:
                touching.add(self._finger_geoms[g1])
        return len(touching) == 2

    def _joints_if_due(self) -> list[Output] | None:
        if self.steps % self._joint_every:
            return None
        self.joint_state = self._make_joints()
        return [(JOINTS, self.joint_state)]

    def _finish(self, traj: JointTrajectory, ok: bool, detail: str) -> list[Output]:
        self._halt = None  # a halt during the gripper's action takes effect at the step's end
        if ok:
            log.info(
                "step done command=%s step=%d label=%s", traj.command_id, traj.step, traj.label
            )
        else:
            self._failed.add(traj.command_id)
            log.warning(
                "step failed command=%s step=%d label=%s reason=%s",
                traj.command_id,
                traj.step,
                traj.label,
                detail,
            )
        out = self._state_outputs()
        event = ExecutionEvent(
            header=self._header(SIM_EVENT),
            command_id=traj.command_id,
            status="step_done" if ok else "failed",
            step=traj.step,
            detail=detail,
        )
        self._events[(traj.command_id, traj.step)] = event
        for old in list(self._events)[:-KEEP_EVENTS]:  # a long session: the latest only
            del self._events[old]
        out.append((SIM_EVENT, event))
        # a refusal at submit may come while another step runs: no checkpoint mid-step
        if self.checkpointing and self._running in (None, (traj.command_id, traj.step)):
            self.checkpoint = self.memory()
        return out

    # -- what survives a restart --------------------------------------------------------------

    def memory(self) -> SimMemory:
        """The sim as it is now, as a value (call it between steps: see checkpoint)."""
        physics = np.empty(mujoco.mj_stateSize(self.model, STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, physics, STATE_SPEC)
        return SimMemory(
            scene=self.cell.scene.name,
            physics=tuple(float(v) for v in physics),
            target=tuple(float(v) for v in self.target),
            holding=self.holding,
            steps=self.steps,
            base_ns=self._base_ns,
            base_steps=self._base_steps,
            last_ns=self._last_ns,
            events=tuple(self._events.values()),
            failed=tuple(sorted(self._failed)),
            scene_state=self.scene_state,
            joint_state=self.joint_state,
            seqs=self.stamper.state(),
            objects=self.cell.scene.objects if getattr(self, "_editor", None) is not None else (),
        )

    def restore(self, mem: SimMemory) -> None:
        """Take back a memory of this same cell. Raises ValueError for another cell's."""
        if (
            mem.objects
            and mem.scene == self.cell.scene.name
            and tuple(mem.objects) != self.cell.scene.objects
        ):
            from services.sim.edits import rebuild

            rebuild(self, mem.objects)  # the cell as scene edits left it
        size = mujoco.mj_stateSize(self.model, STATE_SPEC)
        if (
            mem.scene != self.cell.scene.name
            or len(mem.physics) != size
            or len(mem.target) != len(self.target)
        ):
            raise ValueError(
                f"the saved state is of another cell (scene {mem.scene!r}, "
                f"{len(mem.physics)} state values; this cell: {self.cell.scene.name!r}, {size})"
            )
        mujoco.mj_setState(self.model, self.data, np.array(mem.physics), STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        self.target = np.array(mem.target)
        self.holding = mem.holding
        self.steps = mem.steps
        self._base_ns, self._base_steps, self._last_ns = mem.base_ns, mem.base_steps, mem.last_ns
        self._events = {(e.command_id, e.step): e for e in mem.events}
        self._failed = set(mem.failed)
        self._queue.clear()
        self._queued.clear()
        self._job = self._running = None
        self.scene_state, self.joint_state = mem.scene_state, mem.joint_state
        self.stamper.restore(mem.seqs)
        self.checkpoint = mem

    # -- state messages ---------------------------------------------------------------------

    def _current_objects(self) -> tuple[SceneObject, ...]:
        out = []
        for o in self.cell.scene.objects:
            if o.id in self._body:
                b = self._body[o.id]
                pos = vec3(self.data.xpos[b])
                o = SceneObject(
                    id=o.id,
                    type=o.type,
                    position=pos,
                    size=o.size,
                    yaw=_yaw(self.data.xmat[b]),
                    parent=o.parent,
                    properties=dict(o.properties),
                )
            out.append(o)
        return tuple(out)

    def _scene_changed(self) -> bool:
        last = {o.id: o for o in self.scene_state.objects}
        for oid, b in self._body.items():
            old = last[oid]
            if np.abs(self.data.xpos[b] - np.array(old.position)).max() > MOVED_M:
                return True
            if _angle_diff(_yaw(self.data.xmat[b]), old.yaw) > MOVED_RAD:
                return True
        return False

    def _make_scene(self) -> SceneState:
        scene = self.cell.scene
        return SceneState(
            header=self._header(SCENE),
            scene=scene.name,
            objects=self._current_objects(),
            kinds=scene.kinds,
            words=scene.words,
        )

    def _make_joints(self) -> JointState:
        d = self.data
        return JointState(
            header=self._header(JOINTS),
            names=self.joint_names,
            positions=tuple(float(v) for v in d.qpos[self._arm_q]),
            velocities=tuple(float(v) for v in d.qvel[self._arm_v]),
            gripper=float(d.qpos[self._finger_q].sum()),
            tcp=vec3(d.site_xpos[self._tcp_site]),
            holding=self.holding,
        )
