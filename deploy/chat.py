"""`benchtalk chat`: the text front end. One utterance per line on standard input, one answer
per line out, through the same service code as the stack: the whole stack in this process on
the in-memory bus (default), or the running stack (--connect). It sits with the stack, above
the services: it starts them, or talks to them as a client (Conversation)."""

from __future__ import annotations

import json
import queue
import sys
import time
from pathlib import Path

from shared import messages as m

TURN_NS = 1_000_000_000
"""In one process a turn's stamp is its number in seconds: the same input gives the same
output, bit for bit."""


def command_json(c: m.QueuedCommand) -> dict:
    return {"action": c.action, "object": c.object, "target": c.target}


def reply_json(r: m.Reply) -> dict:
    return {
        "utterance": r.utterance,
        "reply": r.text,
        "clarification": r.clarification,
        "kind": r.kind,
        "candidates": sorted(r.candidates),
        "selected": sorted(r.selected),
        "queue": [command_json(c) for c in r.queue],
        "done": [command_json(c) for c in r.done],
    }


class Conversation:
    """Send utterances, get the reply to each (matched by turn)."""

    def __init__(self, bus, live: bool, timeout: float = 300.0):
        self.bus = bus
        self.live = live
        self.timeout = timeout
        self.replies: queue.Queue = queue.Queue()
        self.handle = bus.subscribe(m.REPLY, self.replies.put)
        self.turn = 0

    def send(self, text: str) -> tuple[int, int]:
        """Say a line without waiting for its reply: (its turn, its stamp)."""
        from shared.bus import wall_ns

        self.turn += 1
        stamp = wall_ns() if self.live else self.turn * TURN_NS
        self.bus.publish(m.TEXT_IN, m.Utterance(header=self.bus.header(m.TEXT_IN, stamp),
                                                text=text, turn=self.turn))
        return self.turn, stamp

    def reply_to(self, turn: int, timeout: float | None = None) -> m.Reply:
        """The reply to `turn` (in one process it is there already: no waiting)."""
        timeout = (self.timeout if timeout is None else timeout) if self.live else 0.0
        deadline = time.monotonic() + timeout
        while True:
            try:
                reply = self.replies.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise TimeoutError(f"no reply to turn {turn}") from None
            if reply.turn == turn:
                return reply

    def say(self, text: str) -> m.Reply:
        turn, _ = self.send(text)
        try:
            return self.reply_to(turn)
        except TimeoutError:
            raise TimeoutError(f"no reply to {text!r}") from None


def _chat(args) -> int:
    from shared.scene import SceneError

    stack = None
    if args.connect:
        from shared.service import open_bus

        bus = open_bus("chat", args.connect)
        from shared.bus import BusError  # noqa: F401  (open_bus raises it)
    else:
        from deploy.inproc import build

        try:
            if args.perceive and args.no_sim:
                print("benchtalk chat: --perceive needs the sim (its camera)", file=sys.stderr)
                return 2
            stack = build(args.scene, sim=not args.no_sim, rapid_out=args.rapid_out, person=args.person,
                          perceive=args.perceive)
        except SceneError as exc:
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            return 2
        bus = stack.client
    conv = Conversation(bus, live=bool(args.connect))
    try:
        for line in sys.stdin:
            text = line.rstrip("\r\n")
            try:
                reply = conv.say(text)
            except TimeoutError as exc:
                print(f"benchtalk chat: {exc}", file=sys.stderr)
                return 1
            if args.json:
                print(json.dumps(reply_json(reply)), flush=True)
            else:
                print(f"you:   {text}")
                print(f"robot: {reply.text}")
                if reply.clarification:
                    print(f"robot: {reply.clarification}")
                sys.stdout.flush()
    finally:
        if stack is not None:
            stack.close()
        else:
            bus.close()
    return 0


def _point(text: str) -> tuple[float, float, float]:
    import argparse

    from services.spatial.config import parse_point

    try:
        return parse_point(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub) -> None:
    from shared.bus import endpoint
    from shared.scene import PAPER_SCENE

    p = sub.add_parser("chat", help="talk to the robot in text, one utterance per line")
    p.add_argument("--scene", type=Path, default=PAPER_SCENE)
    p.add_argument("--json", action="store_true", help="one JSON object per input line")
    p.add_argument("--no-sim", action="store_true",
                   help="plan and check reachability, but do not run MuJoCo")
    p.add_argument("--rapid-out", type=Path, default=None, help="write the RAPID module here on execute")
    p.add_argument("--connect", nargs="?", const=endpoint(), default=None,
                   help="talk to the running stack instead (router endpoint)")
    p.add_argument("--person", type=_point, default=None, metavar="X,Y,Z",
                   help="where a person stands at the bench (metres), for '... from my side'")
    p.add_argument("--perceive", action="store_true",
                   help="the scene is what the cell's camera sees (perception), not the file's")
    p.add_argument("--log-level", default="ERROR")
    p.set_defaults(func=_chat)
