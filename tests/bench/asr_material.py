"""Decode a half of the voices (deploy/voices.split) once with each engine and keep what every
judgement needs, so tune_asr.py and bench_asr_engines.py weigh the same records.

Every voice of the half says, in every room, its seeded sample of the half's sentences and
"yes" / "no" (Half.sentences_for). pocketsphinx decodes each utterance once (it hears by the
audio alone); Whisper encodes it once and searches it in each dialogue context (CONDITIONS):

- none: no expectation (the audio alone);
- dialogue: the state in which the sentence is said in a dialogue (a description after "Which
  one?", a put after a pick, "execute" with something queued, "yes" after "Did you say ...?":
  a state whose openings begin the sentence, seeded among those that do); a sentence outside
  the grammar in a seeded state of any kind;
- against: commands only, each in a seeded state that expects something else (the cost of the
  weight when the user does not follow the dialogue).

A record: the sentence said, its kind (command | near | other | answer), the voice, its room
and speaker, pocketsphinx's decode, Whisper's decode and finished candidates per condition,
and each engine's decode time (ms)."""

from __future__ import annotations

import os
import random
import sys
import time
from dataclasses import dataclass, field

SEED = 2
"""The rooms' noise seed here (the tests use 0, bench_asr 1)."""
PS_ROOMS = ("quiet", "-30 dB")
"""The rooms pocketsphinx (and so the fusion) decodes in, on both halves: its search takes
seconds an utterance in noise on a busy machine, and the other rooms would triple the time."""
CONDITIONS = ("none", "dialogue", "against")


@dataclass
class Heard:
    """Whisper's result for one utterance in one condition."""

    state: str
    """The dialogue's state it was heard in ("" for none)."""
    decoded: object
    candidates: tuple
    search_ms: float


@dataclass
class Record:
    voice: str
    room: str
    speaker: str
    said: str
    kind: str
    ps: object
    ps_ms: float
    encode_ms: float
    audio_s: float
    speech_s: float
    frames: int
    whisper: dict[str, Heard] = field(default_factory=dict)
    unit_ms: float | None = None
    """The calibration unit (tests/bench/calibration.py), timed after every UNIT_EVERY-th
    utterance's decoding by pocketsphinx and Whisper's encoder (None on the others)."""
    unit_search_ms: float | None = None
    """The calibration unit timed after the same utterance's searches (in the process that ran
    them)."""

    def wh_ms(self, condition: str) -> float:
        """Whisper's decode time from the end of the audio in a condition: the encoder and
        that condition's search."""
        return self.encode_ms + self.whisper[condition].search_ms

    def wh_units(self, condition: str) -> float | None:
        """Whisper's decode time in calibration units: the encoder's time over the unit timed
        beside it, plus the search's over the unit timed beside that (None: not sampled)."""
        if self.unit_ms is None or self.unit_search_ms is None:
            return None
        return (
            self.encode_ms / self.unit_ms + self.whisper[condition].search_ms / self.unit_search_ms
        )


UNIT_EVERY = 10


def engines(config=None, pocketsphinx: bool = True):
    from deploy.asr_cli import language_grammar
    from services.asr.config import AsrConfig
    from services.asr.resources import pocketsphinx_engine, whisper_engine
    from shared.scene import PAPER_SCENE

    config = config or AsrConfig()
    g = language_grammar(PAPER_SCENE)
    ps = pocketsphinx_engine(config) if pocketsphinx else None
    wh = whisper_engine(config)
    if ps is not None:
        ps.set_grammar(g.jsgf, g.phrases, g.vocabulary)
    wh.set_grammar(g.jsgf, g.phrases, g.vocabulary)
    return config, ps, wh


def decode(engine, audio):
    t0 = time.perf_counter()
    engine.start()
    engine.feed(audio)
    d = engine.finish()
    return d, (time.perf_counter() - t0) * 1e3


def said(half, extra: tuple[str, ...] = ("yes", "no")):
    """(voice, text, kind, audio) for each voice of the half in each room: its sentences
    (Half.sentences_for) and `extra` (the confirmation's answers, kind 'answer'), rendered."""
    from deploy.voices import Speaker

    speaker = Speaker()
    for voice in half.heard():
        commands, near, other = half.sentences_for(voice)
        items = (
            [(t, "command") for t in commands]
            + [(t, "near") for t in near]
            + [(t, "other") for t in other]
            + [(t, "answer") for t in extra]
        )
        for text, kind in items:
            yield voice, text, kind, speaker.render(text, voice, SEED)


def scene_words() -> tuple[str, ...]:
    """The paper scene's own words, as the language service publishes them."""
    from deploy.asr_cli import language_grammar
    from services.language.expect import scene_words as words
    from shared.scene import PAPER_SCENE, load_scene

    return words(load_scene(PAPER_SCENE).objects, language_grammar(PAPER_SCENE).vocabulary)


