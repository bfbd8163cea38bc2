"""The dialogue core alone (services/reasoning/core.py's Dialogue): real Prolog, the language
core to read the lines, and fake spatial and motion clients in place of the services (the
MockNode habit). No process, no bus, no Zenoh session: each reply kind, clarification,
refinement, refusal, cancel and execute.

FakeSpatial decides relations by a plain rule on the scene's centres (left of: more to +y than
to +x or -x, and within 15 cm), so what the dialogue does with the answers is what is tested,
not the kernels. FakeMotion accepts every pick and place (unless told to refuse one) and keeps
a queue as the motion service would."""

from __future__ import annotations

import time

import pytest

from services.language.config import LanguageConfig
from services.language.startup import build_core
from services.reasoning.core import Dialogue
from services.reasoning.kb import KnowledgeBase
from services.reasoning.prolog import PrologThread
from shared import messages as m
from shared.scene import PAPER_SCENE, load_scene

AXES = {"left_of": (1, 1.0), "right_of": (1, -1.0), "behind": (0, 1.0), "in_front_of": (0, -1.0)}


class FakeSpatial:
    def __init__(self, scene: dict[str, m.SceneObject]):
        self.scene = scene
        self.asked: list[tuple[str, tuple[str, ...], tuple[str, ...]]] = []

    def _holds(self, relation: str, f: str, r: str) -> bool:
        if relation not in AXES or f == r or f not in self.scene or r not in self.scene:
            return False
        axis, sign = AXES[relation]
        a, b = self.scene[f].position, self.scene[r].position
        d = [(a[i] - b[i]) for i in (0, 1)]
        return sign * d[axis] > abs(d[1 - axis]) and sign * d[axis] < 0.15

    def pairs(self, relation, figures, references, frame):
        self.asked.append((relation, tuple(figures), tuple(references)))
        return {(f, r) for f in figures for r in references if self._holds(relation, f, r)}

    def triples(self, relation, figures, first, second, frame):
        return set()

    def region(self, region, figures, frame):
        return set()

    def rank(self, order, figures, references, frame):
        key = {
            "leftmost": lambda o: -self.scene[o].position[1],
            "rightmost": lambda o: self.scene[o].position[1],
        }[order]
        return sorted(figures, key=key)

    def spot(self, relation, references, region, frame):
        return None


class FakeMotion:
    def __init__(self, refuse: dict[str, str] | None = None):
        self.queue: list[m.QueuedCommand] = []
        self.calls: list[tuple[str, str, str | None]] = []
        self.refuse = refuse or {}

    def __call__(self, action, command_id="", object="", target=None, grasp="top", near=None):
        self.calls.append((action, object, target))
        header = m.Header(stamp_ns=0, seq=len(self.calls), source="motion")
        if action in ("pick", "place", "plan_only") and object in self.refuse:
            return m.MotionResult(
                header=header,
                command_id=command_id,
                action=action,
                ok=False,
                code="unreachable",
                reason=self.refuse[object],
                queue=tuple(self.queue),
            )
        if action in ("pick", "place"):
            self.queue.append(
                m.QueuedCommand(
                    id=command_id, action=action, object=object, target=target, grasp=grasp
                )
            )
        elif action == "cancel":
            self.queue.clear()
        return m.MotionResult(
            header=header, command_id=command_id, action=action, ok=True, queue=tuple(self.queue)
        )


@pytest.fixture(scope="module")
def language():
    return build_core(LanguageConfig(scene=PAPER_SCENE))


class Talk:
    def __init__(self, language, refuse=None, scene=None):
        scene = scene or load_scene(PAPER_SCENE)
        self.language = language
        self.objects = {o.id: o for o in scene.objects}
        self.spatial = FakeSpatial(self.objects)
        self.motion = FakeMotion(refuse)
        self.dialogue = Dialogue(KnowledgeBase(PrologThread.get()), self.spatial, self.motion)
        self.dialogue.on_scene(scene.objects)
        self.turn = 0

    def say(self, text: str):
        self.turn += 1
        utterance = m.Utterance(
            header=m.Header(stamp_ns=self.turn, seq=self.turn, source="chat"),
            text=text,
            turn=self.turn,
        )
        pc = self.language.parsed(
            utterance, m.Header(stamp_ns=self.turn, seq=self.turn, source="language")
        )
        return self.dialogue.on_command(pc)

    def end(self, status: m.EventStatus = "done"):
        """The execution under way ends (what motion's last event tells the reasoner)."""
        done = tuple(self.motion.queue) if status == "done" else ()
        event = m.ExecutionEvent(
            header=m.Header(stamp_ns=99, seq=0, source="motion"),
            command_id=self.dialogue.state.execute_id,
            status=status,
        )
        self.motion.queue.clear()
        return self.dialogue.on_execution(event, done)


