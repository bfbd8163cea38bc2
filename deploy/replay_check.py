"""`benchtalk replay FILE --check`: the copper-rs rule for recordings, on any CPU.

Feed only a recording's inputs (what the user said: TEXT_IN utterances or AUDIO_IN audio, the
scene edits people made, each asked again from the request its recorded SceneEditResult holds,
and the scene kept in its metadata) through fresh service nodes, and compare every output message
with the recording, topic by topic, field by field. A mismatch names the topic, the message
index and the field, and says by how much.

What a replay promises (docs/replay.md explains why):
- Everything that is not a float is exact: ids, text, counts, order, booleans, audio bytes,
  stamps and sequence numbers.
- A float agrees within the tolerance of its quantity (TOLERANCES): floats come out of
  numpy, OpenBLAS, Pinocchio and MuJoCo, whose last digits depend on the CPU's SIMD paths and
  the BLAS kernel; the physics amplifies those last digits. A float with no entry of its own
  (spatial scores and kernels, recogniser confidences, ...) may differ by numerical noise
  only (NOISE). Angles about z are compared on the circle.

Exact repeats are dropped on both sides before comparing: a re-send of the last state for
late joiners (the sim's scene and joints, the language's grammar) is the same message again,
header and all, and how many of them a live run sent depends on the wall clock.
"""

from __future__ import annotations

import math
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from shared import messages as m
from shared.bus import MemoryBus, MemoryHub
from shared.recording import RecordingError, read_recording, recording_metadata

INPUTS = (m.TEXT_IN.key, m.AUDIO_IN.key)
VOICE = ("asr", "tts")


@dataclass(frozen=True)
class Tolerance:
    """How far a replayed float may be from the recorded one: |a - b| <= absolute +
    relative * max(|a|, |b|). `angle`: compared on the circle (radians)."""

    absolute: float
    unit: str
    relative: float = 0.0
    angle: bool = False

    def deviation(self, a: float, b: float) -> float:
        d = abs(a - b)
        if self.angle:
            d = abs((a - b + math.pi) % (2 * math.pi) - math.pi)
        return d

    def bar(self, a: float, b: float) -> float:
        return self.absolute + self.relative * max(abs(a), abs(b))


NOISE = Tolerance(1e-12, "", relative=1e-9)
"""Any float without an entry of its own: numerical noise only (the last few of 16 digits).
A changed parameter, even by a part in a million, is caught."""
EXACT = Tolerance(0.0, "")

PLAN_M = Tolerance(1e-5, "m")
"""Planned positions: 10 µm, a third of the IRB 140's position repeatability (0.03 mm). The
planner's IK stops at 1e-7 m, so a Newton loop ending one step earlier on another CPU moves a
point by far less; measured across BLAS kernels: 5e-16 m."""
PLAN_RAD = Tolerance(1e-5, "rad")
"""Planned joint angles: 10 µrad, 5 µm at the TCP at full reach. Measured: 1e-15 rad."""
PLAN_S = Tolerance(1e-6, "s")
"""Trajectory times (s): a microsecond, 2000 times below the sim's 2 ms step. Measured: 6e-15 s."""
PLAN_UNIT = Tolerance(1e-5, "")
"""Orientation quaternions (unit norm). Measured: 1e-16."""
PHYS_M = Tolerance(1e-4, "m")
"""Where the physics put things: 0.1 mm. The contact physics amplifies last-digit
differences in its inputs; measured after the paper's dialogues on four BLAS kernels: at most
2.3e-6 m. 0.1 mm is 40 times that, and 100 times below the 1 cm a placement is judged by."""
PHYS_RAD = Tolerance(1e-4, "rad")
"""Joint angles in the sim: 0.1 mrad (0.05 mm at the TCP at full reach). Measured: 3e-8 rad."""
PHYS_YAW = Tolerance(1e-3, "rad", angle=True)
"""An object's yaw after the physics: 1 mrad (a 4 cm part's corner moves 20 µm). Measured:
8.7e-6 rad."""
PHYS_SPEED = Tolerance(1e-3, "m/s or rad/s")
"""Velocities in the sim. Measured: 1.8e-6."""

