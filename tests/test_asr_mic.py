"""The microphone path without a sound card: a PulseAudio daemon of the test's own (its own
runtime folder and socket) with a null sink whose monitor is the default source; ALSA's pulse
plugin gives PortAudio (sounddevice) a "pulse" device on it. A WAV played into the sink
(paplay) is what the microphone hears: `benchtalk listen` prints it, and `benchtalk stack up
--mic pulse` answers it as the paper does."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import soundfile

from deploy.voices import PIPER_VOICES, Speaker
from shared import messages as m
from shared.bus import ZenohBus, zenoh_config
from tests.conftest import ROOT, Inbox, free_port, service_env, wait_alive
from tests.test_stack import Lines

pytestmark = pytest.mark.integration

COMMAND = "pick up a yellow object"
PAPER_REPLY = "I see five objects that fit the description. Which one?"
VOICE = PIPER_VOICES[0]
"""The committed recordings' user (piper joe)."""


def _pactl_ok(server: str) -> bool:
    done = subprocess.run(
        ["pactl", "--server", server, "info"], capture_output=True, text=True, timeout=10
    )
    return done.returncode == 0 and "Default Source: bench.monitor" in done.stdout


@pytest.fixture
def pulse():
    """{PULSE_SERVER: ...} of a PulseAudio daemon started for this test alone (as this user,
    with its own runtime folder), stopped after it."""
    exe = shutil.which("pulseaudio")
    assert exe and shutil.which("paplay"), "PulseAudio is missing: run make setup (deploy/setup.sh)"
    run = Path(tempfile.mkdtemp(prefix="pa-"))  # short: a unix socket's path has a limit
    sock = run / "native"
    config = run / "default.pa"
    config.write_text(
        f"load-module module-native-protocol-unix auth-anonymous=1 socket={sock}\n"
        "load-module module-null-sink sink_name=bench rate=16000 channels=1\n"
        "set-default-sink bench\n"
        "set-default-source bench.monitor\n"
    )
    env = {
        **{k: v for k, v in os.environ.items() if not k.startswith("PULSE_")},
        "XDG_RUNTIME_DIR": str(run),
        "HOME": str(run),
        "PULSE_RUNTIME_PATH": str(run),
    }
    log = open(run / "pulseaudio.log", "wb")
    daemon = subprocess.Popen(
        [
            exe,
            "-n",
            "-F",
            str(config),
            "--daemonize=no",
            "--exit-idle-time=-1",
            "--use-pid-file=no",
            "--disable-shm=yes",
            "--log-target=stderr",
        ],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    server = f"unix:{sock}"
    deadline = time.monotonic() + 30
    while not (sock.exists() and _pactl_ok(server)):
        assert daemon.poll() is None, (run / "pulseaudio.log").read_text()
        assert time.monotonic() < deadline, "PulseAudio did not come up in 30 s"
        time.sleep(0.1)
    try:
        yield {"PULSE_SERVER": server}
    finally:
        daemon.terminate()
        daemon.wait(10)
        log.close()
        shutil.rmtree(run, ignore_errors=True)


def play(wav: Path, env: dict[str, str]) -> None:
    """Into the null sink: what the microphone (its monitor) hears."""
    subprocess.run(["paplay", str(wav)], env={**os.environ, **env}, check=True, timeout=60)


@pytest.fixture
def command_wav(tmp_path) -> Path:
    wav = tmp_path / "command.wav"
    soundfile.write(wav, Speaker().render(COMMAND, VOICE, 0), 16000, subtype="PCM_16")
    return wav


def listen(env: dict[str, str], *args: str) -> tuple[subprocess.Popen, Lines]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "deploy.cli", "listen", "--device", "pulse", *args],
        cwd=ROOT,
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return proc, Lines(proc.stderr)


