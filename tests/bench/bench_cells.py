"""Cells: a text turn in one cell (language -> reasoning -> spatial -> motion -> reply, each
service its own process) with a second cell on the same router idle, against the same turn
while the second cell is busy with turns of its own the whole time (its own four services, its
own keys: benchtalk/b/...). Timed interleaved in the same run (one cell, two cells, one cell,
...), so the ratio is what the second busy cell costs the first on this machine and router.
A raw zenoh-python get round trip is timed beside them, as information: the turn in raw round
trips (it was a ratio row, with no target) moved by 47 % between two runs on a host whose
speed swung by 2x within a run, while the turn against the same turn held within 4 %.
"""

from __future__ import annotations

import threading

from deploy.chat import Conversation
from shared import messages as m
from shared.bus import CELL_ENV, ZenohBus, zenoh_config
from shared.scene import PAPER_SCENE
from tests.bench.bus_peer import RAW_ECHO
from tests.bench.common import Figure, interleave, p99, ratio_figure, start_module, stop
from tests.conftest import Router, wait_alive

SERVICES = ("language", "spatial", "reasoning", "motion")
CELLS = ("a", "b")
LINES = ["pick up a yellow object", "it is behind a red cylindrical object"]
TARGET_TWO_CELLS = 2.0
"""Two cells each doing the same work at once on a machine where they share the cores: the
first cell's turn may take at most as long again as alone (the second cell's work, no more:
the router and the keys add nothing measurable of their own)."""


class Busy:
    """Turns said in a cell in a loop, while `on` is set."""

    def __init__(self, conv: Conversation):
        self.conv, self.on, self.stop = conv, threading.Event(), threading.Event()
        self.turn = threading.Lock()
        """Held through each of its turns: `quiet()` waits for the one under way."""
        self.turns = 0
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            if not self.on.wait(0.1):
                continue
            with self.turn:
                if self.on.is_set():
                    self.conv.say(LINES[self.turns % len(LINES)])
                    self.turns += 1

    def quiet(self) -> None:
        self.on.clear()
        with self.turn:
            pass

    def close(self) -> None:
        self.stop.set()
        self.on.clear()
        self.thread.join(60)


def run() -> list[Figure]:
    router = Router().start()
    procs = []
    buses: list[ZenohBus] = []
    busy = None
    try:
        for cell in CELLS:
            for name in SERVICES:
                extra = ("--no-sim",) if name == "motion" else ()
                procs.append(
                    start_module(
                        f"services.{name}",
                        router.endpoint,
                        "--scene",
                        str(PAPER_SCENE),
                        *extra,
                        env={CELL_ENV: cell},
                    )
                )
        procs.append(start_module("tests.bench.bus_peer", router.endpoint))
        for cell in CELLS:
            buses.append(
                ZenohBus(f"bench-{cell}", conf=zenoh_config(connect=(router.endpoint,)), cell=cell)
            )
        for b in buses:
            wait_alive(b, set(SERVICES), timeout=180)
        a, other = (Conversation(x, live=True, timeout=60) for x in buses)
        for line in LINES * 3:  # warm up both cells
            a.say(line)
            other.say(line)
        busy = Busy(other)
        said = iter(range(10**9))
        peer = ZenohBus("bench", conf=zenoh_config(connect=(router.endpoint,)))
        buses.append(peer)
        wait_alive(peer, {"peer"}, timeout=60)
        payload = m.encode(m.Ping(header=peer.header(m.ECHO, 0), payload="x" * 32))

        def one() -> None:
            busy.quiet()
            a.say(LINES[next(said) % len(LINES)])

        def two() -> None:
            busy.on.set()
            a.say(LINES[next(said) % len(LINES)])
            busy.on.clear()

        def get() -> None:
            busy.quiet()
            replies = list(peer.session.get(RAW_ECHO, payload=payload, timeout=5.0))
            assert replies and replies[0].ok is not None

        t = interleave(
            {"one": one, "two": two, "get": get}, rounds=16, per_round=10, warmup=4, balance_ms=0.0
        )
        busy_turns = busy.turns
    finally:
        if busy is not None:
            busy.close()
        for x in buses:
            x.close()
        stop(procs, router)

    same = "the same turn with the other cell idle (same router, same run)"
    lines = " / ".join(LINES)
    p99_one, p99_two = p99(t.calls["one"]), p99(t.calls["two"])
    return [
        ratio_figure(
            "text turn, two busy cells on one router / one cell, p50",
            t,
            "two",
            "one",
            reference=same,
            target=TARGET_TWO_CELLS,
            note=f"'{lines}', alternately; cell b said {busy_turns} turns meanwhile",
        ),
        Figure(
            "text turn, two busy cells on one router / one cell, p99",
            p99_two / p99_one,
            "x",
            reference=same,
            note=f"p99 {p99_two:.3g} ms / {p99_one:.3g} ms",
        ),
        Figure(
            "raw zenoh-python get round trip (same router, another process), p50",
            t.median("get"),
            "ms",
        ),
        Figure(
            "text turn, one cell (the other idle), p50",
            t.median("one"),
            "ms",
            note=f"p99 {p99_one:.3g} ms",
        ),
        Figure(
            "text turn, two cells busy at once, p50",
            t.median("two"),
            "ms",
            note=f"p99 {p99_two:.3g} ms",
        ),
    ]


if __name__ == "__main__":
    for f in run():
        print(f"{f.name}: {f.measured:.4g} {f.unit} (target {f.target}) {f.note}")
