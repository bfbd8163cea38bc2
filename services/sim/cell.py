"""Scene file and robot file -> MuJoCo cell: the arm (services/sim/arm.py: the IRB 140's
shared/robot/irb140.xml by default, included first so the arm stays the first body) on its
pedestal, the floor, the workbench, the conveyor bands, every box-shaped static
object with its holes cut as real walls, and each manufacturing object as a free body.

Rules kept:
- Any valid scene builds. Unknown colours get a neutral colour, unknown shapes a box, a hole
  whose parent is not a static box object becomes a marker only; each is logged, never fatal.
- Holes are cut out of their parent (a cassette, or the bench or a conveyor): the parent is
  built as boxes around each hole, so a hole is as deep and as wide as the scene says. A
  cylindrical hole is a regular 24-gon whose sides touch the circle of the hole's diameter;
  a cubic hole is the hole's rectangle. A cylinder of diameter d fits a square hole of side
  >= d, so physics alone cannot keep a cylinder out of a square hole of its width: the
  shape check for that direction belongs to the planner (motion's wrong_hole_shape).
- Collision groups: static cell geoms and objects collide with everything; robot links
  collide with the cell and objects but not with each other.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from services.sim.arm import ArmMjcf, arm_mjcf
from shared.colors import object_rgb
from shared.kinds import CONTAINER_WALL
from shared.messages import SceneObject
from shared.robot.spec import RobotSpec, default_robot
from shared.scene import Scene

log = logging.getLogger(__name__)

CIRCLE_SIDES = 24
MIN_BOX = 5e-4
"""Boxes thinner than this (metres) are left out of a decomposition."""
FLOOR_Z = -0.75


def rgba(obj: SceneObject) -> tuple[float, float, float, float]:
    """The object's colour (shared/colors.py): a known colour name, '#rrggbb', or neutral."""
    name = obj.properties.get("color")
    rgb, known = object_rgb(obj.type, name)
    if not known:
        log.warning("unknown colour object=%s color=%r using=neutral", obj.id, name)
    return (*rgb, 1.0)


@dataclass(frozen=True)
class FreeObject:
    """A manufacturing object built as a free body: body, joint and geom are named by its id."""

    id: str
    shape: str  # box | cylinder | sphere
    half: tuple[float, float, float]
    """Half extents of the built geom along its own axes, metres."""


@dataclass(frozen=True)
class Cell:
    """The built cell: MJCF text and the assets it includes, plus what was built from what."""

    scene: Scene
    xml: str
    assets: dict[str, bytes]
    free: tuple[FreeObject, ...]
    holes: dict[str, str] = field(default_factory=dict)
    """hole id -> 'cut' (real walls) or 'marker' (not cut: its parent is not a static box)."""
    notes: tuple[str, ...] = ()
    robot: RobotSpec = field(default_factory=default_robot)
    """The robot file the arm was built from."""
    arm: ArmMjcf | None = None
    """The arm as included: its file, joint, finger and tcp site names."""

    def model(self) -> mujoco.MjModel:
        return mujoco.MjModel.from_xml_string(self.xml, self.assets)