@pytest.mark.timeout(600)
def test_listen_hears_a_command_said_into_the_microphone(pulse, command_wav):
    proc, err = listen(pulse, "--once", "--seconds", "500", "--json")
    try:
        err.wait(r"listening on pulse", timeout=400)
        play(command_wav, pulse)
        out, _ = proc.communicate(timeout=180)
    finally:
        proc.kill()
    heard = json.loads(out.splitlines()[0])
    assert heard["text"] == COMMAND, "".join(err.lines)
    # accepted (exit 0), or in the band the robot asks about (exit 1): this voice is heard near
    # the accept bar, through the microphone a little under it (0.980 against 0.985 from the
    # file, with the tuning of issue 34)
    assert (heard["accepted"], proc.returncode) in ((True, 0), (False, 1)), heard
    assert heard["accepted"] or heard["confirm"], heard
    assert heard["alternatives"][0][0] == COMMAND
    assert 1.0 < heard["seconds"] < 6.0


@pytest.mark.timeout(600)
def test_listen_says_when_no_speech_was_heard(pulse):
    proc, err = listen(pulse, "--seconds", "2")
    out, _ = proc.communicate(timeout=500)
    assert proc.returncode == 1
    assert "no speech heard in 2 s" in out and "-40 dBFS" in out, out + "".join(err.lines)


def test_listen_names_a_device_that_is_not_there(pulse):
    done = subprocess.run(
        [sys.executable, "-m", "deploy.cli", "listen", "--device", "no-such-card"],
        cwd=ROOT,
        env={**os.environ, **pulse},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2
    assert "benchtalk listen: no input device no-such-card" in done.stderr
    assert "input devices: " in done.stderr and "pulse" in done.stderr
    assert "Traceback" not in done.stderr


def test_the_level_meter_marks_the_threshold():
    from deploy.listen import meter

    quiet, loud = meter(-60.0, -40.0, 14), meter(-10.0, -40.0, 14)
    assert quiet.startswith(" -60.0 dBFS [") and loud.startswith(" -10.0 dBFS [")
    assert quiet.count("|") == 1 and loud.count("|") == 1
    assert quiet.count("#") < loud.count("#")


@pytest.mark.timeout(900)
def test_stack_up_with_a_microphone_answers_a_spoken_command(pulse, command_wav, tmp_path):
    """`benchtalk stack up --mic pulse`: the command said into the microphone gets the paper's
    reply (the Reply the reasoner publishes; tts speaks it into OUT/tts), after at most one
    "Did you say ...?" answered "yes" into the microphone."""
    yes_wav = tmp_path / "yes.wav"
    soundfile.write(yes_wav, Speaker().render("yes", VOICE, 0), 16000, subtype="PCM_16")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    stack = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "deploy.cli",
            "stack",
            "up",
            "--endpoint",
            endpoint,
            "--out",
            str(tmp_path / "out"),
            "--mic",
            "pulse",
            "--only",
            "language,reasoning,spatial,motion,sim,asr",
        ],
        cwd=ROOT,
        env=service_env(endpoint, **pulse),
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    err = Lines(stack.stderr)
    bus = None
    try:
        bus = ZenohBus("test", conf=zenoh_config(connect=(endpoint,)), retry_s=60)
        wait_alive(bus, {"language", "reasoning", "spatial", "motion", "sim", "asr"}, timeout=240)
        log = tmp_path / "out" / "logs" / "asr.log"
        assert "listening device=pulse" in log.read_text(), log.read_text()
        replies = Inbox(bus, m.REPLY)
        heard = Inbox(bus, m.UTTERANCE)
        play(command_wav, pulse)
        utterance = heard.get(timeout=120)
        assert utterance.text == COMMAND, log.read_text()
        assert utterance.context == "idle"
        reply = replies.get(timeout=60)
        if not utterance.accepted:  # asked about (this voice is heard near the accept bar)
            assert reply.text == f"Did you say: {COMMAND}?", log.read_text()
            play(yes_wav, pulse)
            answer = heard.get(timeout=120)
            assert (answer.text, answer.accepted, answer.context) == ("yes", True, "confirm")
            reply = replies.get(timeout=60)
        assert reply.text == PAPER_REPLY
    finally:
        if bus:
            bus.close()
        stack.terminate()
        stack.wait(60)
    assert "stopped service=asr" in "".join(err.lines)
