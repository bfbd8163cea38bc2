"""`benchtalk demo` (`make demo`): the paper's three dialogues through the running stack.

For each dialogue the services start afresh as their own processes (the router and the
viewer stay up for the whole demo), the user's lines are spoken by a synthesized voice into
the `asr` service (or, with --text, typed onto the bus), the robot answers through `tts`,
the moves run in MuJoCo, and the recorder writes `<out>/<dialogue>.mcap`. It prints the
transcript as it goes and exits 0 only if every reply the paper prints came out word for
word and every object ended where it was sent (within 1 cm).

--paced (and --record, `make record`): at a person's pace. The voice goes out as a
microphone's would, each line is said once the robot's last reply has been heard, and the sim
runs on the wall clock (--realtime); after the paper's three, the `stop` dialogue
(deploy/dialogues_paced.yaml, not the paper's) says "stop" while the arm moves.
"""

from __future__ import annotations

import logging
import queue
import shutil
import signal
import sys
import threading
import time
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field
from pathlib import Path

from deploy import dialogues
from deploy.stack import ROUTER, ServiceSpec, Supervisor, load_stack
from services.language.confirm import asked_about
from shared import english
from shared import messages as m
from shared.bus import BusTimeout, ZenohBus, wait_alive, wall_ns, zenoh_config
from shared.scene import PAPER_SCENE

log = logging.getLogger(__name__)

LONG_LIVED = (ROUTER, "viz")
"""Up for the whole demo; every other service starts afresh for each dialogue."""


@dataclass
class Outcome:
    name: str
    problems: list[str] = field(default_factory=list)
    replies: list[m.Reply] = field(default_factory=list)


def free_endpoint() -> str:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


MOVING_AFTER = (1, 3)
"""A pick's steps (the sim's SimEvent step_done) after which the arm moves: the open (the
descent next) and the close (the lift next); a while_moving line is said after the first."""