# ---------------------------------------------------------------------------------------------
# Geometry helpers (2D, parent-local)


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def _polygon(shape: str, half: tuple[float, float], yaw: float, centre: np.ndarray) -> np.ndarray:
    """Counter-clockwise vertices of a hole's outline."""
    if shape == "cylindrical":
        r = min(half) / math.cos(math.pi / CIRCLE_SIDES)
        angles = [2 * math.pi * (k + 0.5) / CIRCLE_SIDES for k in range(CIRCLE_SIDES)]
        pts = np.array([[r * math.cos(a), r * math.sin(a)] for a in angles])
    else:
        hx, hy = half
        pts = np.array([[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    return pts @ _rot(yaw).T + centre


def _clip(poly: np.ndarray, n: np.ndarray, offset: float) -> np.ndarray:
    """The part of a convex polygon where n.x >= offset (Sutherland-Hodgman, one plane)."""
    out = []
    count = len(poly)
    for i in range(count):
        a, b = poly[i], poly[(i + 1) % count]
        da, db = n @ a - offset, n @ b - offset
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            out.append(a + (b - a) * (da / (da - db)))
    return np.array(out) if out else np.zeros((0, 2))


def _area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


@dataclass(frozen=True)
class Box2:
    """A box in parent-local coordinates: centre (x, y), half extents (x, y), yaw."""

    cx: float
    cy: float
    hx: float
    hy: float
    yaw: float = 0.0


def _grid_boxes(
    xmin, xmax, ymin, ymax, cutouts: list[tuple[float, float, float, float]]
) -> list[Box2]:
    """The rectangle minus axis-aligned cut-outs, as few axis-aligned boxes (grid cells merged
    along rows, then equal rows merged)."""
    xs = sorted({xmin, xmax, *(min(max(c[i], xmin), xmax) for c in cutouts for i in (0, 1))})
    ys = sorted({ymin, ymax, *(min(max(c[i], ymin), ymax) for c in cutouts for i in (2, 3))})

    def solid(x0, x1, y0, y1) -> bool:
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        return not any(c[0] < mx < c[1] and c[2] < my < c[3] for c in cutouts)

    rows: list[tuple[float, float, list[tuple[float, float]]]] = []
    for y0, y1 in zip(ys, ys[1:]):
        if y1 - y0 < MIN_BOX:
            continue
        spans: list[tuple[float, float]] = []
        for x0, x1 in zip(xs, xs[1:]):
            if x1 - x0 < 1e-12 or not solid(x0, x1, y0, y1):
                continue
            if spans and abs(spans[-1][1] - x0) < 1e-12:
                spans[-1] = (spans[-1][0], x1)
            else:
                spans.append((x0, x1))
        if rows and rows[-1][2] == spans and abs(rows[-1][1] - y0) < 1e-12:
            rows[-1] = (rows[-1][0], y1, spans)
        else:
            rows.append((y0, y1, spans))
    boxes = []
    for y0, y1, spans in rows:
        for x0, x1 in spans:
            if x1 - x0 >= MIN_BOX:
                boxes.append(Box2((x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2))
    return boxes


def _fill_boxes(poly: np.ndarray, aabb: tuple[float, float, float, float]) -> list[Box2]:
    """Boxes covering the hole's bounding box minus the hole's outline: one per outline edge,
    lying entirely on the outer side of that edge, so none intrudes into the hole."""
    x0, x1, y0, y1 = aabb
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    boxes = []
    count = len(poly)
    for i in range(count):
        a, b = poly[i], poly[(i + 1) % count]
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([t[1], -t[0]])  # outward for a counter-clockwise outline
        region = _clip(rect, n, float(n @ a))
        if _area(region) < MIN_BOX * MIN_BOX:
            continue
        ts, ns = region @ t, region @ n
        t0, t1, n0, n1 = ts.min(), ts.max(), float(n @ a), ns.max()
        if n1 - n0 < MIN_BOX or t1 - t0 < MIN_BOX:
            continue
        centre = t * (t0 + t1) / 2 + n * (n0 + n1) / 2
        boxes.append(
            Box2(
                float(centre[0]),
                float(centre[1]),
                (t1 - t0) / 2,
                (n1 - n0) / 2,
                math.atan2(t[1], t[0]),
            )
        )
    return boxes


@dataclass(frozen=True)
class HoleCut:
    id: str
    shape: str
    poly: np.ndarray
    bottom: float
    """Parent-local z of the hole's floor, metres."""


Slab = tuple[Box2, float, float]
"""A box of a solid: its 2D box and its z bottom and top (parent-local, metres)."""


def _solid_with_holes(
    parent: SceneObject, holes: list[SceneObject]
) -> tuple[list[Slab], list[HoleCut]]:
    """Boxes (2D box, z bottom, z top, parent-local) making up `parent` with `holes` cut out."""
    c = np.array(parent.position)
    hx, hy, hz = (v / 2 for v in parent.size)
    to_local = _rot(-parent.yaw)
    cuts: list[HoleCut] = []
    for h in holes:
        centre = to_local @ (np.array(h.position[:2]) - c[:2])
        shape = (
            "cylindrical"
            if str(h.properties.get("shape", "")).lower() == "cylindrical"
            else "cubic"
        )
        poly = _polygon(shape, (h.size[0] / 2, h.size[1] / 2), h.yaw - parent.yaw, centre)
        bottom = max(h.position[2] - h.size[2] / 2 - c[2], -hz)
        if bottom >= hz - MIN_BOX:
            log.warning("hole above its parent hole=%s parent=%s: not cut", h.id, parent.id)
            continue
        cuts.append(HoleCut(h.id, shape, poly, bottom))
    levels = sorted({-hz, hz, *(cut.bottom for cut in cuts)})
    boxes: list[Slab] = []
    for z0, z1 in zip(levels, levels[1:]):
        if z1 - z0 < MIN_BOX:
            continue
        open_here = [cut for cut in cuts if cut.bottom <= z0 + 1e-12]
        aabbs = []
        for cut in open_here:
            aabb = (
                max(cut.poly[:, 0].min(), -hx),
                min(cut.poly[:, 0].max(), hx),
                max(cut.poly[:, 1].min(), -hy),
                min(cut.poly[:, 1].max(), hy),
            )
            aabbs.append(aabb)
        for box in _grid_boxes(-hx, hx, -hy, hy, aabbs):
            boxes.append((box, z0, z1))
        for cut, aabb in zip(open_here, aabbs):
            for box in _fill_boxes(cut.poly, aabb):
                boxes.append((box, z0, z1))
    return boxes, cuts


# ---------------------------------------------------------------------------------------------
# MJCF text


def _f(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _yaw_quat(yaw: float) -> str:
    return _f(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def mj_name(oid: str) -> str:
    """The MuJoCo name of a scene object's body, geom, joint or site. Scene ids are letters,
    digits and underscores, so the '/' keeps them apart from the robot's names (a scene may
    well call an object 'link1' or 'tcp') and from each other's part names."""
    return f"scene/{oid}"


def _name(oid: str, part: int | None = None) -> str:
    return quoteattr(mj_name(oid) if part is None else f"{mj_name(oid)}/{part}")


STATIC = 'contype="1" conaffinity="1"'
VISUAL = 'contype="0" conaffinity="0" group="1"'


def _static_body(obj: SceneObject, holes: list[SceneObject]) -> tuple[list[str], list[HoleCut]]:
    """A static box object (bench, conveyor, cassette) as a body of boxes, holes cut."""
    material = f'rgba="{_f(*rgba(obj))}"'
    lines = [f'<body name={_name(obj.id)} pos="{_f(*obj.position)}" quat="{_yaw_quat(obj.yaw)}">']
    cuts: list[HoleCut] = []
    if holes:
        boxes, cuts = _solid_with_holes(obj, holes)
        for k, (box, z0, z1) in enumerate(boxes):
            centre = (box.cx, box.cy, (z0 + z1) / 2)
            lines.append(
                f'  <geom name={_name(obj.id, k)} type="box" pos="{_f(*centre)}" '
                f'quat="{_yaw_quat(box.yaw)}" size="{_f(box.hx, box.hy, (z1 - z0) / 2)}" '
                f"{material} {STATIC}/>"
            )
        for cut in cuts:
            centre = cut.poly.mean(axis=0)
            lines.append(
                f'  <site name={_name(cut.id)} pos="{_f(centre[0], centre[1], cut.bottom)}" '
                f'size="0.004" rgba="0.2 0.2 0.2 1" group="4"/>'
            )
    else:
        lines.append(
            f'  <geom name={_name(obj.id)} type="box" size="{_f(*(s / 2 for s in obj.size))}" '
            f"{material} {STATIC}/>"
        )
    lines.append("</body>")
    return lines, cuts


def _container_body(obj: SceneObject) -> list[str]:
    """A container (a bin) as a static open box: a floor and four walls, CONTAINER_WALL
    thick, inside its size."""
    material = f'rgba="{_f(*rgba(obj))}"'
    t = CONTAINER_WALL
    hx, hy, hz = (v / 2 for v in obj.size)
    boxes = [
        ((0.0, 0.0, -hz + t / 2), (hx, hy, t / 2)),  # floor
        ((hx - t / 2, 0.0, 0.0), (t / 2, hy, hz)),
        ((-hx + t / 2, 0.0, 0.0), (t / 2, hy, hz)),
        ((0.0, hy - t / 2, 0.0), (hx - t, t / 2, hz)),
        ((0.0, -hy + t / 2, 0.0), (hx - t, t / 2, hz)),
    ]
    lines = [f'<body name={_name(obj.id)} pos="{_f(*obj.position)}" quat="{_yaw_quat(obj.yaw)}">']
    for k, (centre, half) in enumerate(boxes):
        lines.append(
            f'  <geom name={_name(obj.id, k)} type="box" pos="{_f(*centre)}" '
            f'size="{_f(*half)}" {material} {STATIC}/>'
        )
    lines.append("</body>")
    return lines


def _legs(obj: SceneObject, inset: float = 0.04, radius: float = 0.02) -> list[str]:
    """Visual legs from under a static object down to the floor."""
    bottom = obj.position[2] - obj.size[2] / 2
    if bottom - FLOOR_Z < 0.02:
        return []
    half_z = (bottom - FLOOR_Z) / 2
    lines = []
    rot = _rot(obj.yaw)
    for sx in (-1, 1):
        for sy in (-1, 1):
            local = np.array(
                [sx * max(obj.size[0] / 2 - inset, 0.0), sy * max(obj.size[1] / 2 - inset, 0.0)]
            )
            x, y = rot @ local + np.array(obj.position[:2])
            lines.append(
                f'<geom type="box" pos="{_f(x, y, FLOOR_Z + half_z)}" '
                f'size="{_f(radius, radius, half_z)}" material="steel" {VISUAL}/>'
            )
    return lines


def _free_body(obj: SceneObject, density: float) -> tuple[list[str], FreeObject]:
    shape = str(obj.properties.get("shape", "")).strip().lower()
    sx, sy, sz = (v / 2 for v in obj.size)
    if shape == "cylindrical":
        if abs(sx - sy) > 1e-6:
            log.info(
                "elliptic cylinder built round object=%s diameter=%.4f", obj.id, 2 * min(sx, sy)
            )
        r = min(sx, sy)
        geom = f'type="cylinder" size="{_f(r, sz)}"'
        free = FreeObject(obj.id, "cylinder", (r, r, sz))
    elif shape == "spherical":
        r = min(sx, sy, sz)
        geom = f'type="sphere" size="{_f(r)}"'
        free = FreeObject(obj.id, "sphere", (r, r, r))
    else:
        if shape not in ("cubic", ""):
            log.warning("unknown shape object=%s shape=%r built=box", obj.id, shape)
        geom = f'type="box" size="{_f(sx, sy, sz)}"'
        free = FreeObject(obj.id, "box", (sx, sy, sz))
    color = _f(*rgba(obj))
    lines = [
        f'<body name={_name(obj.id)} pos="{_f(*obj.position)}" quat="{_yaw_quat(obj.yaw)}">',
        f"  <freejoint name={_name(obj.id)}/>",
        f'  <geom name={_name(obj.id)} {geom} rgba="{color}" density="{density:.6g}" '
        f'class="object"/>',
        "</body>",
    ]
    return lines, free


def build_cell(
    scene: Scene,
    *,
    density: float = 600.0,
    timestep: float = 0.002,
    robot: RobotSpec | None = None,
    arm: ArmMjcf | None = None,
) -> Cell:
    """The MJCF of the whole cell for `scene` around the robot file's arm (default the IRB
    140; `arm`: its MJCF already made, as a rebuild passes it). Raises nothing for a valid
    scene (a robot file's arm that MuJoCo cannot read raises ValueError)."""
    robot = robot or default_robot()
    arm = arm or arm_mjcf(robot)
    objects = scene.objects
    by_id = {o.id: o for o in objects}
    kinds = scene.cell
    # what stands still and may have slots cut into it: surfaces, holders of slots, fixtures
    static_roles = ("surface", "slots", "fixture")
    holes_of: dict[str, list[SceneObject]] = {}
    hole_kind: dict[str, str] = {}
    notes: list[str] = []
    for o in objects:
        if kinds.role(o.type) != "slot":
            continue
        parent = by_id.get(o.parent) if o.parent else None
        if parent is not None and kinds.role(parent.type) in static_roles:
            holes_of.setdefault(parent.id, []).append(o)
            hole_kind[o.id] = "cut"
        else:
            hole_kind[o.id] = "marker"
            notes.append(
                f"{kinds.noun(o.type)} {o.id} is a marker only: its parent is not a surface, "
                "a holder of slots or a fixture"
            )
            log.warning("slot not cut slot=%s parent=%s", o.id, o.parent)

    world: list[str] = [
        f'<geom name="floor" type="plane" pos="0 0 {FLOOR_Z}" size="2 2 0.1" material="floor" {STATIC}/>',
        _pedestal(robot),
    ]
    free: list[FreeObject] = []
    for o in objects:
        role = kinds.role(o.type)
        if role in static_roles:
            body, cuts = _static_body(o, holes_of.get(o.id, []))
            for cut in cuts:
                hole_kind[cut.id] = "cut"
            for h in holes_of.get(o.id, []):
                if h.id not in {c.id for c in cuts}:
                    hole_kind[h.id] = "marker"
            world += body
            if role != "slots":  # a holder stands on something; a surface on legs
                world += _legs(o)
            if role == "surface" and kinds.kernel(o.type) == "conveyor":
                world += _conveyor_frame(o)
        elif role == "container":
            world += _container_body(o)
        elif role == "part":
            body, f = _free_body(o, density)
            world += body
            free.append(f)
        elif role == "slot" and hole_kind.get(o.id) == "marker":
            world.append(
                f'<site name={_name(o.id)} pos="{_f(*o.position)}" size="0.005" '
                f'rgba="0.1 0.1 0.1 1" group="4"/>'
            )

    xml = f"""<mujoco model={quoteattr("cell " + scene.name)}>
  <include file="{arm.file}"/>
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:.6g}" integrator="implicitfast" cone="elliptic" impratio="10">
    <flag sleep="enable"/>
  </option>
  <size memory="32M"/>
  <visual>
    <global offwidth="1920" offheight="1440" azimuth="-140" elevation="-30"/>
    <quality shadowsize="4096" offsamples="2"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.35 0.35 0.35" specular="0.05 0.05 0.05"/>
    <map znear="0.01" zfar="20" shadowclip="0.8"/>
  </visual>
  <default>
    <default class="object">
      <geom contype="1" conaffinity="1" condim="4" friction="1.0 0.01 0.0005"
            solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.88 0.92" rgb2="0.55 0.6 0.68"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.62 0.62 0.6" rgb2="0.56 0.56 0.54"
             width="512" height="512"/>
    <material name="floor" texture="grid" texrepeat="12 12"/>
    <material name="steel" rgba="0.6 0.62 0.65 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="0.8 -0.6 2.5" dir="-0.3 0.25 -1" directional="true" castshadow="true"
           diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill" pos="-1 1 2" dir="0.4 -0.3 -1" directional="true" castshadow="false"
           diffuse="0.25 0.25 0.25"/>
    <camera name="overview" mode="targetbody" target="overview_target" pos="1.6 -1.15 1.2"
            fovy="45"/>
    <camera name="top" pos="0.42 0 2.0" xyaxes="0 -1 0 1 0 0" fovy="42"/>
    <camera name="front" mode="targetbody" target="overview_target" pos="1.75 0 1.05" fovy="45"/>
    <body name="overview_target" pos="0.3 0 0.22"/>
    {chr(10).join("    " + line for line in world).strip()}
  </worldbody>
</mujoco>
"""
    return Cell(
        scene=scene,
        xml=xml,
        assets=dict(arm.assets),
        free=tuple(free),
        holes=hole_kind,
        notes=tuple(notes),
        robot=robot,
        arm=arm,
    )


def _pedestal(robot: RobotSpec) -> str:
    """The steel column the arm stands on, from the floor up to its base."""
    x, y, z = robot.base_position
    half = (z - FLOOR_Z) / 2
    at = f"0 0 {FLOOR_Z / 2}" if (x, y, z) == (0.0, 0.0, 0.0) else _f(x, y, FLOOR_Z + half)
    return (
        f'<geom name="pedestal" type="box" pos="{at}" size="0.16 0.16 {half:.6g}" '
        f'material="steel" {STATIC}/>'
    )


def _conveyor_frame(o: SceneObject) -> list[str]:
    """Visual side rails along the long sides of a conveyor, at the belt's height."""
    long_x = o.size[0] >= o.size[1]
    length, width = (o.size[0], o.size[1]) if long_x else (o.size[1], o.size[0])
    rot = _rot(o.yaw)
    lines = []
    top = o.position[2] + o.size[2] / 2
    for side in (-1, 1):
        offset = side * (width / 2 + 0.012)
        local = np.array([0.0, offset]) if long_x else np.array([offset, 0.0])
        x, y = rot @ local + np.array(o.position[:2])
        half = (length / 2, 0.01, 0.03) if long_x else (0.01, length / 2, 0.03)
        lines.append(
            f'<geom type="box" pos="{_f(x, y, top - 0.028)}" quat="{_yaw_quat(o.yaw)}" '
            f'size="{_f(*half)}" material="steel" {VISUAL}/>'
        )
    return lines