def expects(state: str, text: str) -> bool:
    from services.language.expect import OPENINGS

    words = text.split()
    return any(words[: len(o.split())] == o.split() for o in OPENINGS[state])


def states_for(text: str, kind: str, voice: str) -> dict[str, str]:
    """condition -> the dialogue's state the sentence is heard in (module docstring)."""
    from deploy.voices import SPLIT_SEED, seed_of
    from services.language.expect import STATES

    rng = random.Random(seed_of(f"context {kind}", f"{voice}|{text}", SPLIT_SEED))
    fits = [s for s in STATES if expects(s, text)]
    others = [s for s in STATES if not expects(s, text)]
    out = {"none": ""}
    if kind in ("command", "answer"):
        out["dialogue"] = rng.choice(fits) if fits else "idle"
        against = rng.choice(others)
        if kind == "command":
            out["against"] = against
    else:
        out["dialogue"] = rng.choice(STATES)
    return out


def context_for(state: str, config, words: tuple[str, ...]):
    """The whisper.Context the asr core builds from the language's expectation for a state
    (None for no state)."""
    if not state:
        return None
    from services.asr.core import context_of
    from services.language.expect import expectation

    return context_of(expectation(state, words), config)


WORKERS = int(os.environ.get("BENCH_ASR_WORKERS", "4"))
"""Processes the searches are shared out to (each loads its own Whisper): on a 2-core machine
that other work shares, several processes get through the searches sooner than one."""
_JOB: dict = {}


def _search_chunk(indices: list[int]) -> list[tuple[int, str, Heard, float | None]]:
    """A worker's share: (record index, condition, what Whisper heard, the calibration unit
    timed after the record's searches, for the records whose encoder was timed with one)."""
    from tests.bench.calibration import unit_ms

    records, encoded, config, conditions, words = (
        _JOB[k] for k in ("records", "encoded", "config", "conditions", "words")
    )
    _, _, wh = engines(config, pocketsphinx=False)
    weightless = (
        config.context_opening == 0.0 and config.context_word == 0.0 and not config.context_prompt
    )
    out = []
    for i in indices:
        r = records[i]
        states = states_for(r.said, r.kind, r.voice)
        done: list[tuple[str, Heard]] = []
        for cond in conditions:
            if cond not in states:
                continue
            if weightless and done:
                # with no weight a context changes nothing: what the first search heard
                done.append((cond, Heard(states[cond], *_heard_again(done[0][1]))))
                continue
            wh.set_context(context_for(states[cond], config, words))
            t0 = time.perf_counter()
            d = wh.research(encoded[i], r.frames, r.speech_s)
            ms = (time.perf_counter() - t0) * 1e3
            done.append((cond, Heard(states[cond], d, wh.candidates, ms)))
        unit = unit_ms(short=False) if r.unit_ms is not None else None
        out += [(i, cond, heard, unit) for cond, heard in done]
    return out


def _heard_again(h: Heard) -> tuple:
    return h.decoded, h.candidates, h.search_ms


def search_all(
    wh, records, config, conditions=CONDITIONS, encoded=None, words=None, workers=None
) -> None:
    """Whisper's search of each record in each condition (record.whisper), with config's
    settings (length prior, the context's weights); `encoded` holds each record's encoder
    output (by index). In `workers` processes (WORKERS; 1: here, with `wh`)."""
    import multiprocessing

    words = scene_words() if words is None else words
    workers = WORKERS if workers is None else workers
    _JOB.update(records=records, encoded=encoded, config=config, conditions=conditions, words=words)
    chunks = [list(range(k, len(records), workers)) for k in range(workers)]
    try:
        if workers <= 1:
            results = [_search_chunk(chunks[0])]
        else:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                results = pool.map(_search_chunk, chunks)
    finally:
        _JOB.clear()
    for part in results:
        for i, cond, heard, unit in part:
            records[i].whisper[cond] = heard
            if unit is not None:
                records[i].unit_search_ms = unit


