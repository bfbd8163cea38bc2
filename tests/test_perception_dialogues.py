"""The paper's three dialogues on the perceived scene (`benchtalk chat --perceive`, in one
process): every service but the sim knows only what the camera shows; the replies are the
paper's and the sim's physical truth (asked on TRUTH_GET, used only to check) ends as the
dialogue says, and the perceived scene agrees with it."""

import pytest

from deploy import dialogues
from deploy.chat import Conversation
from deploy.inproc import build
from shared import messages as m
from services.perception.measure import match


@pytest.mark.parametrize("d", dialogues.load(), ids=lambda d: d.name)
def test_paper_dialogue_on_the_perceived_scene(d):
    stack = build(perceive=True)
    try:
        conv = Conversation(stack.client, live=False)
        replies = [conv.say(t.user) for t in d.turns]
        bus = stack.client
        truth = bus.request(m.TRUTH_GET, m.SceneRequest(header=bus.header(m.TRUTH_GET, 0)), 30)
        seen = bus.request(m.SCENE_GET, m.SceneRequest(header=bus.header(m.SCENE_GET, 0)), 30)
    finally:
        stack.close()
    problems = [p for t, r in zip(d.turns, replies) if (p := dialogues.reply_problem(t, r.text))]
    assert problems == []
    assert replies[-1].kind == "done", replies[-1]
    assert seen.scene == "perceived" and truth.header.source == "sim"
    assert dialogues.end_problems(d, {o.id: o for o in truth.objects}) == []
    parts = match(list(truth.objects), list(seen.objects), "manufacturing")
    assert not parts.misses and not parts.phantoms and all(p.within for p in parts.pairs)
