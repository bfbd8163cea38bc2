"""A live cell (issue 19): the time from a scene edit on the bus to the reasoner's facts
updated, the sim and the reasoner each their own process on one router, for the paper scene
and a 200-object one.

Timed from the SceneEdit request leaving this process to the reasoner's reply to that edit
arriving (the reasoner replies after its knowledge base has taken the edit, so the reply is
the facts being updated, said): the sim's check, the MjSpec edit and recompile, its
SceneState and SceneEditResult, the reasoner's retract/assert. Edits alternate: take a part
away, put it back where it was (both recompile the model).

The reference, interleaved with it: the same edits applied in this process to a SimCore of
the same scene (services.sim.edits.apply_edit: the check, the MjSpec edit and recompile), so
the ratio is what the services, the bus and the reasoner add to the sim's own work. A raw
zenoh-python get round trip to another process through the same router is timed beside them,
as information (it was the reference once: the edit is mostly compute, and a round trip moved
by 50 % from run to run while the edit held). No target: no figure of the ratio was measured
before to set one from; p50 and p99 are given as information.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from deploy.chat import Conversation
from services.sim.cell import build_cell
from services.sim.config import SimConfig
from services.sim.core import SimCore
from services.sim.edits import apply_edit
from shared import messages as m
from shared.bus import Stamper, ZenohBus, zenoh_config
from shared.scene import PAPER_SCENE, dump_scene, load_scene, random_scene
from shared.scene_edits import parse_edit_line
from shared.terms import Term, render
from tests.bench.bus_peer import RAW_ECHO
from tests.bench.common import Figure, Timings, interleave, ratio_figure, start_module, stop
from tests.conftest import Router, wait_alive

SERVICES = ("sim", "reasoning")


def _flow(o: m.SceneObject) -> str:
    props = ", ".join(f"{k}: {v}" for k, v in o.properties.items())
    return (
        f"{{id: {o.id}, type: {o.type}, position: [{', '.join(repr(v) for v in o.position)}], "
        f"size: [{', '.join(repr(v) for v in o.size)}], properties: {{{props}}}}}"
    )


def edits(
    scene_path: Path, part: m.SceneObject, rounds: int, per_round: int
) -> tuple[Timings, int]:
    router = Router().start()
    procs = [
        start_module(f"services.{name}", router.endpoint, "--scene", str(scene_path))
        for name in SERVICES
    ]
    procs.append(start_module("tests.bench.bus_peer", router.endpoint))
    bus = ZenohBus("bench", conf=zenoh_config(connect=(router.endpoint,)))
    try:
        wait_alive(bus, {*SERVICES, "peer"}, timeout=120)
        conv = Conversation(bus, live=True, timeout=60)
        lines = [f"/remove {part.id}", "/add " + _flow(part)]
        done = [0]

        def edit() -> None:
            result, reply = conv.edit(lines[done[0] % 2])
            done[0] += 1
            if not result.ok or reply is None:
                raise AssertionError(f"an edit of the benchmark was refused: {result.reason}")

        payload = m.encode(m.Ping(header=bus.header(m.ECHO, 0), payload="x" * 32))

        def raw_get() -> None:
            replies = list(bus.session.get(RAW_ECHO, payload=payload, timeout=5.0))
            assert replies and replies[0].ok is not None

        local = SimCore(build_cell(load_scene(scene_path)), SimConfig(), Stamper("bench"))
        local_done = [0]

        def local_edit() -> None:
            line = lines[local_done[0] % 2]
            local_done[0] += 1
            edit = parse_edit_line(line, bus.header(m.SCENE_EDIT, 0), f"local.e{local_done[0]}")
            result, _ = apply_edit(local, edit)
            if not result.ok:
                raise AssertionError(
                    f"an in-process edit of the benchmark was refused: {result.reason}"
                )

        t = interleave(
            {"edit": edit, "local": local_edit, "get": raw_get},
            rounds=rounds,
            per_round=per_round,
            warmup=4,
        )
        if done[0] % 2:  # the part is away: put it back, so the facts hold the whole scene
            edit()
        facts = bus.request(m.FACTS, m.FactsRequest(header=bus.header(m.FACTS, 0))).facts
        if render(Term("object", (part.id,))) not in facts:
            raise AssertionError(f"the reasoner's facts lack {part.id} after the edits")
        return t, sum(1 for f in facts if f.startswith("object("))
    finally:
        bus.close()
        stop(procs, router)


def run() -> list[Figure]:
    paper = load_scene(PAPER_SCENE)
    small, n_small = edits(PAPER_SCENE, paper.get("G11"), rounds=10, per_round=10)
    large_scene = random_scene(200, seed=3)
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "live-cell-200.yaml"
        big.write_text(dump_scene(large_scene))
        large, n_large = edits(big, large_scene.get("O0"), rounds=8, per_round=8)
    local = "the same edit applied to a SimCore in this process (check, MjSpec edit, recompile)"
    figures = []
    for label, t, n in (("paper scene", small, n_small), ("200 objects", large, n_large)):
        figures += [
            ratio_figure(
                f"edit on the bus -> reasoner's facts updated, {label}, p50, in in-process sim edits",
                t,
                "edit",
                "local",
                reference=local,
                note=f"remove / add back a part, alternately; {n} objects in the facts; "
                f"the in-process edit {t.median('local'):.3g} ms",
            ),
            Figure(
                f"edit on the bus -> reasoner's facts updated, {label}, p50",
                t.median("edit"),
                "ms",
                note=f"p99 {t.p99('edit'):.3g} ms",
            ),
            Figure(
                f"edit on the bus -> reasoner's facts updated, {label}, p99", t.p99("edit"), "ms"
            ),
        ]
    figures.append(Figure("raw zenoh get round trip, p50", small.median("get"), "ms"))
    return figures


if __name__ == "__main__":
    for f in run():
        print(f"{f.name}: {f.measured:.4g} {f.unit} {f.note}")
