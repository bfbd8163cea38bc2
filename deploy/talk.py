"""Speaking into the asr service over the bus: a line of text, synthesized (deploy/voices.py Speaker:
TTS, silence around it, a seeded noise floor), cut into AudioChunk messages on AUDIO_IN, and
the Utterance the service answers with. For the spoken demo and the end-to-end tests.

Stamps are given, never read from a clock: chunk k of an utterance stamped T carries
T + k * chunk duration, and the service stamps its Utterance with the final chunk's stamp, so
a run is reproduced bit for bit by a replay. Paced (send_paced, Talker(paced=True)), the audio
goes out as a microphone's would (services/asr/mic.py): 30 ms chunks, each published when its
last sample is due and stamped then.
"""

from __future__ import annotations

import queue
import time

import numpy as np

from deploy.voices import ESPEAK_VOICES, Speaker, Voice
from shared.audio import RATE_HZ, pcm_bytes
from shared.bus import Bus, wall_ns
from shared.messages import AUDIO_IN, UTTERANCE, AudioChunk, Utterance

CHUNK_MS = 100
MIC_CHUNK_MS = 30
"""The microphone's chunk (services/asr/mic.py: FRAME x CHUNK_FRAMES at 16 kHz)."""


def audio_chunks(
    bus: Bus,
    samples: np.ndarray,
    utterance_id: int,
    stamp_ns: int,
    rate_hz: int = RATE_HZ,
    chunk_ms: int = CHUNK_MS,
) -> list[AudioChunk]:
    """One utterance's chunks, ready to publish on AUDIO_IN (headers from `bus`)."""
    step = max(1, rate_hz * chunk_ms // 1000)
    pieces = [samples[i : i + step] for i in range(0, len(samples), step)] or [samples[:0]]
    out = []
    for k, piece in enumerate(pieces):
        stamp = stamp_ns + k * chunk_ms * 1_000_000
        out.append(
            AudioChunk(
                header=bus.header(AUDIO_IN, stamp),
                rate_hz=rate_hz,
                pcm=pcm_bytes(piece),
                utterance_id=utterance_id,
                final=k == len(pieces) - 1,
            )
        )
    return out


def final_stamp(
    samples: np.ndarray, stamp_ns: int, rate_hz: int = RATE_HZ, chunk_ms: int = CHUNK_MS
) -> int:
    """The stamp the service will give the utterance of these samples."""
    step = max(1, rate_hz * chunk_ms // 1000)
    n = max(1, -(-len(samples) // step))
    return stamp_ns + (n - 1) * chunk_ms * 1_000_000


def send(
    bus: Bus, samples: np.ndarray, utterance_id: int, stamp_ns: int, rate_hz: int = RATE_HZ
) -> int:
    """Publish an utterance's audio on AUDIO_IN; returns the stamp its Utterance will have."""
    for chunk in audio_chunks(bus, samples, utterance_id, stamp_ns, rate_hz):
        bus.publish(AUDIO_IN, chunk)
    return final_stamp(samples, stamp_ns, rate_hz)


def send_paced(
    bus: Bus,
    samples: np.ndarray,
    utterance_id: int,
    stamp_ns: int,
    rate_hz: int = RATE_HZ,
    chunk_ms: int = MIC_CHUNK_MS,
    clock=wall_ns,
    sleep=time.sleep,
) -> int:
    """Publish an utterance's audio on AUDIO_IN as it is said, its first sample at `stamp_ns`
    (wall ns; normally now): chunk k when its last sample is due, stamped with that moment.
    Returns the final chunk's stamp (the Utterance's). `clock` and `sleep`: for tests."""
    step = max(1, rate_hz * chunk_ms // 1000)
    n = len(samples)
    starts = range(0, n, step) if n else range(1)
    for i in starts:
        due = stamp_ns + min(i + step, n) * 1_000_000_000 // rate_hz
        wait = (due - clock()) / 1e9
        if wait > 0:
            sleep(wait)  # the audio's own pace: a chunk is not out before it has been said
        bus.publish(
            AUDIO_IN,
            AudioChunk(
                header=bus.header(AUDIO_IN, due),
                rate_hz=rate_hz,
                pcm=pcm_bytes(samples[i : i + step]),
                utterance_id=utterance_id,
                final=i + step >= n,
            ),
        )
    return due


class Talker:
    """Says lines to the asr service on a bus and waits for what it heard.

    talker = Talker(bus)                      # the test's or the demo's own ZenohBus
    heard = talker.say("pick up a yellow object", turn=1, stamp_ns=1_000_000_000)
    heard.accepted, heard.text               # the Utterance the service published

    paced: the audio goes out as it is said (send_paced), from `stamp_ns` or, when that has
    passed, from the moment it is ready; else all at once (send).
    """

    def __init__(
        self,
        bus: Bus,
        voice: Voice = ESPEAK_VOICES[0],
        speaker: Speaker | None = None,
        paced: bool = False,
    ):
        self.bus = bus
        self.paced = paced
        self.voice = voice
        self.speaker = speaker or Speaker()
        self._inbox: queue.Queue = queue.Queue()
        self._handle = bus.subscribe(UTTERANCE, self._inbox.put)

    def render(self, text: str, seed: int = 0) -> np.ndarray:
        return self.speaker.render(text, self.voice, seed)

    def say(
        self, text: str, turn: int, stamp_ns: int, timeout: float = 30.0, seed: int = 0
    ) -> Utterance:
        """Speak `text` as utterance `turn` stamped from `stamp_ns`; return the service's
        Utterance for it. Raises TimeoutError when none comes."""
        return self.say_samples(self.render(text, seed), turn, stamp_ns, timeout)

    def say_samples(
        self, samples: np.ndarray, turn: int, stamp_ns: int, timeout: float = 30.0
    ) -> Utterance:
        if self.paced:
            # said from now, when it was given earlier (the line took time to synthesize)
            stamp_ns = max(stamp_ns, wall_ns())
            expect = send_paced(self.bus, samples, turn, stamp_ns)
        else:
            expect = send(self.bus, samples, turn, stamp_ns)
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no utterance for turn {turn} within {timeout:.0f} s")
            try:
                msg = self._inbox.get(timeout=left)
            except queue.Empty:
                continue
            # stamped with the final chunk's stamp, or an earlier chunk's when the service
            # answered before the end (a spotted "stop", services/asr/spotter.py)
            if msg.turn == turn and stamp_ns <= msg.header.stamp_ns <= expect:
                return msg

    def close(self) -> None:
        self._handle.close()