ASR_CONFIDENCE = Tolerance(2e-4, "")
"""A recogniser's confidence (a probability, published to 4 decimals): two units of its last
digit. Whisper's encoder and decoder are float32 (CTranslate2 on the CPU's instruction set,
numpy on OpenBLAS's kernel), so another CPU moves a probability in its sixth or seventh digit,
and once in a while that carries the fourth across a rounding edge. Measured on the committed
recordings (tests/test_replay.py's second CPU): docs/evaluation/speech.md."""
ASR_SCORE = Tolerance(2e-3, "")
"""A sentence's score in the n-best list (log probability a token, published to 3 decimals):
two units of its last digit, for the same reason."""

TOLERANCES: dict[tuple[str, str], Tolerance] = {
    ("Utterance", "confidence"): ASR_CONFIDENCE,
    ("Utterance", "alternatives[].score"): ASR_SCORE,
    ("MotionResult", "moves[].position[]"): PLAN_M,
    ("MotionResult", "moves[].orientation[]"): PLAN_UNIT,
    ("MotionResult", "moves[].joints[]"): PLAN_RAD,
    ("MotionResult", "queue[].tcp_path[][]"): PLAN_M,
    ("QueueState", "commands[].tcp_path[][]"): PLAN_M,
    ("Reply", "queue[].tcp_path[][]"): PLAN_M,
    ("Reply", "done[].tcp_path[][]"): PLAN_M,
    ("JointTrajectory", "positions[][]"): PLAN_RAD,
    ("JointTrajectory", "times[]"): PLAN_S,
    ("JointTrajectory", "expect[]"): PLAN_M,
    ("JointTrajectory", "opening"): PLAN_M,
    ("JointState", "positions[]"): PHYS_RAD,
    ("JointState", "velocities[]"): PHYS_SPEED,
    ("JointState", "gripper"): PHYS_M,
    ("JointState", "tcp[]"): PHYS_M,
    ("SceneState", "objects[].position[]"): PHYS_M,
    ("SceneState", "objects[].yaw"): PHYS_YAW,
}
"""(message type, field path with [] for any index) -> its tolerance. Fields not listed: NOISE."""


def tolerance_for(type_name: str, path: str, table: dict | None) -> Tolerance:
    if table is None:
        return EXACT
    return table.get((type_name, _pattern(path)), NOISE)


def _pattern(path: str) -> str:
    out, depth = [], 0
    for ch in path:
        if ch == "[":
            depth += 1
            out.append("[]")
        elif ch == "]":
            depth -= 1
        elif depth == 0:
            out.append(ch)
    return "".join(out)


@dataclass(frozen=True)
class Mismatch:
    topic: str
    index: int
    field: str
    recorded: object
    replayed: object
    by: float | None = None
    """For floats: how far apart, and the tolerance it broke."""
    tolerance: Tolerance | None = None

    def __str__(self) -> str:
        text = (
            f"mismatch on {self.topic} at message {self.index}, field {self.field}: "
            f"recorded {_short(self.recorded)}, replayed {_short(self.replayed)}"
        )
        if self.by is not None and self.tolerance is not None:
            unit = f" {self.tolerance.unit}" if self.tolerance.unit else ""
            bar = self.tolerance.bar(float(self.recorded), float(self.replayed))  # type: ignore[arg-type]  # a field with a tolerance holds a number
            text += f" (off by {self.by:.3g}{unit}; tolerance {bar:.3g}{unit})"
        return text


@dataclass(frozen=True)
class Deviation:
    """The largest difference a comparison accepted for one quantity."""

    type_name: str
    field: str
    by: float
    tolerance: Tolerance
    topic: str
    index: int


@dataclass
class Comparison:
    mismatches: list[Mismatch] = field(default_factory=list)
    accepted: dict[tuple[str, str], Deviation] = field(default_factory=dict)
    """(type, field pattern) -> the largest float difference accepted for it."""
    messages: int = 0

    @property
    def ok(self) -> bool:
        return not self.mismatches

    def largest(self) -> Deviation | None:
        """The accepted deviation closest to its bar."""

        def share(d: Deviation) -> float:
            return d.by / d.tolerance.absolute if d.tolerance.absolute else math.inf

        return max(self.accepted.values(), key=share, default=None)


def _short(v: object, n: int = 120) -> str:
    text = repr(v)
    return text if len(text) <= n else text[: n - 3] + "..."