def _encode_voice(voice) -> list[tuple[Record, object]]:
    """One voice in one room (a worker's job): each of its utterances rendered, decoded by
    pocketsphinx (in _JOB's ps_rooms) and encoded by Whisper's encoder."""
    from deploy.voices import Speaker, room_of, speaker_of
    from services.asr.whisper import speech_seconds
    from tests.bench.calibration import unit_ms

    half, config, ps_rooms = (_JOB[k] for k in ("half", "config", "ps_rooms"))
    if "engines" not in _JOB:
        _JOB["engines"] = engines(config)
        _JOB["speaker"] = Speaker()
    _, ps, wh = _JOB["engines"]
    commands, near, other = half.sentences_for(voice)
    items = (
        [(t, "command") for t in commands]
        + [(t, "near") for t in near]
        + [(t, "other") for t in other]
        + [(t, "answer") for t in ("yes", "no")]
    )
    t_voice = time.perf_counter()
    out = []
    for text, kind in items:
        audio = _JOB["speaker"].render(text, voice, SEED)
        d_ps, ms_ps = (None, 0.0)
        if ps_rooms is None or room_of(voice) in ps_rooms:
            d_ps, ms_ps = decode(ps, audio)
        t0 = time.perf_counter()
        enc = wh.m.encode(audio)
        ms_enc = (time.perf_counter() - t0) * 1e3
        # the calibration unit beside one utterance in UNIT_EVERY (seeded by the sentence)
        sampled = seed_of_text(voice.label, text) % UNIT_EVERY == 0
        record = Record(
            voice.label,
            room_of(voice),
            speaker_of(voice),
            text,
            kind,
            d_ps,
            ms_ps,
            ms_enc,
            len(audio) / 16000,
            speech_seconds(audio),
            len(audio) // 160,
            unit_ms=unit_ms(short=False) if sampled else None,
        )
        out.append((record, enc))
    if _JOB.get("progress"):
        print(
            f"  {voice.label}: {len(out)} utterances in {time.perf_counter() - t_voice:.0f} s",
            file=sys.stderr,
            flush=True,
        )
    return out


def seed_of_text(voice: str, text: str) -> int:
    from deploy.voices import SPLIT_SEED, seed_of

    return seed_of(text, voice, SPLIT_SEED)


def encode_all(half, config=None, progress: bool = True, ps_rooms=None, workers=None):
    """Each utterance of the half rendered, decoded by pocketsphinx and encoded by Whisper's
    encoder, in `workers` processes (WORKERS), a voice in a room at a time: (records without
    Whisper's searches, the encoder outputs in the same order, a Whisper engine).
    ps_rooms: the rooms pocketsphinx decodes in (None: all; elsewhere record.ps is None)."""
    import multiprocessing

    from services.asr.config import AsrConfig

    config = config or AsrConfig()
    workers = WORKERS if workers is None else workers
    voices = list(half.heard())
    _JOB.update(half=half, config=config, ps_rooms=ps_rooms, progress=progress)
    try:
        if workers <= 1:
            parts = [_encode_voice(v) for v in voices]
        else:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                parts = pool.map(_encode_voice, voices, chunksize=1)
        wh = _JOB["engines"][2] if "engines" in _JOB else engines(config, pocketsphinx=False)[2]
    finally:
        _JOB.clear()
    records = [r for part in parts for r, _ in part]
    encoded = [e for part in parts for _, e in part]
    return records, encoded, wh


def encoded_tuning(cache: str | None = None, config=None):
    """The tuning half (deploy.voices.split()[0]) as encode_all gives it, pocketsphinx in
    PS_ROOMS: read from the file `cache` when it is there, else encoded and kept there (the
    --cache of tune_asr, bench_consequence --tune and asr_errors). (records, encoded, a
    Whisper engine with config's settings.)"""
    import pickle
    from pathlib import Path

    from deploy.voices import split

    if cache and Path(cache).is_file():
        records, encoded = pickle.loads(Path(cache).read_bytes())
        return records, encoded, engines(config, pocketsphinx=False)[2]
    records, encoded, wh = encode_all(split()[0], config, ps_rooms=PS_ROOMS)
    if cache:
        Path(cache).write_bytes(pickle.dumps((records, encoded)))
    return records, encoded, wh


def collect(half, config=None, progress: bool = True) -> list[Record]:
    """Every utterance of the half, decoded by pocketsphinx and by Whisper in each condition
    with config's settings (the tuned ones by default)."""
    from services.asr.config import AsrConfig

    config = config or AsrConfig()
    records, encoded, wh = encode_all(half, config, progress)
    t0 = time.perf_counter()
    search_all(wh, records, config, encoded=encoded)
    if progress:
        print(
            f"  searched in {len(CONDITIONS)} conditions in {time.perf_counter() - t0:.0f} s",
            file=sys.stderr,
            flush=True,
        )
    return records


def meaning():
    """text -> the command the language makes of it (None when it makes none), a put's
    preposition left out: the target alone says where an object goes (the reasoning plans a
    put by the target's kind and never reads the word: tests/test_reasoning_core.py), so "put
    them onto conveyor band" is the command "put them on the conveyor band" is."""
    import msgspec

    from tests.bench.bench_asr import _parser

    parser = _parser()
    cache: dict[str, object] = {}

    def of(text: str):
        if text not in cache:
            u = parser.understand(text) if text else None
            command = u.command if u is not None and u.ok else None
            if command is not None and command.verb == "put":
                command = msgspec.structs.replace(command, preposition=None)
            cache[text] = command
        return cache[text]

    return of
