"""Reasoning: a text turn through language -> reasoning (SWI-Prolog) -> spatial -> motion ->
reply over the bus, each service its own process, against the bare parts it is made of timed
interleaved in the same run (a raw zenoh-python get round trip to another process through the
same router, and one pyswip query as the reasoner makes it); and benchtalk's resolver against
the paper's literal design (tests/bench/paper_design.py: spatialpos/3 called back from Prolog
for every pair) on the same description, at the paper's 18 objects and at 1,000.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from deploy.chat import Conversation
from services.language.config import LanguageConfig
from services.language.core import LanguageCore
from services.language.grammar import load_grammar
from services.reasoning.kb import KnowledgeBase
from services.reasoning.node import BusSpatial, Stamp
from services.reasoning.prolog import PrologThread
from services.reasoning.resolve import Context, Resolver
from services.spatial.config import load_config
from services.spatial.core import SceneModel, answer
from shared import messages as m
from shared.bus import ZenohBus, zenoh_config
from shared.scene import PAPER_SCENE, Scene, dump_scene, load_scene, random_scene
from shared.terms import Term, Var
from tests.bench.bus_peer import RAW_ECHO
from tests.bench.common import Figure, Timings, interleave, ratio_figure, start_module, stop
from tests.bench.paper_design import PaperDesign
from tests.conftest import Router, wait_alive

SERVICES = ("language", "spatial", "reasoning", "motion")
PAPER_LINES = ["pick up a yellow object", "it is behind a red cylindrical object"]
PAPER_ONE = "pick up a yellow object that is behind a red cylindrical object"
LARGE_LINES = ["pick up a red object", "it is behind a blue object"]
LARGE_ONE = "pick up a red object that is behind a blue object"
TARGET_TURN = 10.0
"""A turn crosses the network about 3.5 round trips' worth (text in, command, reply: one way
each; a spatial query and a motion request: a round trip each); at most 10 round trips means
everything else (parse, Prolog, spatial, motion, our encoding) costs at most twice that."""
TARGET_TURN_LARGE = 50.0
"""With 1,000 objects the spatial work and the facts asserted grow with the candidate sets
(~150 x 150 pairs): five times the paper scene's allowance."""
TARGET_PAPER_SPEEDUP = 5.0
"""At 1,000 objects the whole-set design must beat per-pair callbacks clearly; at 18 objects
it is not asked to (a handful of pairs: the callbacks are cheap there)."""


class DirectSpatial:
    """What BusSpatial talks to, without the bus: the spatial core's answer, as the spatial
    node computes it (services/spatial/node.py), in this process."""

    def __init__(self, model: SceneModel):
        self.model = model

    def header(self, topic: m.Service, stamp_ns: int) -> m.Header:
        return m.Header(stamp_ns=stamp_ns, seq=0, source="bench")

    def request(
        self,
        service: m.Service[m.SpatialQuery, m.SpatialAnswer],
        msg: m.SpatialQuery,
        timeout: float = 0.0,
    ) -> m.SpatialAnswer:
        return answer(self.model, msg, self.header(service, msg.header.stamp_ns))


def designs(
    kb: KnowledgeBase, scene: Scene, text: str, rounds: int, per_round: int
) -> tuple[Timings, int, int]:
    """Timings of 'ours' (the service's resolver, spatial core in-process) and 'paper' on
    one description; (timings, objects found, spatialpos/3 calls per proof)."""
    kb.sync(scene.objects)
    config = load_config()
    model = SceneModel.from_scene(scene, config)
    command = LanguageCore(load_grammar(), LanguageConfig(), scene.objects).understand(text).command
    if command is None or command.object is None:
        raise AssertionError(f"{text!r} is not understood as a command about an object")
    desc = command.object
    ours = Resolver(kb, BusSpatial(DirectSpatial(model), Stamp()))
    paper = PaperDesign(kb, model, config)
    a, b = ours.resolve(m.Command(verb="pick", object=desc), Context()), paper.resolve(desc)
    if a.ids != b or a.goals != paper.rendered(desc):
        raise AssertionError(f"the two designs differ on {text!r}: {a.ids} {a.goals} / {b}")
    before = paper.calls
    paper.resolve(desc)
    calls = paper.calls - before
    t = interleave(
        {
            "ours": lambda: ours.resolve(m.Command(verb="pick", object=desc), Context()),
            "paper": lambda: paper.resolve(desc),
        },
        rounds=rounds,
        per_round=per_round,
        warmup=1,
    )
    return t, len(a.ids), calls


