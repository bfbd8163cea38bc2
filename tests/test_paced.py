"""At a person's pace (`benchtalk demo --paced`, `--record`): the voice sent as a microphone
sends it (deploy.talk.send_paced), the stop dialogue's `while_moving` turn and its checks
(deploy/dialogues_paced.yaml), and a reply to another turn kept for its own reply_to."""

import numpy as np

from deploy import demo, dialogues
from deploy.chat import Conversation
from deploy.talk import MIC_CHUNK_MS, send_paced
from shared import audio
from shared import messages as m
from shared.bus import MemoryBus
from shared.messages import SceneObject


class FakeClock:
    def __init__(self, now: int):
        self.now = now
        self.slept: list[float] = []

    def __call__(self) -> int:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += int(round(seconds * 1e9))


def test_the_paced_voice_goes_out_in_30_ms_chunks_each_when_its_last_sample_is_due():
    bus = MemoryBus("test")
    sent: list[tuple[int, m.AudioChunk]] = []
    clock = FakeClock(1_000_000_000)
    bus.subscribe(m.AUDIO_IN, lambda c: sent.append((clock.now, c)))
    x = np.arange(1000, dtype=np.int16)  # 62.5 ms at 16 kHz: two full chunks and a piece
    start = clock.now
    final = send_paced(bus, x, 7, start, clock=clock, sleep=clock.sleep)
    assert MIC_CHUNK_MS == 30
    assert [len(c.pcm) // 2 for _, c in sent] == [480, 480, 40]
    due = [start + 30_000_000, start + 60_000_000, start + 62_500_000]
    assert [c.header.stamp_ns for _, c in sent] == due  # stamped when the last sample is due
    assert [t for t, _ in sent] == due  # and sent then, not before
    assert [c.final for _, c in sent] == [False, False, True]
    assert {c.utterance_id for _, c in sent} == {7}
    assert final == due[-1]
    assert np.array_equal(np.concatenate([audio.from_pcm(c.pcm) for _, c in sent]), x)


def test_a_late_paced_voice_catches_up_without_sleeping_and_keeps_its_stamps():
    """Given a start already past (a loaded machine), the chunks due by now go at once."""
    bus = MemoryBus("test")
    sent: list[m.AudioChunk] = []
    bus.subscribe(m.AUDIO_IN, sent.append)
    clock = FakeClock(2_000_000_000)
    x = np.zeros(480 * 4, dtype=np.int16)
    send_paced(bus, x, 1, clock.now - 70_000_000, clock=clock, sleep=clock.sleep)
    assert [c.header.stamp_ns - 1_930_000_000 for c in sent] == [
        30_000_000,
        60_000_000,
        90_000_000,
        120_000_000,
    ]
    assert len(clock.slept) == 2  # the first two were due already


def test_the_stop_dialogue_is_said_while_the_arm_moves_and_only_when_paced():
    (d,) = dialogues.load(dialogues.PACED_FILE)
    assert d.name == "stop" and "Not the paper's" in d.note
    execute, stop = d.turns[-2:]
    assert stop.user == "stop" and stop.while_moving and stop.robot == "Stopping."
    assert not any(t.while_moving for t in d.turns[:-1])
    assert all(not t.while_moving for p in dialogues.load() for t in p.turns)
    assert execute.robot_starts == "I stopped." and execute.robot_includes == "Not done: "
    assert [x.name for x in demo.played(dialogues.FILE, paced=False)] == [
        "dialogue-1",
        "dialogue-2",
        "dialogue-3",
    ]
    assert [x.name for x in demo.played(dialogues.FILE, paced=True)][-1] == "stop"
    said = "I stopped. I did nothing yet. Not done: put R19 into hole one. Say continue."
    assert dialogues.reply_problem(execute, said) is None
    assert "should start" in dialogues.reply_problem(execute, "Done. " + said)
    assert "should say" in dialogues.reply_problem(execute, "I stopped. Done.")


def _red(oid: str, x: float) -> SceneObject:
    return SceneObject(
        id=oid,
        type="manufacturing",
        position=(x, 0.0, 0.01),
        size=(0.02, 0.02, 0.02),
        properties={"color": "red"},
    )


def test_after_a_stop_some_red_object_is_in_no_hole():
    (d,) = dialogues.load(dialogues.PACED_FILE)
    hole = SceneObject(id="H1", type="hole", position=(0.0, 0.0, 0.01), size=(0.03, 0.03, 0.04))
    one_left = {"R1": _red("R1", 0.0), "R2": _red("R2", 0.5), "H1": hole}
    assert dialogues.end_problems(d, one_left) == []
    all_in = {"R1": _red("R1", 0.0), "H1": hole}
    assert dialogues.end_problems(d, all_in) == ["every red object is in a hole"]


def test_a_reply_to_another_turn_is_kept_for_its_own_reply_to():
    """The stop's reply and the stopped execute's come in either order."""
    bus = MemoryBus("test")
    conv = Conversation(bus, live=False)

    def reply(turn: int, text: str) -> None:
        bus.publish(
            m.REPLY,
            m.Reply(
                header=bus.header(m.REPLY, 0), utterance="", turn=turn, text=text, kind="stopped"
            ),
        )

    reply(4, "I stopped.")
    reply(5, "Stopping.")
    assert conv.reply_to(5).text == "Stopping."
    assert conv.reply_to(4).text == "I stopped."


def test_the_next_line_waits_until_the_replies_have_played_out():
    """Each reply's TTS audio (stamped as the reply) plays from when its first chunk came,
    after the one before: two replies of 0.2 s and 0.1 s are heard 0.3 s on."""
    import time

    bus = MemoryBus("test")
    heard = demo.Playout(bus)
    replies = [
        m.Reply(header=bus.header(m.REPLY, s), utterance="", turn=t, text="x", kind="stopped")
        for t, s in ((1, 111), (2, 222))
    ]
    for r in replies:
        heard.expect(r)
    t0 = time.monotonic()
    for stamp, seconds in ((111, 0.2), (222, 0.1)):
        pcm = bytes(2 * int(16000 * seconds))
        bus.publish(
            m.TTS_AUDIO,
            m.AudioChunk(header=bus.header(m.TTS_AUDIO, stamp), rate_hz=16000, pcm=pcm, final=True),
        )
    heard.wait_heard(timeout=5)
    assert 0.29 <= time.monotonic() - t0 < 1.0
