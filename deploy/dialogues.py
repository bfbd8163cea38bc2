"""The paper's three dialogues (deploy/dialogues.yaml) and the checks of their outcome: the
replies the paper prints, and where the objects must end. Used by `make demo`, the dialogue
tests and the recordings. deploy/dialogues_paced.yaml (PACED_FILE) holds a dialogue that is
not the paper's and is played only at a person's pace (`benchtalk demo --paced`, `--record`):
"stop" said while the arm moves."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from shared.messages import SceneObject

FILE = Path(__file__).with_name("dialogues.yaml")
PACED_FILE = Path(__file__).with_name("dialogues_paced.yaml")
TOLERANCE = 0.01
"""Metres: an object more than 1 cm from where it was sent has not arrived."""


@dataclass(frozen=True)
class Turn:
    user: str
    robot: str | None
    """The reply word for word; None: any (the checks below may still apply)."""
    while_moving: bool = False
    """Said once a moving step of the execution the turn before started has begun, without
    waiting for that turn's reply (it comes when the execution ends, after this one's)."""
    robot_starts: str | None = None
    """The reply starts so."""
    robot_includes: str | None = None
    """The reply says this somewhere."""


@dataclass(frozen=True)
class Dialogue:
    name: str
    note: str
    turns: tuple[Turn, ...]
    end: tuple[dict, ...]


def scene_of(path: Path = FILE) -> Path:
    """The scene a dialogues file is played in: its `scene`, relative to the file's folder
    (an example's session.yaml: cell.yaml), else to the repository (deploy/dialogues.yaml:
    shared/scenes/paper.yaml)."""
    name = yaml.safe_load(Path(path).read_text())["scene"]
    here = Path(path).parent / name
    return here if here.is_file() else Path(__file__).resolve().parent.parent / name


def load(path: Path = FILE) -> list[Dialogue]:
    data = yaml.safe_load(Path(path).read_text())
    return [
        Dialogue(
            d["name"],
            d.get("note", ""),
            tuple(
                Turn(
                    t["user"],
                    t.get("robot"),
                    bool(t.get("while_moving", False)),
                    t.get("robot_starts"),
                    t.get("robot_includes"),
                )
                for t in d["turns"]
            ),
            tuple(d.get("end", ())),
        )
        for d in data["dialogues"]
    ]


def reply_problem(turn: Turn, said: str) -> str | None:
    if turn.robot is not None and said != turn.robot:
        return f"to {turn.user!r} the paper's robot says {turn.robot!r}, ours said {said!r}"
    if turn.robot_starts is not None and not said.startswith(turn.robot_starts):
        return f"to {turn.user!r} the robot's reply should start {turn.robot_starts!r}: {said!r}"
    if turn.robot_includes is not None and turn.robot_includes not in said:
        return f"to {turn.user!r} the robot's reply should say {turn.robot_includes!r}: {said!r}"
    return None


def _local_xy(obj: SceneObject, point) -> tuple[float, float]:
    dx, dy = point[0] - obj.position[0], point[1] - obj.position[1]
    c, s = math.cos(-obj.yaw), math.sin(-obj.yaw)
    return c * dx - s * dy, s * dx + c * dy


def on_top_of(obj: SceneObject, support: SceneObject) -> bool:
    x, y = _local_xy(support, obj.position)
    inside = abs(x) <= support.size[0] / 2 and abs(y) <= support.size[1] / 2
    rest = support.position[2] + support.size[2] / 2 + obj.size[2] / 2
    return inside and abs(obj.position[2] - rest) <= TOLERANCE


def inside(obj: SceneObject, box: SceneObject) -> bool:
    """Within a container's walls, below its rim (a part dropped into a bin)."""
    x, y = _local_xy(box, obj.position)
    below_rim = obj.position[2] - obj.size[2] / 2 < box.position[2] + box.size[2] / 2
    return abs(x) <= box.size[0] / 2 and abs(y) <= box.size[1] / 2 and below_rim


def in_hole(obj: SceneObject, hole: SceneObject) -> bool:
    x, y = _local_xy(hole, obj.position)
    below_rim = obj.position[2] - obj.size[2] / 2 < hole.position[2] + hole.size[2] / 2
    return math.hypot(x, y) <= TOLERANCE and below_rim


def end_problems(d: Dialogue, objects: dict[str, SceneObject]) -> list[str]:
    """Where the dialogue's objects are not where the dialogue sent them."""
    problems = []
    for rule in d.end:
        if "object" in rule:
            obj = objects.get(rule["object"])
            if obj is None:
                problems.append(f"{rule['object']} is not in the scene")
                continue
            where = rule.get("onto") or rule.get("into") or rule.get("inside")
            target = objects.get(where) if where else None
            if target is None:
                problems.append(f"{where} is not in the scene")
            elif "inside" in rule and not inside(obj, target):
                problems.append(f"{obj.id} is not inside {where}: it is at {_fmt(obj.position)}")
            elif "onto" in rule and not on_top_of(obj, target):
                problems.append(f"{obj.id} is not on {where}: it is at {_fmt(obj.position)}")
            elif "into" in rule and not in_hole(obj, target):
                problems.append(
                    f"{obj.id} is not in {where}: it is at {_fmt(obj.position)}, "
                    f"{where} at {_fmt(target.position)}"
                )
        elif rule.get("in_hole_of_shape"):
            holes = [o for o in objects.values() if o.type == "hole"]
            used: set[str] = set()
            for obj in sorted(objects.values(), key=lambda o: o.id):
                if obj.type != "manufacturing" or obj.properties.get("color") != rule.get("color"):
                    continue
                hole = next((h for h in holes if in_hole(obj, h)), None)
                if hole is None:
                    problems.append(f"{obj.id} is in no hole: it is at {_fmt(obj.position)}")
                elif hole.properties.get("shape") != obj.properties.get("shape"):
                    problems.append(
                        f"{obj.id} ({obj.properties.get('shape')}) is in {hole.id} "
                        f"({hole.properties.get('shape')})"
                    )
                elif hole.id in used:
                    problems.append(f"{hole.id} holds two objects")
                else:
                    used.add(hole.id)
        elif rule.get("some_in_no_hole"):  # an execution stopped before its end
            holes = [o for o in objects.values() if o.type == "hole"]
            of_colour = [
                o
                for o in objects.values()
                if o.type == "manufacturing" and o.properties.get("color") == rule.get("color")
            ]
            if of_colour and all(any(in_hole(o, h) for h in holes) for o in of_colour):
                problems.append(f"every {rule.get('color')} object is in a hole")
    return problems


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ")"
