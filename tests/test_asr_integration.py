"""The asr and tts services as their own processes on a real Zenoh router: spoken audio in
on AUDIO_IN -> Utterance out; a Reply in -> TTS_AUDIO out; the spoken reply heard again by
the recogniser; `benchtalk asr` on sound files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest
import soundfile

from deploy.talk import Talker
from deploy.voices import OUT_OF_GRAMMAR, Speaker
from services.asr.config import AsrConfig
from shared.messages import GRAMMAR, REPLY, TTS_AUDIO, Reply
from shared.scene import PAPER_SCENE
from tests.conftest import Inbox, wait_alive

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.integration


@pytest.mark.timeout(180)
def test_asr_service_hears_commands_and_refuses_the_rest(procs, bus):
    procs.service("language", "--scene", str(PAPER_SCENE))
    wait_alive(bus, {"language"})
    asr = procs.service("asr")  # asks the language service for its grammar before it is alive
    wait_alive(bus, {"asr"})
    talker = Talker(bus)
    try:
        # whisper, the default: "execute" is heard, and asked about below its strict bar
        heard = talker.say("execute", turn=1, stamp_ns=1_000_000_000)
        assert (heard.text, heard.turn) == ("execute", 1)
        assert heard.accepted == (heard.confidence >= AsrConfig().whisper_strict)
        assert heard.header.source == "asr" and heard.context == "idle"
        heard = talker.say("pick up a yellow object", turn=2, stamp_ns=5_000_000_000)
        assert heard.text == "pick up a yellow object"
        assert heard.accepted or AsrConfig().whisper_confirm <= heard.confidence
        assert heard.alternatives[0].text == heard.text
        for turn, text in enumerate(("what time is it", "please make me a coffee"), start=3):
            heard = talker.say(text, turn=turn, stamp_ns=turn * 5_000_000_000)
            assert not heard.accepted, text  # refused, or at most asked about
            assert heard.confidence < AsrConfig().whisper_accept

        # a new vocabulary arrives on GRAMMAR: "orange" is heard from the next utterance on
        from tests.test_asr_core import orange_grammar

        bus.publish(
            GRAMMAR,
            msgspec.structs.replace(orange_grammar(2), header=bus.header(GRAMMAR, 30_000_000_000)),
        )
        heard = talker.say("pick up an orange object", turn=7, stamp_ns=40_000_000_000)
        assert heard.text == "pick up an orange object"
    finally:
        talker.close()
    assert asr.poll() is None, Path(asr.log_path).read_text()


@pytest.mark.timeout(180)
def test_tts_service_speaks_replies_onto_the_bus_and_into_wavs(procs, bus, tmp_path):
    from services.tts.core import TtsCore
    from services.tts.engines import EspeakEngine

    out = tmp_path / "spoken"
    procs.service("tts", "--out", str(out), "--play", "never")
    wait_alive(bus, {"tts"})
    inbox = Inbox(bus, TTS_AUDIO)
    text = "I see five objects that fit the description. Which one?"
    bus.publish(
        REPLY,
        Reply(
            header=bus.header(REPLY, 7_000_000_000),
            utterance="pick up an object",
            turn=1,
            text=text,
            kind="which",
        ),
    )
    chunks = []
    while not chunks or not chunks[-1].final:
        chunks.append(inbox.get(timeout=30))
    assert {c.text for c in chunks} == {text}
    assert {c.header.stamp_ns for c in chunks} == {7_000_000_000}
    assert {c.header.source for c in chunks} == {"tts"}
    audio = np.frombuffer(b"".join(c.pcm for c in chunks), "<i2")
    # bit for bit what the same engine makes here: a recording can be checked against it
    assert np.array_equal(audio, TtsCore(EspeakEngine()).speak(text).bus)
    # written before the audio is published
    assert soundfile.info(out / "reply-0000-turn1.wav").samplerate == 22050


@pytest.mark.timeout(240)
def test_the_robots_spoken_reply_is_heard_by_the_recogniser(procs, bus):
    """tts -> TTS_AUDIO -> (the test plays it back as a microphone would) -> asr."""
    procs.service("tts", "--play", "never")
    procs.service("language", "--scene", str(PAPER_SCENE))
    wait_alive(bus, {"language"})
    procs.service("asr")  # the language service's grammar, asked for before it is alive
    wait_alive(bus, {"tts", "asr"})
    inbox = Inbox(bus, TTS_AUDIO)
    bus.publish(
        REPLY,
        Reply(
            header=bus.header(REPLY, 1_000),
            utterance="",
            turn=1,
            text="select all red objects",
            kind="which",
        ),
    )
    chunks = []
    while not chunks or not chunks[-1].final:
        chunks.append(inbox.get(timeout=30))
    spoken = np.frombuffer(b"".join(c.pcm for c in chunks), "<i2")
    from deploy.voices import with_room

    talker = Talker(bus)
    try:
        heard = talker.say_samples(with_room(spoken, 16000, seed=1), turn=9, stamp_ns=2_000)
    finally:
        talker.close()
    # heard right: accepted, or (below the strict bar, which the confidence of a voice through
    # a room may fall under on another CPU) the very sentence the robot asks "Did you say" about
    # (a refused utterance's text is empty)
    assert heard.text == "select all red objects", heard


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "deploy.cli", "asr", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.timeout(300)
def test_asr_cli_json_on_sound_files(tmp_path):
    from scipy.signal import resample_poly

    speaker = Speaker()
    command = speaker.render("apply selection").astype(np.float64) / 32768
    wide = resample_poly(command, 441, 160)
    stereo = tmp_path / "stereo44k.wav"
    soundfile.write(stereo, np.stack([wide, wide], axis=1), 44100, subtype="PCM_16")
    run = run_cli("--wav", str(stereo), "--json")
    assert run.returncode in (0, 1), run.stderr
    out = json.loads(run.stdout)
    assert list(out)[:3] == ["text", "confidence", "accepted"]
    assert set(out) == {"text", "confidence", "accepted", "engine", "confirm", "alternatives"}
    # heard right: accepted (exit 0), or in the confirmation band below the strict bar, as the
    # confidence may fall on another CPU (exit 1: not accepted, the sentence to ask about)
    assert out["text"] == "apply selection" and (out["accepted"] or out["confirm"])
    assert run.returncode == (0 if out["accepted"] else 1)
    assert 0.5 <= out["confidence"] <= 1

    other = tmp_path / "other.wav"
    soundfile.write(other, speaker.render(OUT_OF_GRAMMAR[0]), 16000)
    run = run_cli("--wav", str(other), "--json")
    assert run.returncode == 1
    out = json.loads(run.stdout)
    assert (out["text"], out["accepted"]) == ("", False) and out["confidence"] < 0.5
    run = run_cli("--wav", str(other))
    assert run.returncode == 1 and run.stdout.startswith("(not accepted:")

    for bad, message in (
        (tmp_path / "missing.wav", "no such file"),
        (tmp_path / "junk.wav", "not a readable sound file"),
    ):
        if bad.name == "junk.wav":
            bad.write_bytes(b"junk")
        run = run_cli("--wav", str(bad), "--json")
        assert run.returncode == 2 and message in run.stderr
        assert "Traceback" not in run.stderr
    run = run_cli("--wav", str(other), "--engine", "vosk")
    assert run.returncode == 2 and "never downloaded" in run.stderr


@pytest.mark.timeout(300)
def test_asr_service_with_the_fused_engine(procs, bus):
    """The fused engine (pocketsphinx and the grammar-held Whisper) as the service: a command
    comes back as itself (accepted, or in the confirmation band: not accepted, its text the
    sentence to ask about); a sentence outside the grammar is never accepted."""
    procs.service("language", "--scene", str(PAPER_SCENE))
    wait_alive(bus, {"language"})
    asr = procs.service("asr", "--engine", "fused")
    wait_alive(bus, {"asr"}, timeout=120)
    talker = Talker(bus)
    try:
        heard = talker.say("put it in hole three", turn=1, stamp_ns=1_000_000_000, timeout=120)
        assert heard.text == "put it in hole three" and heard.turn == 1
        assert heard.accepted or 0.0 < heard.confidence < 1.0
        heard = talker.say("what time is it", turn=2, stamp_ns=9_000_000_000, timeout=120)
        assert not heard.accepted
    finally:
        talker.close()
    assert asr.poll() is None, Path(asr.log_path).read_text()


@pytest.mark.timeout(120)
def test_the_grammar_asked_for_at_start_loads_on_the_callbacks_thread(procs, router):
    """activate asks the language service for its grammar while GRAMMAR may bring the same
    one: both reach the core on the bus's one dispatcher thread, never two at once (a load
    from the main thread beside one from the dispatcher broke pocketsphinx's search once:
    "Failed to start utterance processing")."""
    import threading

    from services.asr.config import AsrConfig
    from services.asr.node import AsrNode
    from services.asr.resources import build_core
    from shared.bus import ZenohBus, zenoh_config

    procs.service("language", "--scene", str(PAPER_SCENE))
    asr_bus = ZenohBus("asr", conf=zenoh_config(connect=(router.endpoint,)))
    try:
        wait_alive(asr_bus, {"language"})
        core = build_core(AsrConfig())
        threads, loaded = [], threading.Event()
        on_grammar = core.on_grammar

        def recorded(msg):
            threads.append(threading.current_thread().name)
            report = on_grammar(msg)
            loaded.set()
            return report

        core.on_grammar = recorded
        node = AsrNode(asr_bus, core, AsrConfig())
        node.activate()
        assert loaded.wait(30)
        assert threads and set(threads) == {"bus-asr"}, threads
        assert core.grammar_version is not None
        node.close()
    finally:
        asr_bus.close()
