"""Confirm by consequence (issue 41, services/language/consequence.py) on the test voices of
deploy/voices.split(): each command the test voices said, as Whisper and the fusion heard it
(bench_asr_engines' decodes, in the dialogue's context as the asr service runs: HEARD_IN), given to the
language core as the asr service sends it (text, confidence, accepted, the n-best), once with
the language's costs (services/language/config.py) and once without them (the recogniser's bar
alone, as before issue 41).

Per engine, with and without the costs: broader commands taken without a question (a command
taken that touches more parts than the one said: a group of more parts, every object, a broad
or final reading where a narrow one was said), wrong commands taken, the same command after at
most one "Did you say ...?" (taken, or asked about and right), and the cost: the questions
asked about a sentence that, right, would have been taken before.

    .venv/bin/python -m tests.bench.bench_consequence [--cache FILE.pkl]
    .venv/bin/python -m tests.bench.bench_consequence --tune [--cache FILE.pkl]

--tune runs on the tuning half only (the test half is never read) and prints the costs its
evidence gives (`tune`), to be written into services/language/config.py by hand. --cache keeps that half's encoded utterances in FILE.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from tests.bench.common import Figure

ENGINES = ("whisper", "fused")
BARS = (0.0, 0.975, 0.98, 0.985, 0.99, 0.995, 0.998, 0.999, 1.0)
MARGINS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)
OFF = {"accept_broad": 0.0, "accept_final": 0.0, "competitor_margin": 0.0}
"""The language's costs off: the recogniser's bar alone (as before issue 41)."""


@dataclass
class Count:
    commands: int = 0
    taken: int = 0
    taken_right: int = 0
    taken_wrong: int = 0
    broader: int = 0
    asked: int = 0
    asked_right: int = 0
    misses: list = field(default_factory=list)

    @property
    def confirmed(self) -> int:
        return self.taken_right + self.asked_right


def _language(config):
    from services.language.startup import build_core

    return build_core(config)


HEARD_IN = "dialogue"
"""The condition a command is heard in (tests/bench/asr_material.CONDITIONS): the dialogue's
context, as the service runs (its weights in services/asr/tuned.json); a record searched
without it (none of its conditions): by the audio alone."""


def decoded(r):
    return (r.whisper.get(HEARD_IN) or r.whisper["none"]).decoded


def heard(r, engine: str, config):
    """What the asr service sends for a record (an Utterance), heard in HEARD_IN."""
    from services.asr.core import judge
    from services.asr.engines import Decoded
    from shared.messages import Alternative, Header, Utterance

    wh = decoded(r)
    if engine == "whisper":
        v, text = judge(wh, config, "whisper"), wh.text
    else:
        if r.ps is None:
            return None
        v = judge(Decoded(text="", engine="fused", parts=(r.ps, wh)), config, "fused")
        text = v.text or ""
    said = (v.text if v.text is not None else text) if (v.accepted or v.confirm) else ""
    return Utterance(
        header=Header(stamp_ns=1, seq=0, source="asr"),
        text=said,
        confidence=round(v.confidence, 4),
        accepted=v.accepted,
        alternatives=tuple(Alternative(text=t, score=s) for t, s in wh.alternatives),
    )


def parts(core, text: str):
    """The parts a sentence's reading touches, ordered for 'broader': (class rank, count)."""
    c = core.consequence_of(text)
    if c is None:
        return None
    rank = {"narrow": 0, "broad": 1, "final": 2}[c.kind]
    return rank, (c.count if c.count is not None else (1 if rank == 0 else 10**6))


def outcome(core, u, said: str, of) -> tuple[str, bool, bool]:
    """(taken | asked | refused, right, broader) for one utterance, a new dialogue each."""
    from shared.messages import Header

    core.confirmation.pending = None
    p = core.parsed(u, Header(stamp_ns=1, seq=0, source="language"))
    right = bool(u.text) and of(u.text) is not None and of(u.text) == of(said)
    if p.ok:
        mine, theirs = parts(core, u.text), parts(core, said)
        broader = not right and mine is not None and (theirs is None or mine > theirs)
        return "taken", right, broader
    if core.confirmation.pending is not None:
        return "asked", right, False
    return "refused", right, False


