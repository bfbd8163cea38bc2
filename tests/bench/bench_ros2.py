"""benchtalk on ROS 2 (issue 36): one turn from a ROS 2 node (std_msgs/String on the utterance
topic, timed to the reply on the reply topic, through services/ros2's bridge) as a ratio to
the same turn over Zenoh (deploy.chat's Conversation, the path of `benchtalk chat --connect`).

The stack (`stack up --detach --ros2-bridge`, language, spatial, motion, reasoning and the
bridge) and the timing peer (tests/bench/ros2_peer.py, in .venv-ros2) run in a network
namespace with only loopback, as the tests run ROS 2 (DDS stays inside it), the two paths
interleaved turn by turn. The turn is "Pick up a yellow object." (five candidates), said again
and again. Needs root (the namespace) and .venv-ros2; without them the row says why. No
target: no earlier figure to set one from; p50 and p99 of both paths are information.
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import tempfile
from pathlib import Path

from shared import ros2 as ros
from tests.bench.common import Figure, Timings, p99, ratio_figure
from tests.conftest import ROOT

ROS_PY = ROOT / ".venv-ros2" / "bin" / "python"
ENDPOINT = "tcp/127.0.0.1:7447"


def _env() -> dict[str, str]:
    return {**os.environ, **ros.DISCOVERY, "PYTHONUNBUFFERED": "1"}


def measure(rounds: int = 6, per_round: int = 5) -> Timings:
    if os.geteuid() != 0:
        raise RuntimeError("needs root (a network namespace keeps DDS on loopback)")
    if not ROS_PY.exists():
        raise RuntimeError("no .venv-ros2 (deploy/setup.sh makes it)")
    ns = "btb" + secrets.token_hex(3)
    subprocess.run(["ip", "netns", "add", ns], check=True)
    subprocess.run(["ip", "-n", ns, "link", "set", "lo", "up"], check=True)
    inside = ["ip", "netns", "exec", ns]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "stack"
        cli = [*inside, sys.executable, "-m", "deploy.cli", "stack"]
        try:
            subprocess.run(
                [
                    *cli,
                    "up",
                    "--detach",
                    "--ros2-bridge",
                    "--connect",
                    ENDPOINT,
                    "--out",
                    str(out),
                    "--only",
                    "language,spatial,motion,reasoning,ros2",
                    "--log-level",
                    "WARNING",
                ],
                cwd=ROOT,
                env=_env(),
                check=True,
                capture_output=True,
                timeout=300,
            )
            done = subprocess.run(
                [
                    *inside,
                    str(ROS_PY),
                    "-m",
                    "tests.bench.ros2_peer",
                    ENDPOINT,
                    str(rounds),
                    str(per_round),
                ],
                cwd=ROOT,
                env=_env(),
                capture_output=True,
                text=True,
                timeout=900,
            )
            if done.returncode != 0:
                raise RuntimeError(f"the peer failed: {done.stderr.strip()[-400:]}")
            data = json.loads(done.stdout.strip().splitlines()[-1])
        finally:
            subprocess.run(
                [*cli, "down", "--out", str(out)], cwd=ROOT, env=_env(), capture_output=True
            )
            pids = subprocess.run(
                ["ip", "netns", "pids", ns], capture_output=True, text=True
            ).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except ProcessLookupError:
                    pass
            subprocess.run(["ip", "netns", "del", ns], check=False)
    return Timings(data["calls"], data["rounds"], data["reps"])


def run() -> list[Figure]:
    t = measure()
    zenoh = "the same turn over Zenoh (chat --connect's Conversation), interleaved"
    n = len(t.calls["ros2"])
    return [
        ratio_figure(
            "utterance topic -> reply topic over ROS 2, p50, in turns over Zenoh",
            t,
            "ros2",
            "zenoh",
            reference=zenoh,
            note=f"{n} turns each; ROS 2 {t.median('ros2'):.3g} ms, Zenoh {t.median('zenoh'):.3g} ms",
        ),
        Figure(
            "utterance topic -> reply topic over ROS 2, p99, in turns over Zenoh",
            p99(t.calls["ros2"]) / p99(t.calls["zenoh"]),
            "x",
            reference=zenoh,
            note=f"ROS 2 {t.p99('ros2'):.3g} ms, Zenoh {t.p99('zenoh'):.3g} ms",
        ),
        Figure(
            "a turn over ROS 2, p50", t.median("ros2"), "ms", note=f"p99 {t.p99('ros2'):.3g} ms"
        ),
        Figure(
            "a turn over Zenoh, p50", t.median("zenoh"), "ms", note=f"p99 {t.p99('zenoh'):.3g} ms"
        ),
    ]


if __name__ == "__main__":
    for f in run():
        print(f"{f.name}: {f.measured:.4g} {f.unit} {f.note}")