class _Walk:
    """Walks two decoded messages together; the first difference beyond tolerance stops it."""

    def __init__(
        self,
        type_name: str,
        table: dict | None,
        topic: str,
        index: int,
        accepted: dict[tuple[str, str], Deviation],
    ):
        self.type_name, self.table, self.topic, self.index = type_name, table, topic, index
        self.accepted = accepted

    def diff(self, a, b, path: str = "") -> Mismatch | None:
        if isinstance(a, float) and isinstance(b, float):
            return self._floats(a, b, path)
        if type(a) is not type(b):
            return self._mismatch(path or "(message)", a, b)
        if isinstance(a, dict):
            for k in sorted(set(a) | set(b)):
                sub = f"{path}.{k}".lstrip(".")
                if k not in a or k not in b:
                    return self._mismatch(sub, a.get(k), b.get(k))
                d = self.diff(a[k], b[k], sub)
                if d:
                    return d
            return None
        if isinstance(a, (list, tuple)):
            if len(a) != len(b):
                return self._mismatch(f"{path} (length)", len(a), len(b))
            for i, (x, y) in enumerate(zip(a, b)):
                d = self.diff(x, y, f"{path}[{i}]")
                if d:
                    return d
            return None
        return None if a == b else self._mismatch(path or "(message)", a, b)

    def _floats(self, a: float, b: float, path: str) -> Mismatch | None:
        if a == b or (math.isnan(a) and math.isnan(b)):
            return None
        tol = tolerance_for(self.type_name, path, self.table)
        by = tol.deviation(a, b)
        if not by <= tol.bar(a, b):
            return Mismatch(self.topic, self.index, path, a, b, by, tol)
        key = (self.type_name, _pattern(path))
        known = self.accepted.get(key)
        if known is None or by > known.by:
            self.accepted[key] = Deviation(
                self.type_name, _pattern(path), by, tol, self.topic, self.index
            )
        return None

    def _mismatch(self, path: str, a, b) -> Mismatch:
        return Mismatch(self.topic, self.index, path, a, b)


def dedupe(frames: list[bytes]) -> list[bytes]:
    out: list[bytes] = []
    for f in frames:
        if not out or out[-1] != f:
            out.append(f)
    return out


def compare(
    recorded: dict[str, list[bytes]],
    replayed: dict[str, list[bytes]],
    tolerances: dict | None = TOLERANCES,
) -> Comparison:
    """Every topic's outputs, message by message: the first mismatch of each topic, and the
    largest float difference accepted per quantity. `tolerances=None`: every float exact."""
    result = Comparison()
    for topic in sorted(set(recorded) | set(replayed)):
        cls = m.type_for_key(topic)
        a, b = dedupe(recorded.get(topic, [])), dedupe(replayed.get(topic, []))
        result.messages += len(a)
        for i in range(max(len(a), len(b))):
            if i >= len(a) or i >= len(b):
                result.mismatches.append(
                    Mismatch(
                        topic,
                        i,
                        "(message)",
                        "absent" if i >= len(a) else "present",
                        "absent" if i >= len(b) else "present",
                    )
                )
                break
            if a[i] == b[i]:
                continue
            if cls is None:  # a key of no message type: its frames are compared as bytes
                result.mismatches.append(Mismatch(topic, i, "(frame)", a[i], b[i]))
                break
            ra = msgspec.to_builtins(m.decode(a[i], cls))
            rb = msgspec.to_builtins(m.decode(b[i], cls))
            diff = _Walk(cls.__name__, tolerances, topic, i, result.accepted).diff(ra, rb)
            if diff:
                result.mismatches.append(diff)
                break
    return result


def voiced_services(records) -> tuple[str, ...]:
    """The services a recording's outputs came from, in the in-process stack's order, the asr
    first: it then hears what the language service publishes as it starts (its grammar and
    its first expectation) as it did live, where a late joiner gets both again."""
    from deploy.inproc import SERVICES

    sources = {r.msg.header.source for r in records}
    order = ("asr", *SERVICES, *(v for v in VOICE if v != "asr"))
    return tuple(s for s in order if s in sources)


RECORDED_BEFORE_ENGINES = "pocketsphinx"
"""The recogniser of a spoken recording whose metadata names none: recordings made before they
named their engine were all made with pocketsphinx."""


def asr_engine(meta: dict[str, str]) -> str:
    """The engine a recording's audio was recognised with (its metadata, `asr_engine`)."""
    return meta.get("asr_engine") or RECORDED_BEFORE_ENGINES


