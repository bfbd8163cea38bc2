"""The stop spotter (services/asr/spotter.py) with the real pocketsphinx keyword search and
spotter.json's thresholds, on audio synthesized here: it hears "stop" and "halt" as they are
said, close to the end of the word, whatever the chunking and the utterances before; and in
the asr core, a spotted stop while motion executes is answered at once, and the whole
utterance is still decoded at its end (marked `spotted`), while at rest every utterance goes
to its decode alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from deploy.talk import audio_chunks
from deploy.voices import PAPER_COMMANDS, split
from services.asr.config import AsrConfig
from services.asr.core import AsrCore, Heard
from services.asr.resources import build_engine, build_spotter
from services.asr.spotter import TUNED, Spotter, kws_decoder
from shared.audio import RATE_HZ, word_end
from shared.bus import MemoryBus


@pytest.fixture(scope="module")
def speaker():
    from deploy.voices import Speaker

    return Speaker()


@pytest.fixture(scope="module")
def spotter():
    return Spotter(kws_decoder(TUNED["thresholds"], TUNED["delay_frames"]))


def tuning_voice(i: int = 0):
    return split()[0].voices[i]


def spot(spotter: Spotter, audio: np.ndarray, chunk: int):
    spotter.begin()
    for i in range(0, len(audio), chunk):
        got = spotter.feed(audio[i : i + chunk])
        if got is not None:
            spotter.end()
            return got
    spotter.end()
    return None


@pytest.mark.parametrize("word", ["stop", "halt"])
def test_the_word_is_spotted_soon_after_it_ends(spotter, speaker, word):
    voice = tuning_voice()
    audio = speaker.render(word, voice, 2)
    got = spot(spotter, audio, 480)
    assert got is not None and got.word == word
    end = word_end(speaker.render(word, voice, 2, 0.0))
    # spotted within 150 ms of the word's end (never before the word began)
    assert 0.1 < got.at_s < end + 0.15, (got.at_s, end)


def test_the_same_audio_is_spotted_the_same_whatever_the_chunking_and_history(spotter, speaker):
    voice = tuning_voice()
    stop = speaker.render("stop", voice, 2)
    other = speaker.render("put selection into cassette", voice, 2)
    first = spot(spotter, stop, 1600)
    spot(spotter, other, 333)
    second = spot(spotter, stop, 4096)
    third = spot(spotter, stop, 7)
    assert first is not None and first == second == third


def test_at_rest_the_papers_commands_go_to_their_decode(speaker):
    """The spotter, tuned for recall, fires on most other sentences too
    (docs/evaluation/stop.md): at rest (config.stop_spotter 'moving') none of them is cut
    short, each is heard by the decode as before."""
    core = core_with_spotter()
    voice = tuning_voice()
    for text in PAPER_COMMANDS[:4]:
        out = feed(core, speaker.render(text, voice, 2), 1)
        assert len(out) == 1 and out[0][1].reason != "spotted", (text, out)


def test_feeding_outside_an_utterance_says_nothing(spotter, speaker):
    spotter.begin()
    spotter.end()
    assert spotter.feed(speaker.render("stop", tuning_voice(), 2)) is None


def core_with_spotter(mode: str = "moving") -> AsrCore:
    from deploy.asr_cli import language_grammar
    from shared.scene import PAPER_SCENE

    config = AsrConfig(engine="pocketsphinx", stop_spotter=mode)
    core = AsrCore(build_engine(config), config, build_spotter(config))
    g = language_grammar(PAPER_SCENE)
    assert core.set_grammar(g.jsgf, g.phrases, g.vocabulary).ok
    return core


def feed(core: AsrCore, samples: np.ndarray, turn: int) -> list[tuple[int, Heard]]:
    """(chunk index, Heard) for each Heard the core gives as the chunks come."""
    bus = MemoryBus("test")
    out = []
    for k, chunk in enumerate(audio_chunks(bus, samples, turn, 1_000_000_000, chunk_ms=30)):
        out += [(k, h) for h in core.on_chunk(chunk)]
    return out


def test_while_motion_executes_a_stop_is_heard_at_once_and_the_whole_is_decoded_too(speaker):
    core = core_with_spotter()
    audio = speaker.render("stop", tuning_voice(), 2)
    n_chunks = -(-len(audio) // (RATE_HZ * 30 // 1000))
    core.on_motion(True)
    out = feed(core, audio, 7)
    assert len(out) == 2, out
    (k, heard), (end, whole) = out
    assert heard.text == "stop" and heard.accepted and heard.reason == "spotted"
    assert heard.turn == 7 and k < n_chunks - 1  # before the utterance's end
    assert heard.stamp_ns == 1_000_000_000 + k * 30_000_000  # the chunk it was heard in
    assert not heard.spotted  # the spotter's own word: it is the stop, no mark
    # at the final chunk, the whole utterance's decode, marked with the word spotted in it
    assert end == n_chunks - 1 and whole.turn == 7 and whole.spotted == "stop"
    assert whole.reason != "spotted" and whole.engine == "pocketsphinx"
    # the same decode as the same audio at rest gives (the spotter changes nothing in it)
    at_rest = feed(core_with_spotter(), audio, 7)
    assert [(end, dataclasses.replace(whole, spotted=""))] == at_rest
    # the next utterance is heard as any other
    core.on_motion(False)
    out = feed(core, speaker.render("execute", tuning_voice(), 2), 8)
    assert [h.turn for _, h in out] == [8] and out[0][1].reason != "spotted"
    assert not out[0][1].spotted


def test_a_sentence_the_spotter_fires_on_is_decoded_whole(speaker):
    """The spotter fires on most speech (docs/evaluation/stop.md); the sentence said is not
    lost: its decode comes at its end, marked."""
    core = core_with_spotter("always")
    for text in ("what are you holding", "pick up a red object", "put it in hole three"):
        out = [h for _, h in feed(core, speaker.render(text, tuning_voice(), 2), 4)]
        if out[0].reason != "spotted":
            continue  # this one it did not fire on
        assert len(out) == 2 and out[1].spotted == out[0].text, out
        assert out[1].heard == text, out[1]
        return
    pytest.fail("the spotter fired on none of the sentences")


def test_at_rest_a_stop_goes_to_the_decode(speaker):
    core = core_with_spotter()
    audio = speaker.render("stop", tuning_voice(), 2)
    out = feed(core, audio, 3)
    assert len(out) == 1
    k, heard = out[0]
    assert heard.reason != "spotted" and heard.engine == "pocketsphinx"
    assert k == -(-len(audio) // (RATE_HZ * 30 // 1000)) - 1  # at the final chunk


def test_always_spots_at_rest_and_off_never(speaker):
    audio = speaker.render("halt", tuning_voice(), 2)
    [(_, always), (_, whole)] = feed(core_with_spotter("always"), audio, 1)
    assert always.reason == "spotted" and always.text == "halt" and whole.spotted == "halt"
    off = core_with_spotter("off")
    off.on_motion(True)
    [(_, heard)] = feed(off, audio, 1)
    assert heard.reason != "spotted"


def test_a_new_utterance_after_a_spotted_one_is_not_refused_as_incomplete(speaker):
    core = core_with_spotter()
    core.on_motion(True)
    bus = MemoryBus("test")
    stop = audio_chunks(bus, speaker.render("stop", tuning_voice(), 2), 1, 0, chunk_ms=30)
    out = []
    for chunk in stop[:-1]:  # its final chunk never comes
        out += core.on_chunk(chunk)
    assert [h.reason for h in out] == ["spotted"]
    core.on_motion(False)
    nxt = audio_chunks(bus, speaker.render("cancel", tuning_voice(), 2), 2, 0, chunk_ms=30)
    out = []
    for chunk in nxt:
        out += core.on_chunk(chunk)
    assert [h.turn for h in out] == [2] and out[0].reason != "incomplete"


def test_an_utterance_begun_at_rest_is_searched_from_when_motion_starts(speaker):
    """At rest (stop_spotter moving) the spotter searches nothing; motion starting in the
    middle of an utterance starts the search there, and a stop said after it is heard."""
    core = core_with_spotter()
    bus = MemoryBus("test")
    quiet = np.zeros(RATE_HZ // 2, np.int16)  # half a second before the arm starts
    audio = np.concatenate([quiet, speaker.render("stop", tuning_voice(), 2)])
    chunks = audio_chunks(bus, audio, 5, 0, chunk_ms=30)
    starts = len(quiet) // (RATE_HZ * 30 // 1000)
    out = []
    for k, chunk in enumerate(chunks):
        if k == starts:
            core.on_motion(True)
        out += [(k, h) for h in core.on_chunk(chunk)]
    assert out[0][1].reason == "spotted" and out[0][1].text == "stop", out
    assert starts <= out[0][0] < len(chunks) - 1
