"""The language core: vocabulary as data, refusals, hostile text, determinism, normalising."""

from __future__ import annotations

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.language.config import LanguageConfig
from services.language.core import LanguageCore
from services.language.grammar import load_grammar
from services.language.lexicon import Lexicon, normalize
from shared.messages import (
    Attribute,
    Header,
    ParsedCommand,
    PropertyWord,
    SceneObject,
    SceneState,
    Utterance,
    Vocabulary,
    decode,
    encode,
)
from shared.scene import PAPER_SCENE, load_scene
from shared.terms import render_value as atom

GRAMMAR = load_grammar()
PAPER = load_scene(PAPER_SCENE).objects
H = Header(stamp_ns=5, seq=0, source="test")


def obj(oid: str, **props) -> SceneObject:
    return SceneObject(
        id=oid,
        type="manufacturing",
        position=(0.5, 0.0, 0.02),
        size=(0.04, 0.04, 0.04),
        properties=props,
    )


def core_with(objects=PAPER, **config) -> LanguageCore:
    return LanguageCore(GRAMMAR, LanguageConfig(**config), objects)


def scene(*objects) -> SceneState:
    return SceneState(header=H, scene="t", objects=tuple(objects))


@pytest.fixture(scope="module")
def paper() -> LanguageCore:
    return core_with()


# ---- vocabulary is data
def test_an_orange_object_in_the_scene_makes_orange_understood():
    core = core_with(())
    before = core.understand("pick up an orange object")
    assert not before.ok and before.reply == "I don't know the word 'orange'."
    assert core.on_scene(scene(obj("O1", color="orange", shape="cubic")))
    after = core.understand("pick up an orange object")
    assert after.ok
    assert after.command.object.attributes == (
        Attribute(key="color", value="orange", word="orange"),
    )
    assert after.goals == "object(X), property(X,color,orange), pickup(X)"
    assert "orange" in core.speech().words and "orange" in core.speech().jsgf


def test_the_same_property_words_leave_the_version_alone():
    core = core_with(())
    assert core.on_scene(scene(obj("A", color="red")))
    version = core.version
    # Another object with words already known, and objects moving, change nothing.
    assert not core.on_scene(scene(obj("A", color="red")))
    assert not core.on_scene(scene(obj("A", color="red"), obj("B", color="red")))
    assert core.version == version
    assert core.on_scene(scene(obj("A", color="blue"))) and core.version == version + 1
    assert core.understand("pick up a red object").error == "unknown_word"


def test_a_boolean_scene_property_is_a_quality_word():
    core = core_with((obj("A", color="red", fragile=True), obj("B", color="blue", fragile=False)))
    u = core.understand("pick up a fragile red object")
    assert u.ok and u.command.object.attributes[0] == Attribute(
        key="fragile", value=True, word="fragile"
    )
    assert u.goals == "object(X), property(X,fragile,true), property(X,color,red), pickup(X)"
    # Known, so "they are fragile" describes the selection rather than declaring a word.
    d = core.understand("they are fragile")
    assert d.ok and d.command.new_properties == ()
    assert d.command.object.attributes[0].key == "fragile"


def test_declared_vocabulary_from_the_knowledge_base():
    core = core_with()
    declare = core.understand("they are fragile")
    assert declare.command.new_properties == ("fragile",) and declare.unknown == ("fragile",)
    assert core.understand("pick up a fragile object").error == "unknown_word"
    vocab = Vocabulary(header=H, version=1, words=(PropertyWord(key="fragile", value=True),))
    assert core.on_vocabulary(vocab)
    assert not core.on_vocabulary(vocab)
    u = core.understand("pick up a fragile object")
    assert u.ok and u.goals == "object(X), property(X,fragile,true), pickup(X)"
    # Declared words come first when a word names two things.
    core2 = core_with((obj("A", finish="glossy"),))
    core2.on_vocabulary(
        Vocabulary(header=H, version=1, words=(PropertyWord(key="coating", value="glossy"),))
    )
    assert core2.understand("pick up a glossy object").command.object.attributes[0].key == "coating"


def test_multiword_values_and_their_spelling():
    core = core_with((obj("A", color="dark_green"), obj("B", color="Red")))
    u = core.understand("pick up a dark green object")
    assert u.ok and u.command.object.attributes == (
        Attribute(key="color", value="dark_green", word="dark green"),
    )
    red = core.understand("pick up a red object")
    assert red.command.object.attributes[0].value == "Red"
    assert red.goals == "object(X), property(X,color,'Red'), pickup(X)"


def test_values_that_use_the_fixed_language_are_left_out():
    core = core_with((obj("A", color="red", state="in stock", place="behind"),))
    assert set(core.lexicon.excluded) == {"in stock", "behind"}
    assert "behind" not in core.lexicon.properties
    u = core.understand("pick up a red object behind the cassette")
    assert u.ok and u.command.object.relations[0].term == "behind"