def test_counts_refinements_and_a_single_candidate_queued(language):
    t = Talk(language)
    first = t.say("Pick up a green object.")
    assert (first.kind, first.text) == (
        "which",
        "I see five objects that fit the description. Which one?",
    )
    assert len(t.dialogue.state.candidates) == 5 and t.motion.calls == []
    again = t.say("It is on the left of a blue object.")
    # the fake's rule, computed here, is what the dialogue must follow
    blues = [o for o, x in t.objects.items() if x.properties.get("color") == "blue"]
    greens = [o for o, x in t.objects.items() if x.properties.get("color") == "green"]
    expect = sorted({g for g in greens for b in blues if t.spatial._holds("left_of", g, b)})
    assert sorted(t.dialogue.state.candidates) == expect
    assert ("left_of", tuple(sorted(greens)), tuple(sorted(blues))) in {
        (r, tuple(sorted(f)), tuple(sorted(x))) for r, f, x in t.spatial.asked
    }
    if len(expect) == 1:
        assert again.kind == "queued" and t.motion.calls == [("pick", expect[0], None)]
    else:
        assert again.kind in ("count", "which")


def _conveyors_without_sides(keep: tuple[str, ...]):
    """The paper scene with its conveyors renamed conveyor_l / conveyor_r, no side property,
    only those in `keep`."""
    import dataclasses

    import msgspec

    scene = load_scene(PAPER_SCENE)
    names = {"conveyor_left": "conveyor_l", "conveyor_right": "conveyor_r"}
    objects = []
    for o in scene.objects:
        if o.type == "conveyor":
            if names[o.id] not in keep:
                continue
            props = {k: v for k, v in o.properties.items() if k != "side"}
            o = msgspec.structs.replace(o, id=names[o.id], properties=props)
        objects.append(o)
    return dataclasses.replace(scene, objects=tuple(objects))


def test_replies_name_places_as_a_person_would_not_by_id(language):
    one = Talk(language, scene=_conveyors_without_sides(("conveyor_r",)))
    one.say("Select all red objects.")
    one.say("Apply selection.")
    reply = one.say("Put selection on the conveyor band.")
    assert (reply.kind, reply.text) == (
        "queued",
        "I can put four objects on the conveyor band. Say execute to run it.",
    )
    two = Talk(language, scene=_conveyors_without_sides(("conveyor_l", "conveyor_r")))
    # no side property: the side of the robot each stands on (left of the robot = +y)
    assert two.dialogue._describe("conveyor_l") == "the conveyor band on the left"
    assert two.dialogue._describe("conveyor_r") == "the conveyor band on the right"


def test_a_description_that_fits_nothing_is_no_match(language):
    t = Talk(language)
    reply = t.say("Pick up a green object.")
    assert reply.kind == "which"
    none = t.say("It is on the left of the workbench.")
    assert none.kind == "no_match" and t.motion.calls == []


def test_select_apply_put_and_execute(language):
    t = Talk(language)
    assert t.say("Select all red objects.").text == "I see four objects that fit the description."
    applied = t.say("Apply selection.")
    assert (applied.kind, applied.text) == ("selected", "Four objects are selected.")
    put = t.say("Put selection into cassette.")
    assert (
        put.kind == "queued"
        and put.text == "I can put four objects into the cassette. Say execute to run it."
    )
    assert [(c.action, c.object, c.target) for c in t.motion.queue if c.action == "place"] == [
        ("place", "R19", "H1"),
        ("place", "R20", "H4"),
        ("place", "R21", "H2"),
        ("place", "R27", "H3"),
    ]
    running = t.say("Execute")
    assert running is None and t.motion.calls[-1][0] == "execute"  # the reply comes at the end
    done = t.end("done")
    assert (done.kind, done.text) == ("done", "I put four objects into the cassette.")
    assert t.say("Execute").text == "There is nothing to execute."


