"""`benchtalk chat`: the text front end. One utterance per line on standard input, one answer
per line out, through the same service code as the stack: the whole stack in this process on
the in-memory bus (default), or the running stack (--connect). It sits with the stack, above
the services: it starts them, or talks to them as a client (Conversation)."""

from __future__ import annotations

import json
import queue
import sys
import threading
import time
from pathlib import Path

from shared import messages as m
from shared.cli import EXIT_OK, CliError, Unreachable, add_connect, connect, one_line

TURN_NS = 1_000_000_000
"""In one process a turn's stamp is its number in seconds: the same input gives the same
output, bit for bit."""


def command_json(c: m.QueuedCommand) -> dict:
    return {"action": c.action, "object": c.object, "target": c.target}


def reply_json(r: m.Reply) -> dict:
    out = {
        "utterance": r.utterance,
        "reply": r.text,
        "clarification": r.clarification,
        "kind": r.kind,
        "candidates": sorted(r.candidates),
        "selected": sorted(r.selected),
        "queue": [command_json(c) for c in r.queue],
        "done": [command_json(c) for c in r.done],
    }
    if r.kind == "answer":  # a question's answer as data (the ids, or where's description)
        out["answer"] = list(r.answer)
    return out


NEEDED = ("language", "reasoning")
"""The services a text turn's reply comes through."""
LATE_S = 30.0
"""After a lost service is back, how long a reply to words it may have had is still waited for."""


class Conversation:
    """Send utterances, get the reply to each (matched by turn); send scene edits, get the
    sim's answer and the dialogue's reply (matched by the edit's id).

    Live, it watches the liveliness of the services a reply needs (NEEDED). A turn said while
    one is out of reach waits up to `patience` seconds for it to be back; a service lost while
    it had the words (a partition, a host down) is waited for as long, then the reply for
    `late` seconds more; no reply then is said plainly, a Reply of kind lost_contact ("I lost contact
    with reasoning ..."), never a silent loss, and the words are not sent again (they may have
    been acted on). lost_contact is this front end's own kind: a Reply made here, never
    published (the reasoner's kinds are in shared/messages.py)."""

    def __init__(
        self,
        bus,
        live: bool,
        timeout: float = 300.0,
        patience: float = 120.0,
        late: float = LATE_S,
        perceive: bool = False,
    ):
        self.bus = bus
        self.perceive = perceive
        """The stack runs on what its camera sees: an edit gets the sim's answer only."""
        self.late = late
        self.live = live
        self.timeout = timeout
        self.patience = patience
        self.replies: queue.Queue = queue.Queue()
        self.handle = bus.subscribe(m.REPLY, self.replies.put)
        self.turn = 0
        self._others: dict[int, m.Reply] = {}  # the first reply to a turn not waited for yet
        self.edits = 0
        self._edit_replies: dict[str, m.Reply] = {}
        self._alive: set[str] = set()
        self._lost: set[str] = set()
        self._changed = threading.Condition()
        self._watch = bus.watch_alive(self._on_alive) if live else None

    def _on_alive(self, name: str, alive: bool) -> None:
        with self._changed:
            if alive:
                self._alive.add(name)
            else:
                self._alive.discard(name)
                if name in NEEDED:
                    self._lost.add(name)
            self._changed.notify_all()

    def _missing(self) -> list[str]:
        return [n for n in NEEDED if n not in self._alive]

    def _wait_back(self, timeout: float) -> list[str]:
        """Wait until every needed service is alive; what is still missing after `timeout`."""
        with self._changed:
            self._changed.wait_for(lambda: not self._missing(), timeout)
            return self._missing()

    def _lost_contact(self, text: str, turn: int, names: list[str], had_it: bool) -> m.Reply:
        who = " and ".join(names)
        said = (
            f"I lost contact with {who} while it had your words; it may not have heard "
            f"them. Say it again."
            if had_it
            else f"I lost contact with {who}; your words were not sent. Say it again later."
        )
        return m.Reply(
            header=self.bus.header(m.REPLY, 0),
            utterance=text,
            turn=turn,
            text=said,
            kind="lost_contact",
        )

    def send(self, text: str) -> tuple[int, int]:
        """Say a line without waiting for its reply: (its turn, its stamp)."""
        from shared.bus import wall_ns

        self.turn += 1
        stamp = wall_ns() if self.live else self.turn * TURN_NS
        self.bus.publish(
            m.TEXT_IN,
            m.Utterance(header=self.bus.header(m.TEXT_IN, stamp), text=text, turn=self.turn),
        )
        return self.turn, stamp

    def reply_to(self, turn: int, timeout: float | None = None) -> m.Reply:
        """The reply to `turn` (in one process it is there already: no waiting). A reply to
        another turn that comes meanwhile is kept for that turn's reply_to (a stop's reply and
        the stopped execute's come in either order)."""
        if turn in self._others:
            return self._others.pop(turn)
        timeout = (self.timeout if timeout is None else timeout) if self.live else 0.0
        deadline = time.monotonic() + timeout
        while True:
            try:
                reply = self.replies.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise TimeoutError(f"no reply to turn {turn}") from None
            if reply.kind == "scene":  # an edit's reply (utterance: the edit's id)
                self._edit_replies[reply.utterance] = reply
                continue
            if reply.turn == turn:
                return reply
            if reply.turn > 0:
                self._others.setdefault(reply.turn, reply)

    def edit(self, line: str) -> tuple[m.SceneEditResult, m.Reply | None]:
        """Send a chat edit line (/add, /remove, /move) to the sim: its answer, and the
        dialogue's reply when the edit was applied. Raises EditSyntaxError for a bad line,
        TimeoutError when the sim or the reasoner does not answer."""
        from shared.bus import BusError, BusTimeout, wall_ns
        from shared.scene_edits import parse_edit_line

        self.edits += 1
        edit_id = f"{self.bus.source}.e{self.edits}"
        stamp = wall_ns() if self.live else self.turn * TURN_NS
        edit = parse_edit_line(line, self.bus.header(m.SCENE_EDIT, stamp), edit_id)
        try:
            result = self.bus.request(m.SCENE_EDIT, edit, 10.0)
        except (BusError, BusTimeout) as exc:
            raise TimeoutError(f"no sim answers scene edits ({exc})") from None
        if not result.ok or self.perceive:  # perceived: the dialogue learns it from the camera
            return result, None
        deadline = time.monotonic() + (self.timeout if self.live else 0.0)
        while edit_id not in self._edit_replies:
            try:
                reply = self.replies.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise TimeoutError(f"no reply to the edit {line.strip()!r}") from None
            if reply.kind == "scene":
                self._edit_replies[reply.utterance] = reply
        return result, self._edit_replies.pop(edit_id)

    def say(self, text: str) -> m.Reply:
        if self.live:
            return self._say_live(text)
        turn, _ = self.send(text)
        return self.reply_to(turn)

    def _say_live(self, text: str) -> m.Reply:
        missing = self._wait_back(self.patience)
        if missing:
            self.turn += 1
            return self._lost_contact(text, self.turn, missing, had_it=False)
        with self._changed:
            self._lost.clear()
        turn, _ = self.send(text)
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                return self.reply_to(turn, timeout=min(1.0, max(deadline - time.monotonic(), 0)))
            except TimeoutError:
                pass
            with self._changed:
                lost = sorted(self._lost)
            if lost:
                break
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no reply to {text!r}")
        # A needed service went away while it had the words: wait for it, then for the reply.
        missing = self._wait_back(self.patience)
        try:
            return self.reply_to(turn, timeout=0.0 if missing else self.late)
        except TimeoutError:
            return self._lost_contact(text, turn, missing or lost, had_it=True)