def heard_commands(records, asr_config):
    """(record, engine, what the asr service sent) for every command each engine heard."""
    for r in records:
        if r.kind != "command" or "none" not in r.whisper:
            continue
        for engine in ENGINES:
            u = heard(r, engine, asr_config)
            if u is not None:
                yield r, engine, u


def count(records, language_config, asr_config=None) -> dict[str, Count]:
    """engine -> Count over the command records."""
    from services.asr.config import AsrConfig
    from tests.bench.asr_material import meaning

    asr_config = asr_config or AsrConfig()
    core = _language(language_config)
    of = meaning()
    out = {e: Count() for e in ENGINES}
    for r, engine, u in heard_commands(records, asr_config):
        t = out[engine]
        t.commands += 1
        what, right, broader = outcome(core, u, r.said, of)
        if what == "taken":
            t.taken += 1
            t.taken_right += right
            t.taken_wrong += not right
            t.broader += broader
            if not right:
                t.misses.append((r.voice, r.said, u.text, u.confidence, broader))
        elif what == "asked":
            t.asked += 1
            t.asked_right += right
    return out


def config_with(**costs):
    from services.language.config import LanguageConfig
    from shared.scene import PAPER_SCENE

    return LanguageConfig(scene=PAPER_SCENE, **costs)


def figures(on: dict[str, Count], off: dict[str, Count], voices: int) -> list[Figure]:
    figs = []
    for engine in ENGINES:
        a, b = on[engine], off[engine]
        if not a.commands:
            continue
        base = f"consequence, {engine}, {voices} test voices, {a.commands} commands"
        extra = a.asked - b.asked
        figs += [
            Figure(
                f"{base}: broader commands taken without a question",
                float(a.broader),
                "commands",
                0.0,
                "lower",
                note=f"without the costs {b.broader}; questions asked {a.asked} against "
                f"{b.asked} without ({extra:+d}, {100.0 * extra / a.commands:+.1f} % of the "
                "commands)",
                reference=f"{a.commands} commands said",
            ),
            Figure(
                f"{base}: wrong commands taken",
                float(a.taken_wrong),
                "commands",
                note=f"without the costs {b.taken_wrong}",
            ),
            Figure(
                f"{base}: same command after at most one confirmation",
                100.0 * a.confirmed / a.commands,
                "%",
                note=f"{a.confirmed} of {a.commands}; without the costs {b.confirmed}",
            ),
            Figure(
                f"{base}: extra questions (the cost)",
                float(extra),
                "questions",
                note=f"{a.asked} asked against {b.asked}; taken right {a.taken_right} against "
                f"{b.taken_right}",
            ),
        ]
    return figs


def test_records(cache: str | None = None):
    """The test half's records searched by the audio alone (bench_asr_engines' in this process
    when it ran already), and how many voices said them."""
    from tests.bench import bench_asr_engines

    if bench_asr_engines.LAST is not None:
        return bench_asr_engines.LAST
    records, voices, _ = bench_asr_engines.measure(cache)
    return records, voices


def tuning_records(cache: str | None):
    from services.asr.config import AsrConfig
    from tests.bench.asr_material import encoded_tuning, search_all

    config = AsrConfig()
    records, encoded, wh = encoded_tuning(cache, config)
    search_all(wh, records, config, conditions=("none", HEARD_IN), encoded=encoded)
    return records


def evidence(records, asr_config=None):
    """Per command record and engine, in every band (accepted, asked about, refused): (the
    reading's class, its confidence, right, the gap to a competitor of its best sentence or
    None) -- what the costs are chosen by."""
    from services.asr.config import AsrConfig
    from services.language import consequence as cq
    from tests.bench.asr_material import meaning

    asr_config = asr_config or AsrConfig()
    core = _language(config_with())
    of = meaning()
    out = []
    for r, _engine, u in heard_commands(records, asr_config):
        text = u.text or decoded(r).text
        c = core.consequence_of(text)
        right = of(text) is not None and of(text) == of(r.said)
        u = msgspec.structs.replace(u, text=text)
        rival = cq.competitor(u, core.lexicon.properties, 30.0)
        gap = None
        if rival is not None:
            scores = {a.text: a.score for a in u.alternatives}
            gap = scores[text] - scores[rival]
        out.append((c.kind if c else None, u.confidence, right, gap))
    return out


