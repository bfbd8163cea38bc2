"""shared/clock.py: the manual clock of the in-memory bus and the wall clock of Zenoh's."""

from __future__ import annotations

import threading

from shared.bus import MemoryBus, MemoryHub
from shared.clock import ManualClock, WallClock


def test_manual_time_stands_still_and_runs_what_falls_due_in_order():
    clock = ManualClock()
    ran: list[str] = []
    clock.after(2.0, ran.append, "b")
    clock.after(1.0, ran.append, "a")
    dropped = clock.after(1.5, ran.append, "never")
    dropped.cancel()
    assert clock.advance(0.5) == 0 and ran == [] and clock.now() == 0.5
    assert clock.advance(1.6) == 2 and ran == ["a", "b"] and clock.now() == 2.1
    clock.after(0.0, ran.append, "now")  # due at once, but only when time is moved
    assert ran == ["a", "b"] and clock.advance(0.0) == 1 and ran[-1] == "now"


def test_the_endpoints_of_one_hub_share_one_time():
    hub = MemoryHub()
    a, b = MemoryBus("a", hub), MemoryBus("b", hub)
    assert a.clock is b.clock is hub.clock


def test_the_wall_clock_hands_its_callbacks_to_the_poster():
    posted = threading.Event()
    seen: list = []

    def post(fn, *args):  # as ZenohBus.call_soon: onto the dispatcher thread
        seen.append((fn, args))
        posted.set()

    clock = WallClock(post)
    before = clock.now()
    clock.after(0.05, print, "x")
    assert posted.wait(5.0) and seen == [(print, ("x",))] and clock.now() - before >= 0.05
    cancelled = clock.after(0.05, print, "y")
    cancelled.cancel()
    assert not threading.Event().wait(0.2) and len(seen) == 1