def turns(scene: Path, lines: list[str], kb: KnowledgeBase, rounds: int, per_round: int) -> Timings:
    """Text turns over the bus, interleaved with a raw get round trip and a pyswip query."""
    router = Router().start()
    procs = []
    for name in SERVICES:
        extra = ("--no-sim",) if name == "motion" else ()
        procs.append(
            start_module(f"services.{name}", router.endpoint, "--scene", str(scene), *extra)
        )
    procs.append(start_module("tests.bench.bus_peer", router.endpoint))
    bus = ZenohBus("bench", conf=zenoh_config(connect=(router.endpoint,)))
    try:
        wait_alive(bus, {*SERVICES, "peer"}, timeout=120)
        conv = Conversation(bus, live=True, timeout=60)
        for line in lines * 3:  # warm up
            conv.say(line)
        said = iter(range(10**9))
        payload = m.encode(m.Ping(header=bus.header(m.ECHO, 0), payload="x" * 32))

        def turn() -> None:
            conv.say(lines[next(said) % len(lines)])

        def raw_get() -> None:
            replies = list(bus.session.get(RAW_ECHO, payload=payload, timeout=5.0))
            assert replies and replies[0].ok is not None

        x = Var("X")
        own = [Term("object", (x,)), Term("property", (x, "color", "yellow")), Term("pickup", (x,))]
        return interleave(
            {"turn": turn, "get": raw_get, "query": lambda: kb.solutions(x, own)},
            rounds=rounds,
            per_round=per_round,
            warmup=4,
        )
    finally:
        bus.close()
        stop(procs, router)


def run() -> list[Figure]:
    kb = KnowledgeBase(PrologThread.get())
    paper_scene = load_scene(PAPER_SCENE)
    large_scene = random_scene(1000, seed=1)

    kb.sync(paper_scene.objects)
    small = turns(PAPER_SCENE, PAPER_LINES, kb, rounds=10, per_round=20)
    d_small, found_small, calls_small = designs(kb, paper_scene, PAPER_ONE, rounds=10, per_round=10)
    d_large, found_large, calls_large = designs(kb, large_scene, LARGE_ONE, rounds=8, per_round=1)
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "big.yaml"
        big.write_text(dump_scene(large_scene))
        # 20 rounds: with 10 the median of the per-round ratios moved by 30 % between runs
        large = turns(big, LARGE_LINES, kb, rounds=20, per_round=10)

    raw = "raw zenoh-python get round trip (same router, another process)"
    query = "one pyswip query (findall, on the reasoner's Prolog thread)"
    paper = "the paper's design: spatialpos/3 called back from Prolog per pair"
    said = " / ".join(PAPER_LINES)
    return [
        ratio_figure(
            "text turn, paper scene, p50, in raw round trips",
            small,
            "turn",
            "get",
            reference=raw,
            target=TARGET_TURN,
            note=f"'{said}', alternately; 4 services over the bus",
        ),
        ratio_figure(
            "text turn, paper scene, in pyswip queries", small, "turn", "query", reference=query
        ),
        ratio_figure(
            "text turn, 1,000 objects, p50, in raw round trips",
            large,
            "turn",
            "get",
            reference=raw,
            target=TARGET_TURN_LARGE,
            note=f"'{' / '.join(LARGE_LINES)}'",
        ),
        ratio_figure(
            "resolve a description, 18 objects: speed-up of the whole-set design",
            d_small,
            "ours",
            "paper",
            invert=True,
            reference=paper,
            note=f"'{PAPER_ONE}': {found_small} found, {calls_small} callbacks per proof; "
            "in-process, no bus",
        ),
        ratio_figure(
            "resolve a description, 1,000 objects: speed-up of the whole-set design",
            d_large,
            "ours",
            "paper",
            invert=True,
            reference=paper,
            target=TARGET_PAPER_SPEEDUP,
            better="higher",
            note=f"'{LARGE_ONE}': {found_large} found, {calls_large:,} callbacks per proof",
        ),
        Figure(
            "text turn, paper scene, p50",
            small.median("turn"),
            "ms",
            note=f"p99 {small.p99('turn'):.3g} ms",
        ),
        Figure(
            "text turn, 1,000 objects, p50",
            large.median("turn"),
            "ms",
            note=f"p99 {large.p99('turn'):.3g} ms",
        ),
        Figure("raw zenoh get round trip, p50", small.median("get"), "ms"),
        Figure("one pyswip query, p50", small.median("query"), "ms"),
        Figure(
            "resolve, 18 objects, whole-set design / paper design, p50",
            d_small.median("ours"),
            "ms",
            note=f"paper design {d_small.median('paper'):.3g} ms",
        ),
        Figure(
            "resolve, 1,000 objects, whole-set design / paper design, p50",
            d_large.median("ours"),
            "ms",
            note=f"paper design {d_large.median('paper'):.4g} ms",
        ),
    ]


if __name__ == "__main__":
    for f in run():
        print(f"{f.name}: {f.measured:.4g} {f.unit} (target {f.target}) {f.note}")
