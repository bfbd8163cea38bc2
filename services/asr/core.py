"""The recogniser's core: audio chunks and grammars in, what was heard out. Pure apart from
the engine it is given (built at start-up): no bus, no clock, no printing.

Rules it keeps:
- One answer per utterance: the chunk with final=True ends it, and exactly one `Heard` comes
  out, accepted or not. Bad audio (a rate change inside an utterance, an odd byte count, more
  than max_seconds, no grammar yet) is refused with a reason, never a crash.
- No guessing: text that the grammar forced onto the audio is not passed on. An utterance is
  accepted only when the best path is a sentence of the grammar (not the garbage loop, not
  [unk]) and its acoustic score clears the configured bar (a higher one for strict words
  such as "execute"; see utterance_score). A refused utterance has empty text, except in
  the confirmation band (whisper, fused): not accepted, its text the sentence to ask about.
- Heard in context: the last Expectation of the language service (what the dialogue makes
  likely next) weighs the sentences of the engines that use it (whisper, fused): a weight,
  not a filter. Without one, or with config.context false, the audio alone decides.
- Deterministic: the stamp is the final chunk's stamp; the engine decodes the whole
  utterance at once, so the result depends on the audio and the expectation in force alone
  (not on how the audio was chunked, nor on earlier utterances).
- "stop" at once (issue 39): with a spotter (spotter.py), each chunk that comes while motion
  executes (config.stop_spotter "moving"; "always": in any state) is searched for "stop" and
  "halt" as it comes (an utterance begun at rest is searched from the chunk motion started
  in); when one is heard, a Heard of that word comes at once, stamped with the
  chunk it ended in (reason "spotted"), and the utterance still goes on to its decode at its
  end: that second Heard of the same turn carries `spotted` (the word), so the language can
  tell a stop said from a sentence the spotter fired on (it fires on most speech). While
  nothing moves an utterance is decoded as any other.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from shared.audio import RATE_HZ, AudioError, from_pcm, prepare
from shared.messages import AudioChunk, Expectation, SpeechGrammar

from .config import AsrConfig
from .engines import Coverage, Decoded, Engine, EngineError, is_filler
from .spotter import Spotter

log = logging.getLogger(__name__)

SCORE_SCALE = 1.0
"""Width of the logistic that turns a word score into a confidence (nats)."""


@dataclass(frozen=True)
class Heard:
    """What one utterance gave: the fields of an Utterance, and why."""

    text: str
    confidence: float
    accepted: bool
    stamp_ns: int
    turn: int
    reason: str = ""
    """ok | confirm | no_match | garbage | unknown_word | not_in_grammar | low_confidence |
    no_grammar | bad_audio | incomplete | spotted (the stop spotter's, before the end)."""
    heard: str = ""
    """The best path's words even when refused (for logs and benchmarks, never published)."""
    seconds: float = 0.0
    confirm: bool = False
    """In the confirmation band: not accepted, and `text` is the sentence to ask about ("Did
    you say: ...?"); it moves nothing until the user says yes."""
    engine: str = ""
    alternatives: tuple[tuple[str, float], ...] = ()
    context: str = ""
    """The state of the Expectation the sentences were weighed by ("": the audio alone)."""
    spotted: str = ""
    """The whole utterance's decode after the spotter heard this word in it (its own Heard,
    reason "spotted", came before): "" otherwise."""


@dataclass(frozen=True)
class Verdict:
    accepted: bool
    confidence: float
    reason: str
    confirm: bool = False
    text: str | None = None
    """fused: the sentence chosen (None: the decoded text)."""


def judge(decoded: Decoded, config: AsrConfig, engine: str = "pocketsphinx", dfa=None) -> Verdict:
    """Accept or refuse a decoded utterance (see the module rules). dfa: the grammar's
    automaton, when known: text that is not one of its sentences is refused. Vosk decodes any
    sequence of phrases; pocketsphinx, when no path reaches the grammar's end, returns the
    best partial path ("it are on the white"), which is not a sentence either."""
    if engine == "fused":
        return judge_fused(decoded, config, dfa)
    if not decoded.text:
        return Verdict(False, 0.0, "no_match")
    if dfa is not None and not dfa.accepts(decoded.text.split()):
        return Verdict(False, 0.0, "not_in_grammar")
    if engine == "whisper":
        return _banded(
            config.whisper_calibration(decoded.features),
            decoded.text,
            (config.whisper_accept, config.whisper_confirm, config.whisper_strict),
            config,
        )
    if any(w.word.startswith("gbg_") for w in decoded.words):
        return Verdict(False, 0.0, "garbage")
    if any(w.word == "[unk]" for w in decoded.words):
        return Verdict(False, 0.0, "unknown_word")
    if dfa is not None and not dfa.accepts(decoded.text.split()):
        return Verdict(False, 0.0, "not_in_grammar")
    content = [w for w in decoded.words if not is_filler(w.word)]
    if engine == "vosk":
        conf = min(w.score for w in content)
        return Verdict(
            conf >= config.vosk_min_conf,
            round(conf, 4),
            "ok" if conf >= config.vosk_min_conf else "low_confidence",
        )
    score = utterance_score(content)
    bar = config.min_score
    if any(w.word in config.strict_words for w in content):
        bar = max(bar, config.strict_min_score)
    if " ".join(w.word for w in content) in config.stop_sentences:
        bar = min(bar, config.stop_min_score)
    confidence = 1.0 / (1.0 + math.exp(-(score - bar) / SCORE_SCALE))
    ok = score >= bar
    return Verdict(ok, round(confidence, 4), "ok" if ok else "low_confidence")


def _banded(
    p: float,
    text: str,
    bars: tuple[float, float, float],
    config: AsrConfig,
    chosen: str | None = None,
) -> Verdict:
    """bars: (accept, confirm, strict). Accepted at accept (at strict when a strict word is
    said), asked about from confirm, refused below."""
    accept, confirm, strict = bars
    p = round(p, 4)
    if " ".join(text.split()) in config.stop_sentences:  # recall: a missed stop costs more
        ok = p >= min(accept, config.stop_accept)
        return Verdict(ok, p, "ok" if ok else "low_confidence", text=chosen)
    if any(w in config.strict_words for w in text.split()):
        accept = max(accept, strict)
    if p >= accept:
        return Verdict(True, p, "ok", text=chosen)
    if p >= confirm:
        return Verdict(False, p, "confirm", confirm=True, text=chosen)
    return Verdict(False, p, "low_confidence", text=chosen)


def pocketsphinx_probability(decoded: Decoded, config: AsrConfig, dfa=None) -> float:
    """pocketsphinx's result as a calibrated probability (0 when it is no sentence)."""
    if not decoded.text or any(w.word.startswith("gbg_") for w in decoded.words):
        return 0.0
    if dfa is not None and not dfa.accepts(decoded.text.split()):
        return 0.0
    content = [w for w in decoded.words if not is_filler(w.word)]
    return config.pocketsphinx_calibration((max(-20.0, utterance_score(content)),))


def fused_features(p_s: float, s_text: str, p_w: float, w_text: str) -> tuple[str, tuple]:
    """The sentence the fusion proposes and the features its confidence is computed from.
    Whisper's sentence when it has one (it is the better engine on the tuning voices, and
    pocketsphinx's own scores are not comparable across voices), else pocketsphinx's. The
    features: Whisper's log odds for it, whether pocketsphinx said the same, and then
    pocketsphinx's log odds (0 when it did not)."""
    from .calibrate import logit

    chosen = w_text or s_text
    agree = 1.0 if s_text and s_text == chosen else 0.0
    return chosen, (logit(p_w) if w_text == chosen else -8.0, agree, agree * logit(p_s))


def judge_fused(decoded: Decoded, config: AsrConfig, dfa=None) -> Verdict:
    ps, wh = decoded.parts
    p_s = pocketsphinx_probability(ps, config, dfa)
    p_w = config.whisper_calibration(wh.features) if wh.text else 0.0
    s_text = ps.text if p_s > 0 else ""
    chosen, x = fused_features(p_s, s_text, p_w, wh.text)
    if not chosen:
        return Verdict(False, 0.0, "no_match", text="")
    return _banded(
        config.fused_calibration(x),
        chosen,
        (config.fused_accept, config.fused_confirm, config.fused_strict),
        config,
        chosen=chosen,
    )


def context_of(msg: Expectation | None, config: AsrConfig):
    """The whisper.Context an expectation makes with config's weights; None without one or
    with config.context off."""
    if msg is None or not config.context:
        return None
    from .whisper import Context

    return Context(
        state=msg.state,
        openings=tuple(tuple(o.split()) for o in msg.openings if o.strip()),
        words=frozenset(msg.words),
        opening_weight=config.context_opening,
        word_weight=config.context_word,
        prompt=config.context_prompt,
    )


def utterance_score(words) -> float:
    """pocketsphinx: the mean of the weakest word's score and the duration-weighted mean
    score of all words (nats a frame). The weakest word alone punishes short words ('a')
    that score low even when right; the mean alone lets a long good word hide a bad one."""
    weakest = min(w.score for w in words)
    frames = sum(w.frames for w in words)
    mean = sum(w.score * w.frames for w in words) / max(1, frames)
    return 0.5 * weakest + 0.5 * mean


@dataclass(frozen=True)
class GrammarReport:
    ok: bool
    version: int
    coverage: Coverage | None = None
    error: str = ""
    repeat: bool = False


class AsrCore:
    """Collects each utterance's chunks and decodes it at its final chunk."""

    def __init__(self, engine: Engine, config: AsrConfig, spotter: Spotter | None = None):
        self.engine = engine
        self.config = config
        self.spotter = spotter
        self.moving = False
        """Whether motion executes (its QueueState's running), for config.stop_spotter."""
        self._spotted = ""
        """The word the spotter heard in the utterance under way ("": none yet)."""
        self.grammar_version: int | None = None
        self._grammar_key: tuple | None = None
        self._coverage: Coverage | None = None
        self._id: int | None = None
        self._rate = RATE_HZ
        self._parts: list[np.ndarray] = []
        self._samples = 0
        self._problem = ""
        self.expectation: Expectation | None = None

    # ---- context
    def on_expectation(self, msg: Expectation) -> None:
        """What the dialogue expects next: the next utterances are heard in it."""
        self.expectation = msg

    def context(self):
        """The whisper.Context of the expectation in force, or None (none yet, or config.context
        off)."""
        return context_of(self.expectation, self.config)

    def on_motion(self, running: bool) -> None:
        """Whether motion executes now (its queue state): the spotter speaks only then."""
        self.moving = running

    # ---- grammar
    def set_grammar(
        self,
        jsgf: str,
        phrases: tuple[str, ...] = (),
        vocabulary: tuple[str, ...] = (),
        version: int = 0,
    ) -> GrammarReport:
        """Swap the grammar; the next utterance uses it. A grammar that cannot be used is
        refused and the current one stays. The same grammar again (the language service
        re-sends it when a service joins) changes nothing."""
        key = (jsgf, tuple(phrases))
        if key == self._grammar_key:
            self.grammar_version = version
            return GrammarReport(True, version, self._coverage, repeat=True)
        try:
            coverage = self.engine.set_grammar(jsgf, tuple(phrases), tuple(vocabulary))
        except EngineError as exc:
            return GrammarReport(False, version, error=str(exc))
        self.grammar_version = version
        self._grammar_key = key
        self._coverage = coverage
        return GrammarReport(True, version, coverage)

    def on_grammar(self, msg: SpeechGrammar) -> GrammarReport:
        return self.set_grammar(msg.jsgf, msg.phrases, msg.vocabulary, msg.version)

    # ---- audio
    def on_chunk(self, chunk: AudioChunk) -> list[Heard]:
        """Feed one chunk; returns the utterances it ended (usually none or one; two when a
        new utterance cuts an unfinished one short)."""
        out: list[Heard] = []
        if self._id is not None and chunk.utterance_id != self._id and self._spotted:
            self._id = None  # its stop was answered when spotted; its rest will never come
        if self._id is not None and chunk.utterance_id != self._id:
            out.append(
                self._refuse(
                    chunk.header.stamp_ns,
                    self._id,
                    "incomplete",
                    "a new utterance began before this one's final chunk",
                )
            )
            self._id = None
        if self._id is None:
            self._begin(chunk)
        spotted = self._add(chunk)
        if spotted is not None:
            out.append(spotted)
        if chunk.final:
            out.append(self._end(chunk.header.stamp_ns))
        return out

    def _begin(self, chunk: AudioChunk) -> None:
        self._id = chunk.utterance_id
        self._rate = chunk.rate_hz
        self._parts = []
        self._samples = 0
        self._problem = ""
        self._spotted = ""
        if self.spotter is not None and self.config.stop_spotter != "off":
            self.spotter.begin()

    def _add(self, chunk: AudioChunk) -> Heard | None:
        """Keep the chunk's samples; the spotter's Heard when it heard a stop in them."""
        if self._problem:
            return None
        if chunk.rate_hz != self._rate:
            self._problem = f"the sample rate changed from {self._rate} to {chunk.rate_hz} Hz"
        elif not 4000 <= chunk.rate_hz <= 192000:
            self._problem = f"sample rate {chunk.rate_hz} Hz is outside 4000..192000"
        elif len(chunk.pcm) % 2:
            self._problem = f"16-bit PCM has an even number of bytes, not {len(chunk.pcm)}"
        else:
            samples = from_pcm(chunk.pcm)
            self._samples += len(samples)
            if self._samples > self.config.max_seconds * self._rate:
                self._problem = f"the utterance is longer than {self.config.max_seconds:g} s"
                self._parts = []
            else:
                self._parts.append(samples)
                return self._spot(samples, chunk)
        return None

    def _spot(self, samples: np.ndarray, chunk: AudioChunk) -> Heard | None:
        mode = self.config.stop_spotter
        if self.spotter is None or mode == "off" or chunk.rate_hz != RATE_HZ or self._spotted:
            return None
        if mode == "moving" and not self.moving:
            return None  # its word would be left to the decode: not searched (nor its CPU spent)
        spotted = self.spotter.feed(samples)
        if spotted is None:
            return None
        self._spotted = spotted.word
        assert self._id is not None  # on_chunk began the utterance
        log.info(
            "stop spotted turn=%d word=%s at_s=%.2f; the whole utterance is decoded at its end",
            self._id,
            spotted.word,
            spotted.at_s,
        )
        return Heard(
            text=spotted.word,
            confidence=1.0,
            accepted=True,
            stamp_ns=chunk.header.stamp_ns,
            turn=self._id,
            reason="spotted",
            heard=spotted.word,
            seconds=spotted.at_s,
            engine="spotter",
        )

    def _end(self, stamp_ns: int) -> Heard:
        turn, problem, spotted = self._id, self._problem, self._spotted
        assert turn is not None  # on_chunk began the utterance
        parts, rate = self._parts, self._rate
        self._id, self._parts, self._problem, self._spotted = None, [], "", ""
        if problem:
            heard = self._refuse(stamp_ns, turn, "bad_audio", problem)
        elif self.grammar_version is None:
            heard = self._refuse(stamp_ns, turn, "no_grammar", "no grammar loaded yet")
        else:
            samples = np.concatenate(parts) if parts else np.zeros(0, np.int16)
            try:
                samples = prepare(samples, rate)
            except AudioError as exc:
                heard = self._refuse(stamp_ns, turn, "bad_audio", str(exc))
            else:
                heard = self.decode(samples, stamp_ns, turn)
        return replace(heard, spotted=spotted) if spotted else heard

    def decode(self, samples: np.ndarray, stamp_ns: int = 0, turn: int = 0) -> Heard:
        """Recognise one whole utterance of 16 kHz mono int16 samples."""
        if self.grammar_version is None:
            return self._refuse(stamp_ns, turn, "no_grammar", "no grammar loaded yet")
        seconds = len(samples) / RATE_HZ
        context = self.context()
        weighed = self.engine.set_context(context) and context is not None
        self.engine.start()
        self.engine.feed(samples)
        decoded = self.engine.finish()
        verdict = judge(decoded, self.config, self.engine.name, getattr(self.engine, "dfa", None))
        said = decoded.text if verdict.text is None else verdict.text
        wh = decoded.parts[1] if decoded.parts else decoded
        heard = Heard(
            text=said if verdict.accepted or verdict.confirm else "",
            confidence=verdict.confidence,
            accepted=verdict.accepted,
            stamp_ns=stamp_ns,
            turn=turn,
            reason=verdict.reason,
            heard=said,
            seconds=seconds,
            confirm=verdict.confirm,
            engine=self.engine.name,
            alternatives=wh.alternatives,
            context=context.state if weighed and context is not None else "",
        )
        log.info(
            "heard turn=%d accepted=%s reason=%s confidence=%.3f seconds=%.2f context=%s "
            "text=%r best_path=%r",
            turn,
            heard.accepted,
            heard.reason,
            heard.confidence,
            seconds,
            heard.context or "-",
            heard.text,
            said,
        )
        return heard

    def _refuse(self, stamp_ns: int, turn: int, reason: str, why: str) -> Heard:
        log.warning("utterance refused turn=%d reason=%s detail=%s", turn, reason, why)
        return Heard(
            text="", confidence=0.0, accepted=False, stamp_ns=stamp_ns, turn=turn, reason=reason
        )
