"""sim: mj_step of the whole cell (the robot, the gripper, the paper's 18 objects at rest on the
bench, asleep as the cell's MJCF lets them: services/sim/core.py) against mj_step of the bare
robot model (shared/robot/irb140.xml), timed interleaved; the same cell with MuJoCo's sleeping
switched off (every part awake, in contact); physics speed against real time of a scripted
pick and place through the service core, and the time of a 640x480 render (information)."""

from __future__ import annotations

import time

from tests.bench.common import Figure, interleave, median, ratio_figure, samples_ms

TARGET_CELL = 60.0
"""The compass asks the sim for >= 5x real time: with 2 ms steps, at most 400 us per step of
the cell. The bare robot steps in about 6.5 us on the reference machine (this benchmark, the
calibration's MuJoCo line), so the cell may cost at most ~60 bare-robot steps."""
BATCH = 50
"""mj_step calls per timed call."""


def run() -> list[Figure]:
    from services.sim.render import choose_gl

    backend = choose_gl()
    import mujoco

    from services.sim.cell import build_cell
    from services.sim.config import SimConfig
    from services.sim.core import SimCore
    from services.sim.render import CellRenderer, png
    from services.sim.script import pick_and_place
    from shared.bus import Stamper
    from shared.robot import ARM_XML
    from shared.scene import PAPER_SCENE, load_scene

    scene = load_scene(PAPER_SCENE)
    cell = build_cell(scene)

    def picked_and_placed(sleep: bool) -> tuple[SimCore, float, int]:
        """A core after a scripted pick and place: its physics speed and most contacts."""
        core = SimCore(cell, SimConfig(), Stamper("bench"))
        if not sleep:
            core.model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        trajs = pick_and_place(core, scene, "G11", "conveyor_left")
        sim0, wall0 = core.sim_time, time.perf_counter()
        contacts = 0
        for traj in trajs:
            core.submit(traj)
            while core.busy:
                core.advance(0.05)
                contacts = max(contacts, core.data.ncon)
        return core, (core.sim_time - sim0) / (time.perf_counter() - wall0), contacts

    core, speed, contacts = picked_and_placed(sleep=True)
    awake, awake_speed, _ = picked_and_placed(sleep=False)
    model, data = core.model, core.data
    asleep = sum(1 for b in range(model.nbody) if data.body_awake[b] == 0)
    bare = mujoco.MjModel.from_xml_path(str(ARM_XML))
    bare_data = mujoco.MjData(bare)
    bare_data.qpos[:] = 0.0
    bare_data.ctrl[:] = 0.0

    def whole() -> None:
        for _ in range(BATCH):
            mujoco.mj_step(model, data)

    def robot() -> None:
        for _ in range(BATCH):
            mujoco.mj_step(bare, bare_data)

    def all_awake() -> None:
        for _ in range(BATCH):
            mujoco.mj_step(awake.model, awake.data)

    t = interleave(
        {"cell": whole, "robot": robot, "awake": all_awake}, rounds=10, per_round=10, warmup=2
    )
    raw = BATCH * model.opt.timestep / (t.median("cell") / 1e3)

    renderer = CellRenderer(model, backend)
    try:
        render = samples_ms(lambda: renderer.render(data, "overview", 640, 480), 20, warmup=3)
        rgb = renderer.render(data, "overview", 640, 480)
    finally:
        renderer.close()
    encode = samples_ms(lambda: png(rgb), 20, warmup=2)
    return [
        ratio_figure(
            "sim mj_step of the cell, p50",
            t,
            "cell",
            "robot",
            target=TARGET_CELL,
            reference="mj_step of the bare robot model",
            note=f"18 objects at rest after a pick and place, {asleep} bodies asleep, {data.ncon} contacts",
        ),
        ratio_figure(
            "sim mj_step of the cell with sleeping off, p50",
            t,
            "awake",
            "robot",
            reference="mj_step of the bare robot model",
            note=f"every part awake, {awake.data.ncon} contacts (information)",
        ),
        Figure(
            "sim physics, pick and place with 18 objects (x real time)",
            speed,
            "x",
            note=f"timestep {model.opt.timestep * 1e3:g} ms, up to {contacts} contacts, service core",
        ),
        Figure("sim physics, pick and place with sleeping off (x real time)", awake_speed, "x"),
        Figure("sim physics, mj_step of the cell only (x real time)", raw, "x"),
        Figure("sim mj_step of the cell, p50", t.median("cell") / BATCH * 1e3, "us"),
        Figure("sim mj_step of the bare robot model, p50", t.median("robot") / BATCH * 1e3, "us"),
        Figure("sim render 640x480 (median)", median(render), "ms", note=backend),
        Figure("sim render 640x480 PNG encode (median)", median(encode), "ms"),
    ]


if __name__ == "__main__":
    for f in run():
        target = (
            ""
            if f.target is None
            else f" (target {'>=' if f.better == 'higher' else '<='} {f.target:g})"
        )
        print(f"{f.name}: {f.measured:.2f} {f.unit}{target} {f.note}")
