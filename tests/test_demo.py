"""Each paper dialogue through the running stack: every service its own process on a real
Zenoh session, the user's lines typed onto the bus (the spoken path: test_voice_e2e)."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deploy import demo, dialogues
from shared.recording import read_recording
from tests.conftest import ROOT


@pytest.mark.integration
@pytest.mark.parametrize("name", [d.name for d in dialogues.load()])
def test_dialogue_through_the_stack(name, tmp_path):
    lines = []
    assert demo.run(tmp_path, text=True, only=[name], echo=lines.append) == 0, "\n".join(lines)
    assert f"{name}: every reply as the paper prints it, every object where it was sent" in lines
    keys = {r.key for r in read_recording(tmp_path / f"{name}.mcap")}
    assert {
        "benchtalk/reasoning/reply",
        "benchtalk/sim/joints",
        "benchtalk/motion/trajectory",
    } <= keys
    assert (tmp_path / "view.rrd").stat().st_size > 0


@pytest.mark.integration
@pytest.mark.parametrize("name", [d.name for d in dialogues.load()])
def test_dialogue_through_the_stack_on_the_perceived_scene(name, tmp_path):
    """`benchtalk demo --perceive`: perception makes the scene, the end is checked on the sim's
    truth, and the recording holds the perceived scene but no camera frame."""
    lines = []
    assert demo.run(tmp_path, text=True, only=[name], echo=lines.append, perceive=True) == 0, (
        "\n".join(lines)
    )
    assert f"{name}: every reply as the paper prints it, every object where it was sent" in lines
    recorded = list(read_recording(tmp_path / f"{name}.mcap"))
    keys = {r.key for r in recorded}
    assert {"benchtalk/sim/truth", "benchtalk/sim/scene", "benchtalk/motion/trajectory"} <= keys
    assert "benchtalk/sim/rgbd" not in keys
    assert {r.msg.header.source for r in recorded if r.key == "benchtalk/sim/scene"} == {
        "perception"
    }


def test_a_confirmation_is_answered_by_the_words_that_carry_the_command():
    same = demo._content
    assert same("Pick up a yellow object.") == same("pick up the yellow object")
    assert same("It is on the left of a cassette.") == same("it is on the left of the cassette")
    assert same("Put it in hole three") != same("put it in hole four")
    assert same("Pick up a yellow object.") != same("pick up a yellow objects")


@pytest.mark.integration
def test_the_second_dialogue_spoken_in_the_demo_voice(tmp_path):
    """`make demo`'s own path: the user's lines spoken by deploy.voices.DEMO_VOICE (a test voice,
    espeak-ng) into the asr service running DEMO_ENGINE; the dialogue that failed while the
    grammar let "an" stand before "yellow" (it was heard "pick up an yellow object")."""
    from deploy.voices import DEMO_ENGINE

    lines: list[str] = []
    assert (
        demo.run(tmp_path, only=["dialogue-2"], echo=lines.append, asr_engine=DEMO_ENGINE) == 0
    ), "\n".join(lines)


def _children(pid: int) -> set[int]:
    """The processes whose parent is `pid` (from /proc)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _running(pid: int) -> bool:
    """Alive and not a zombie (an exited child its new parent has not reaped yet)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return "(gone)"


@pytest.mark.integration
def test_a_terminated_demo_leaves_no_process_behind(tmp_path):
    """SIGTERM to `benchtalk demo` stops the stacks it started (their processes are sessions
    of their own: the signal never reaches them); they were left running."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "deploy.cli", "demo", "--text", "--out", str(tmp_path)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while len(children := _children(proc.pid)) < 5:  # the router, viewer, the services
            assert proc.poll() is None and time.monotonic() < deadline, children
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 128 + signal.SIGTERM
        deadline = time.monotonic() + 30
        while (alive := {p for p in children if _running(p)}) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert alive == set(), [_cmdline(p) for p in alive]
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_read_is_asked_again_until_its_server_answers():
    """deploy.demo.read: a query that comes back with no reply is asked again within its
    timeout (here the server begins to serve after the first asks), and the bus's own
    BusTimeout once the timeout has gone by."""
    import threading

    from deploy.demo import read
    from shared import messages as m
    from shared.bus import BusTimeout, MemoryBus

    asker = MemoryBus("asker")
    server = asker.endpoint("server")
    request = m.SceneRequest(header=asker.header(m.SCENE_GET, 0))
    with pytest.raises(BusTimeout):
        t0 = time.monotonic()
        read(asker, m.SCENE_GET, request, 0.5, again=0.05)
    assert time.monotonic() - t0 >= 0.45
    state = m.SceneState(header=server.header(m.SCENE_GET, 0), scene="paper", objects=())
    later = threading.Timer(0.3, lambda: server.serve(m.SCENE_GET, lambda _r: state))
    later.start()
    try:
        got = read(asker, m.SCENE_GET, request, 5.0, again=0.05)
    finally:
        later.cancel()
    assert got == state
