"""A spoken "stop" during an execute, through the running stack (issue 39): real processes on
a real Zenoh session, the sim paced to the wall clock (--realtime) so that an execution takes
as long as it would on the arm. The commands are typed (chat's TEXT_IN); "stop" is spoken
into the asr service as a microphone would send it: 30 ms chunks, each published when its
last sample has been said and stamped then, so that the asr's stop spotter
(services/asr/spotter.py) can hear the word as it comes.

Measured here, for STOPS stops in one run (stop, continue, stop again): from the end of the
word (the last sample above a tenth of the peak) to the sim's halted event, in sim time (the
wall time of the end of the word mapped onto the sim's clock by the joint states, the way
that can only make the figure larger) and in wall time (to the event reaching this test),
and inside the sim, from the halted event to the arm standing still (it brakes on its servos'
damping, issue 33). Issue 39 asks for at most 200 ms of sim time (LIMIT_MS);
docs/evaluation/stop.md has the figures."""

import time

import numpy as np
import pytest

from deploy.chat import Conversation
from deploy.talk import audio_chunks
from deploy.voices import PIPER_VOICES, Speaker
from shared import messages as m
from shared.audio import RATE_HZ, word_end
from shared.bus import wall_ns
from tests.conftest import Inbox, wait_alive

SCENE = "shared/scenes/paper.yaml"
SERVICES = ("asr", "spatial", "language", "reasoning", "motion", "sim")
CHUNK_MS = 90
"""The chunk the test sends: three of the microphone's 30 ms (services/asr/mic.py FRAME x
CHUNK_FRAMES), so the stop is heard no sooner than from a microphone."""
STOPS = 2
LIMIT_MS = 200.0
"""Issue 39's bar, sim time (30 to 164 ms measured on this 2-core machine under other
sessions' load; before the stop spotter, 1.8 to 2.2 s: docs/evaluation/stop.md)."""


def _replies(inbox: Inbox, turns: set[int], timeout: float = 30.0) -> dict:
    """The first reply to each of these turns, in whatever order they come."""
    got: dict = {}
    deadline = time.monotonic() + timeout
    while set(got) != turns:
        r = inbox.get(timeout=max(0.01, deadline - time.monotonic()))
        if r.turn in turns and r.turn not in got:
            got[r.turn] = r
    return got


class Clock:
    """The sim's clock seen from here: sim time = wall time + offset, the offset the smallest
    (stamp - arrival) of the joint states that are new (stamped later than every one before:
    at rest the sim sends its last state again, old stamp and all). The sim computes a slice
    of 50 ms ahead and sends it at once, so the smallest difference is the latest a state
    came: the sim time of a wall moment is never overestimated, and a latency measured with
    it never too small."""

    def __init__(self, bus):
        self.offsets: list[tuple[int, int]] = []  # (arrival wall ns, stamp - arrival)
        self._last = 0
        bus.subscribe(m.JOINTS, self._on)

    def _on(self, j) -> None:
        now = wall_ns()
        if j.header.stamp_ns > self._last:
            self._last = j.header.stamp_ns
            self.offsets.append((now, j.header.stamp_ns - now))

    def sim_ns(self, wall: int, window_s: float = 1.0) -> int:
        recent = [o for t, o in self.offsets if wall - window_s * 1e9 <= t <= wall]
        assert recent, "no new joint states in the second before the end of the word"
        return wall + min(recent)


def speak_paced(bus, samples: np.ndarray, turn: int) -> tuple[int, dict[int, int]]:
    """Publish the utterance as it is said: chunk k when its last sample is due, stamped
    then. Returns the wall time (ns) of its first sample, and when each chunk went out (by
    its stamp: this loaded machine may send one late)."""
    step = RATE_HZ * CHUNK_MS // 1000
    start = wall_ns()
    sent: dict[int, int] = {}
    chunks = audio_chunks(bus, samples, turn, start + CHUNK_MS * 1_000_000, chunk_ms=CHUNK_MS)
    for k, chunk in enumerate(chunks):
        due = start + min((k + 1) * step, len(samples)) * 1_000_000_000 // RATE_HZ
        wait = (due - wall_ns()) / 1e9
        if wait > 0:
            time.sleep(wait)  # the audio's own pace, not a wait for something to happen
        bus.publish(m.AUDIO_IN, chunk)
        sent[chunk.header.stamp_ns] = wall_ns()
    return start, sent


