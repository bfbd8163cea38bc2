"""Why Whisper's sentence is wrong, on the tuning half: the search or the model.

For each command of the tuning half (deploy/voices.split()[0], every room) heard in the
dialogue's context with the tuned settings, the sentence the search chose against the said
sentence's own best score (the search held to a grammar of that sentence alone, with the full
grammar's shortlist and the same context, so the two scores are alike):

- right: the chosen sentence means the said command;
- search: the said sentence scores above the chosen one: the beam lost it (a wider or better
  search would find it);
- model: the chosen sentence scores above the said one: Whisper, with the context's weights,
  prefers it, and no search over this grammar would hear it;
- cap: the said sentence cannot finish within the length cap the speech's duration sets;
- nothing: the search finished no sentence.

right + search is what a perfect search would hear in context, the ceiling for this model and
these weights.

    .venv/bin/python -m tests.bench.asr_errors [--cache FILE.pkl]

--cache is tune_asr's (the encoded tuning utterances): made if missing. The test half is never
read here.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tests.bench.asr_material import Record

ROOMS = ("quiet", "-40 dB", "-30 dB", "-20 dB", "reverberation")
KINDS = ("right", "search", "model", "cap", "nothing")


def classify(wh, records, encoded, config) -> list[tuple[Record, str, str]]:
    """(record, kind, the chosen sentence) for each command, searched in its dialogue state."""
    from services.asr.whisper import pick
    from tests.bench.asr_material import context_for, meaning, scene_words, states_for

    of = meaning()
    words = scene_words()
    full = next(iter(wh._cache))
    shortlist = wh._shortlist
    out = []
    for r, enc in zip(records, encoded):
        if r.kind != "command":
            continue
        wh.set_context(context_for(states_for(r.said, r.kind, r.voice)["dialogue"], config, words))
        chosen = wh.research(enc, r.frames, r.speech_s).text
        if chosen and of(chosen) == of(r.said):
            out.append((r, "right", chosen))
            continue
        if not wh.candidates:
            out.append((r, "nothing", chosen))
            continue
        best = pick(wh.candidates, wh.length_power)[2][0][1]
        wh.set_grammar(f"#JSGF V1.0;\ngrammar said;\npublic <s> = {r.said};\n")
        wh._shortlist = shortlist
        wh.research(enc, r.frames, r.speech_s)
        if not wh.candidates:
            kind = "cap"
        else:
            kind = "search" if pick(wh.candidates, wh.length_power)[2][0][1] > best else "model"
        wh.set_grammar(full)
        wh._shortlist = shortlist
        out.append((r, kind, chosen))
    return out


def main(argv=None) -> int:
    from services.asr.config import AsrConfig
    from tests.bench.asr_material import encoded_tuning

    ap = argparse.ArgumentParser(prog="python -m tests.bench.asr_errors")
    ap.add_argument("--cache", help="tune_asr's cache of the encoded tuning utterances")
    ap.add_argument(
        "--no-recombine", action="store_true", help="search without recombining spellings"
    )
    args = ap.parse_args(argv)
    config = AsrConfig()
    records, encoded, wh = encoded_tuning(args.cache, config)
    wh.recombine = not args.no_recombine
    rows = classify(wh, records, encoded, config)
    count = Counter((r.room, kind) for r, kind, _ in rows)
    n = Counter(r.room for r, _, _ in rows)
    print("| room | commands | " + " | ".join(KINDS) + " | ceiling (right + search) |")
    print("|---|---:|" + "---:|" * (len(KINDS) + 1))
    for room in (*ROOMS, "overall"):
        rooms = ROOMS if room == "overall" else (room,)
        got = {k: sum(count[x, k] for x in rooms) for k in KINDS}
        total = sum(n[x] for x in rooms)
        ceiling = 100.0 * (got["right"] + got["search"]) / max(1, total)
        cells = " | ".join(str(got[k]) for k in KINDS)
        print(f"| {room} | {total} | {cells} | {ceiling:.1f} % |")
    print("\nSearch errors (voice, room: said -> chosen):")
    for r, kind, chosen in rows:
        if kind == "search":
            print(f"  {r.voice}, {r.room}: {r.said!r} -> {chosen!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