def edit_json(
    line: str, result: m.SceneEditResult | None, reply: m.Reply | None, reason: str = ""
) -> dict:
    out = {
        "edit": line,
        "action": result.action if result else "",
        "id": result.id if result else "",
        "ok": bool(result and result.ok),
        "reason": result.reason if result else reason,
    }
    if reply is not None:
        out.update(
            {
                "reply": reply.text,
                "candidates": sorted(reply.candidates),
                "selected": sorted(reply.selected),
                "queue": [command_json(c) for c in reply.queue],
            }
        )
    return out


def _edit_line(conv: Conversation, text: str, as_json: bool) -> None:
    """One chat edit line: printed as one JSON object, or as text. Unreachable when nothing
    answers."""
    from shared.scene_edits import EditSyntaxError

    try:
        result, reply = conv.edit(text)
        reason = ""
    except EditSyntaxError as exc:
        result, reply, reason = None, None, str(exc)
    except TimeoutError as exc:
        raise Unreachable(str(exc)) from None
    if as_json:
        print(json.dumps(edit_json(text, result, reply, reason)), flush=True)
        return
    print(f"you:   {text}")
    if result is None or not result.ok:
        print(f"cell:  refused: {result.reason if result else reason}")
    else:
        print(f"cell:  {result.action} {result.id}: done")
    if reply is not None:
        print(f"robot: {reply.text}")
    sys.stdout.flush()


def _chat(args) -> int:
    from shared.robot.spec import RobotFileError
    from shared.scene import SceneError

    stack = None
    if args.connect:
        bus = connect("chat", args.connect, cell=args.cell)
    else:
        from deploy.inproc import build

        if args.perceive and args.no_sim:
            raise CliError("--perceive needs the sim (its camera)")
        try:
            stack = build(
                args.scene,
                sim=not args.no_sim,
                rapid_out=args.rapid_out,
                person=args.person,
                perceive=args.perceive,
                robot=args.robot,
            )
        except (SceneError, RobotFileError) as exc:
            raise CliError(one_line(str(exc))) from None
        bus = stack.client
    conv = Conversation(bus, live=bool(args.connect), perceive=args.perceive)
    try:
        for line in sys.stdin:
            text = line.rstrip("\r\n")
            from shared.scene_edits import is_edit_line

            if is_edit_line(text):
                _edit_line(conv, text, args.json)
                continue
            try:
                reply = conv.say(text)
            except TimeoutError as exc:
                raise Unreachable(str(exc)) from None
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
    return EXIT_OK


def _point(text: str) -> tuple[float, float, float]:
    import argparse

    from services.spatial.config import parse_point

    try:
        return parse_point(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub) -> None:
    from shared.scene import PAPER_SCENE

    p = sub.add_parser("chat", help="talk to the robot in text, one utterance per line")
    p.add_argument("--scene", type=Path, default=PAPER_SCENE)
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help="the cell's arm, a robot file (docs/your-robot.md; default irb140); with "
        "--connect the running stack's is used",
    )
    p.add_argument("--json", action="store_true", help="one JSON object per input line")
    p.add_argument(
        "--no-sim", action="store_true", help="plan and check reachability, but do not run MuJoCo"
    )
    p.add_argument(
        "--rapid-out", type=Path, default=None, help="write the RAPID module here on execute"
    )
    add_connect(p, in_process=True)
    p.add_argument(
        "--person",
        type=_point,
        default=None,
        metavar="X,Y,Z",
        help="where a person stands at the bench (metres), for '... from my side'",
    )
    p.add_argument(
        "--perceive",
        action="store_true",
        help="the scene is what the cell's camera sees (perception), not the file's",
    )
    p.add_argument("--log-level", default="ERROR")
    p.set_defaults(func=_chat)
