"""From a parse tree of grammar.lark to the logical form (shared.messages.Command).

A few things the grammar reads but cannot mean are refused here with a reply a person can
act on (`Unsupported`): an ordinal with no order ('the second red object'), two orders at
once, a side adjective no object has, picking up a place or the robot, a description nested
deeper than max_depth, a new property that is not a plain word.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import get_args

import msgspec
from lark import Token, Tree

from services.language.lexicon import NOUN, NUMBER_WORDS, ORDINAL_WORDS, PICK, PROPERTY, Lexicon
from shared.messages import (
    Attribute,
    Command,
    Description,
    Frame,
    Ranking,
    RankOrder,
    RegionName,
    Relation,
    RelationTerm,
)


class Unsupported(Exception):
    """A parse the language cannot mean; `reply` is what the robot says."""

    def __init__(self, reply: str):
        super().__init__(reply)
        self.reply = reply


GENERIC_NOUNS = {"object": False, "objects": True, "one": False, "ones": True}
"""The grammar's own nouns for any object, and whether each is plural; every other noun is the
cell's (Lexicon.nouns)."""
ALL_DETERMINERS = {"all", "all the", "every"}
TERMS: dict[str, RelationTerm] = {
    "behind": "behind",
    "in front of": "in_front_of",
    "to the left of": "left_of",
    "on the left of": "left_of",
    "left of": "left_of",
    "to the right of": "right_of",
    "on the right of": "right_of",
    "right of": "right_of",
    "near": "near",
    "close to": "near",
    "next to": "next_to",
    "beside": "next_to",
    "over": "over",
    "above": "over",
    "on top of": "over",
    "under": "under",
    "below": "under",
    "beneath": "under",
    "in": "in",
    "inside": "in",
    "on": "on",
}
ORDERS: dict[str, RankOrder] = {
    "leftmost": "leftmost",
    "rightmost": "rightmost",
    "frontmost": "frontmost",
    "backmost": "backmost",
    "left": "leftmost",
    "right": "rightmost",
    "front": "frontmost",
    "back": "backmost",
}
CLOSENESS: dict[str, RankOrder] = {
    "closest": "closest",
    "nearest": "closest",
    "farthest": "farthest",
    "furthest": "farthest",
}
DEPTH_WORDS = {
    "upper": "upper",
    "back": "upper",
    "far": "upper",
    "lower": "lower",
    "front": "lower",
    "near": "lower",
}
PREPOSITIONS = {
    "into": "into",
    "in": "in",
    "inside": "in",
    "on": "on",
    "onto": "onto",
    "over": "over",
    "to": "to",
}
REGION_NAMES: dict[str, RegionName] = {name: name for name in get_args(RegionName)}
"""The region a region phrase's words name ('upper' 'left' 'corner': upper_left_corner)."""
NOT_OBJECTS = {"place": "a place", "robot": "myself", "person": "you"}
MAX_NEW_WORD = 30


def _words(node) -> str:
    """The words of a `!` rule (or a token)."""
    if isinstance(node, Token):
        return str(node)
    return " ".join(str(c) for c in node.children if isinstance(c, Token))


def _first_token(node: Tree) -> Token:
    return next(c for c in node.children if isinstance(c, Token))


def _subtrees(node: Tree, name: str) -> list[Tree]:
    return [c for c in node.children if isinstance(c, Tree) and c.data == name]


def _first(node: Tree, name: str) -> Tree | None:
    for c in node.children:
        if isinstance(c, Tree) and c.data == name:
            return c
    return None


def _child(node: Tree, name: str) -> Tree:
    """The subtree grammar.lark always gives this rule."""
    found = _first(node, name)
    if found is None:
        raise LookupError(f"{node.data} without {name}: grammar.lark and semantics.py disagree")
    return found


