"""`benchtalk asr --wav FILE [--json]`: recognise one sound file with the asr service's engine
and the language service's grammar for the --scene vocabulary (or a --grammar file), the two
services composed here, without a bus. Prints the text heard (or why nothing was accepted);
with --json one object with exactly the keys text, confidence and accepted. Exit 0 when
accepted, 1 when refused, 2 on bad input (a missing or unreadable file, a bad grammar or
model). --engine whisper|pocketsphinx|fused|vosk picks the recogniser; --json then also gives
engine, confirm (true in the confirmation band: text is the sentence the robot would ask
about) and alternatives (whisper, fused: the best sentences and their scores). The file is heard
as said in --state STATE of the dialogue (the language service's expectation for it:
services/language/expect.py; by default idle, a new command, as the service hears a first
utterance), or with --no-context by its audio alone."""

from __future__ import annotations

import json
from pathlib import Path

from shared.cli import CliError, one_line


def language_grammar(scene_path: str | Path):
    """The language service's speech grammar for a scene's vocabulary, as it publishes it
    (a StartGrammar for the asr core). Raises SceneError, SetupError."""
    from services.asr.resources import StartGrammar
    from services.language.config import LanguageConfig
    from services.language.startup import build_core

    export = build_core(LanguageConfig(scene=Path(scene_path))).speech()
    return StartGrammar(
        export.jsgf, tuple(export.phrases), tuple(export.words), f"language export for {scene_path}"
    )


def state_expectation(state: str, scene_path: str | Path):
    """The language service's expectation in a dialogue state, with the scene's own words."""
    from services.language.expect import expectation, scene_words
    from shared.scene import load_scene

    words = scene_words(load_scene(scene_path).objects, language_grammar(scene_path).vocabulary)
    return expectation(state, words)


def _run(args) -> int:
    from services.asr.__main__ import config_from_args
    from services.asr.config import ConfigError
    from services.asr.engines import EngineError
    from services.asr.node import log_report
    from services.asr.resources import build_core
    from services.language.startup import SetupError
    from shared.audio import AudioError, read_wav
    from shared.scene import SceneError

    try:
        samples = read_wav(args.wav)
        config = config_from_args(args)
        core = build_core(config)
        if core.grammar_version is None:
            grammar = language_grammar(config.scene)
            log_report(
                core.set_grammar(grammar.jsgf, grammar.phrases, grammar.vocabulary, 0),
                grammar.source,
            )
        core.on_expectation(state_expectation(args.state, config.scene))
    except (AudioError, ConfigError, EngineError, SceneError, SetupError, OSError) as exc:
        raise CliError(one_line(str(exc))) from None
    heard = core.decode(samples)
    if args.json:
        print(
            json.dumps(
                {
                    "text": heard.text,
                    "confidence": heard.confidence,
                    "accepted": heard.accepted,
                    "engine": heard.engine,
                    "confirm": heard.confirm,
                    "alternatives": [list(a) for a in heard.alternatives],
                }
            )
        )
    elif heard.accepted:
        print(heard.text)
    elif heard.confirm:
        print(f'(not sure: did you say "{heard.text}"? confidence {heard.confidence:.2f})')
    else:
        why = {
            "no_match": "no sentence of the grammar fits the audio",
            "low_confidence": "the best sentence of the grammar fits the audio poorly",
            "garbage": "the audio fits the garbage model better than the grammar",
            "unknown_word": "the recogniser heard a word outside the grammar",
            "not_in_grammar": "the words heard are not a sentence of the grammar",
        }
        print(
            f"(not accepted: {why.get(heard.reason, heard.reason)}; "
            f"confidence {heard.confidence:.2f})"
        )
    return 0 if heard.accepted else 1


def register(subparsers) -> None:
    from services.asr.__main__ import add_engine_args

    p = subparsers.add_parser(
        "asr", help="recognise a spoken command in a sound file", description=__doc__
    )
    p.add_argument("--wav", required=True, help="a sound file (any rate, mono or stereo)")
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: text, confidence, accepted, engine, confirm, alternatives",
    )
    add_engine_args(p)
    add_state_arg(p, "idle")
    p.add_argument("--log-level", default="WARNING")
    p.set_defaults(func=_run)


def add_state_arg(p, default: str) -> None:
    from services.language.expect import STATES

    p.add_argument(
        "--state",
        default=default,
        choices=STATES,
        help="hear it as said in this state of the dialogue (what the language service "
        f"expects then; default {default}; --no-context: the audio alone)",
    )