def feed(
    records,
    scene_yaml: str,
    hub: MemoryHub,
    built=lambda: None,
    engine: str | None = None,
    robot: str | None = None,
) -> None:
    """Fresh nodes of the recording's services on `hub`, the recording's inputs published in
    order, the stack closed once they are handled; `built()` is called between start-up and
    the first input (the benchmark times the two apart). engine: the asr's recogniser, as
    the recording names it (asr_engine); robot: the recording's arm (its metadata's; None:
    the IRB 140)."""
    from deploy.inproc import build

    services = voiced_services(records)
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "scene.yaml"
        scene.write_text(scene_yaml)
        stack = build(
            scene,
            sim="sim" in services,
            services=services,
            hub=hub,
            client="replay",
            rapid_out=Path(tmp) / "rapid",
            robot=robot,
            asr_engine=engine if "asr" in services else None,
        )
        sim = stack.nodes.get("sim")
        clock = sim_clock(records)
        if sim is not None:
            sim.drive(clock.halted)  # type: ignore[attr-defined]  # the stack's sim is a SimNode
        built()
        try:
            for r in records:
                edit = (
                    r.key == m.SCENE_EDITED.key and r.msg.request is not None and "sim" in services
                )
                if sim is not None and (r.key in INPUTS or edit):
                    sim.run_to(clock.joints_before[r.index])  # type: ignore[attr-defined]
                if r.key in INPUTS:
                    stack.client.publish_raw(r.key, r.payload, m.schema_name(type(r.msg)))
                elif edit:
                    stack.client.request(m.SCENE_EDIT, r.msg.request)  # a live cell's, again
            if sim is not None:
                sim.run_to(None)  # type: ignore[attr-defined]
        finally:
            stack.close()


@dataclass(frozen=True)
class SimClock:
    """The sim's progress as a recording saw it, for the replay to run the physics on.

    joints_before: for each record (by index), the sequence number of the last joint state the
      sim had sent before it (-1: none yet): an input is replayed once the sim has run that
      far, so a word said while the arm moved is heard while it moves.
    halted: (command_id, step) -> the stamps of the sim's halted events for that step, in
      order: where each halt took hold."""

    joints_before: list[int]
    halted: dict[tuple[str, int], list[int]]


def sim_clock(records) -> SimClock:
    before: list[int] = []
    halted: dict[tuple[str, int], list[int]] = {}
    seq = -1
    for r in records:
        before.append(seq)
        source = r.msg.header.source
        if r.key == m.JOINTS.key and source == "sim":
            seq = max(seq, r.msg.header.seq)
        elif r.key == m.SIM_EVENT.key and source == "sim" and r.msg.status == "halted":
            halted.setdefault((r.msg.command_id, r.msg.step), []).append(r.msg.header.stamp_ns)
    return SimClock(before, halted)


def replay(path: Path, built=lambda: None) -> tuple[dict[str, list[bytes]], dict[str, list[bytes]]]:
    """(recorded outputs, replayed outputs) by topic; `built()` is called between the start-up
    and the first input (the benchmark times the parts apart)."""
    records = list(read_recording(path))
    meta = recording_metadata(path)
    if "scene_yaml" not in meta:
        raise RecordingError("the recording holds no scene (recorded without --scene)")
    recorded: dict[str, list[bytes]] = {}
    for r in records:
        if r.key not in INPUTS:
            recorded.setdefault(r.key, []).append(r.payload)
    hub = MemoryHub()
    replayed: dict[str, list[bytes]] = {}
    tap = MemoryBus("replay-check", hub)

    def on_frame(key: str, _schema: str, payload: bytes) -> None:
        if key not in INPUTS:  # compared as recorded: JSON (audio comes as MessagePack)
            cls = m.type_for_key(key)
            replayed.setdefault(key, []).append(m.as_json(payload, cls) if cls else payload)

    tap.subscribe_raw(m.ALL_KEYS, on_frame)
    feed(records, meta["scene_yaml"], hub, built, engine=asr_engine(meta), robot=meta.get("robot"))
    for frames in (recorded, replayed):
        frames[m.RAPID.key] = [_rapid_file_name(f) for f in frames.get(m.RAPID.key, [])]
    return recorded, replayed


def _rapid_file_name(frame: bytes) -> bytes:
    """A RAPID module's `path` names the folder it was written to, which is the run's own:
    compared by file name only (the one field not compared whole)."""
    msg = m.decode(frame, m.RapidModule)
    return m.encode(msgspec.structs.replace(msg, path=Path(msg.path).name if msg.path else ""))


