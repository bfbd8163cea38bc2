from __future__ import annotations

import logging
import threading
from pathlib import Path

from shared.bus import Bus, Handle
from shared.messages import (
    ALL_KEYS,
    LIVELINESS_PREFIX,
    RECOGNISER,
    UNRECORDED,
    Recogniser,
    schema_name,
    split_cell,
    type_for_key,
)
from shared.recording import McapSink, RecordingError

log = logging.getLogger(__name__)


def scene_metadata(scene: Path, robot: str | None = None) -> dict[str, str]:
    """What a replay needs to rebuild the cell: the scene file's name and its text, and the
    robot (a robot NAME or file, docs/your-robot.md) when it is not the default IRB 140."""
    out = {"scene": str(scene), "scene_yaml": Path(scene).read_text(encoding="utf-8")}
    from shared.robot.spec import DEFAULT_ROBOT

    if robot and robot != DEFAULT_ROBOT:
        out["robot"] = str(robot)
    return out


PACED_METADATA = {
    "pace": "a person's: each line said as a microphone sends it (30 ms chunks, each when "
    "its last sample was due) once the robot's last reply had played out; the sim on the "
    "wall clock (--realtime)"
}
"""In the metadata of a run at a person's pace (recorder --paced: benchtalk demo --paced)."""


def recogniser_metadata(msg: Recogniser) -> dict[str, str]:
    """What the asr service recognised with (its Recogniser message), for the recording's
    metadata: `replay --check` decodes the recorded audio with the same engine."""
    return {"asr_engine": msg.engine, "asr_models": "; ".join(msg.models), "asr_tuned": msg.tuned}


def next_free(path: Path) -> Path:
    """A restarted recorder must not overwrite what it wrote before: recording.mcap, then
    recording.1.mcap, recording.2.mcap, ..."""
    n = 0
    candidate = path
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}.{n}{path.suffix}")
    return candidate


class RecorderNode:
    def __init__(
        self, bus: Bus, out: Path, metadata: dict[str, str] | None = None, images: bool = False
    ):
        self.bus = bus
        self.skip = () if images else UNRECORDED
        self.out = next_free(Path(out))
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.out, "wb")
        self.sink: McapSink | None = McapSink(self._file, metadata)
        self._lock = threading.Lock()
        self._handle: Handle | None = None
        self._noted: dict[str, str] | None = None

    def activate(self) -> None:
        self._handle = self.bus.subscribe_raw(ALL_KEYS, self.on_frame)
        log.info("recording out=%s", self.out)

    def on_frame(self, key: str, schema: str, payload: bytes) -> None:
        # A recorder of one cell sees logical keys; of every cell, wire keys (kept as they are).
        found = split_cell(key)
        logical = found[1] if found is not None else key
        if logical in self.skip:  # not recorded, and not decoded when it says it is the right type
            cls = type_for_key(logical)
            if cls is not None and schema != schema_name(cls):
                self.bus._check(key, cls, schema, payload)  # tells what is wrong with it
            return
        cls = type_for_key(logical)
        if cls is None:
            if not logical.startswith(LIVELINESS_PREFIX + "/"):
                self.bus.bad_frame(key, "no message type is bound to this key")
            return
        msg = self.bus._check(key, cls, schema, payload)
        if msg is None:
            return
        with self._lock:
            if self.sink is None:
                return
            try:
                self.sink.write(key, msg, payload)
            except RecordingError as exc:
                log.warning("not recorded key=%s reason=%s", key, exc)
            if logical == RECOGNISER.key and isinstance(msg, Recogniser):
                noted = recogniser_metadata(msg)
                if noted != self._noted:
                    self._noted = noted
                    self.sink.add_metadata("asr", noted)

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
        with self._lock:
            if self.sink is not None:
                self.sink.close()
                self._file.close()
                log.info("recording closed out=%s messages=%d", self.out, self.sink.count)
                self.sink = None
