"""Tune the stop spotter (services/asr/spotter.py) on the tuning voices only, and measure it on
the test voices (deploy/voices.split: no speaker and no sentence on both sides).

Each voice of a half, in its rooms (the tuning half: one room a voice; the test half: every
room), says "stop", "halt", "stop now" and every sentence of its half (the commands, the near
misses, the sentences outside the grammar), then "yes" and "no". A sentence holding "stop" or
"halt" ("stop the music") should fire; every other one must not (a false fire halts the arm).

Tuning (--write): for each threshold of GRID, both words at it, the spotter searches every
tuning utterance; each word gets the highest threshold at which it still fires on every
tuning utterance that holds it (recall first: a missed stop costs more than a repeat), and
the search's delay is DELAY_FRAMES. spotter.json is written with what was chosen, and the
false fires and the delay from the end of the word (its last sample above a tenth of the peak,
measured on the voice without the room's noise) to the spot, on both halves.

    .venv/bin/python -m tests.bench.tune_stop [--write] [--cache FILE.pkl] [--test]

--test also measures the test half with the thresholds chosen (or spotter.json's, without
--write). The test half is never used to choose anything.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from shared.audio import word_end

GRID = (1e-5, 1e-10, 1e-15, 1e-20, 1e-30)
DELAY_FRAMES = 0
"""pocketsphinx's kws_delay: 10 ms frames it waits for a better end of the word (its default,
10, adds 100 ms to every spot; on piper's joe, 0 spots "stop" 60 ms sooner than 2)."""
WORDS = ("stop", "halt")
STOPS = ("stop", "halt", "stop now")
SEED = 2
TUNING_ROOMS = 1
"""The tuning half heard in one room a voice, the rooms dealt in turn, as when spotter.json was
chosen (the recogniser's tuning, tune_asr, hears it in every room: deploy/voices.TUNING_ROOMS)."""


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def material(half) -> list[tuple[str, str, np.ndarray, float]]:
    """(voice label, text, audio, end of the stop word or 0) for every utterance of the half."""
    from deploy.voices import Speaker

    speaker = Speaker()
    texts = STOPS + half.commands + half.near + half.other + ("yes", "no")
    out = []
    for voice in half.heard():
        t0 = time.perf_counter()
        for text in texts:
            audio = speaker.render(text, voice, SEED)
            end = 0.0
            if holds_stop(text):
                clean = speaker.render(text, replace(voice, noise_db=None, reverb=False), SEED, 0.0)
                end = word_end(clean) if len(text.split()) == 1 else 0.0
            out.append((voice.label, text, audio, end))
        say(f"  {voice.label}: {len(texts)} utterances in {time.perf_counter() - t0:.0f} s")
    return out


def holds_stop(text: str) -> bool:
    return any(w in WORDS for w in text.split())


def search(items, thresholds: dict[str, float], delay: int = DELAY_FRAMES) -> list:
    """(word or '', at_s) the spotter gives for each utterance."""
    from services.asr.spotter import Spotter, kws_decoder

    spotter = Spotter(kws_decoder(thresholds, delay))
    out = []
    for _, _, audio, _ in items:
        spotter.begin()
        spotted = spotter.feed(audio)
        spotter.end()
        out.append((spotted.word, spotted.at_s) if spotted else ("", 0.0))
    return out