def describe(d: Deviation) -> str:
    unit = f" {d.tolerance.unit}" if d.tolerance.unit else ""
    return (
        f"{d.type_name}.{d.field} off by {d.by:.3g}{unit} "
        f"(tolerance {d.tolerance.absolute:.3g}{unit}; {d.topic} message {d.index})"
    )


def check_recording(
    path: Path, verbose: bool = True, exact: bool = False, as_json: bool = False
) -> int:
    """Replay one recording and compare: 0 when it matches, 1 on a mismatch, 2 when it is no
    recording. as_json: one JSON object (file, ok, messages, topics, mismatches, largest)."""
    try:
        recorded, replayed = replay(path)
    except (RecordingError, ValueError) as exc:
        print(f"{path}: cannot check: {exc}", file=sys.stderr)
        return 2
    result = compare(recorded, replayed, None if exact else TOLERANCES)
    largest = result.largest() if result.ok else None
    if as_json:
        import json

        print(
            json.dumps(
                {
                    "file": str(path),
                    "ok": result.ok,
                    "messages": result.messages,
                    "topics": len(recorded),
                    "mismatches": [str(p) for p in result.mismatches],
                    "largest": describe(largest) if largest is not None else None,
                }
            )
        )
        return 0 if result.ok else 1
    for p in result.mismatches:
        print(f"{path}: {p}")
    if result.ok and verbose:
        how = (
            "every float bit for bit"
            if largest is None
            else f"largest float deviation accepted: {describe(largest)}"
        )
        meta = recording_metadata(path)
        heard = (
            f"; its audio decoded by {asr_engine(meta)}, as the recording names"
            if m.AUDIO_IN.key in recorded or any(k == m.UTTERANCE.key for k in recorded)
            else ""
        )
        print(
            f"{path}: replay matches the recording: {result.messages} output messages on "
            f"{len(recorded)} topics; {how}{heard}"
        )
    return 0 if result.ok else 1


@dataclass(frozen=True)
class StopHeard:
    """A halt caused by a spoken word while the arm moved, on the replay's clock (sim time)."""

    turn: int
    word: str
    latency_s: float
    """From the end of the word (its last sample above a tenth of the peak) to the halted
    event: the chunk holding that sample is replayed when the sim has sent the joint state
    the recording shows before it, so the word ends (chunk's end - word's end) before that
    joint state's stamp."""
    at_s: float
    """How far into its step the arm was halted."""


def stops_heard(records) -> list[StopHeard]:
    """Each utterance of a recording's audio after which the sim halted a step: its word's end
    to the halted event, on the replay's clock (SimClock). The same on the recording (its
    stamps) and, when the replay matches, on the replay."""
    import numpy as np

    from shared.audio import RATE_HZ, word_end

    records = list(records)
    clock = sim_clock(records)
    stamp_of = {
        r.msg.header.seq: r.msg.header.stamp_ns
        for r in records
        if r.key == m.JOINTS.key and r.msg.header.source == "sim"
    }
    chunks: dict[int, list] = {}
    for r in records:
        if r.key == m.AUDIO_IN.key:
            chunks.setdefault(r.msg.utterance_id, []).append(r)
    heard: dict[int, set[str]] = {}  # turn -> the words accepted in it (the spotter's too)
    for r in records:
        if r.key == m.UTTERANCE.key and r.msg.accepted:
            heard.setdefault(r.msg.turn, set()).add(r.msg.text)
    out: list[StopHeard] = []
    for uid, rs in chunks.items():
        pcm = [np.frombuffer(r.msg.pcm, dtype="<i2") for r in rs]
        end = word_end(np.concatenate(pcm))
        lengths = np.cumsum([len(p) for p in pcm]) / RATE_HZ
        k = int(np.searchsorted(lengths, end - 1e-9))  # the chunk the word ends in
        seq = clock.joints_before[rs[k].index]
        if seq < 0:
            continue
        word_ns = stamp_of[seq] - int(round((lengths[k] - end) * 1e9))
        after = next(
            (
                r.msg
                for r in records[rs[k].index :]
                if r.key == m.SIM_EVENT.key and r.msg.status == "halted"
            ),
            None,
        )
        words = heard.get(uid, set()) & {"stop", "halt"}
        if after is None or after.header.stamp_ns < word_ns or not words:
            continue
        out.append(StopHeard(uid, min(words), (after.header.stamp_ns - word_ns) / 1e9, after.at_s))
    return out