@pytest.mark.integration
def test_a_spoken_stop_halts_the_arm_at_once_and_the_reply_says_what_was_done(procs, bus):
    for name in ("asr", "spatial", "language", "reasoning", "motion"):
        procs.service(name, "--scene", SCENE)
    procs.service("sim", "--scene", SCENE, "--realtime")
    wait_alive(bus, set(SERVICES))
    clock = Clock(bus)
    sim_events, joints = Inbox(bus, m.SIM_EVENT), Inbox(bus, m.JOINTS)
    utterances = Inbox(bus, m.UTTERANCE)
    arrived: list[int] = []  # when each halted event reached this test (wall ns)
    bus.subscribe(
        m.SIM_EVENT, lambda e: arrived.append(wall_ns()) if e.status == "halted" else None
    )
    seen: dict[str, list[int]] = {"utterance": [], "halt": []}  # when each reached this test
    bus.subscribe(  # the spotter's word (the whole decode comes later, marked spotted)
        m.UTTERANCE, lambda u: None if u.spotted else seen["utterance"].append(wall_ns())
    )
    bus.subscribe(m.HALT, lambda h: seen["halt"].append(wall_ns()))
    replies = Inbox(bus, m.REPLY)
    every: list[m.Reply] = []
    bus.subscribe(m.REPLY, every.append)
    stop_turns: list[int] = []
    chat = Conversation(bus, live=True, timeout=120)
    assert chat.say("select all red objects").kind == "count"
    assert chat.say("apply selection").kind == "selected"
    put = chat.say("put selection into cassette")
    assert put.kind == "queued" and len(put.queue) == 8, put.text
    samples = Speaker().render("stop", PIPER_VOICES[0])
    end_of_word = word_end(samples)
    turn, _ = chat.send("execute")
    results = []
    done_before = 0
    for i in range(STOPS):
        # a moving step has begun: after a pick's open (descend next) or close (lift next)
        sim_events.get(timeout=120, where=lambda e: e.status == "step_done" and e.step in (1, 3))
        halts_before = len(arrived)
        chat.turn += 1
        start, sent = speak_paced(bus, samples, chat.turn)
        word_ended = start + int(end_of_word * 1e9)
        heard = utterances.get(timeout=30, where=lambda u: u.turn == chat.turn)
        assert heard.accepted and heard.text == "stop" and not heard.spotted, heard
        got = _replies(replies, {chat.turn, turn})
        said, end = got[chat.turn], got[turn]
        assert said.kind == "stopped" and said.text == "Stopping.", said.text
        assert end.kind == "stopped", end.text
        assert end.text.startswith("I stopped.") and "Not done: " in end.text, end.text
        assert len(end.queue) > 0 and done_before + len(end.done) < 8
        done_before += len(end.done)
        # the whole utterance's decode comes too, marked; it is the stop, so nothing more
        # comes of it (no second reply, no second halt: checked at the end, after replies
        # that come later than any of it would)
        whole = utterances.get(timeout=30, where=lambda u: u.turn == chat.turn)
        assert whole.spotted == "stop" and whole.accepted and whole.text == "stop", whole
        stop_turns.append(chat.turn)
        if len(arrived) == halts_before:  # during a gripper action: that step ended first
            results.append(None)
        else:
            halted = sim_events.get(timeout=5, where=lambda e: e.status == "halted")
            sim_ms = (halted.header.stamp_ns - clock.sim_ns(word_ended)) / 1e6
            wall_ms = (arrived[-1] - word_ended) / 1e6
            t_halt = halted.header.stamp_ns
            still = joints.get(timeout=10, where=lambda j, t=t_halt: j.header.stamp_ns >= t)
            while max(map(abs, still.velocities)) >= 0.05:
                still = joints.get(timeout=10)
            braked_ms = (still.header.stamp_ns - halted.header.stamp_ns) / 1e6
            results.append((sim_ms, wall_ms, halted.detail, halted.at_s, braked_ms))
            heard_ms = (seen["utterance"][-1] - word_ended) / 1e6
            chunk_ms = (heard.header.stamp_ns - word_ended) / 1e6  # the chunk it was heard in
            late_ms = (sent[heard.header.stamp_ns] - heard.header.stamp_ns) / 1e6
            halt_ms = (seen["halt"][-1] - word_ended) / 1e6
            print(
                f"\nstop {i + 1}: end of word -> halted {sim_ms:.0f} ms sim time, "
                f"{wall_ms:.0f} ms wall (to this test: spotted in the chunk due at {chunk_ms:.0f} ms, sent "
                f"{late_ms:.0f} ms late; the utterance at {heard_ms:.0f} ms, "
                f"motion's halt at {halt_ms:.0f} ms); {halted.detail}; still {braked_ms:.0f} ms after (sim time)"
            )
        if i < STOPS - 1:
            turn, _ = chat.send("continue")
    timed = [r for r in results if r is not None]
    assert timed, "every stop came during a gripper action"
    sims = sorted(r[0] for r in timed)
    print(f"\nstops timed: {len(timed)} of {STOPS}; sim ms {[round(s) for s in sims]}")
    assert max(sims) <= LIMIT_MS, sims
    go = chat.say("continue")
    assert go.kind in ("done", "refused", "failed"), go.text
    for t in stop_turns:  # one reply each, and one halt each
        assert [r.text for r in every if r.turn == t] == ["Stopping."], t
    assert len(seen["halt"]) == len(stop_turns)


