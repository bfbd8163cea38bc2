"""The language service's settings, loaded once at start and checked."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

DECLARABLE: tuple[str, ...] = (
    "big",
    "broken",
    "clean",
    "cold",
    "damaged",
    "defective",
    "dirty",
    "dry",
    "finished",
    "fragile",
    "hard",
    "heavy",
    "hollow",
    "hot",
    "large",
    "magnetic",
    "metallic",
    "new",
    "old",
    "painted",
    "plastic",
    "rough",
    "rusty",
    "sharp",
    "small",
    "smooth",
    "soft",
    "sticky",
    "tiny",
    "wet",
    "wooden",
)
"""Words the speech grammar offers for 'it is / they are WORD' declarations. Typed text may
declare any plain word; a recogniser can only hear words its grammar lists."""


# The costs of a heard command's consequence, in one place (issue 41; the rule is
# services/language/consequence.py). Chosen on the tuning voices only by
# `python -m tests.bench.bench_consequence --tune` (deploy/voices.split()'s tuning half: 350
# commands heard by Whisper, 140 by the fusion; the test half is never read there), as the asr's
# strict bar is: above every wrong reading of the class heard there, in any band.
# docs/evaluation/consequence.md has the evidence and the test half's figures.
ACCEPT_BROAD = 0.975
"""A broad reading (a group, every object, clear) is taken without a question from here: the
wrong broad readings of the tuning half, heard in the dialogue's context as the asr service
runs (`python -m tests.bench.bench_consequence --tune`), reached 0.913, 0.805 and 0.736 (9 in
all). It is below the asr's own accept bar (services/asr/tuned.json whisper_accept, 0.995),
so with that tuning it asks about nothing the asr had not; it is the bar a broad reading meets
when the asr's config sets a lower whisper_accept."""
ACCEPT_FINAL = 0.99
"""execute, cancel, continue: asked about below this. The asr's own strict bar for "execute" and
"continue" (services/asr/tuned.json whisper_strict, chosen on the tuning half: 0.995) is above
it, so that is the bar those words meet with the tuned asr; the tuning half says none of these
three, so there is nothing to tune it on here."""
COMPETITOR_MARGIN = 1.5
"""A competitor with one property or number word more, scored within this of the best
sentence (Whisper's n-best: log probability a token under the length prior), is asked about.
The wrong best sentences of the tuning half with such a competitor (heard in the dialogue's
context) led it by 0.251 and 0.473 (each twice) and 1.434."""


@dataclass(frozen=True)
class LanguageConfig:
    """scene: a scene file whose property words seed the vocabulary before the first scene
      state arrives (None: start with the fixed language only).
    max_depth: the most nested reference descriptions in one utterance ('a red object behind
      a cubic object to the left of you' has two); the parser and the speech grammar share it.
    max_words / max_chars: longer utterances are refused before parsing.
    declarable: see DECLARABLE.
    accept_broad / accept_final / competitor_margin: confirm by consequence
      (services/language/consequence.py): the confidence a heard sentence needs to be taken
      without "Did you say ...?" when its reading is broad (a group of parts, every object,
      clear) or final (execute, cancel, continue), and the score margin (the recogniser's
      n-best score, log probability a token) within which a sentence with one property or
      number word more is a competitor that is asked about. A narrow reading keeps the
      recogniser's own bar. Typed text is never asked about. See ACCEPT_BROAD.
    """

    scene: Path | None = None
    max_depth: int = 3
    max_words: int = 40
    max_chars: int = 1000
    declarable: tuple[str, ...] = DECLARABLE
    accept_broad: float = ACCEPT_BROAD
    accept_final: float = ACCEPT_FINAL
    competitor_margin: float = COMPETITOR_MARGIN

    def problems(self) -> list[str]:
        out = []
        if self.scene is not None and not Path(self.scene).is_file():
            out.append(f"scene {self.scene}: no such file")
        if not 1 <= self.max_depth <= 6:
            out.append(f"max_depth {self.max_depth}: must be 1 to 6")
        if not 1 <= self.max_words <= 200:
            out.append(f"max_words {self.max_words}: must be 1 to 200")
        if not 10 <= self.max_chars <= 100_000:
            out.append(f"max_chars {self.max_chars}: must be 10 to 100000")
        for name in ("accept_broad", "accept_final"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                out.append(f"{name} {getattr(self, name)}: must be 0 to 1")
        if not 0.0 <= self.competitor_margin <= 30.0:
            out.append(f"competitor_margin {self.competitor_margin}: must be 0 to 30")
        for word in self.declarable:
            if not (word.isascii() and word.isalpha() and word == word.lower()):
                out.append(f"declarable word {word!r}: must be one plain lower-case word")
        return out