@pytest.mark.parametrize(
    "target, prepositions",
    [("cassette", ("into", "in", "onto", "on")), ("workbench", ("on", "onto", "over", "to", "in"))],
)
def test_a_puts_target_not_its_preposition_says_where_it_goes(language, target, prepositions):
    """Each preposition plans the same moves and says the same (the voice benchmark counts a
    put by its target: tests/bench/asr_material.meaning)."""
    done = set()
    for word in prepositions:
        t = Talk(language)
        t.say("Select all red objects.")
        t.say("Apply selection.")
        reply = t.say(f"Put selection {word} the {target}.")
        assert reply.kind == "queued", (word, reply.text)
        done.add((reply.text, tuple((c.action, c.object, c.target) for c in t.motion.queue)))
    assert len(done) == 1


def test_cancel_empties_the_queue_and_a_cancelled_execution_says_so(language):
    t = Talk(language)
    t.say("Select all red objects.")
    t.say("Apply selection.")
    t.say("Put selection into cassette.")
    cancelled = t.say("Cancel")
    assert cancelled.kind == "cancelled" and t.motion.queue == [] and t.dialogue.state.queue == ()
    t.say("Select all red objects.")
    t.say("Apply selection.")
    t.say("Put selection into cassette.")
    assert t.say("Execute") is None
    stopped = t.end("cancelled")
    assert (stopped.kind, stopped.text) == ("cancelled", "I stopped: the execution was cancelled.")


def test_a_refused_pick_says_why_and_queues_nothing(language):
    scene = {o.id: o for o in load_scene(PAPER_SCENE).objects}
    yellows = [o for o, x in scene.items() if x.properties.get("color") == "yellow"]
    leftmost = max(yellows, key=lambda o: scene[o].position[1])
    t = Talk(language, refuse={leftmost: f"I cannot reach {leftmost} from above."})
    reply = t.say("Pick up the leftmost yellow object.")
    assert t.motion.calls[0][:2] == ("pick", leftmost)
    assert reply.kind == "refused" and f"I cannot reach {leftmost} from above." in reply.text
    assert t.motion.queue == [] and t.dialogue.state.queue == ()


def test_declared_words_are_new_properties(language):
    t = Talk(language)
    t.say("Select all red objects.")
    t.say("Apply selection.")
    declared = t.say("They are fragile.")
    assert (declared.kind, declared.text) == ("declared", "I will remember that they are fragile.")
    assert ("fragile", True) in t.dialogue.kb.words()


def test_lines_that_were_not_understood_or_not_heard(language):
    t = Talk(language)
    assert t.say("pick the").kind == "not_understood"
    heard = m.ParsedCommand(
        header=m.Header(stamp_ns=1, seq=0, source="language"),
        utterance="",
        turn=99,
        ok=False,
        reply="I did not catch that.",
        error="not_caught",
    )
    assert t.dialogue.on_command(heard).kind == "not_caught"


def test_the_unit_tier_is_fast(language):
    start = time.perf_counter()
    t = Talk(language)
    for line in (
        "Select all red objects.",
        "Apply selection.",
        "Put selection into cassette.",
        "Execute",
    ):
        t.say(line)
    t.end("done")
    assert time.perf_counter() - start < 10.0


def test_the_core_keeps_the_execution_and_gives_the_reply_at_its_end(language):
    """The execute turn's bookkeeping is the dialogue's: commands done are counted as
    motion's events say (in queue order, whatever order they come in), it survives a
    memory round trip (a restarted reasoner), and the end gives the turn and its reply."""
    t = Talk(language)
    t.say("Select all red objects.")
    t.say("Apply selection.")
    t.say("Put selection into cassette.")
    assert t.say("Execute") is None
    ex = t.dialogue.execution
    assert ex is not None and ex.command.turn == t.turn and ex.running == tuple(t.motion.queue)
    xid = t.dialogue.state.execute_id

    def event(cid, status):
        return m.ExecutionEvent(
            header=m.Header(stamp_ns=5, seq=0, source="motion"), command_id=cid, status=status
        )

    ids = [c.id for c in ex.running]
    assert t.dialogue.on_motion_event(event(ids[0], "started")) is None
    assert t.dialogue.on_motion_event(event(ids[2], "done")) is None
    assert t.dialogue.on_motion_event(event(ids[0], "done")) is None
    assert t.dialogue.on_motion_event(event(ids[0], "done")) is None  # sent again: once
    assert [c.id for c in t.dialogue.execution.done] == [ids[2], ids[0]]
    memory = m.decode(m.encode(t.dialogue.memory()), type(t.dialogue.memory()))
    again = Talk(language)
    again.dialogue.restore(memory)
    pc, say = again.dialogue.on_motion_event(event(xid, "failed"))
    assert pc.turn == t.turn and pc.utterance == "Execute" and say.kind == "failed"
    assert [c.id for c in say.done] == [ids[0], ids[2]]  # queue order
    assert (
        again.dialogue.execution is None
        and again.dialogue.on_motion_event(event(xid, "done")) is None
    )


