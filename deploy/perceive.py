"""`benchtalk perceive`: build a scene's cell, let it settle, render its RGB-D camera and print
what perception makes of the frame; with --truth, the matching against the scene file (misses,
phantoms, centre errors, colour and shape right); with --json, the objects in the scene
contract's fields. It lives above the services because it runs the sim's renderer and the
perception core in one process, with no bus.

`benchtalk perceive --suite` runs the measured set of docs/evaluation/perception.md: the paper's scene, 20 seeded
random scenes and 5 dense trays (seeds 100.. kept apart from the seeds the parameters were
tried on, 0..9).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TUNE_SEEDS = range(0, 10)
"""Seeds the perception parameters were tried on (random scenes and trays)."""
REPORT_SEEDS = range(100, 120)
"""Seeds docs/evaluation/perception.md's figures come from."""


def register(sub) -> None:
    p = sub.add_parser(
        "perceive",
        help="what the cell's camera sees of a scene (offline)",
        description="Render the cell's RGB-D camera over a scene and print the "
        "objects perception finds in the frame.",
    )
    p.add_argument(
        "--scene", type=Path, default=None, help="scene file (default: the paper's cell)"
    )
    p.add_argument(
        "--json", action="store_true", help="print the objects as JSON (scene contract fields)"
    )
    p.add_argument(
        "--truth", action="store_true", help="match against the scene file and report errors"
    )
    p.add_argument(
        "--suite",
        choices=("report", "tune"),
        default=None,
        help="measure on the documented set (report: seeds 100..; tune: seeds 0..9)",
    )
    p.add_argument(
        "--png", type=Path, default=None, metavar="OUT.png", help="also write the colour image here"
    )
    p.set_defaults(func=run)


@dataclass
class Camera:
    """A scene's cell with the camera, settled, and a renderer on it."""

    scene: object
    core: object
    renderer: object
    spec: object

    @classmethod
    def build(cls, scene, spec=None):
        from services.sim.render import choose_gl

        backend = choose_gl()
        from services.sim.camera import with_camera
        from services.sim.cell import build_cell
        from services.sim.config import SimConfig
        from services.sim.core import SimCore
        from services.sim.render import CellRenderer
        from shared.bus import Stamper
        from shared.camera import CameraSpec

        spec = spec or CameraSpec()
        cell = with_camera(build_cell(scene), spec)
        core = SimCore(cell, SimConfig(), Stamper("perceive"))
        core.start_outputs()
        return cls(scene, core, CellRenderer(core.model, backend), spec)

    def frame(self):
        from services.perception.core import Frame
        from services.sim.camera import info, render

        rgb, depth = render(self.renderer, self.core.data, self.spec)
        return Frame(rgb=rgb, depth=depth, info=info(self.spec))

    def truth(self):
        return list(self.core.scene_state.objects)

    def close(self):
        self.renderer.close()


def perceive(scene, words=None):
    """(frame, perceived objects, truth objects, render seconds, detect seconds) for one scene."""
    from services.perception.config import PerceptionConfig
    from services.perception.core import Tracker, detect

    cfg = PerceptionConfig()
    namer = cfg.namer(words)
    cam = Camera.build(scene)
    try:
        t0 = time.perf_counter()
        frame = cam.frame()
        t1 = time.perf_counter()
        det = detect(frame, namer, cfg.params)
        t2 = time.perf_counter()
        objects = Tracker(cfg.params).update(det)
        return frame, list(objects), cam.truth(), t1 - t0, t2 - t1
    finally:
        cam.close()


def scene_words(scene) -> list[str]:
    """The colour words a scene's vocabulary knows (its objects' colour properties)."""
    return sorted(
        {str(o.properties["color"]).lower() for o in scene.objects if "color" in o.properties}
    )


def suite(which: str):
    from shared.scene import PAPER_SCENE, load_scene, random_scene, tray_scene

    seeds = list(REPORT_SEEDS if which == "report" else TUNE_SEEDS)
    yield load_scene(PAPER_SCENE)
    for s in seeds[:20]:
        yield random_scene(18, seed=s)
    for s in seeds[:5]:
        yield tray_scene(5, 5, 0.06, 0.04, seed=s, jitter=0.004, turn=0.4)


def report(scene, objects, truth) -> dict:
    from services.perception.measure import match

    parts = match(truth, objects, "manufacturing")
    holes = match(truth, objects, "hole")
    out = {
        "scene": scene.name,
        "parts": len([o for o in truth if o.type == "manufacturing"]),
        "misses": [o.id for o in parts.misses],
        "phantoms": [o.id for o in parts.phantoms],
        "wrong_color": [
            f"{p.truth.id}:{p.seen.properties.get('color')}" for p in parts.wrong("color")
        ],
        "wrong_shape": [
            f"{p.truth.id}:{p.seen.properties.get('shape')}" for p in parts.wrong("shape")
        ],
        "outside": [p.truth.id for p in parts.pairs if not p.within],
        "holes": len([o for o in truth if o.type == "hole"]),
        "hole_misses": [o.id for o in holes.misses],
        "hole_phantoms": [o.id for o in holes.phantoms],
        "hole_wrong_shape": [p.truth.id for p in holes.wrong("shape")],
        "errors": [p.error for p in parts.pairs],
    }
    out["ok"] = parts.ok and holes.ok
    return out