def tune(records) -> dict:
    """The costs by the tuning half's evidence, as the asr's strict bar is chosen: the lowest
    accept_broad of BARS above every wrong broad reading's confidence (in any band: a wrong
    sentence just under a bar is one noisier voice from over it), and the smallest
    competitor_margin of MARGINS above every gap by which a wrong best sentence led a
    competitor. accept_final stays the asr's strict bar when the half says no final word."""
    ev = evidence(records)
    wrong_broad = [conf for kind, conf, right, _ in ev if kind == "broad" and not right]
    wrong_final = [conf for kind, conf, right, _ in ev if kind == "final" and not right]
    wrong_gaps = [gap for _, _, right, gap in ev if gap is not None and not right]
    bar = next(b for b in BARS if b > max(wrong_broad, default=-1.0))
    margin = next((m for m in MARGINS if m > max(wrong_gaps, default=-1.0)), MARGINS[-1])
    final = next((b for b in BARS if b > max(wrong_final)), 1.0) if wrong_final else None
    return {
        "accept_broad": bar,
        "accept_final": final,
        "competitor_margin": margin,
        "wrong_broad": sorted(wrong_broad),
        "wrong_final": sorted(wrong_final),
        "wrong_gaps": sorted(round(g, 3) for g in wrong_gaps),
        "finals_heard": sum(kind == "final" for kind, *_ in ev),
    }


def run() -> list[Figure]:
    records, voices = test_records()
    return figures(count(records, config_with()), count(records, config_with(**OFF)), voices)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.bench_consequence")
    ap.add_argument("--cache", help="keep the half's encoded utterances in this file")
    ap.add_argument("--tune", action="store_true", help="choose the costs on the tuning half")
    ap.add_argument(
        "--searched",
        help="keep the test half's searched records in this file and reuse them (the same file "
        "as bench_asr_engines --searched)",
    )
    args = ap.parse_args(argv)
    if args.tune:
        records = tuning_records(args.cache)
        n = sum(r.kind == "command" for r in records)
        print(f"tuning half: {len(records)} utterances, {n} commands")
        chosen = tune(records)
        for k, v in chosen.items():
            print(f"{k}: {v}")
        costs = {k: chosen[k] for k in ("accept_broad", "competitor_margin")}
        on, off = count(records, config_with(**costs)), count(records, config_with(**OFF))
        for engine in ENGINES:
            a, b = on[engine], off[engine]
            print(
                f"{engine}: {a.commands} commands; broader taken {a.broader} (without {b.broader}); "
                f"asked {a.asked} (without {b.asked}); taken right {a.taken_right} "
                f"(without {b.taken_right})"
            )
        return 0
    if args.searched and Path(args.searched).is_file():
        # bench_asr_engines --searched's file: (records, voices, seconds)
        records, voices, _ = pickle.loads(Path(args.searched).read_bytes())
    else:
        t0 = time.perf_counter()
        records, voices = test_records(args.cache)
        if args.searched:
            Path(args.searched).write_bytes(
                pickle.dumps((records, voices, time.perf_counter() - t0))
            )
    on, off = count(records, config_with()), count(records, config_with(**OFF))
    for f in figures(on, off, voices):
        mark = "" if f.ok is None else (" ok" if f.ok else " MISSED")
        print(f"{f.name}: {f.measured:.3f} {f.unit}{mark} [{f.note}]")
    for engine in ENGINES:
        for label, c in (("with the costs", on[engine]), ("without", off[engine])):
            for voice, said, text, conf, broader in c.misses:
                mark = " BROADER" if broader else ""
                print(f"  {engine} {label} {voice}: {said!r} -> {text!r} ({conf}){mark}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