SENTENCE = "what are you holding"
"""Said during an execute: the spotter fires on it (it hears "halt" in Piper's joe saying it;
it fires on 88 % of the test voices' sentences, docs/evaluation/stop.md), the arm halts, and
the whole sentence's decode then shows the halt was spurious."""
SENTENCE_ACCEPT = 0.97
"""The asr's accept bar in that test. The path it tests needs the whole sentence accepted (one
asked about leaves the arm stopped: tests/test_stop_resume.py), and with the tuned bar (0.995)
Piper's joe saying it is heard right at 0.993 (`benchtalk asr --state stopped`), so it would
be asked about."""


@pytest.mark.integration
def test_a_sentence_the_spotter_fires_on_halts_then_goes_on_by_itself_and_is_answered(procs, bus):
    """Measured here, from the halt to going on: the halted event to the trajectory that
    resumes reaching this test (wall), and to the first new joint state after the arm stood
    still (the resumed step's first; wall, and sim time from the halted event's stamp); and a
    part of it: the end of the sentence to its whole decode reaching this test."""
    accept = procs.tmp / "asr.yaml"
    accept.write_text(f"whisper_accept: {SENTENCE_ACCEPT}\n", encoding="utf-8")
    procs.service("asr", "--scene", SCENE, "--config", str(accept))
    for name in ("spatial", "language", "reasoning", "motion"):
        procs.service(name, "--scene", SCENE)
    procs.service("sim", "--scene", SCENE, "--realtime")
    wait_alive(bus, set(SERVICES))
    sim_events = Inbox(bus, m.SIM_EVENT)
    utterances, replies = Inbox(bus, m.UTTERANCE), Inbox(bus, m.REPLY)
    trajectories = Inbox(bus, m.TRAJECTORY)
    arrived: dict[str, list[int]] = {"halted": [], "trajectory": [], "whole": []}
    bus.subscribe(
        m.SIM_EVENT,
        lambda e: arrived["halted"].append(wall_ns()) if e.status == "halted" else None,
    )
    bus.subscribe(m.TRAJECTORY, lambda t: arrived["trajectory"].append(wall_ns()))
    bus.subscribe(m.UTTERANCE, lambda u: arrived["whole"].append(wall_ns()) if u.spotted else None)
    halts: list[m.Halt] = []
    bus.subscribe(m.HALT, halts.append)
    joint_arrival: dict[int, int] = {}  # a new joint state's stamp -> when it came here
    bus.subscribe(m.JOINTS, lambda j: joint_arrival.setdefault(j.header.stamp_ns, wall_ns()))
    chat = Conversation(bus, live=True, timeout=120)
    assert chat.say("pick up the leftmost red object").kind == "queued"
    put = chat.say("put it into cassette")
    assert put.kind == "queued" and len(put.queue) == 2, put.text
    samples = Speaker().render(SENTENCE, PIPER_VOICES[0])
    end_of_sentence = word_end(samples)
    execute, _ = chat.send("execute")
    sim_events.get(timeout=120, where=lambda e: e.status == "step_done" and e.step in (1, 3))
    chat.turn += 1
    said = chat.turn
    start, _ = speak_paced(bus, samples, said)
    spotted = utterances.get(timeout=30, where=lambda u: u.turn == said)
    assert spotted.text in ("stop", "halt") and not spotted.spotted, spotted
    got = _replies(replies, {said, execute})
    assert got[said].text == "Stopping.", got[said].text
    assert got[execute].kind == "stopped" and "Say continue to go on" in got[execute].text
    halted = (
        sim_events.get(timeout=5, where=lambda e: e.status == "halted")
        if arrived["halted"]
        else None
    )
    sent_before = len(arrived["trajectory"])  # the execution has stopped: none comes now
    whole = utterances.get(timeout=30, where=lambda u: u.turn == said)
    assert whole.spotted == spotted.text and whole.accepted and whole.text == SENTENCE, whole
    answer = replies.get(timeout=30, where=lambda r: r.turn == said)
    assert answer.kind == "answer" and answer.text == "Going on. I am holding nothing.", answer
    # on by itself, from where it halted, to the execution's end (its reply: the turn's)
    for _ in range(sent_before):
        trajectories.get(timeout=5)
    again = trajectories.get(timeout=30)
    if halted is not None:
        assert (again.command_id, again.step) == (halted.command_id, halted.step), again
    done = replies.get(timeout=120, where=lambda r: r.turn == said)
    assert done.kind == "done" and done.done and not done.queue, done.text
    assert len(halts) == 1
    if halted is None:
        print("\nthe spurious halt came during a gripper action: that step ended first; not timed")
        return
    resumed_wall = arrived["trajectory"][sent_before]
    t_halt = halted.header.stamp_ns
    # the resumed step's first joint state: the first new one to come after the trajectory
    # (the execution has ended by now, so every state of it has come)
    first_new = min((t, stamp) for stamp, t in joint_arrival.items() if t > resumed_wall)
    moving_stamp = first_new[1]
    pause_sim = (moving_stamp - t_halt) / 1e9
    pause_wall = (resumed_wall - arrived["halted"][0]) / 1e9
    moving_wall = (first_new[0] - arrived["halted"][0]) / 1e9
    decoded = (arrived["whole"][0] - (start + int(end_of_sentence * 1e9))) / 1e9
    print(
        f"\nspurious halt ({halted.detail}): halted -> the resuming trajectory here "
        f"{pause_wall:.2f} s wall, -> the resumed step's first joint state "
        f"{moving_wall:.2f} s wall, "
        f"{pause_sim:.2f} s sim time (the sim's clock runs only while it has a job); the end "
        f"of the sentence -> its whole decode here {decoded:.2f} s wall; the sentence "
        f"{len(samples) / RATE_HZ:.2f} s, its end at {end_of_sentence:.2f} s"
    )