def _fail(message: str) -> int:
    print(f"benchtalk perceive: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from shared.scene import PAPER_SCENE, SceneError, load_scene

    if args.suite:
        return run_suite(args.suite)
    try:
        scene = load_scene(args.scene or PAPER_SCENE)
    except SceneError as exc:
        from shared.cli import one_line

        return _fail(f"the scene does not load: {one_line(str(exc))}")
    frame, objects, truth, t_render, t_detect = perceive(scene)
    if args.png:
        from services.sim.render import png

        args.png.write_bytes(png(frame.rgb))
    if args.json:
        import msgspec

        print(json.dumps([msgspec.to_builtins(o) for o in objects], indent=1))
    else:
        for o in objects:
            props = " ".join(f"{k}={v}" for k, v in o.properties.items())
            print(
                f"{o.id:14s} {o.type:13s} at ({o.position[0]:.3f}, {o.position[1]:.3f}, {o.position[2]:.3f})"
                f" size ({o.size[0]:.3f}, {o.size[1]:.3f}, {o.size[2]:.3f}) yaw {o.yaw:+.2f} {props}"
            )
        print(
            f"render {t_render * 1000:.0f} ms, detect {t_detect * 1000:.0f} ms "
            f"({frame.info.width}x{frame.info.height})",
            file=sys.stderr,
        )
    if args.truth:
        r = report(scene, objects, truth)
        e = np.abs(np.array(r["errors"]).reshape(-1, 3)) * 1000
        print(
            f"{scene.name}: {r['parts'] - len(r['misses'])}/{r['parts']} parts found, "
            f"phantoms {r['phantoms'] or 'none'}, colour wrong {r['wrong_color'] or 'none'}, "
            f"shape wrong {r['wrong_shape'] or 'none'}, outside 5/5/3 mm {r['outside'] or 'none'}; "
            f"holes {r['holes'] - len(r['hole_misses'])}/{r['holes']} found, shape wrong "
            f"{r['hole_wrong_shape'] or 'none'}, phantoms {r['hole_phantoms'] or 'none'}",
            file=sys.stderr,
        )
        if len(e):
            print(
                f"centre error mm max |dx| {e[:, 0].max():.1f} |dy| {e[:, 1].max():.1f} "
                f"|dz| {e[:, 2].max():.1f}",
                file=sys.stderr,
            )
        return 0 if r["ok"] else 1
    return 0


def run_suite(which: str) -> int:
    rows = []
    t_r, t_d = [], []
    for scene in suite(which):
        _, objects, truth, tr, td = perceive(scene)
        r = report(scene, objects, truth)
        rows.append(r)
        t_r.append(tr)
        t_d.append(td)
        bad = {k: v for k, v in r.items() if isinstance(v, list) and v and k != "errors"}
        print(f"{r['scene']:28s} {'ok ' if r['ok'] else 'BAD'} {bad or ''}")
    e = np.abs(np.array([x for r in rows for x in r["errors"]])) * 1000
    xy = np.max(e[:, :2], axis=1)
    parts = sum(r["parts"] for r in rows)
    holes = sum(r["holes"] for r in rows)
    print(
        f"{len(rows)} scenes, {parts} parts, {holes} holes: misses {sum(len(r['misses']) for r in rows)}, "
        f"phantoms {sum(len(r['phantoms']) for r in rows)}, colour wrong "
        f"{sum(len(r['wrong_color']) for r in rows)}, shape wrong {sum(len(r['wrong_shape']) for r in rows)}, "
        f"outside tolerance {sum(len(r['outside']) for r in rows)}; hole misses "
        f"{sum(len(r['hole_misses']) for r in rows)}, hole shape wrong "
        f"{sum(len(r['hole_wrong_shape']) for r in rows)}, hole phantoms {sum(len(r['hole_phantoms']) for r in rows)}"
    )
    print(
        f"centre error mm: xy (larger of |dx|, |dy|) p50 {np.percentile(xy, 50):.2f} p95 "
        f"{np.percentile(xy, 95):.2f} max {xy.max():.2f}; |dz| p50 {np.percentile(e[:, 2], 50):.2f} "
        f"p95 {np.percentile(e[:, 2], 95):.2f} max {e[:, 2].max():.2f}"
    )
    print(
        f"render ms p50 {np.percentile(t_r, 50) * 1000:.0f}, detect ms p50 {np.percentile(t_d, 50) * 1000:.0f} "
        f"p95 {np.percentile(t_d, 95) * 1000:.0f}"
    )
    return 0 if all(r["ok"] for r in rows) else 1