def test_a_side_word_is_an_adjective_only_when_something_has_that_side():
    assert core_with().understand("put it on the left conveyor band").ok
    u = core_with((obj("A", color="red"),)).understand("put it on the left conveyor band")
    assert not u.ok and u.error == "unsupported"
    assert u.reply.startswith("Nothing here is called left.")


def test_examples_follow_the_vocabulary():
    assert core_with().examples[0] == "pick up a red object"
    assert core_with((obj("A", color="green"),)).examples[0] == "pick up a green object"
    assert core_with((obj("A", color="orange"),)).examples[0] == "pick up an orange object"
    bare = core_with(())
    assert bare.examples[0] == "pick up an object"
    assert (
        bare.understand("pick the").reply
        == "I did not understand 'pick the'. Try: pick up an object."
    )


# ---- replies a person can act on
@pytest.mark.parametrize(
    "text, reply",
    [
        ("pick up a purple object", "I don't know the word 'purple'."),
        ("pick the", "I did not understand 'pick the'. Try: pick up a red object."),
        (
            "pick the red object",
            "I did not understand 'pick the red object'. Try: pick up the red object.",
        ),
        (
            "put it in hole twenty one",
            "I did not understand 'put it in hole twenty one'. Try: put it in hole twenty.",
        ),
        ("execute quickly", "I don't know the word 'quickly'. Try: execute."),
        ("execute now", "I did not understand 'execute now'. Try: execute."),
        ("pick up hole 25", "I can count from one to twenty, not 25."),
    ],
)
def test_replies(paper, text, reply):
    assert paper.understand(text).reply == reply


def test_every_suggestion_is_a_command(paper):
    """The "Try: ..." part of a refusal is itself understood."""
    texts = [
        "pick the",
        "grab the red object",
        "pick up a red object which is",
        "put it on",
        "select all red",
        "move all red objects",
        "a red object",
        "they are fragile heavy",
        "execute execute",
        "pick up the red object and execute",
        "it is left",
    ]
    for text in texts:
        reply = paper.understand(text).reply
        if "Try: " in reply:
            suggestion = reply.split("Try: ", 1)[1].rstrip(".")
            assert paper.understand(suggestion).ok, (text, reply)


def test_refusing_an_utterance_the_recogniser_rejected(paper):
    u = paper.understand("pick up a red object", accepted=False)
    assert not u.ok and u.reply == "I did not catch that." and u.error == "not_caught"


def test_depth_is_bounded_with_a_clear_reply():
    two = "pick up a red object behind a cubic object to the left of the cassette"
    assert core_with(max_depth=2).understand(two).ok
    one = core_with(max_depth=1).understand(two)
    assert not one.ok and one.error == "unsupported" and "too many steps" in one.reply
    assert not core_with(max_depth=1).syntax_accepts(normalize(two))


# ---- hostile input: always exactly one answer, never an exception
@pytest.mark.parametrize(
    "text",
    [
        "x" * 10_000,
        "pick up " * 5000,
        "\x00\x1b[2J\x07",
        "). halt. (",
        "'), halt, ('",
        "assertz(object(evil)).",
        "\ud800",
        "é" * 900,
        "🤖 pick up a red object 🤖",
        "pick up a red object\r\nexecute",
        "\u202e tcejbo der a pu kcip",
        "٣",
        "hole ３",
    ],
)
def test_hostile_text(paper, text):
    msg = paper.parsed(Utterance(header=H, text=text), H)
    assert isinstance(msg, ParsedCommand) and msg.header == H
    if not msg.ok:
        assert msg.reply and msg.error
    back = decode(encode(msg), ParsedCommand)  # always encodable, lone surrogates included
    assert back.reply == msg.reply and back.ok == msg.ok
    assert len(msg.utterance) <= paper.config.max_chars + 3


def test_prolog_syntax_is_only_words(paper):
    u = paper.understand("it is x). abort. (")
    assert not u.ok and u.reply == "I can learn one new word at a time, like: they are fragile."
    u = paper.understand("pick up a red object). abort. (")
    assert not u.ok and u.reply == "I don't know the word 'abort'. Try: pick up a red object."
    u = paper.understand("they are abort")
    assert u.ok and u.command.new_properties == ("abort",)
    assert u.goals == "them(X), assertz(property(X,abort,true))"
    # "halt" is the language's own word for stop: its goal is kb.pl's atom stop, never
    # Prolog's halt/0, whatever punctuation is around it
    u = paper.understand("). halt. (")
    assert u.ok and u.command.verb == "stop" and u.goals == "stop"


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=300))
def test_any_text_gets_one_answer(text):
    core = _shared_core()
    u = core.understand(text)
    assert u.ok or (u.reply and u.error)
    if u.ok:
        assert u.goals and u.command is not None
        msgspec.json.encode(u.command)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.sampled_from(
            sorted(
                {w for p in GRAMMAR.terminals for w in p.split()}
                | {"red", "cubic", "purple", "3", "25"}
            )
        ),
        max_size=25,
    )
)
def test_any_word_salad_gets_one_answer(words):
    u = _shared_core().understand(" ".join(words))
    assert u.ok or (u.reply and u.error)