@dataclass
class Reader:
    """Reads one parse tree. frame: 'person' when the utterance ends 'from my side'."""

    lexicon: Lexicon
    max_depth: int
    frame: Frame = "robot"

    # ---- commands
    def command(self, tree: Tree) -> Command:
        if _first(tree, "frame") is not None:
            self.frame = "person"
        node = next(c for c in tree.children if isinstance(c, Tree) and c.data != "frame")
        return getattr(self, "c_" + node.data)(node)

    def c_act(self, node: Tree) -> Command:
        verb_node = node.children[0]
        verb = "pick up" if _first_token(verb_node).type == PICK else _words(verb_node)
        if node.children[1].data == "deictic":  # "this one": the part pointed at
            if verb == "clear":
                raise Unsupported("I can clear a place of the workbench, not a part pointed at.")
            pointed = Description(noun="pointed")
            return Command(verb="pick" if verb == "pick up" else "select", object=pointed)
        target = self.np(node.children[1])
        if verb == "clear":
            if target.noun in ("robot", "person"):
                raise Unsupported(
                    "I can clear a place or a thing on the bench, like: clear "
                    "the center of the workbench."
                )
            return Command(verb="clear", target=target)
        self.check_object(target, verb)
        return Command(verb="pick" if verb == "pick up" else "select", object=target)

    def c_pick_it(self, node: Tree) -> Command:
        return Command(verb="pick", object=self.pronoun(_child(node, "pronoun")))

    def c_put(self, node: Tree) -> Command:
        theme, target = _child(node, "theme"), _child(node, "target")
        desc, prep = self.target(target)
        return Command(verb="put", object=self.theme(theme), target=desc, preposition=prep)

    def c_apply(self, node: Tree) -> Command:
        return Command(verb="apply")

    def c_execute(self, node: Tree) -> Command:
        return Command(verb="execute")

    def c_cancel(self, node: Tree) -> Command:
        return Command(verb="cancel")

    def c_confirm(self, node: Tree) -> Command:
        return Command(verb="confirm")

    def c_deny(self, node: Tree) -> Command:
        return Command(verb="deny")

    # ---- questions: a description to answer about, never an act
    def c_ask_count(self, node: Tree) -> Command:
        return Command(verb="ask", question="count", object=self.asked(node))

    def c_ask_which(self, node: Tree) -> Command:
        return Command(verb="ask", question="which", object=self.asked(node))

    def c_ask_where(self, node: Tree) -> Command:
        obj = self.np(_child(node, "np"))
        if obj.noun in ("robot", "person", "place"):
            raise Unsupported("I can say where an object is, like: where is the cassette.")
        return Command(verb="ask", question="where", object=obj)

    def c_ask_holding(self, node: Tree) -> Command:
        return Command(verb="ask", question="holding")

    def c_ask_plan(self, node: Tree) -> Command:
        return Command(verb="ask", question="plan")

    def c_ask_see(self, node: Tree) -> Command:
        return Command(verb="ask", question="see", object=Description(quantifier="all"))

    def asked(self, node: Tree) -> Description:
        """The objects a 'how many' / 'which' / 'what is' question is about, all of them: an
        np ('how many red objects'), or a head (or none, after 'what') with the predicates
        of 'is' / 'are' ('which objects are behind the cassette')."""
        np_node = _first(node, "np")
        if np_node is not None:
            desc = self.np(np_node)
        else:
            head = _first(node, "head")
            if head is not None:
                parts, fields = self.head(head)
            else:
                parts, fields = _Parts(), {"noun": "object"}
            for pred in _subtrees(node, "predicate"):
                self.predicate(pred, parts, depth=0)
            desc = parts.description(**fields)
        if desc.noun in NOT_OBJECTS:
            raise Unsupported("I can count and list objects, like: how many red objects are there.")
        if desc.ranking is not None:
            raise Unsupported("Ask for one object with: where is the leftmost red object.")
        return msgspec.structs.replace(desc, quantifier="all")

    # ---- corrections and stopping
    def c_undo(self, node: Tree) -> Command:
        verb = next((c for c in node.children if isinstance(c, Token) and c.type == PICK), None)
        if verb is not None and str(verb) != "take":
            raise Unsupported("To take back the last command, say: undo.")
        return Command(verb="undo")

    def c_other(self, node: Tree) -> Command:
        return Command(verb="other")

    def c_exclude(self, node: Tree) -> Command:
        return Command(verb="exclude")

    def c_stop(self, node: Tree) -> Command:
        return Command(verb="stop")

    def c_resume(self, node: Tree) -> Command:
        return Command(verb="resume")

    def c_move(self, node: Tree) -> Command:
        what, where = node.children
        obj = self.theme(what) if what.data == "theme" else self.np(what)
        self.check_object(obj, "move")
        target = self.np(where)
        self.check_destination(target)
        return Command(verb="move_all", object=obj, target=target, preposition="to")

    def c_declare(self, node: Tree) -> Command:
        subject = _words(node.children[0])
        parts = _Parts()
        new: list[str] = []
        for declared in _subtrees(node, "declared"):
            part = declared.children[0]
            if isinstance(part, Token):  # NEWWORD
                word = str(part)
                if not (word.isascii() and word.isalpha()) or len(word) > MAX_NEW_WORD:
                    raise Unsupported(
                        "I can learn a plain word as a new property, like: they are fragile."
                    )
                if word not in new:
                    new.append(word)
            else:
                self.predicate(part, parts, depth=0)
        obj = parts.description(noun="it" if subject == "it" else "them", quantifier="it")
        return Command(verb="declare", object=obj, new_properties=tuple(new))

    # ---- pieces
    def check_object(self, obj: Description, verb: str) -> None:
        what = NOT_OBJECTS.get(obj.noun)
        if what is not None:
            raise Unsupported(
                f"I can {verb} objects, not {what}. Try: {verb} the object in "
                "the center of the workbench."
            )

    def check_destination(self, target: Description) -> None:
        if target.noun in ("robot", "person"):
            raise Unsupported(
                "I can put things into the cassette or a hole, on a conveyor "
                "band or at a place on the workbench. Try: put it into the "
                "cassette."
            )

    def pronoun(self, node: Tree) -> Description:
        return Description(noun=_words(node), quantifier="it")

    def theme(self, node: Tree) -> Description:
        child = node.children[0]
        if isinstance(child, Tree):  # selection
            return Description(noun="selection", quantifier="it")
        return Description(noun=str(child), quantifier="it")

    def target(self, node: Tree) -> tuple[Description, str | None]:
        first = node.children[0]
        if first.data == "put_prep":
            target = self.np(node.children[1])
            self.check_destination(target)
            return target, PREPOSITIONS[_words(first)]
        if first.data == "here":  # "put it here": a place at the point tapped
            return Description(noun="here"), None
        if first.data == "between":
            relation = self.between(first)
        else:
            relation = self.relation(_words(first), self.np(node.children[1]), negated=False)
        return Description(noun="place", relations=(relation,)), None

    def np(self, node: Tree, depth: int = 0) -> Description:
        """np and ref alike; depth counts the references (ref nodes) down to this one."""
        if node.data == "ref":
            depth += 1
            if depth > self.max_depth:
                raise Unsupported(
                    "That is too many steps in one description. Say the "
                    "first part, then add to it with: it is ..."
                )
        parts, fields = self.head(node.children[0])
        if len(node.children) > 1:
            self.tail(node.children[1], parts, depth)
        self.numbered(parts, fields)
        return parts.description(**fields)

    def numbered(self, parts: _Parts, fields: dict) -> None:
        """'the third hole': with no order said, an ordinal of a numbered slot's kind is its
        number (hole three); 'the third hole from the left' stays a ranking."""
        cell = self.lexicon.cell
        if (
            parts.ordinal is not None
            and parts.ranking is None
            and "number" not in fields
            and cell is not None
            and cell.role(fields.get("noun", "")) == "slot"
        ):
            fields["number"] = parts.ordinal
            parts.ordinal = None

    def head(self, node: Tree) -> tuple[_Parts, dict]:
        parts = _Parts()
        if node.data == "you":
            return parts, {"noun": "robot"}
        if node.data == "me":
            return parts, {"noun": "person"}
        if node.data == "name":
            return self.name(str(node.children[0]), parts)
        det = _first(node, "det")
        det_words = _words(det) if det is not None else ""
        region = _first(node, "region")
        if region is not None:
            parts.relations.append(
                Relation(term="region", region=self.region(region), frame=self.frame)
            )
            return parts, {"noun": "place"}
        noun_node = _child(node, "noun")
        fields, plural = self.noun(noun_node, parts)
        number_node = _first(noun_node, "number")  # "hole three", "hole number three"
        if number_node is not None:
            fields["number"] = NUMBER_WORDS.index(_words(number_node)) + 1
        holder = _first(noun_node, "holder")  # "slot five of the tray"
        if holder is not None:
            of = _Parts()
            of_fields, _ = self.noun(holder, of)
            of.attributes.extend(self.attribute(a) for a in _subtrees(holder, "attribute"))
            fields["of"] = of.description(**of_fields)
        if det_words in ALL_DETERMINERS or (plural and det_words not in ("a", "an")):
            fields["quantifier"] = "all"
        parts.attributes.extend(self.attribute(a) for a in _subtrees(node, "attribute"))
        label = _first(node, "label")  # "the part labelled A3"
        if label is not None:
            parts.attributes.append(self.label(str(label.children[-1])))
        ordinal = _first(node, "ordinal")
        if ordinal is not None:
            parts.ordinal = ORDINAL_WORDS.index(_words(ordinal)) + 1
        superlative = _first(node, "superlative")
        if superlative is not None:
            word = _words(superlative)
            if word in ORDERS:
                parts.rank(Ranking(order=ORDERS[word], frame=self.frame))
            else:  # "the closest object": closest to the robot, or to me 'from my side'
                me = "person" if self.frame == "person" else "robot"
                parts.rank(
                    Ranking(order=CLOSENESS[word], reference=Description(noun=me), frame=self.frame)
                )
        return parts, fields

    def noun(self, node: Tree, parts: _Parts) -> tuple[dict, bool]:
        """The noun of a head (or of a holder): its kind and whether it is plural; a noun word
        that says properties ('cube': shape cubic) adds them to `parts`."""
        token = _first_token(node)
        if token.type != NOUN:
            word = str(token)
            if word == "robot":
                return {"noun": "robot"}, False
            return {"noun": "object"}, GENERIC_NOUNS[word]
        meaning = self.lexicon.nouns[str(token)]
        for key, value in meaning.properties:
            parts.attributes.append(Attribute(key=key, value=value, word=meaning.word))
        return {"noun": meaning.type}, meaning.plural

    def name(self, phrase: str, parts: _Parts) -> tuple[_Parts, dict]:
        """An object said by its name ('G11'), or by a label alone ('A3')."""
        named = self.lexicon.names[phrase]
        if named.ids:
            return parts, {"noun": "object", "name": named.ids[0]}
        parts.attributes.append(self.label(phrase))
        return parts, {"noun": "object"}

    def label(self, phrase: str) -> Attribute:
        named = self.lexicon.names[phrase]
        if not named.labels:
            raise Unsupported(f"Nothing here is labelled {phrase}. Say its name: pick up {phrase}.")
        key, value = named.labels[0]
        return Attribute(key=key, value=value, word=phrase)

    def tail(self, node: Tree, parts: _Parts, depth: int) -> None:
        kids = [c for c in node.children if isinstance(c, Tree)]
        first = kids[0]
        if first.data == "clause":
            kids = kids[1:]
            first = kids[0]
        if first.data == "side_of":
            parts.rank(Ranking(order=ORDERS[_words(first)], frame=self.frame))
        elif first.data == "source":  # "from the tray": in it
            of = _Parts()
            of_fields, _ = self.noun(first, of)
            of.attributes.extend(self.attribute(a) for a in _subtrees(first, "attribute"))
            source = of.description(**of_fields)
            cell = self.lexicon.cell
            term: RelationTerm = (
                "on" if cell is not None and cell.role(source.noun) == "surface" else "in"
            )
            parts.relations.append(Relation(term=term, references=(source,), frame=self.frame))
        elif kids[-1].data == "between":  # [neg] between
            parts.relations.append(self.between(kids[-1], negated=first.data == "neg"))
        elif first.data == "link":
            self.link(first, kids[1], parts, depth)
        elif first.data == "predicate":
            for pred in kids:
                self.predicate(pred, parts, depth)
        else:  # [neg] quality
            parts.attributes.append(self.attribute(kids[-1], negated=first.data == "neg"))

    def predicate(self, node: Tree, parts: _Parts, depth: int) -> None:
        kids = node.children
        if kids[-1].data == "between":
            parts.relations.append(self.between(kids[-1], negated=kids[0].data == "neg"))
        elif kids[-1].data == "quality":
            parts.attributes.append(self.attribute(kids[-1], negated=kids[0].data == "neg"))
        else:
            self.link(kids[0], kids[1], parts, depth)

    def link(self, link: Tree, ref_node: Tree, parts: _Parts, depth: int) -> None:
        negated = _first(link, "neg") is not None
        word = link.children[-1]
        ref = self.np(ref_node, depth)
        if word.data in ("closest", "farthest"):
            parts.rank(Ranking(order=CLOSENESS[word.data], reference=ref, frame=self.frame))
        elif not self.regions_surface(parts, _words(word), ref, negated):
            parts.relations.append(self.relation(_words(word), ref, negated))

    def regions_surface(self, parts: _Parts, words: str, ref: Description, negated: bool) -> bool:
        """ "the center on the workbench": a region's own surface said with "on" (or "in") in
        place of "of" means what "the center of the workbench" means, so it adds no relation
        (a place on the workbench to find, which no place of the scene is)."""
        cell = self.lexicon.cell
        return (
            not negated
            and TERMS[words] in ("on", "in")
            and any(r.term == "region" for r in parts.relations)
            and cell is not None
            and bool(cell.regions(ref.noun))
            and ref == Description(noun=ref.noun)
        )

    def relation(self, words: str, ref: Description, negated: bool) -> Relation:
        term = TERMS[words]
        if (
            term in ("in", "on", "over")
            and ref.noun == "place"
            and len(ref.relations) == 1
            and ref.relations[0].term == "region"
        ):
            # "in the center of the workbench": the region itself, not a place in a place
            return Relation(
                term="region", region=ref.relations[0].region, negated=negated, frame=self.frame
            )
        return Relation(term=term, references=(ref,), negated=negated, frame=self.frame)

    def between(self, node: Tree, negated: bool = False) -> Relation:
        refs = []
        for head in node.children:
            parts, fields = self.head(head)
            refs.append(parts.description(**fields))
        return Relation(term="between", references=tuple(refs), negated=negated, frame=self.frame)

    def attribute(self, node: Tree, negated: bool = False) -> Attribute:
        child = node.children[0]
        if isinstance(child, Token) and child.type == PROPERTY:
            meaning = self.lexicon.properties[str(child)]
        else:
            word = _words(child)
            found = self.lexicon.sides.get(word)
            if found is None:
                raise Unsupported(
                    f"Nothing here is called {word}. Try: the conveyor band on the {word} of you."
                )
            meaning = found
        return Attribute(key=meaning.key, value=meaning.value, negated=negated, word=meaning.word)

    def region(self, node: Tree) -> RegionName:
        bench = _first(node, "of_bench")
        if bench is not None:
            meaning = self.lexicon.nouns[str(bench.children[-1])]
            cell = self.lexicon.cell
            if meaning.plural or cell is None or not cell.regions(meaning.type):
                raise Unsupported(
                    "I know the corners, edges and centre of the workbench, like: the "
                    "upper left corner of the workbench."
                )
        parts = {c.data: _words(c) for c in node.children if isinstance(c, Tree)}
        if "middle" in parts:
            return "center"
        if "edge_word" in parts:
            edge = parts["edge_word"]
            return REGION_NAMES[f"{DEPTH_WORDS.get(edge, edge)}_edge"]
        return REGION_NAMES[f"{DEPTH_WORDS[parts['depth_word']]}_{parts['side']}_corner"]


@dataclass
class _Parts:
    """What a description collects from its head and its tail."""

    attributes: list[Attribute] = field(default_factory=list)
    relations: list[Relation] = field(default_factory=list)
    ranking: Ranking | None = None
    ordinal: int | None = None

    def rank(self, ranking: Ranking) -> None:
        if self.ranking is not None:
            raise Unsupported("Use one order at a time, like: the leftmost red object.")
        self.ranking = ranking

    def description(self, **fields) -> Description:
        ranking = self.ranking
        if self.ordinal is not None:
            if ranking is None:
                word = ORDINAL_WORDS[self.ordinal - 1]
                raise Unsupported(
                    f"{word.capitalize()} in which order? Try: the {word} object from the left."
                )
            ranking = Ranking(
                order=ranking.order,
                ordinal=self.ordinal,
                reference=ranking.reference,
                frame=ranking.frame,
            )
        if ranking is not None and fields.get("quantifier") != "it":
            fields["quantifier"] = "one"
        return Description(
            attributes=tuple(self.attributes),
            relations=tuple(self.relations),
            ranking=ranking,
            **fields,
        )
