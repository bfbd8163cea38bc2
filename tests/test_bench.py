"""The benchmarks run and leave the tree as it was; the paper-design baseline proves what the
resolver proves. (Benchmarks print figures; these tests check behaviour only.)"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT


def test_one_benchmark_writes_its_table_to_the_given_folder(tmp_path):
    before = subprocess.run(
        ["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True
    ).stdout
    out = tmp_path / "bench"
    done = subprocess.run(
        [sys.executable, "-m", "tests.bench.run", "--only", "spatial", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    table = (out / "table.md").read_text()
    assert "calibration: pure Python 10M additions" in table
    assert table in done.stdout + "\n"
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert {r["benchmark"] for r in rows} == {"spatial"}
    assert all(r["reference"] for r in rows if r["target"] is not None)
    assert any(r["target"] is not None and r["spread"] for r in rows)
    after = subprocess.run(
        ["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True
    ).stdout
    assert after == before


def test_a_target_without_a_reference_is_refused():
    from tests.bench.common import Figure

    with pytest.raises(ValueError):
        Figure("turn", 3.0, "ms", target=5.0)


@pytest.mark.parametrize(
    "text",
    [
        "pick up a yellow object that is behind a red cylindrical object",
        "pick up a blue object that is to the left of a red object",
        "pick up a green object that is not near a blue cubic object",
        "pick up the red cylindrical object",
    ],
)
def test_the_paper_design_finds_what_the_resolver_finds(text):
    from services.language.config import LanguageConfig
    from services.language.core import LanguageCore
    from services.language.grammar import load_grammar
    from services.reasoning.kb import KnowledgeBase
    from services.reasoning.node import BusSpatial, Stamp
    from services.reasoning.prolog import PrologThread
    from services.reasoning.resolve import Context, Resolver
    from services.spatial.config import load_config
    from services.spatial.core import SceneModel
    from shared.messages import Command
    from shared.scene import PAPER_SCENE, load_scene
    from tests.bench.bench_reasoning import DirectSpatial
    from tests.bench.paper_design import PaperDesign

    scene = load_scene(PAPER_SCENE)
    kb = KnowledgeBase(PrologThread.get())
    kb.sync(scene.objects)
    config = load_config()
    model = SceneModel.from_scene(scene, config)
    parsed = LanguageCore(load_grammar(), LanguageConfig(), scene.objects).understand(text)
    assert parsed.ok, parsed.reply
    desc = parsed.command.object
    ours = Resolver(kb, BusSpatial(DirectSpatial(model), Stamp())).resolve(
        Command(verb="pick", object=desc), Context()
    )
    paper = PaperDesign(kb, model, config)
    calls = paper.calls
    assert paper.resolve(desc) == ours.ids
    assert paper.rendered(desc) == ours.goals
    assert (paper.calls > calls) == bool(desc.relations)


def test_the_voice_benchmark_counts_a_put_by_its_target():
    from tests.bench.asr_material import meaning

    of = meaning()
    assert of("put them onto conveyor band") == of("put them on the conveyor band")
    assert of("put it into hole two") == of("put it in hole two")
    assert of("put it in all one") != of("put it in hole one")  # another target
    assert of("it is on the left of me") != of("it is on the left of you")
    assert of("put it in the bin") is None