_CORE: list[LanguageCore] = []


def _shared_core() -> LanguageCore:
    if not _CORE:
        _CORE.append(core_with())
    return _CORE[0]


def test_deterministic():
    texts = [
        "Pick up a red object which is behind a cubic object.",
        "pick the",
        "x" * 5000,
        "they are fragile",
    ]
    a, b = core_with(), core_with()
    for t in texts:
        ua = a.parsed(Utterance(header=H, text=t), H)
        ub = b.parsed(Utterance(header=H, text=t), H)
        assert encode(ua) == encode(ub)
    assert a.speech() == b.speech()


# ---- pieces
@pytest.mark.parametrize(
    "text, words",
    [
        ("Pick UP a Red object!!", ("pick", "up", "a", "red", "object")),
        ("it's behind   it", ("it", "is", "behind", "it")),
        ("They're fragile.", ("they", "are", "fragile")),
        ("hole 3, 2nd", ("hole", "three", "second")),
        ("hole 21", ("hole", "21")),
        ("ＰＩＣＫ\u3000up", ("pick", "up")),
        ("a\x00b\tc", ("a", "b", "c")),
        ("", ()),
    ],
)
def test_normalize(text, words):
    assert normalize(text) == words


def test_atoms():
    assert atom("red") == "red" and atom("Red") == "'Red'" and atom("it's") == "'it\\'s'"
    assert atom(True) == "true" and atom(3) == "3" and atom("dark_green") == "dark_green"
    assert atom("2x") == "'2x'" and atom("") == "''"


def test_lexicon_reads_the_longest_phrase():
    lex = Lexicon.build(GRAMMAR.fixed(), (obj("A", color="dark_green"), obj("B", color="dark")))
    toks = lex.tokens(
        ("the", "dark", "green", "object", "to", "the", "left", "of", "you"), GRAMMAR.terminals
    )
    assert [str(t) for t in toks] == ["the", "dark green", "object", "to the left of", "you"]
    assert [t.start_pos for t in toks] == [0, 1, 3, 4, 8]


@pytest.mark.parametrize(
    "variant, plain",
    [
        ("put it in the third hole", "put it in hole three"),
        ("put it into the first hole", "put it into hole one"),
        ("pick up the yellow one", "pick up the yellow object"),
        ("pick up the red cube", "pick up the red cubic object"),
        ("clear the center on the workbench", "clear the center of the workbench"),
        (
            "put it in the upper left corner on the workbench",
            "put it in the upper left corner of the workbench",
        ),
    ],
)
def test_natural_variants_mean_what_the_plain_sentence_means(paper, variant, plain):
    """Issue 39: 'the third hole' is hole three (a numbered slot's kind with no order said);
    'the yellow one', 'the red cube' (issue 25's noun words) are the objects they describe."""
    v, p = paper.understand(variant), paper.understand(plain)
    assert v.ok and p.ok, (v.reply, p.reply)
    if "cube" in variant:  # the noun word says the part's kind too
        assert "property(X,shape,cubic)" in v.goals and "property(X,color,red)" in v.goals
    else:
        assert v.goals == p.goals


def test_a_regions_surface_said_with_on_is_its_own_but_any_other_surface_is_a_relation(paper):
    """'the center on the workbench' is the workbench's centre (it was a place to find on the
    workbench, and 'put it in the upper left corner on the workbench' found none); anything
    else said after a region is still a relation of its own."""
    for text, kept in [
        ("clear the center not on the workbench", "\\+ (object(Y), property(Y,type,workbench)"),
        ("clear the center on the red workbench", "property(Y,color,red), spatialpos(X,Y,on)"),
        ("clear the center on the cassette", "property(Y,type,cassette), spatialpos(X,Y,on)"),
    ]:
        u = paper.understand(text)
        assert u.ok and kept in u.goals, (text, u.goals)


def test_the_third_hole_from_the_left_is_still_a_ranking(paper):
    u = paper.understand("put it into the third hole from the left")
    assert "ranked(Ys,leftmost,3,Y)" in u.goals
    assert paper.understand("pick up the third object").reply.startswith("Third in which order?")
