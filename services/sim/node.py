"""The sim service on the bus: trajectories in, physics run in short slices on the bus's one
dispatcher thread (so renders and scene requests are answered between slices), outputs
published as the core makes them.

With a state folder, the end of every step is saved (sim.json: the core's checkpoint) before
its outputs go out, and a restarted sim starts from it: the objects where they were, the arm
where it stopped, a held object still in the fingers, the events it already sent."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence

from services.sim import camera
from services.sim.cell import build_cell
from services.sim.config import SimConfig
from services.sim.core import Output, SimCore, SimMemory
from shared.bus import Bus, Handle
from shared.camera import CameraSpec
from shared.messages import (
    CAMERA_RGBD,
    HALT,
    JOINTS,
    RENDER,
    RGBD_GET,
    SCENE,
    SCENE_EDIT,
    SCENE_EDITED,
    SCENE_GET,
    SIM_EVENT,
    TRAJECTORY,
    TRUTH_GET,
    CameraImage,
    Halt,
    JointTrajectory,
    RenderRequest,
    RgbdImage,
    RgbdRequest,
    SceneEdit,
    SceneEditResult,
    SceneRequest,
    SceneState,
)
from shared.scene import load_scene
from shared.state import StateFile

log = logging.getLogger(__name__)

SLICE_S = 0.05
"""Simulated seconds run per dispatcher turn."""
REALTIME_SLICE_S = 0.01
"""The same, paced to the wall clock (--realtime): a Halt is heard between two slices and the
sim runs up to a slice ahead of the wall, so a halt takes hold up to a slice of the wall's
time after it arrived (issue 33: the page's Stop within 100 ms; 50 ms slices took up to half
of that)."""


class SimNode:
    def __init__(self, bus: Bus, config: SimConfig, state_dir=None):
        self.bus = bus
        self.config = config.check()
        scene = load_scene(config.scene)
        self.cell = build_cell(
            scene, density=config.density, timestep=config.timestep, robot=config.robot
        )
        if config.camera is not None:
            self.cell = camera.with_camera(self.cell, config.camera)
        for note in self.cell.notes:
            log.warning("cell note=%s", note)
        self.core = SimCore(self.cell, self.config, bus.stamper)
        self.core.foreign_names = self.config.perceive
        log.info(
            "cell built scene=%s robot=%s bodies=%d geoms=%d objects=%d",
            scene.name,
            self.cell.robot.name,
            self.core.model.nbody,
            self.core.model.ngeom,
            len(self.cell.free),
        )
        # a bus with a dispatcher thread (ZenohBus) runs physics in slices on it; without one
        # (MemoryBus) a trajectory runs to its end at once
        self._soon: Callable[..., None] | None = getattr(bus, "call_soon", None)
        self._handles: list[Handle] = []
        self._stop = threading.Event()
        self._ticking = False
        self._pace: tuple[float, float] | None = None  # (wall start, sim start) of a busy spell
        self._renderer = None
        self._render_error = ""
        self._resender: threading.Thread | None = None
        # replay (drive): the physics runs on the recording's clock, halts take hold where
        # the recording's did
        self._driven = False
        self._halt_stamps: dict[tuple[str, int], deque[int]] = {}
        self._pending: list[tuple[int, Halt]] = []
        self._state = StateFile(state_dir, "sim", SimMemory)
        self.core.checkpointing = self._state.enabled
        self._saved: SimMemory | None = None
        self._restore()

    def _restore(self) -> None:
        mem = self._state.restore(self.core.restore)
        if mem is None:
            return
        self._saved = mem
        log.info(
            "restored steps=%d events=%d holding=%s", mem.steps, len(mem.events), mem.holding or "-"
        )

    # -- lifecycle --------------------------------------------------------------------------

    def activate(self) -> None:
        self._handles.append(self.bus.subscribe(TRAJECTORY, self.on_trajectory))
        self._handles.append(self.bus.subscribe(HALT, self.on_halt))
        self._handles.append(self.bus.serve(RENDER, self.on_render))
        if not self.config.perceive:  # with perception on, it serves the scene
            self._handles.append(self.bus.serve(SCENE_GET, self.on_scene_get))
        self._handles.append(self.bus.serve(TRUTH_GET, self.on_scene_get))
        self._handles.append(self.bus.serve(RGBD_GET, self.on_rgbd))
        self._handles.append(self.bus.serve(SCENE_EDIT, self.on_edit))  # issue 19: live cell
        self._publish(self.core.start_outputs())
        # the first frame on the thread every render runs on (a GL context is current on one)
        if self._soon is not None:
            self._soon(self._frame)
        else:
            self._frame()
        if self._soon is not None:
            self._resender = threading.Thread(
                target=self._resend_loop, args=(self._soon,), name="sim-resend", daemon=True
            )
            self._resender.start()
            if self.config.camera is not None and self.config.camera.rate_hz > 0:
                threading.Thread(
                    target=self._camera_loop,
                    args=(self._soon, self.config.camera.rate_hz),
                    name="sim-camera",
                    daemon=True,
                ).start()

    def close(self) -> None:
        self._stop.set()
        for h in self._handles:
            h.close()
        self._handles.clear()
        if self._renderer is not None:
            if self._soon is None:
                self._close_renderer()
            else:
                done = threading.Event()
                self._soon(lambda: (self._close_renderer(), done.set()))
                done.wait(5)

    # -- handlers (dispatcher thread) -------------------------------------------------------

    def on_trajectory(self, traj: JointTrajectory) -> None:
        log.info(
            "trajectory command=%s step=%d label=%s points=%d gripper=%s",
            traj.command_id,
            traj.step,
            traj.label,
            len(traj.times),
            traj.gripper,
        )
        self._emit(self.core.submit(traj))
        if self._soon is None:
            if not self._driven:  # replay's runs in run_to
                self._emit(self.core.run_until_idle())
        elif self.core.busy and not self._ticking:
            self._ticking = True
            self._pace = (time.monotonic(), self.core.sim_time)
            self._soon(self._tick)

    def on_halt(self, halt: Halt) -> None:
        """'stop': between two physics slices (SLICE_S, REALTIME_SLICE_S paced), the arm stops
        at the next control step."""
        log.info("halt command=%s step=%d", halt.command_id, halt.step)
        stamps = self._halt_stamps.get((halt.command_id, halt.step))
        if stamps:
            due = stamps.popleft()
            if self._driven and self.core.now_ns < due:  # replay: where the recording's took hold
                self._pending.append((due, halt))
                return
        self._emit(self.core.halt(halt.command_id, halt.step))

    # -- replay: the recording's clock (deploy/replay_check.py) ------------------------------

    def drive(self, halted: Mapping[tuple[str, int], Sequence[int]]) -> None:
        """Replay on a bus without a dispatcher: the physics runs only in `run_to`, between
        the recording's inputs, as far as it had run when each input arrived; and a halt for
        a step takes hold at the control step whose stamp the recording's halted event for it
        carries (`halted`: (command_id, step) -> those stamps, in order). Live, a halt takes
        hold a few slices after the word that caused it, a lag the in-memory bus does not
        have; a halt the replayed stack did not send is never applied."""
        self._driven = True
        self._halt_stamps = {key: deque(stamps) for key, stamps in halted.items()}

    def run_to(self, joints_seq: int | None) -> None:
        """Replay: run the physics until the sim has sent its joint state of sequence number
        `joints_seq` (None: until it is idle), one control step at a time, taking each held
        halt at its stamp."""
        step_s = self.config.timestep
        while self.core.busy or self._pending:
            for due, halt in list(self._pending):
                if self.core.now_ns >= due or not self.core.busy:
                    self._pending.remove((due, halt))
                    self._emit(self.core.halt(halt.command_id, halt.step))
            if not self.core.busy:
                break
            if joints_seq is not None and self.core.joint_state.header.seq >= joints_seq:
                break
            self._emit(self.core.advance(step_s))

    def on_scene_get(self, _request: SceneRequest) -> SceneState:
        return self.core.scene_state

    def on_edit(self, edit: SceneEdit) -> SceneEditResult:
        """A scene edit (services/sim/edits.py), between physics slices: published (scene
        first, then the result on SCENE_EDITED) and answered. With perception on, the edit is
        physical truth like the scene: the asker gets the answer, the rest of the stack only
        what the camera shows next (a frame is taken at once)."""
        from services.sim.edits import apply_edit

        result, outputs = apply_edit(self.core, edit)
        if result.ok and self._renderer is not None:  # drawn from the model an edit replaced
            self._close_renderer()
        if result.ok and self.core.checkpointing and not self.core.busy:
            self.core.checkpoint = self.core.memory()  # between steps: a restart keeps the edit
        if self.config.perceive:
            outputs = [(t, msg) for t, msg in outputs if t is not SCENE_EDITED]
        self._emit(outputs)
        if result.ok and self.config.perceive:
            self._frame()
        return result

    def on_render(self, request: RenderRequest) -> CameraImage:
        header = self.bus.header(RENDER, self.core.joint_state.header.stamp_ns)

        def image(png: bytes, error: str = "") -> CameraImage:
            return CameraImage(
                header=header,
                camera=request.camera,
                width=request.width,
                height=request.height,
                png=png,
                error=error,
            )

        renderer = self._get_renderer()
        if renderer is None:
            return image(b"", f"no renderer: {self._render_error}")
        from services.sim.render import RenderError, png

        try:
            rgb = renderer.render(self.core.data, request.camera, request.width, request.height)
        except RenderError as exc:
            return image(b"", str(exc))
        return image(png(rgb))

    def on_rgbd(self, _request: RgbdRequest) -> RgbdImage:
        return self._rgbd()

    # -- internals --------------------------------------------------------------------------

    def _rgbd(self) -> RgbdImage:
        spec = self.config.camera
        header = self.bus.header(CAMERA_RGBD, self.core.joint_state.header.stamp_ns)
        if spec is None:
            return RgbdImage(
                header=header,
                info=camera.info(CameraSpec()),
                error="no camera: the sim runs without --camera",
            )
        renderer = self._get_renderer()
        if renderer is None:
            return RgbdImage(
                header=header, info=camera.info(spec), error=f"no renderer: {self._render_error}"
            )
        rgb, depth = camera.render(renderer, self.core.data, spec)
        return camera.message(header, spec, rgb, depth)

    def _frame(self) -> None:
        """A camera frame on the bus now (dispatcher thread)."""
        if self.config.camera is not None and not self._stop.is_set():
            self.bus.publish(CAMERA_RGBD, self._rgbd())

    def _camera_loop(self, soon: Callable[..., None], rate_hz: float) -> None:
        period = 1.0 / rate_hz
        while not self._stop.wait(period):
            soon(lambda: None if self.core.busy else self._frame())

    def _tick(self) -> None:
        soon = self._soon
        assert soon is not None  # ticks are scheduled only on a bus with a dispatcher
        if self._stop.is_set():
            return
        self._emit(self.core.advance(REALTIME_SLICE_S if self.config.realtime else SLICE_S))
        if not self.core.busy:
            self._ticking = False
            return
        if self.config.realtime and self._pace is not None:
            wall0, sim0 = self._pace
            ahead = (self.core.sim_time - sim0) - (time.monotonic() - wall0)
            if ahead > 0:
                timer = threading.Timer(ahead, soon, (self._tick,))
                timer.daemon = True
                timer.start()
                return
        soon(self._tick)

    def _emit(self, outputs: list[Output]) -> None:
        """Save the last step's end, then publish: what was sent is never ahead of the file."""
        cp = self.core.checkpoint
        if cp is not None and cp is not self._saved:
            self._state.save(cp)
            self._saved = cp
        self._publish(outputs)

    def _publish(self, outputs: list[Output]) -> None:
        stepped = False
        for topic, msg in outputs:
            self.bus.publish(camera.truth_topic(topic, self.config.perceive), msg)
            stepped |= topic is SIM_EVENT
        if stepped:  # a step ended: the camera shows where it left things
            self._frame()

    def _resend_loop(self, soon: Callable[..., None]) -> None:
        while not self._stop.wait(self.config.resend_s):
            soon(self._resend)

    def _resend(self) -> None:
        if self._stop.is_set():
            return
        # The same messages, same headers: a late joiner's first look, not news.
        self._publish([(SCENE, self.core.scene_state)])
        if not self.core.busy:
            self._publish([(JOINTS, self.core.joint_state)])

    def _get_renderer(self):
        if self._renderer is None and not self._render_error:
            try:
                from services.sim.render import CellRenderer

                self._renderer = CellRenderer(self.core.model)
                log.info("renderer ready backend=%s", self._renderer.backend)
            except Exception as exc:  # no GL at all: renders answer with the reason
                self._render_error = f"{type(exc).__name__}: {exc}"
                log.error("no renderer reason=%s", self._render_error)
        return self._renderer

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