class Driver:
    """The user's side of the demo, on its own bus session: a Conversation (typed lines), or
    a synthesized voice into the asr service whose utterance carries the conversation's turn.

    paced: at a person's pace: the voice goes out as a microphone's would (deploy.talk
    send_paced), and each line is said only once every reply so far has been heard (its TTS
    audio has played out)."""

    def __init__(
        self, bus: ZenohBus, text: bool, timeout: float = 180.0, voice=None, paced: bool = False
    ):
        from deploy.chat import Conversation

        self.text = text
        self.timeout = timeout
        self.conv = Conversation(bus, live=True, timeout=timeout)
        self.heard: list[m.Utterance] = []
        self.executing: int | None = None
        """The turn of the execution a say(until_moving=True) left moving (its reply to come)."""
        self._moving = threading.Event()
        self._handles = [bus.subscribe(m.SIM_EVENT, self._on_sim_event)]
        self._speaker = Playout(bus) if paced else None
        if not text:
            from deploy.talk import Talker
            from deploy.voices import DEMO_VOICE, slower, voice_named

            # the user's voice (default deploy.voices.DEMO_VOICE); the robot answers in
            # espeak-ng's. A line the robot did not catch is said again, slower, as a person
            # would; "Did you say ...?" (the whisper or fused engine's confirmation band) is
            # answered yes or no.
            voice = voice or voice_named(DEMO_VOICE)
            self._talkers = [Talker(bus, voice=v, paced=paced) for v in (voice, slower(voice))]
            # what the language service expects after each reply: the next line is said once
            # it is out, so the recogniser hears it in the state the reply left (as a person
            # speaks after hearing the reply), and a recording replays the same
            self._expected: queue.Queue = queue.Queue()
            self._expected_turn = 0
            self._handles.append(bus.subscribe(m.EXPECTATION, self._expected.put))

    def _on_sim_event(self, e: m.ExecutionEvent) -> None:
        if e.status == "step_done" and e.step in MOVING_AFTER:
            self._moving.set()

    def _wait_expected(self, turn: int, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while self._expected_turn < turn:
            left = deadline - time.monotonic()
            if left <= 0:
                log.warning("no expectation for turn=%d; the next line is said anyway", turn)
                return
            try:
                self._expected_turn = max(
                    self._expected_turn, self._expected.get(timeout=left).turn
                )
            except queue.Empty:
                continue

    def say(
        self, line: str, echo=lambda text: None, tries: int = 3, until_moving: bool = False
    ) -> m.Reply | None:
        """The robot's reply to `line`; a line it did not catch, or heard wrong, is said again
        (slower), up to `tries` times in all, as a person would. until_moving: the line starts
        an execution; None once a moving step of it has begun (the next line is said while the
        arm moves; reply_to(self.executing) is its reply, when the execution ends)."""
        reply = self._say_once(line, 0, until_moving)
        for _ in range(tries - 1):
            if self.text or reply is None:
                break
            if reply.text.startswith("Did you say: "):
                # the recogniser's confirmation band: yes when it heard the line (as a person
                # answers: by the words that carry the command, not by "a" for "the"), else no
                echo(f"robot: {reply.text}")
                right = _content(asked_about(reply.text) or "") == _content(line)
                echo(f"user:  {'yes' if right else 'no'}")
                reply = self._say_once("yes" if right else "no", 0, until_moving and right)
                if right or reply is None:
                    break
            elif reply.kind != "not_caught":
                break
            echo(f"robot: {reply.text}")
            echo(f"user:  {line} (again, slower)")
            reply = self._say_once(line, 1, until_moving)
        return reply

    def _say_once(self, line: str, voice: int, until_moving: bool) -> m.Reply | None:
        if self._speaker:
            self._speaker.wait_heard(self.timeout)
        self._moving.clear()
        if self.text:
            turn, _ = self.conv.send(line)
        else:
            self.conv.turn += 1
            turn = self.conv.turn
            self.heard.append(
                self._talkers[voice].say(line, turn=turn, stamp_ns=wall_ns(), timeout=self.timeout)
            )
        reply = self._reply(turn, until_moving)
        if reply is None:
            self.executing = turn
        elif not self.text:
            self._wait_expected(reply.turn)
        return reply

    def _reply(self, turn: int, until_moving: bool = False) -> m.Reply | None:
        """The reply to `turn`; until_moving: None if a moving step begins first."""
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                reply = self.conv.reply_to(turn, timeout=0.1 if until_moving else self.timeout)
                break
            except TimeoutError:
                if not until_moving or time.monotonic() > deadline:
                    raise
                if self._moving.is_set():
                    return None
        if self._speaker:
            self._speaker.expect(reply)
        return reply

    def reply_to(self, turn: int) -> m.Reply:
        """The reply to an earlier turn (the execution a say(until_moving=True) left moving)."""
        reply = self._reply(turn)
        assert reply is not None
        return reply

    def wait_heard(self) -> None:
        """Paced: until every reply so far has been heard."""
        if self._speaker:
            self._speaker.wait_heard(self.timeout)


class Playout:
    """When the robot's replies have been heard: each one's TTS audio (TTS_AUDIO, stamped as
    the reply) played out from when its first chunk came, after the one before."""

    def __init__(self, bus: ZenohBus):
        self._changed = threading.Condition()
        self._audio: dict[int, list] = {}  # stamp -> [first arrival (monotonic), seconds, final]
        self._due: list[m.Reply] = []  # replies not yet heard
        self._ends = 0.0  # when the audio heard so far has played out (monotonic)
        self._handle = bus.subscribe(m.TTS_AUDIO, self._on_audio)

    def _on_audio(self, c: m.AudioChunk) -> None:
        with self._changed:
            got = self._audio.setdefault(c.header.stamp_ns, [time.monotonic(), 0.0, False])
            got[1] += len(c.pcm) / 2 / c.rate_hz
            got[2] = got[2] or c.final
            self._changed.notify_all()

    def expect(self, reply: m.Reply) -> None:
        if reply.text.strip():  # the tts says nothing for an empty reply
            self._due.append(reply)

    def wait_heard(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        for reply in self._due:
            stamp = reply.header.stamp_ns

            def spoken(stamp: int = stamp) -> bool:  # its final chunk has come
                return stamp in self._audio and self._audio[stamp][2]

            with self._changed:
                if not self._changed.wait_for(spoken, max(0.0, deadline - time.monotonic())):
                    log.warning("the reply to turn=%d was not spoken; going on", reply.turn)
                    continue
                first, seconds, _ = self._audio.pop(stamp)
            self._ends = max(self._ends, first) + seconds
        self._due.clear()
        while (left := self._ends - time.monotonic()) > 0:
            time.sleep(left)  # the reply's audio is still playing


ARTICLES = (*english.ARTICLES, "the")


def _content(text: str) -> tuple[str, ...]:
    """A line's words, lower case, without punctuation and articles."""
    words = text.lower().replace(".", " ").replace(",", " ").replace("?", " ").split()
    return tuple(w for w in words if w not in ARTICLES)


def run_dialogue(
    d: dialogues.Dialogue,
    specs: list[ServiceSpec],
    values: dict[str, str],
    out: Path,
    text: bool,
    echo,
    also_up: AbstractSet[str] = frozenset(),
    perceive: bool = False,
    voice=None,
    paced: bool = False,
) -> Outcome:
    outcome = Outcome(d.name)
    sup = Supervisor(
        specs,
        {**values, "out": str(out / d.name), "record": str(out / f"{d.name}.mcap")},
        out / "logs" / d.name,
    )
    runner = threading.Thread(target=sup.run, name=f"stack-{d.name}", daemon=True)
    runner.start()
    try:
        return _talk_through(
            d, specs, values, out, text, echo, also_up, perceive, voice, paced, outcome
        )
    finally:  # a failure, Ctrl-C or SIGTERM anywhere above: the dialogue's stack stops
        sup.stop.set()
        runner.join(60)


def _talk_through(d, specs, values, out, text, echo, also_up, perceive, voice, paced, outcome):
    bus = ZenohBus("demo", conf=zenoh_config(connect=(values["endpoint"],)))
    spoken: queue.Queue = queue.Queue()  # the stamps of the replies the tts finished saying
    spoken_handle = bus.subscribe(
        m.TTS_AUDIO, lambda c: spoken.put(c.header.stamp_ns) if c.final else None
    )
    try:
        wait_alive(bus, {s.name for s in specs} | set(also_up), timeout=300)
        if perceive:
            wait_perceived(bus, timeout=90)
        driver = Driver(bus, text, voice=voice, paced=paced)

        def answered(turn: dialogues.Turn, reply: m.Reply) -> None:
            outcome.replies.append(reply)
            echo(
                f"robot: {reply.text}" + (f" {reply.clarification}" if reply.clarification else "")
            )
            for c in reply.done:
                echo(f"moved: {c.action} {c.object}" + (f" -> {c.target}" if c.target else ""))
            problem = dialogues.reply_problem(turn, reply.text)
            if problem:
                outcome.problems.append(problem)

        echo(f"== {d.name}: {d.note}")
        moving: dialogues.Turn | None = None  # the turn whose execution is under way
        for i, turn in enumerate(d.turns):
            if turn.while_moving and moving is None:
                outcome.problems.append(f"{turn.user!r} was to be said while the arm moved")
                break
            echo(f"user:  {turn.user}")
            until_moving = i + 1 < len(d.turns) and d.turns[i + 1].while_moving
            reply = driver.say(turn.user, echo, until_moving=until_moving)
            if driver.heard:
                heard = driver.heard[-1]
                echo(
                    f"heard: {heard.text!r} (confidence {heard.confidence:.2f})"
                    if heard.accepted
                    else f"heard, not sure: {heard.text!r} (confidence {heard.confidence:.2f})"
                    if heard.text
                    else "heard: nothing the grammar accepts"
                )
            if reply is None:  # the arm moves: the next line is said now
                echo("(the arm is moving)")
                moving = turn
                continue
            answered(turn, reply)
            if moving is not None:  # the execution's reply, when it has ended
                assert driver.executing is not None
                answered(moving, driver.reply_to(driver.executing))
                moving = None
        if paced:
            driver.wait_heard()  # the dialogue ends when the robot's last reply has been heard
        elif outcome.replies and outcome.replies[-1].text and "tts" in {s.name for s in specs}:
            # the dialogue ends when the robot has said its last reply: the recording holds
            # the audio a replay makes again
            _wait_spoken(spoken, outcome.replies[-1].header.stamp_ns, timeout=60)
        # With perception on, the end is checked on the sim's physical truth (measuring only).
        where = m.TRUTH_GET if perceive else m.SCENE_GET
        state = read(bus, where, m.SceneRequest(header=bus.header(where, 0)), 10)
        outcome.problems += dialogues.end_problems(d, {o.id: o for o in state.objects})
        _picture(bus, out / f"{d.name}-end.png", echo)
    except Exception as exc:  # reported as the dialogue's failure, the demo goes on
        outcome.problems.append(f"{type(exc).__name__}: {exc}")
    finally:
        spoken_handle.close()
        bus.close()
    return outcome


def read(bus, service, request, timeout: float, again: float = 0.2):
    """bus.request for a read (it changes nothing, so it may be asked twice), asked again while
    the bus says no reply within the timeout. A query can come back at once with no reply
    while its server is up: seen once at the end of a recorded dialogue, the sim alive and
    idle, 65 s after it began to serve its scene (the demo failed a dialogue that had gone
    right; why Zenoh closed the query is not known)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return bus.request(service, request, max(0.1, deadline - time.monotonic()))
        except BusTimeout as exc:
            if time.monotonic() + again >= deadline:
                raise
            log.warning("no reply, asking again key=%s reason=%s", service.key, exc)
            time.sleep(again)


def _wait_spoken(spoken: queue.Queue, stamp_ns: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        try:
            if spoken.get(timeout=left) == stamp_ns:
                return
        except queue.Empty:
            break
    log.warning("the last reply was not spoken within %.0f s", timeout)


def wait_perceived(bus, timeout: float) -> None:
    """Until the reasoner knows the objects the camera shows and the language their words (up
    is not ready: perception has no scene before its first frame). Raises TimeoutError."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            seen = bus.request(m.SCENE_GET, m.SceneRequest(header=bus.header(m.SCENE_GET, 0)), 5)
            words = {
                str(o.properties["color"]).lower() for o in seen.objects if "color" in o.properties
            }
            facts = bus.request(m.FACTS, m.FactsRequest(header=bus.header(m.FACTS, 0)), 5).facts
            grammar = bus.request(
                m.GRAMMAR_GET, m.GrammarRequest(header=bus.header(m.GRAMMAR_GET, 0)), 5
            )
            known = {f for f in facts if f.startswith("object(")} - {"object(robot)"}
            if known and words <= {w.lower() for w in grammar.vocabulary}:
                return
        except Exception as exc:  # not up yet: ask again
            log.info("not ready on the perceived scene reason=%s", exc)
        if time.monotonic() > deadline:
            raise TimeoutError("the reasoner or the language does not know the perceived scene")
        time.sleep(0.5)


def _picture(bus, path: Path, echo) -> None:
    """A picture of the cell as the dialogue left it (the sim's camera)."""
    try:
        img = read(
            bus,
            m.RENDER,
            m.RenderRequest(header=bus.header(m.RENDER, 0), width=960, height=720),
            60,
        )
    except Exception as exc:  # a missing picture is worth a line, not a failed dialogue
        echo(f"(no picture of the end state: {exc})")
        return
    if img.png:
        path.write_bytes(img.png)
    else:
        echo(f"(no picture of the end state: {img.error})")


def run(
    out: Path,
    text: bool = False,
    serve: bool = False,
    only: list[str] | None = None,
    scene: Path = PAPER_SCENE,
    echo=print,
    perceive: bool = False,
    voice=None,
    asr_engine: str | None = None,
    robot: str | None = None,
    session: Path = dialogues.FILE,
    paced: bool = False,
) -> int:
    """voice: the user's (deploy.voices.Voice; default deploy.voices.DEMO_VOICE); asr_engine:
    the asr service's recogniser (default the service's own, whisper; `benchtalk demo`
    passes deploy.voices.DEMO_ENGINE); robot: the cell's arm (a robot NAME or file; default
    the IRB 140); session: the dialogues file played (the paper's, or an example's
    session.yaml, with the scene it names instead of `scene`); paced: at a person's pace
    (Driver's paced, the sim on the wall clock: --realtime), and with the paper's dialogues
    also deploy/dialogues_paced.yaml's (a stop while the arm moves)."""
    out.mkdir(parents=True, exist_ok=True)
    if Path(session) != dialogues.FILE:
        scene = dialogues.scene_of(session)
    values = {
        "endpoint": free_endpoint(),
        "scene": str(Path(scene).resolve()),
        "out": str(out),
        "robot": _robot_arg(robot),
    }
    all_specs = load_stack(perceive=perceive)
    if text:
        all_specs = [s for s in all_specs if s.name not in ("asr",)]
    elif asr_engine:
        all_specs = [
            ServiceSpec(s.name, (*s.args, "--engine", asr_engine), s.container_args, s.ports)
            if s.name == "asr"
            else s
            for s in all_specs
        ]
    if paced:  # an execution takes as long as on the arm, and a line said meanwhile is heard;
        # the recording says it was made so
        more = {"sim": "--realtime", "recorder": "--paced"}
        all_specs = [
            ServiceSpec(s.name, (*s.args, more[s.name]), s.container_args, s.ports)
            if s.name in more
            else s
            for s in all_specs
        ]
    viz_args = (
        "--save",
        str(out / "view.rrd"),
        "--robot",
        values["robot"],
        *(("--serve",) if serve else ()),
    )
    long_lived = [
        ServiceSpec(s.name, viz_args if s.name == "viz" else s.args)
        for s in all_specs
        if s.name in LONG_LIVED
    ]
    per_dialogue = [s for s in all_specs if s.name not in LONG_LIVED]
    base = Supervisor(long_lived, values, out / "logs")
    base_thread = threading.Thread(target=base.run, name="stack-base", daemon=True)
    outcomes: list[Outcome] = []
    t0 = time.monotonic()
    base_thread.start()
    try:
        for d in played(session, paced):
            if only and d.name not in only:
                continue
            outcomes.append(
                run_dialogue(
                    d,
                    per_dialogue,
                    values,
                    out,
                    text,
                    echo,
                    also_up={s.name for s in long_lived} - {ROUTER},
                    perceive=perceive,
                    voice=voice,
                    paced=paced,
                )
            )
    finally:
        base.stop.set()
        base_thread.join(60)
    echo("")
    ok = True
    paper = {d.name for d in dialogues.load()} if Path(session) == dialogues.FILE else set()
    for o in outcomes:
        if o.problems:
            ok = False
            echo(f"{o.name}: FAILED")
            for p in o.problems:
                echo(f"  {p}")
        else:
            said = "the paper prints it" if o.name in paper else "written"
            echo(f"{o.name}: every reply as {said}, every object where it was sent")
    echo(
        f"output: {out} ({time.monotonic() - t0:.0f} s): "
        + ", ".join(sorted(p.name for p in out.glob("*.mcap")))
        + ", view.rrd, logs/"
    )
    return 0 if ok and outcomes else 1


def played(session: Path, paced: bool) -> list[dialogues.Dialogue]:
    """The session's dialogues; paced, with the paper's also deploy/dialogues_paced.yaml's."""
    extra = paced and Path(session) == dialogues.FILE
    return dialogues.load(session) + (dialogues.load(dialogues.PACED_FILE) if extra else [])


def _robot_arg(robot: str | None) -> str:
    """A robot NAME as it is, a robot file made absolute (the services run elsewhere)."""
    from shared.robot.spec import DEFAULT_ROBOT

    if robot and Path(robot).is_file():
        return str(Path(robot).resolve())
    return robot or DEFAULT_ROBOT


def _terminate(signum: int, _frame) -> None:
    raise SystemExit(128 + signum)


def _demo(args) -> int:
    # SIGTERM (`kill`, a service manager) ends the demo as Ctrl-C does: each dialogue's stack
    # and the router and viewer are stopped on the way out (their processes are sessions of
    # their own, which no signal to the demo reaches)
    signal.signal(signal.SIGTERM, _terminate)
    paced = args.paced or bool(args.record)
    if args.only:
        names = [d.name for d in played(dialogues.FILE, paced)]
        unknown = [n for n in args.only.split(",") if n not in names]
        if unknown:
            slow = [d.name for d in dialogues.load(dialogues.PACED_FILE)]
            print(
                f"benchtalk demo: unknown dialogue {unknown[0]!r}; there are: {', '.join(names)}"
                + ("" if paced else f" (and with --paced {', '.join(slow)})"),
                file=sys.stderr,
            )
            return 2
    out = Path(args.out or f"benchtalk-out/demo-{time.strftime('%Y%m%d-%H%M%S')}")
    from shared.robot.spec import RobotFileError, load_robot

    try:
        load_robot(args.robot)
    except RobotFileError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return 2
    if args.robot and args.record:
        print(
            "--record re-records the committed fixtures, which are the IRB 140's", file=sys.stderr
        )
        return 2
    if out.exists() and any(out.iterdir()):
        print(f"{out}: not empty; give another --out", file=sys.stderr)
        return 2
    if args.perceive and args.record:
        print(
            "--record re-records the committed fixtures, which are made without --perceive",
            file=sys.stderr,
        )
        return 2
    from deploy.voices import DEMO_ENGINE, RECORD_ENGINE, RECORD_VOICE, voice_named

    if args.record and args.asr_engine not in (None, RECORD_ENGINE):
        print(
            f"--record makes the committed fixtures with the asr service's default engine: "
            f"--asr-engine {RECORD_ENGINE} only",
            file=sys.stderr,
        )
        return 2
    voice = RECORD_VOICE if args.record else None
    if args.voice:
        try:
            voice = voice_named(args.voice)
        except KeyError as exc:
            print(exc.args[0], file=sys.stderr)
            return 2
    engine = args.asr_engine or (RECORD_ENGINE if args.record else DEMO_ENGINE)
    session = Path(args.session) if args.session else dialogues.FILE
    if args.record and args.session:
        print("--record re-records the paper's dialogues; leave out --session", file=sys.stderr)
        return 2
    if not session.is_file():
        print(f"{session}: no such file", file=sys.stderr)
        return 2
    code = run(
        out,
        text=args.text,
        serve=args.serve,
        only=args.only.split(",") if args.only else None,
        perceive=args.perceive,
        voice=voice,
        asr_engine=engine,
        robot=args.robot,
        session=session,
        paced=paced,
    )
    if args.record and code == 0:
        # re-recording the committed fixtures is this explicit step, never a test's side effect
        target = Path(args.record)
        target.mkdir(parents=True, exist_ok=True)
        for rec in sorted(out.glob("*.mcap")):
            shutil.copyfile(rec, target / rec.name)
            print(f"recorded {target / rec.name}")
    elif args.record:
        print("not recorded: the demo failed", file=sys.stderr)
    return code


def register(sub) -> None:
    p = sub.add_parser(
        "demo", help="the paper's three dialogues, spoken, through the running stack"
    )
    p.add_argument(
        "--text", action="store_true", help="type the user's lines instead of speaking them"
    )
    p.add_argument(
        "--serve", action="store_true", help="watch in the Rerun web viewer on 127.0.0.1"
    )
    p.add_argument("--out", default=None, help="output folder (default benchtalk-out/demo-<time>)")
    p.add_argument("--only", default=None, help="comma-separated dialogue names")
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help="the cell's arm, a robot file (docs/your-robot.md; default irb140)",
    )
    p.add_argument(
        "--session",
        default=None,
        metavar="FILE",
        help="play these dialogues in the scene they name (an example's session.yaml) "
        "instead of the paper's",
    )
    p.add_argument(
        "--perceive",
        action="store_true",
        help="the services use the scene the cell's camera sees (perception); the "
        "end state is checked on the sim's truth",
    )
    p.add_argument(
        "--voice",
        default=None,
        metavar="LABEL",
        help="the user's voice, by its label in deploy/voices.py (e.g. 'espeak "
        "en-029+klatt 175wpm pitch 30'; default deploy.voices.DEMO_VOICE, with "
        "--record piper joe x1)",
    )
    p.add_argument(
        "--asr-engine",
        default=None,
        choices=("pocketsphinx", "whisper", "fused"),
        help="the asr service's recogniser (default whisper, the service's own)",
    )
    p.add_argument(
        "--record",
        default=None,
        metavar="DIR",
        help="after a successful run, copy the dialogues' recordings into DIR "
        "(make record: into recordings/); implies --paced",
    )
    p.add_argument(
        "--paced",
        action="store_true",
        help="at a person's pace (off by default, so make demo stays quick): the voice goes "
        "out as a microphone's would, each line is said once the robot's reply has been "
        "heard, the sim runs on the wall clock; and after the paper's dialogues, 'stop' "
        "(deploy/dialogues_paced.yaml): stop said while the arm moves",
    )
    p.set_defaults(func=_demo)
