"""Tune the neural and fused recognisers on the tuning half only (deploy/voices.split()[0]:
its speakers, its sentences, in every room) and write what was chosen to
services/asr/tuned.json:

- Whisper's length prior (length_power: a finished sentence's log probability over its token
  count to this power): with --powers, the one of POWERS that gives the most right commands
  and answers, heard by the audio alone; without, the one tuned.json holds;
- the dialogue's context: whether the scene's words are named to Whisper before the utterance
  (context_prompt: whisper.WhisperModel.prompt), then its weights (context_opening,
  context_word: what a sentence gains for beginning as the dialogue expects and for each of
  the scene's words it says; whisper.Context), by coordinate search over OPENING_GRID then
  WORD_GRID: the most right commands and answers,
  counted once said in the dialogue's context and once against it (tests/bench/
  asr_material.CONDITIONS), as if the user followed the dialogue half of the time. A weight
  that filtered (too high) loses what is said against the context; none helps nothing;
- the calibrations (calibrate.fit): Whisper's features, pocketsphinx's utterance score, the
  fusion's features (core.fused_features), each against "the language makes the said
  command of it" (out-of-grammar sentences: never right), on every utterance in every
  condition pooled (no context, the dialogue's, against it);
- the thresholds: accept at the lowest probability where, on the tuning half, no
  out-of-grammar sentence and, in each condition, at most 0.5 % of the commands and answers
  would be accepted wrongly (choose_thresholds); ask
  ("Did you say ...?") down to where asking gains most (a right sentence asked about counts
  one, a wrong one minus one: the user says no and repeats); strict words (execute) only above
  every wrong sentence's probability, each engine above its own (with one bar for both, the
  fusion's wrong sentences set Whisper's at 0.998; its own give 0.993).

    .venv/bin/python -m tests.bench.tune_asr [--write] [--cache FILE.pkl]

--cache keeps the rendered and encoded tuning utterances (and pocketsphinx's decodes) in FILE
and takes them from there the next time. The test half is never read here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

POWERS = (0.5, 0.75, 1.0, 1.25)
"""The length priors --powers searches (without it: the one tuned.json holds, kept)."""
OPENING_GRID = (0.0, 0.5, 1.0, 2.0, 3.0)
WORD_GRID = (0.0, 0.5, 1.0)
WEIGHTS = ((False, 0.0, 0.0), (True, 3.0, 0.0))
"""The contexts tried (prompt, opening, word) without --grid: none, and one with the prompt and
an opening weight. --grid tries the prompt, then searches OPENING_GRID then WORD_GRID
(coordinate search)."""
"""Coarse on purpose: each point decodes the tuning half's commands and answers twice (in and
against the context), about ten minutes on a busy 2-core machine."""
MAX_WRONG = 0.005
GRID = tuple(round(0.05 + 0.005 * i, 3) for i in range(190))


def right_of(meaning):
    def right(r, text: str) -> bool:
        if not text or r.kind in ("near", "other"):
            return False
        if r.kind == "answer":
            return text == r.said
        m = meaning(text)
        return m is not None and m == meaning(r.said)

    return right


def choose_thresholds(probs, labels, groups) -> dict:
    """groups: each row's condition (none, dialogue, against) for a command or an answer, None
    for a sentence outside the grammar. Accept at the lowest GRID probability at which no
    sentence outside the grammar is accepted and, in each condition, at most MAX_WRONG of its
    commands and answers are accepted wrongly (pooled over the conditions, the wrong ones of
    the dialogue's context, where the weight lifts an expected but wrong sentence, hid among
    the others: the tuning half then accepted 6 of its 350 commands wrongly in context)."""
    sizes: dict = {}
    for g in groups:
        if g is not None:
            sizes[g] = sizes.get(g, 0) + 1
    accept = GRID[-1]
    for t in GRID:
        wrong: dict = {}
        for p, y, g in zip(probs, labels, groups):
            if g is not None and p >= t and not y:
                wrong[g] = wrong.get(g, 0) + 1
        bad_oog = sum(1 for p, g in zip(probs, groups) if p >= t and g is None)
        if bad_oog == 0 and all(n <= MAX_WRONG * sizes[g] for g, n in wrong.items()):
            accept = t
            break
    # ask down to where asking gains most: each right sentence in the band a command heard
    # after a yes, each wrong one a "no" and the command again (one for one)
    best, confirm = 0, accept
    for t in sorted((g for g in GRID if g < accept), reverse=True):
        gain = sum(1 if y else -1 for p, y in zip(probs, labels) if t <= p < accept)
        if gain > best:
            best, confirm = gain, t
    worst = max([p for p, y in zip(probs, labels) if not y] + [0.0])
    return {
        "accept": accept,
        "confirm": confirm,
        "strict": round(min(0.999, max(accept, worst + 0.001)), 3),
    }


def say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def right_count(wh, records, encoded, config, conditions) -> int:
    """Right commands and answers, Whisper searching with config's settings in each of the
    conditions (each counted)."""
    from tests.bench.asr_material import meaning, search_all

    right = right_of(meaning())
    keep = [i for i, r in enumerate(records) if r.kind in ("command", "answer")]
    subset = [records[i] for i in keep]
    for r in subset:
        r.whisper = {}
    wh.length_power = config.whisper_length_power
    search_all(wh, subset, config, conditions, encoded=[encoded[i] for i in keep])
    total = 0
    for r in subset:
        heard = [right(r, h.decoded.text) for h in r.whisper.values()]
        # a sentence said in one state only (an answer: only after "Did you say ...?") has
        # no "against" search: it counts once for each condition, as the unweighted
        # baseline (twice heard alone) counts it
        total += sum(heard) * len(conditions) // len(heard) if heard else 0
    return total


def tune(records, config, by_power, by_weights) -> dict:
    from services.asr.calibrate import fit, reliability
    from services.asr.core import fused_features, utterance_score
    from services.asr.engines import is_filler
    from services.asr.whisper import pick
    from tests.bench.asr_material import meaning

    right = right_of(meaning())
    power = config.whisper_length_power

    # pocketsphinx, once per utterance (it hears by the audio alone; its text must be a
    # sentence of the grammar, no garbage)
    ps_score: list[float | None] = []
    sx, sy = [], []
    for r in records:
        if r.ps is None:  # not decoded by pocketsphinx in this room (asr_material.PS_ROOMS)
            ps_score.append(None)
        elif r.ps.text and not any(w.word.startswith("gbg_") for w in r.ps.words):
            s = max(-20.0, utterance_score([w for w in r.ps.words if not is_filler(w.word)]))
            sx.append((s,))
            sy.append(right(r, r.ps.text))
            ps_score.append(s)
        else:
            ps_score.append(None)
    sfit = fit(sx, sy)

    # Whisper and the fusion: every utterance in every condition it was heard in
    rows = [(i, cond, h) for i, r in enumerate(records) for cond, h in r.whisper.items()]
    wx, wy, w_text, w_has = [], [], [], []
    for i, _, h in rows:
        r = records[i]
        if h.candidates:
            # re-ranked under `power`; whether the search had a prompt is its decode's last
            # feature (Feature.prompted)
            text, feat, _ = pick(
                h.candidates, power, r.speech_s, prompted=bool(h.decoded.features[-1])
            )
            wx.append(feat.vector())
            wy.append(right(r, text))
            w_text.append(text)
            w_has.append(True)
        else:
            w_text.append("")
            w_has.append(False)
    wfit = fit(wx, wy)
    # each row's condition for a command or an answer, None outside the grammar
    groups = [None if records[i].kind in ("near", "other") else c for i, c, _ in rows]
    probs_w, fx, fy, f_groups = [], [], [], []
    k = 0
    for (i, _, _), text, has, group in zip(rows, w_text, w_has, groups):
        r = records[i]
        p_w = 0.0
        if has:
            p_w = wfit(wx[k])
            k += 1
        probs_w.append(p_w)
        if r.ps is None:  # the fusion is tuned where pocketsphinx decoded
            continue
        p_s = sfit((ps_score[i],)) if ps_score[i] is not None else 0.0
        s_text = r.ps.text if ps_score[i] is not None else ""
        chosen, x = fused_features(p_s, s_text, p_w, text)
        fx.append(x)
        fy.append(right(r, chosen))
        f_groups.append(group)
    ffit = fit(fx, fy)
    probs_f = [ffit(x) for x in fx]
    labels_w = [right(records[i], t) for (i, _, _), t in zip(rows, w_text)]
    th_w = choose_thresholds(probs_w, labels_w, groups)
    th_f = choose_thresholds(probs_f, fy, f_groups)
    return {
        "whisper": {
            "beam": config.whisper_beam,
            "length_power": power,
            "right_by_power": {str(p): n for p, n in by_power.items()},
        },
        "context": {
            "opening": config.context_opening,
            "word": config.context_word,
            "prompt": config.context_prompt,
            "right_by_weights": {
                f"{'prompt ' if p else ''}{o} {w}": n for (p, o, w), n in by_weights.items()
            },
        },
        "thresholds": {
            "whisper_accept": th_w["accept"],
            "whisper_confirm": th_w["confirm"],
            "fused_accept": th_f["accept"],
            "fused_confirm": th_f["confirm"],
            "whisper_strict": th_w["strict"],
            "fused_strict": th_f["strict"],
        },
        "calibration": {
            "whisper": wfit.as_dict(),
            "pocketsphinx": sfit.as_dict(),
            "fused": ffit.as_dict(),
        },
        "reliability_on_tuning": {
            "whisper": reliability(probs_w, labels_w),
            "fused": reliability(probs_f, fy),
        },
    }


def main(argv=None) -> int:
    from deploy.voices import SPLIT_SEED, split
    from services.asr.config import TUNED_PATH, AsrConfig
    from tests.bench.asr_material import encoded_tuning, meaning, search_all

    ap = argparse.ArgumentParser(prog="python -m tests.bench.tune_asr")
    ap.add_argument("--write", action="store_true", help="write services/asr/tuned.json")
    ap.add_argument(
        "--cache", help="keep the encoded tuning utterances in this file and reuse them"
    )
    ap.add_argument("--powers", action="store_true", help="search the length prior again (POWERS)")
    ap.add_argument(
        "--grid", action="store_true", help="search the weights over OPENING_GRID and WORD_GRID"
    )
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    tuning, _ = split()
    records, encoded, wh = encoded_tuning(args.cache)
    say(f"{len(records)} tuning utterances encoded ({time.perf_counter() - t_start:.0f} s)")
    config = replace(AsrConfig(), context_opening=0.0, context_word=0.0, context_prompt=False)
    right = right_of(meaning())
    keep = [r for r in records if r.kind in ("command", "answer")]
    by_power: dict[float, int] = {}
    by_weights: dict[tuple[bool, float, float], int] = {}
    if args.powers or args.grid:
        for power in POWERS if args.powers else (config.whisper_length_power,):
            c = replace(config, whisper_length_power=power)
            by_power[power] = right_count(wh, records, encoded, c, ("none",))
            say(
                f"  length power {power}: {by_power[power]} right ({time.perf_counter() - t_start:.0f} s)"
            )
        best_power = max(by_power, key=lambda p: (by_power[p], -abs(p - 1.0)))
        config = replace(config, whisper_length_power=best_power)
        # with no weight and no prompt the context changes nothing: as heard alone
        by_weights[False, 0.0, 0.0] = 2 * by_power[best_power]

        def weigh(prompt: bool, opening: float, word: float) -> int:
            if (prompt, opening, word) not in by_weights:
                c = replace(
                    config, context_prompt=prompt, context_opening=opening, context_word=word
                )
                by_weights[prompt, opening, word] = right_count(
                    wh, records, encoded, c, ("dialogue", "against")
                )
                say(
                    f"  prompt {prompt}, weights {opening} {word}: {by_weights[prompt, opening, word]} right"
                )
            return by_weights[prompt, opening, word]

        best_prompt = max((False, True), key=lambda p: (weigh(p, 0.0, 0.0), not p))
        best_opening = max(OPENING_GRID, key=lambda o: (weigh(best_prompt, o, 0.0), -o))
        best_word = max(WORD_GRID, key=lambda w: (weigh(best_prompt, best_opening, w), -w))
        config = replace(
            config,
            context_prompt=best_prompt,
            context_opening=best_opening,
            context_word=best_word,
        )
        for r in records:
            r.whisper = {}
        search_all(wh, records, config, encoded=encoded)
    else:
        # one pass: every utterance in every condition with the one weight tried; with no
        # weight the dialogue's conditions hear as no context does, so that needs no search
        (prompt, opening, word) = WEIGHTS[1]
        tried = replace(config, context_prompt=prompt, context_opening=opening, context_word=word)
        search_all(wh, records, tried, encoded=encoded)
        none = sum(right(r, r.whisper["none"].decoded.text) for r in keep)
        by_power[config.whisper_length_power] = none
        by_weights[WEIGHTS[0]] = 2 * none
        by_weights[WEIGHTS[1]] = sum(
            right(r, r.whisper[c].decoded.text)
            for r in keep
            for c in ("dialogue", "against")
            if c in r.whisper
        ) + sum(
            right(r, r.whisper["none"].decoded.text) for r in keep if "against" not in r.whisper
        )
        say(f"  weights {by_weights} ({time.perf_counter() - t_start:.0f} s)")
        if by_weights[WEIGHTS[1]] > by_weights[WEIGHTS[0]]:
            config = tried
        else:
            from dataclasses import replace as with_

            for r in records:
                for c, h in list(r.whisper.items()):
                    if c != "none":
                        r.whisper[c] = with_(r.whisper["none"], state=h.state)
    out = tune(records, config, by_power, by_weights)
    out = {
        "note": "chosen by tests/bench/tune_asr.py on the tuning half only",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "split_seed": SPLIT_SEED,
        "tuning_speakers": list(tuning.speakers),
        "tuning_voices": [v.label for v in tuning.voices],
        "tuning_sentences": len(tuning.commands) + len(tuning.near) + len(tuning.other),
        "utterances": len(records),
        "seconds": round(time.perf_counter() - t_start),
        **out,
    }
    text = json.dumps(out, indent=1)
    print(text)
    if args.write:
        TUNED_PATH.write_text(text + "\n", encoding="utf-8")
        say(f"written to {TUNED_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