def test_an_end_that_counts_more_than_was_seen_waits_for_the_events_again(language):
    """A restarted reasoner can get the execution's live end (its step: the commands motion
    completed) before the events it missed while down: it does not reply with fewer commands
    than were done, but marks the execute to be asked again (once), and replies at the end
    that motion sends again after them."""
    t = Talk(language)
    for line in ("Select all red objects.", "Apply selection.", "Put selection into cassette."):
        t.say(line)
    assert t.say("Execute") is None
    xid = t.dialogue.state.execute_id
    ids = [c.id for c in t.dialogue.execution.running]
    n = len(ids)

    def event(cid, status, step=0):
        return m.ExecutionEvent(
            header=m.Header(stamp_ns=5, seq=0, source="motion"),
            command_id=cid,
            status=status,
            step=step,
        )

    for cid in ids[:2] + ids[-1:]:  # the ones between were sent while it was down
        assert t.dialogue.on_motion_event(event(cid, "done")) is None
    assert not t.dialogue.missed(event(xid, "done", 3))
    assert t.dialogue.missed(event(xid, "done", n))
    assert t.dialogue.on_motion_event(event(xid, "done", n)) is None
    assert t.dialogue.execution.asked_again and not t.dialogue.missed(event(xid, "done", n))
    memory = m.decode(m.encode(t.dialogue.memory()), type(t.dialogue.memory()))
    assert memory.execution.asked_again  # a kill now does not ask twice
    for cid in ids:  # motion sends every event again, its end last
        assert t.dialogue.on_motion_event(event(cid, "done")) is None
    pc, say = t.dialogue.on_motion_event(event(xid, "done", n))
    assert say.kind == "done" and [c.id for c in say.done] == ids
    assert say.text == "I put four objects into the cassette."
    # asked once: a second short end replies with what was seen
    t2 = Talk(language)
    for line in ("Select all red objects.", "Apply selection.", "Put selection into cassette."):
        t2.say(line)
    t2.say("Execute")
    x2 = t2.dialogue.state.execute_id
    assert t2.dialogue.on_motion_event(event(x2, "done", 8)) is None
    pc, say = t2.dialogue.on_motion_event(event(x2, "done", 8))
    assert say.kind == "done" and say.done == ()


def test_stop_during_an_execution_keeps_the_rest_and_says_what_was_done(language):
    """Issue 39: 'stop' asks motion to halt; the execute's own reply (at the stopped end)
    says what was done and what was not, the rest stays queued, and 'continue' runs it."""
    t = Talk(language)
    assert t.say("stop").text == "I am not moving."
    t.say("Select all red objects.")
    t.say("Apply selection.")
    t.say("Put selection into cassette.")
    queued = tuple(t.motion.queue)
    assert len(queued) == 8
    assert t.say("Execute") is None
    said = t.say("halt")
    assert (said.kind, said.text) == ("stopped", "Stopping.")
    assert t.motion.calls[-1][0] == "stop"
    event = m.ExecutionEvent(
        header=m.Header(stamp_ns=99, seq=0, source="motion"),
        command_id=t.dialogue.state.execute_id,
        status="stopped",
        step=2,
    )
    reply = t.dialogue.on_execution(event, queued[:2])
    assert reply.kind == "stopped"
    first = queued[0].object
    assert reply.text.startswith(f"I stopped. I put {first} into ")
    assert "Not done: put " in reply.text and reply.text.endswith(
        "Say continue to go on, or cancel."
    )
    assert t.dialogue.state.queue == queued[2:]
    assert t.say("continue") is None and t.motion.calls[-1][0] == "execute"
