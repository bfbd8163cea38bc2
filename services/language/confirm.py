"""'Did you say ...?': the recogniser's confirmation band (services/asr: an Utterance that is
not accepted but carries text is a sentence it is unsure of). The language asks about it and
holds it; the next utterance decides: "yes" makes it the command (nothing of it acts before),
"no" drops it and asks for the command again, anything else drops it and is read as itself.
Typed text (TEXT_IN) is always accepted, so it never asks. Pure: utterances in, what to read
or say out."""

from __future__ import annotations

from dataclasses import dataclass

from shared.messages import Utterance

YES, NO = "yes", "no"
AGAIN = "Please say the command again."


def question(text: str) -> str:
    return f"Did you say: {text}?"


@dataclass(frozen=True)
class Step:
    utterance: Utterance | None
    """What to read now (the held sentence after a yes), or None: say `reply` only."""
    reply: str = ""
    error: str = ""
    """The ParsedCommand's error: not_caught (shared.messages.ParseError) both for the
    question and after a no: the sentence was not caught for sure; the reply says which."""


class Confirmation:
    def __init__(self) -> None:
        self.pending: str | None = None

    def step(self, u: Utterance) -> Step:
        pending, self.pending = self.pending, None
        if not u.accepted and u.text.strip():
            self.pending = " ".join(u.text.split())
            return Step(None, question(self.pending), "not_caught")
        if pending is not None and u.accepted:
            said = " ".join(u.text.lower().split())
            if said == YES:
                return Step(Utterance(header=u.header, text=pending, confidence=u.confidence,
                                      accepted=True, turn=u.turn))
            if said == NO:
                return Step(None, AGAIN, "not_caught")
        return Step(u)