def summary(items, results) -> dict:
    stops = [(i, r) for i, r in zip(items, results) if holds_stop(i[1])]
    others = [(i, r) for i, r in zip(items, results) if not holds_stop(i[1])]
    hit = sum(1 for _, r in stops if r[0])
    false = [(i[0], i[1], r[0]) for i, r in others if r[0]]
    seconds = sum(len(i[2]) / 16000 for i, _ in others)
    delays = sorted(r[1] - i[3] for i, r in stops if r[0] and i[3] > 0)
    return {
        "stop_utterances": len(stops),
        "spotted": hit,
        "missed": [(i[0], i[1]) for i, r in stops if not r[0]],
        "other_utterances": len(others),
        "other_seconds": round(seconds, 1),
        "false_fires": len(false),
        "false_per_utterance": round(len(false) / max(1, len(others)), 4),
        "false_per_hour": round(len(false) / max(1e-9, seconds) * 3600, 1),
        "false": false,
        "after_word_end_ms": {
            "p50": round(1000 * float(np.percentile(delays, 50)), 0) if delays else None,
            "p95": round(1000 * float(np.percentile(delays, 95)), 0) if delays else None,
            "max": round(1000 * max(delays), 0) if delays else None,
        },
    }


def choose(items, progress=True) -> tuple[dict[str, float], dict]:
    table: dict[float, dict] = {}
    for t in GRID:
        t0 = time.perf_counter()
        results = search(items, dict.fromkeys(WORDS, t))
        per_word = {}
        for w in WORDS:
            holding = [r for i, r in zip(items, results) if w in i[1].split()]
            per_word[w] = {
                "recall": sum(1 for r in holding if r[0]) / max(1, len(holding)),
                "false": sum(
                    1 for i, r in zip(items, results) if r[0] == w and not holds_stop(i[1])
                ),
            }
        table[t] = per_word
        if progress:
            say(f"  threshold {t:g}: {per_word} ({time.perf_counter() - t0:.0f} s)")
    chosen = {}
    for w in WORDS:
        best = max(table[t][w]["recall"] for t in GRID)
        chosen[w] = max(t for t in GRID if table[t][w]["recall"] == best)
    return chosen, {f"{t:g}": table[t] for t in GRID}


def main(argv=None) -> int:
    from deploy.voices import SPLIT_SEED, split
    from services.asr.spotter import TUNED_PATH

    ap = argparse.ArgumentParser(prog="python -m tests.bench.tune_stop")
    ap.add_argument("--write", action="store_true", help="write services/asr/spotter.json")
    ap.add_argument("--cache", help="keep the rendered utterances in this file and reuse them")
    ap.add_argument("--test", action="store_true", help="measure the test half too")
    args = ap.parse_args(argv)
    tuning, test = split()
    tuning = replace(tuning, rooms=TUNING_ROOMS)
    cache = Path(args.cache) if args.cache else None
    halves: dict = pickle.loads(cache.read_bytes()) if cache and cache.is_file() else {}
    if "tuning" not in halves:
        say("rendering the tuning half")
        halves["tuning"] = material(tuning)
        if cache:
            cache.write_bytes(pickle.dumps(halves))
    if args.test and "test" not in halves:
        say("rendering the test half")
        halves["test"] = material(test)
    if cache:
        cache.write_bytes(pickle.dumps(halves))
    tuned = json.loads(TUNED_PATH.read_text(encoding="utf-8"))
    if args.write:
        thresholds, table = choose(halves["tuning"])
        tuned = {
            "note": "chosen by tests/bench/tune_stop.py on the tuning half only",
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "split_seed": SPLIT_SEED,
            "tuning_voices": [v.label for v in tuning.heard()],
            "thresholds": thresholds,
            "delay_frames": DELAY_FRAMES,
            "by_threshold": table,
        }
    thresholds = tuned["thresholds"]
    for name in ("tuning", "test") if args.test else ("tuning",):
        t0 = time.perf_counter()
        s = summary(halves[name], search(halves[name], thresholds, tuned["delay_frames"]))
        say(f"{name}: {json.dumps({k: v for k, v in s.items() if k != 'false'})}")
        say(f"  false fires: {s['false']}  ({time.perf_counter() - t0:.0f} s)")
        if args.write:
            tuned[name] = s
    if args.write:
        TUNED_PATH.write_text(json.dumps(tuned, indent=1) + "\n", encoding="utf-8")
        say(f"wrote {TUNED_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
