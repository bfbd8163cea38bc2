"""`benchtalk stack up`: the router and every service of deploy/stack.yaml as their own
processes, supervised. A service that exits is restarted (with a log line and a growing
back-off); SIGTERM or Ctrl-C stops every service, then the router, and exits 0.

`benchtalk stack compose` prints compose.yaml from the same file, so the two never differ.
`benchtalk stack up --access` runs it under access control (deploy/access.py) with fresh
passwords for this run; `benchtalk stack compose --secure` prints deploy/compose.secure.yaml,
the same stack with mutual TLS and access control.
`benchtalk run NAME [ARGS...]` runs one service in the foreground; `benchtalk run` lists them.

From another terminal: `stack up` writes OUT/stack.json (the supervisor's pid, the router, each
service's pid and log) and keeps it current; `stack status` reads it and asks the bus which
services hold their liveliness token, `stack down` stops the supervisor (which stops every
service, then the router) and then ends whatever of its processes is left, `stack logs
[SERVICE]` prints the logs in OUT/logs. `stack up --detach` runs the supervisor in the
background (its own log: OUT/logs/stack.log) and returns once every service is alive.
`--connect ENDPOINT` is the router every service uses; a router this stack starts listens there.

Cells: `benchtalk stack up --cell NAME --scene FILE` runs one cell's services (every key under
benchtalk/NAME/, shared/messages.py) against a router that may serve other cells already:
`--router` starts one, `--no-router` does not, and by default one is started unless something
already listens on the endpoint. A named cell's state, logs, recording and other output are its
own, in OUT/NAME/; the default cell's are in OUT/ as they always were. `--access --cells a,b` makes the router's rules and passwords for those cells; a
cell joining that router takes its passwords with `--credentials FILE`.

Services with state (reasoning, motion, sim) save it in OUT/state after every change; a
service the supervisor restarts takes it back and goes on. `stack up` removes what a previous
stack left there first, unless `--resume`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from deploy.images import image_of
from shared.bus import ACCESS_ENV, CELL_ENV, TLS_ENV
from shared.cli import (
    EXIT_OK,
    EXIT_REFUSED,
    EXIT_UNREACHABLE,
    CliError,
    Unreachable,
    add_connect,
    add_json,
    check_endpoint,
    connect,
    one_line,
    probe,
    require_router,
)
from shared.messages import DEFAULT_CELL, check_cell
from shared.robot.spec import DEFAULT_ROBOT
from shared.ros2 import DISCOVERY
from shared.scene import PAPER_SCENE

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parent.parent
STACK_FILE = Path(__file__).with_name("stack.yaml")
COMPOSE_FILE = ROOT / "compose.yaml"
COMPOSE_ENDPOINT = "tcp/router:7447"
SECURE_COMPOSE_FILE = Path(__file__).with_name("compose.secure.yaml")
SECURE_COMPOSE_ENDPOINT = "tls/router:7447"
SECRETS_MOUNT = "/run/benchtalk"
ROUTER = "router"


@dataclass(frozen=True)
class ServiceSpec:
    name: str
    args: tuple[str, ...] = ()
    container_args: tuple[str, ...] = ()
    """Added in compose.yaml only (the viewer serving the web page from a container)."""
    ports: tuple[int, ...] = ()
    """Published by compose.yaml on the host's 127.0.0.1 only."""
    python: str = ""
    """The interpreter ('' this one's): the ROS 2 processes run in .venv-ros2's."""
    module: str = ""
    """The module run ('' services.NAME)."""
    bus: bool = True
    """On the bus (--connect, a liveliness token); False: the sim as a ROS 2 robot."""

    def argv(self, values: dict[str, str]) -> list[str]:
        if self.module or self.python:
            values = {"state": str(Path(values["out"]) / "state"), "robot": DEFAULT_ROBOT, **values}
            connect = ["--connect", values["endpoint"]] if self.bus else []
            return [
                self.python or sys.executable,
                "-m",
                self.module or f"services.{self.name}",
                *connect,
                *(a.format(**values) for a in self.args),
            ]
        if self.name == ROUTER:
            access = [
                a for k in ("access", "credentials") if values.get(k) for a in (f"--{k}", values[k])
            ]
            return [sys.executable, "-m", "deploy.router", "--listen", values["endpoint"], *access]
        values = {
            "state": str(Path(values["out"]) / "state"),
            "robot": DEFAULT_ROBOT,
            "station_port": "0",  # any free port: a stack of the demo, soak or a test
            **values,
        }
        return [
            sys.executable,
            "-m",
            f"services.{self.name}",
            "--connect",
            values["endpoint"],
            *(a.format(**values) for a in self.args),
        ]


def load_cells(path: Path = STACK_FILE) -> dict[str, str]:
    """The plant's cells: name -> scene file (relative to the repository), in file order."""
    data = yaml.safe_load(path.read_text())
    cells = data.get("cells") or {DEFAULT_CELL: {"scene": str(PAPER_SCENE.relative_to(ROOT))}}
    return {
        check_cell(name): str((spec or {}).get("scene") or PAPER_SCENE.relative_to(ROOT))
        for name, spec in cells.items()
    }


def load_cell_robots(path: Path = STACK_FILE) -> dict[str, str]:
    """Each cell's arm: name -> a robot NAME or a robot file (relative to the repository),
    in file order; `irb140` where a cell names none."""
    data = yaml.safe_load(path.read_text())
    cells = data.get("cells") or {DEFAULT_CELL: {}}
    return {
        check_cell(name): str((spec or {}).get("robot") or DEFAULT_ROBOT)
        for name, spec in cells.items()
    }


def _robot_value(robot: str, root: Path = ROOT) -> str:
    """A robot NAME as it is; a robot file made absolute (relative to the repository)."""
    from shared.robot.spec import NAME_PATTERN

    if NAME_PATTERN.match(robot) and not robot.endswith((".yaml", ".yml")):
        return robot
    p = Path(robot)
    return str(p if p.is_absolute() else (root / p).resolve())


def load_stack(path: Path = STACK_FILE, perceive: bool = False) -> list[ServiceSpec]:
    """The router first, then the services in file order. perceive: with the file's
    `perceive` section applied (perception added, the services' arguments replaced)."""
    data = yaml.safe_load(path.read_text())
    if perceive:
        return _perceived(data, _load(data))
    return _load(data)


ROS2_PYTHON = ROOT / ".venv-ros2" / "bin" / "python"
"""The ROS 2 bridge's environment (deploy/setup.sh: every extra plus ros2)."""
ROS2_BRIDGE = "ros2"
ROS2_SIM_ROBOT = "ros2_robot"
OFF_THE_BUS = (ROUTER, ROS2_SIM_ROBOT)
"""Processes with no liveliness token: `stack status` shows no 'on the bus' for them."""


def with_robot_driver(
    specs: list[ServiceSpec],
    driver: str = "sim",
    sim_robot: bool = False,
    camera: str | None = None,
    bridge: bool = False,
) -> list[ServiceSpec]:
    """The stack with its arm behind `driver`: 'sim' as it is; 'ros2' without benchtalk's sim:
    the ROS 2 bridge in its place drives a ROS 2 robot (services/ros2, --driver), and with
    sim_robot the MuJoCo cell is that robot (services/sim/ros2_robot.py, not on the bus).
    camera: a ROS 2 camera's namespace, whose frames the bridge gives perception (the
    stack perceives: `--perceive --camera ros2:NAMESPACE`); the sim robot then publishes
    its camera there. bridge: with the sim, the ROS 2 bridge beside it (mirroring: the sim's
    joint states, each step, the camera's frames out on ROS 2)."""
    if driver == "sim" and not bridge:
        return list(specs)
    if driver not in ("sim", "ros2"):
        raise CliError(f"unknown robot driver {driver!r}: sim or ros2")
    if not ROS2_PYTHON.exists():
        raise CliError(
            f"no ROS 2 environment at {ROS2_PYTHON}\nhelp: run ./deploy/setup.sh (it makes "
            ".venv-ros2 with the ros2 extra)"
        )
    py = str(ROS2_PYTHON)
    if driver == "sim":
        beside = ServiceSpec(
            ROS2_BRIDGE,
            ("--robot", "{robot}", "--scene", "{scene}", "--camera-out", "/camera"),
            python=py,
        )
        out: list[ServiceSpec] = []
        for s in specs:
            out.append(s)
            if s.name == "sim":
                out.append(beside)
        return out
    seen = ("--camera-in", camera) if camera else ("--scene", "{scene}")
    driving = ServiceSpec(ROS2_BRIDGE, ("--driver", "--robot", "{robot}", *seen), python=py)
    shows = ("--camera", "2", "--camera-namespace", camera) if camera else ()
    out = []
    for s in specs:
        if s.name == "motion":  # the arm is where the robot's joint states say
            out.append(
                ServiceSpec(s.name, (*s.args, "--joints-from-robot"), s.container_args, s.ports)
            )
        elif s.name == "sim":
            out.append(driving)
            if sim_robot:
                out.append(
                    ServiceSpec(
                        ROS2_SIM_ROBOT,
                        ("--scene", "{scene}", "--robot", "{robot}", *shows),
                        python=py,
                        module="services.sim.ros2_robot",
                        bus=False,
                    )
                )
        else:
            out.append(s)
    return out


def _perceived(data: dict, specs: list[ServiceSpec]) -> list[ServiceSpec]:
    section = data.get("perceive") or {}
    args = section.get("args") or {}
    out = [
        ServiceSpec(s.name, tuple(str(a) for a in args[s.name]), s.container_args, s.ports)
        if s.name in args
        else s
        for s in specs
    ]
    for name, spec in (section.get("add") or {}).items():
        spec = spec or {}
        new = ServiceSpec(name, tuple(str(a) for a in spec.get("args", ())))
        after = [i for i, s in enumerate(out) if s.name == spec.get("after")]
        out.insert(after[0] + 1 if after else len(out), new)
    return out


def _load(data: dict) -> list[ServiceSpec]:
    router = data.get("router") or {}
    specs = [ServiceSpec(ROUTER, ports=tuple((router.get("container") or {}).get("ports", ())))]
    for name, spec in (data.get("services") or {}).items():
        spec = spec or {}
        container = spec.get("container") or {}
        specs.append(
            ServiceSpec(
                name,
                tuple(str(a) for a in spec.get("args", ())),
                tuple(str(a) for a in container.get("args", ())),
                tuple(int(p) for p in container.get("ports", ())),
            )
        )
    return specs


@dataclass
class Child:
    spec: ServiceSpec
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    started: float = 0.0
    restarts: int = 0
    backoff: float = 0.5
    due: float = 0.0


@dataclass
class Supervisor:
    specs: list[ServiceSpec]
    values: dict[str, str]
    log_dir: Path
    env: dict[str, str] = field(default_factory=lambda: dict(os.environ))
    children: list[Child] = field(default_factory=list)
    stop: threading.Event = field(default_factory=threading.Event)
    pidfile: Path | None = None
    """OUT/stack.json for `stack status|down|logs` from another terminal (stack up only)."""
    info: dict = field(default_factory=dict)
    """What the pid file says beside the pids (endpoint, cell, out, router started or not)."""

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(self.env)
        env["BENCHTALK_ZENOH"] = self.values["endpoint"]
        env[CELL_ENV] = self.values.get("cell", DEFAULT_CELL)
        if self.values.get("credentials"):
            env[ACCESS_ENV] = self.values["credentials"]
        env["PYTHONUNBUFFERED"] = "1"
        env.update(DISCOVERY)  # every process it starts: DDS discovers on this machine only
        self.env = env
        for spec in self.specs:
            child = Child(spec, spec.argv(self.values), self.log_dir / f"{spec.name}.log")
            self.children.append(child)
            self._spawn(child)

    def _spawn(self, child: Child) -> None:
        out = open(child.log_path, "ab")
        child.proc = subprocess.Popen(
            child.argv,
            cwd=ROOT,
            env=self.env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        out.close()
        child.started = time.monotonic()
        log.info(
            "started service=%s pid=%d log=%s", child.spec.name, child.proc.pid, child.log_path
        )
        self._write_pidfile()

    def _write_pidfile(self) -> None:
        if self.pidfile is None:
            return
        services = {
            c.spec.name: {
                "pid": c.proc.pid if c.proc else None,
                "started": proc_started(c.proc.pid) if c.proc else None,
                "log": str(c.log_path),
                "restarts": c.restarts,
            }
            for c in self.children
        }
        pid = os.getpid()
        doc = {
            **self.info,
            "supervisor": {"pid": pid, "started": proc_started(pid)},
            "services": services,
        }
        tmp = self.pidfile.with_suffix(".tmp")
        tmp.write_text(json.dumps(doc, indent=1))
        tmp.replace(self.pidfile)

    def poll(self) -> None:
        now = time.monotonic()
        for child in self.children:
            if child.proc is None:
                if now >= child.due:
                    child.restarts += 1
                    self._spawn(child)
                continue
            code = child.proc.poll()
            if code is None:
                if now - child.started > 30:
                    child.backoff = 0.5
                continue
            log.warning(
                "exited service=%s code=%s restart_in=%.1fs", child.spec.name, code, child.backoff
            )
            child.proc = None
            self._write_pidfile()
            child.due = now + child.backoff
            child.backoff = min(child.backoff * 2, 8.0)

    def run(self) -> int:
        self.start()
        while not self.stop.wait(0.1):
            self.poll()
        self.shutdown()
        return 0

    def shutdown(self) -> None:
        # Services first (the recorder finishes its file), the router last.
        services = [c for c in self.children if c.spec.name != ROUTER]
        routers = [c for c in self.children if c.spec.name == ROUTER]
        for group in (services, routers):
            for c in group:
                if c.proc and c.proc.poll() is None:
                    c.proc.send_signal(signal.SIGTERM)
            # 15 s for the whole group, not each: a service still starting may not act on
            # SIGTERM before it is up, and its wait must not hold the others' kill back
            deadline = time.monotonic() + 15
            for c in group:
                if c.proc is None:
                    continue
                try:
                    code = c.proc.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    log.warning("did not stop in time, killing service=%s", c.spec.name)
                    c.proc.kill()
                    code = c.proc.wait()
                log.info("stopped service=%s code=%s", c.spec.name, code)
        if self.pidfile is not None:
            self.pidfile.unlink(missing_ok=True)

    def pids(self) -> dict[str, int]:
        return {c.spec.name: c.proc.pid for c in self.children if c.proc}


def _out_folder(out: str, cell: str) -> Path:
    """The output folder of a cell's stack: OUT for the default cell, OUT/CELL for another."""
    folder = Path(out).resolve()
    return folder / cell if cell != DEFAULT_CELL else folder


def _cell(args) -> str:
    try:
        return check_cell(getattr(args, "cell", None) or DEFAULT_CELL)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _values(args) -> dict[str, str]:
    cell = _cell(args)
    scene = args.scene or ROOT / load_cells().get(cell, str(PAPER_SCENE.relative_to(ROOT)))
    robot = getattr(args, "robot", None)
    robot = (
        str(Path(robot).resolve()) if robot and Path(robot).is_file() else robot
    ) or _robot_value(load_cell_robots().get(cell, DEFAULT_ROBOT))
    out = _out_folder(args.out, cell)  # a named cell's state, logs, recording, RAPID: its own
    return {
        "endpoint": check_endpoint(args.connect),
        "scene": str(Path(scene).resolve()),
        "robot": robot,
        "out": str(out),
        "record": str(out / "recording.mcap"),
        "state": str(out / "state"),
        "logs": str(out / "logs"),
        "cell": cell,
        "station_port": str(_station_port(args, cell)),
    }


STATION_PORT = 8080


def _station_port(args, cell: str) -> int:
    """The operator's page's port: --station-port, else 8080 for the default cell's `stack up`
    and any free one (0) for a named cell's, so two cells on one host never collide."""
    given = getattr(args, "station_port", None)
    if given is not None:
        return given
    return STATION_PORT if cell == DEFAULT_CELL else 0


def router_running(endpoint: str, timeout: float = 1.0) -> bool:
    """Whether something accepts TCP connections at a tcp/ or tls/ endpoint's address."""
    return endpoint.partition("/")[0] in ("tcp", "tls") and probe(endpoint, timeout) is None


def fresh_state(folder: Path) -> list[Path]:
    """Remove the state files a previous stack left in `folder` (a new stack starts afresh;
    only a restarted service takes its state back). Returns what was removed."""
    gone = sorted(folder.glob("*.json")) if folder.is_dir() else []
    for f in gone:
        f.unlink()
    return gone


# -- the pid file, and processes seen from another terminal -------------------------------------

JOIN_S = 20.0
"""How long `stack up --no-router` waits for the router it joins to listen (seconds)."""
PIDFILE = "stack.json"
STACK_LOG = "stack.log"
"""The supervisor's own log when it runs detached (OUT/logs/stack.log)."""


def proc_started(pid: int) -> int | None:
    """When a process started (clock ticks since boot, /proc/PID/stat), to tell it from a later
    process given the same pid; None where /proc does not say."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[19])


def proc_alive(pid: int | None, started: int | None) -> bool:
    """Whether the process `pid` that started at `started` still runs (a zombie does not)."""
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return False  # not ours: another process has the pid now
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return started is None
    if state == "Z":
        return False
    return started is None or proc_started(pid) == started


def group_alive(pgid: int | None) -> bool:
    """Whether any process of the process group `pgid` is left (a service and its children:
    each service runs in a session of its own, its pid its group's id)."""
    if not pgid:
        return False
    try:
        os.killpg(pgid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def read_pidfile(out: Path) -> dict | None:
    try:
        return json.loads((out / PIDFILE).read_text())
    except (OSError, ValueError):
        return None


def _running(info: dict | None) -> bool:
    sup = (info or {}).get("supervisor") or {}
    return proc_alive(sup.get("pid"), sup.get("started"))


def _up(args) -> int:
    values = _values(args)
    cells = tuple(_checked_cells(args.cells.split(","))) if args.cells else (values["cell"],)
    out = Path(values["out"])
    info = read_pidfile(out)
    if info is not None and _running(info):
        raise CliError(
            f"a stack already runs in {out} (supervisor pid {info['supervisor']['pid']}); "
            f"stop it with: benchtalk stack down --out {args.out}",
            EXIT_REFUSED,
        )
    from shared.robot.spec import RobotFileError, load_robot

    try:  # a robot file's problems are said here, before anything starts
        load_robot(values["robot"])
    except RobotFileError as exc:
        raise CliError(one_line(str(exc))) from None
    specs = load_stack(perceive=args.perceive)
    camera = None
    if args.camera is not None:
        kind, _, camera = args.camera.partition(":")
        if kind != "ros2" or not camera.strip("/"):
            raise CliError(
                f"--camera {args.camera}: not a camera the stack takes\nhelp: --camera ros2:NAMESPACE (a ROS 2 "
                "camera driver's namespace, e.g. ros2:/camera)"
            )
        if not args.perceive or args.robot_driver != "ros2":
            raise CliError(
                "--camera ros2:NAMESPACE is the real cell's camera\nhelp: use it with "
                "--perceive --robot-driver ros2"
            )
    elif args.robot_driver == "ros2" and args.perceive:
        raise CliError(
            "--perceive with --robot-driver ros2 needs the camera: no sim runs to show the cell"
            "\nhelp: add --camera ros2:NAMESPACE (the camera driver's namespace)"
        )
    if args.ros2_sim_robot and args.robot_driver != "ros2":
        raise CliError("--ros2-sim-robot needs --robot-driver ros2")
    specs = with_robot_driver(
        specs, args.robot_driver, args.ros2_sim_robot, camera, bridge=args.ros2_bridge
    )
    if args.mic is not None:  # the asr service listens on a microphone too
        device = () if args.mic == "default" else ("--mic-device", args.mic)
        specs = [
            ServiceSpec(s.name, (*s.args, "--mic", *device), s.container_args, s.ports)
            if s.name == "asr"
            else s
            for s in specs
        ]
    if args.feed:  # a conveyor that delivers (services/feeder): checked before anything starts
        from services.feeder.config import FeedError, load_feed

        try:
            load_feed(args.feed)
        except FeedError as exc:
            raise CliError(one_line(str(exc))) from None
        specs.append(ServiceSpec("feeder", ("--feed", str(Path(args.feed).resolve()))))
    start_router = (
        args.router if args.router is not None else not router_running(values["endpoint"])
    )
    if not start_router:
        if args.router is False:  # --no-router: join one, so there must be one (soon)
            require_router(values["endpoint"], wait_s=JOIN_S)
        specs = [s for s in specs if s.name != ROUTER]
    if args.only:
        wanted = {ROUTER, *args.only.split(",")}
        unknown = wanted - {s.name for s in specs} - {ROUTER}
        if unknown:
            raise CliError(
                f"unknown services: {', '.join(sorted(unknown))}; the stack has: "
                f"{', '.join(s.name for s in specs)}"
            )
        specs = [s for s in specs if s.name in wanted]
    if args.credentials:
        values.update(credentials=str(Path(args.credentials).resolve()))
    elif args.access:
        from deploy.access import acl_text, users, write_credentials

        # Both made for this run: the passwords fresh, the rules from the keys as they are now.
        folder = out / "access"
        credentials = write_credentials(folder / "credentials.txt", users(cells))
        (folder / "access.json5").write_text(acl_text(cells))
        values.update(access=str(folder / "access.json5"), credentials=str(credentials))
    if not args.resume:
        for f in fresh_state(Path(values["state"])):
            log.info("state of a previous stack removed path=%s", f)
    out.mkdir(parents=True, exist_ok=True)
    sup = Supervisor(specs, values, Path(values["logs"]), pidfile=out / PIDFILE)
    sup.info = {
        "endpoint": values["endpoint"],
        "cell": values["cell"],
        "out": str(out),
        "router": "started" if start_router else "joined",
        "detached": bool(args.detach),
        "credentials": values.get("credentials", ""),
    }
    router = "started" if start_router else "already running"
    summary = [
        f"benchtalk stack: cell {values['cell']}, robot {values['robot']}, router on "
        f"{values['endpoint']} ({router}), output in {values['out']}"
    ]
    summary += [f"  {spec.name:<10} {' '.join(spec.argv(values)[1:])}" for spec in specs]
    if values.get("credentials"):
        summary.append(
            f"access control on; other sessions: export {ACCESS_ENV}={values['credentials']}"
        )
    if args.detach:
        return _detach(sup, specs, values, summary, args.timeout)
    print("\n".join(summary), flush=True)
    return _supervise(sup)


def _checked_cells(names) -> list[str]:
    try:
        return [check_cell(c) for c in names]
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _supervise(sup: Supervisor) -> int:
    def on_signal(signum, _frame) -> None:
        log.info("stopping signal=%s", signal.Signals(signum).name)
        sup.stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    return sup.run()


def _detach(sup: Supervisor, specs, values: dict, summary: list[str], wait_s: float) -> int:
    """Fork the supervisor into a session of its own (its output to OUT/logs/stack.log), then
    wait until every service holds its liveliness token."""
    logs = Path(values["logs"])
    logs.mkdir(parents=True, exist_ok=True)
    stack_log = logs / STACK_LOG
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the supervisor
        code = 70
        try:
            os.setsid()
            fd = os.open(stack_log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            null = os.open(os.devnull, os.O_RDONLY)
            os.dup2(null, 0)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            print("\n".join(summary), flush=True)
            code = _supervise(sup)
        except BaseException:
            import traceback

            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    print("\n".join(summary), flush=True)
    out = Path(values["out"])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        info = read_pidfile(out)
        if info and info["supervisor"]["pid"] == pid and len(info["services"]) == len(specs):
            break
        if os.waitpid(pid, os.WNOHANG)[0] == pid:
            raise CliError(f"the stack did not start: see {stack_log}", EXIT_REFUSED)
        time.sleep(0.05)
    names = {s.name for s in specs if s.name != ROUTER and s.bus}
    if values.get("credentials"):
        os.environ[ACCESS_ENV] = values["credentials"]
    from shared.bus import wait_alive

    started = time.monotonic()
    bus = None
    while bus is None:
        try:
            bus = connect("stack", values["endpoint"], cell=values["cell"])
        except CliError:
            if time.monotonic() - started > 30:
                raise
            time.sleep(0.2)
    try:
        wait_alive(bus, names, timeout=max(wait_s - (time.monotonic() - started), 1.0))
    except TimeoutError as exc:
        raise CliError(
            f"{exc} after {wait_s:g} s (see: benchtalk stack logs SERVICE --out "
            f"{values['out']}); the stack keeps running: benchtalk stack down stops it",
            EXIT_REFUSED,
        ) from None
    finally:
        bus.close()
    print(
        f"benchtalk stack: detached (supervisor pid {pid}), every service alive in "
        f"{time.monotonic() - started:.1f} s; benchtalk stack status | logs | down"
    )
    return EXIT_OK


def _where(args) -> Path:
    return _out_folder(args.out, _cell(args))


def _status(args) -> int:
    out = _where(args)
    info = read_pidfile(out)
    if info is None:
        raise Unreachable(f"no stack in {out} (start one: benchtalk stack up --detach)")
    running = _running(info)
    services = info.get("services", {})
    rows = {
        name: {
            "name": name,
            "pid": s.get("pid"),
            "running": proc_alive(s.get("pid"), s.get("started")),
            "restarts": s.get("restarts", 0),
            "log": s.get("log", ""),
            "alive": None,
        }
        for name, s in services.items()
    }
    bus_note = ""
    if running:
        bus_note = _liveliness(info, rows)
    doc = {
        "running": running,
        "supervisor": info["supervisor"]["pid"],
        "endpoint": info.get("endpoint"),
        "cell": info.get("cell"),
        "out": info.get("out"),
        "router": info.get("router"),
        "detached": info.get("detached", False),
        "services": list(rows.values()),
    }
    if args.json:
        print(json.dumps(doc))
    else:
        state = "running" if running else "not running (its supervisor is gone)"
        print(
            f"benchtalk stack: {state}; supervisor pid {doc['supervisor']}"
            f"{' (detached)' if doc['detached'] else ''}; cell {doc['cell']}, router "
            f"{doc['endpoint']} ({doc['router']}), output in {doc['out']}{bus_note}"
        )
        print(f"  {'service':<11} {'pid':>7}  {'process':<8} {'restarts':>8}  on the bus")
        for r in rows.values():
            alive = "-" if r["alive"] is None else ("alive" if r["alive"] else "not alive")
            proc = "running" if r["running"] else "exited"
            print(f"  {r['name']:<11} {r['pid'] or '-':>7}  {proc:<8} {r['restarts']:>8}  {alive}")
    if not running:
        left = [r["name"] for r in rows.values() if r["running"]]
        if left:
            print(
                f"benchtalk stack status: still running without their supervisor: "
                f"{', '.join(left)}; end them with: benchtalk stack down --out {args.out}",
                file=sys.stderr,
            )
        return EXIT_UNREACHABLE
    return EXIT_OK


def _liveliness(info: dict, rows: dict) -> str:
    """Fill rows' 'alive' from the services' liveliness tokens; a note when the bus is out."""
    from shared.bus import wait_alive

    if info.get("credentials"):
        os.environ.setdefault(ACCESS_ENV, info["credentials"])
    try:
        bus = connect("stack-status", info["endpoint"], cell=info.get("cell"))
    except CliError as exc:
        return f"; bus: {exc}"
    names = {n for n in rows if n not in OFF_THE_BUS}
    seen: set[str] = set()
    try:
        handle = bus.watch_alive(lambda name, alive: (seen.add if alive else seen.discard)(name))
        try:
            wait_alive(bus, names, timeout=1.5)
        except TimeoutError:
            pass
        handle.close()
    finally:
        bus.close()
    for name, r in rows.items():
        if name not in OFF_THE_BUS:
            r["alive"] = name in seen
    return ""


def _down(args) -> int:
    out = _where(args)
    info = read_pidfile(out)
    if info is None:
        raise Unreachable(f"no stack in {out} (nothing to stop)")
    sup = info["supervisor"]
    services = info.get("services", {})
    if _running(info):
        os.kill(sup["pid"], signal.SIGTERM)
        deadline = time.monotonic() + args.timeout
        while _running(info) and time.monotonic() < deadline:
            time.sleep(0.1)
        if _running(info):
            log.warning("the supervisor did not stop in %.0f s, killing it", args.timeout)
            os.kill(sup["pid"], signal.SIGKILL)
    # What the supervisor could not stop (it was killed itself): each service's whole group.
    left = [
        (n, s["pid"])
        for n, s in services.items()
        if proc_alive(s.get("pid"), s.get("started")) or group_alive(s.get("pid"))
    ]
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for _, pgid in left:
            try:
                os.killpg(pgid, sig)
            except (ProcessLookupError, PermissionError):
                pass
        deadline = time.monotonic() + 10
        while any(group_alive(pgid) for _, pgid in left) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [(n, pgid) for n, pgid in left if group_alive(pgid)]
        if not left:
            break
    (out / PIDFILE).unlink(missing_ok=True)
    if left:
        raise CliError(
            f"could not stop: {', '.join(f'{n} (pid {p})' for n, p in left)}", EXIT_REFUSED
        )
    print(f"benchtalk stack: stopped {len(services)} processes of the stack in {out}")
    return EXIT_OK


def _logs(args) -> int:
    out = _where(args)
    folder = out / "logs"
    files = {p.stem: p for p in sorted(folder.glob("*.log"))} if folder.is_dir() else {}
    if not files:
        raise CliError(f"no logs in {folder} (a stack writes them there: benchtalk stack up)")
    info = read_pidfile(out) or {}
    order = [n for n in (info.get("services") or {}) if n in files]
    order += [n for n in files if n not in order]
    if args.service:
        if args.service not in files:
            raise CliError(f"no log of {args.service!r} in {folder}; there are: {', '.join(order)}")
        order = [args.service]
    prefix = len(order) > 1
    width = max(len(n) for n in order)
    offsets = {}
    for name in order:
        with open(files[name], "rb") as f:
            data = f.read()
            offsets[name] = f.tell()
        for line in data.decode("utf-8", "replace").splitlines()[-args.lines :]:
            print(f"{name:<{width}} | {line}" if prefix else line)
    sys.stdout.flush()
    if not args.follow:
        return EXIT_OK
    try:
        while True:
            for name in order:
                with open(files[name], "rb") as f:
                    f.seek(offsets[name])
                    data = f.read()
                    offsets[name] = f.tell()
                for line in data.decode("utf-8", "replace").splitlines():
                    print(f"{name:<{width}} | {line}" if prefix else line, flush=True)
            time.sleep(0.2)
    except KeyboardInterrupt:
        return EXIT_OK


DATA = "/data"
STATE = "/data/state"
VOLUMES = {"benchtalk-data": DATA, "benchtalk-state": STATE}
"""Named volumes: the recordings, the viewer's .rrd, RAPID modules and spoken WAVs; the state
the services take back when restarted (a volume of its own, to keep or drop on its own)."""
PORT_ENV = "BENCHTALK_PORT_"
"""BENCHTALK_PORT_7447=N publishes the router's port 7447 on the host's 127.0.0.1:N (so for
every published port; the tests use free ones)."""
HEALTHCHECK = {"interval": "5s", "timeout": "30s", "retries": 3, "start_period": "120s"}
"""How often the engine asks deploy/health.py whether a service holds its liveliness token. The
check is a Python process of its own: on a machine at load 50 its imports alone took 9 s."""


def compose_text(
    specs: list[ServiceSpec] | None = None,
    secure: bool = False,
    cells: dict[str, str] | None = None,
    robots: dict[str, str] | None = None,
) -> str:
    """compose.yaml; with `secure`, deploy/compose.secure.yaml: mutual TLS, identity by
    certificate, access control, certificates from ${BENCHTALK_SECRETS:-deploy/secrets}/tls.

    Every service is a container of its image (deploy/images.py) on the project's network, restarted by
    the engine when it exits (unless stopped), healthy while it holds its liveliness token,
    logging to the engine (`docker-compose logs`); the router and the viewer's ports are
    published on the host's 127.0.0.1 only. One router; each cell of `cells` (deploy/stack.yaml)
    its own unit of the services, named <service>-<cell> outside the default cell, with its
    output in /data/<cell> and its state in /data/state/<cell>; only the default cell's
    ports are published."""
    specs = specs or load_stack()
    cells = cells or load_cells()
    robots = robots or load_cell_robots()
    endpoint = SECURE_COMPOSE_ENDPOINT if secure else COMPOSE_ENDPOINT
    if secure and set(cells) != {DEFAULT_CELL}:
        raise ValueError(
            "the secure compose file's access control (deploy/access.json5) is the "
            "default cell's only"
        )
    services = {}
    built: set[str] = set()
    units = [
        (spec, cell)
        for cell in cells
        for spec in specs
        if spec.name != ROUTER or cell == next(iter(cells))
    ]
    for spec, cell in units:
        named = cell != DEFAULT_CELL
        out = f"{DATA}/{cell}" if named else DATA
        values = {
            "endpoint": endpoint,
            "scene": f"/app/{cells[cell]}",
            "robot": _robot_value(robots.get(cell, DEFAULT_ROBOT), Path("/app")),
            "out": out,
            "record": f"{out}/recording.mcap",
            "state": f"{STATE}/{cell}" if named else STATE,
            "station_port": str(STATION_PORT),  # in its container: published on 127.0.0.1
        }
        argv = ["python" if a == sys.executable else a for a in spec.argv(values)]
        argv += list(spec.container_args)
        if spec.name == ROUTER:
            argv = [*argv[:3], "--listen", "tcp/0.0.0.0:7447"]
            if secure:
                argv = [
                    *argv[:3],
                    "--listen",
                    "tls/0.0.0.0:7447",
                    "--access",
                    "deploy/access.json5",
                    "--tls",
                    f"{SECRETS_MOUNT}/tls",
                ]
        img = image_of(spec.name)
        entry: dict[str, Any] = {
            "image": img.tag,
            "command": argv,
            "environment": {
                "BENCHTALK_ZENOH": endpoint,
                # MuJoCo renders in the sim's image only (it has the EGL); elsewhere it reads
                # the robot file's MJCF, and a GL backend it cannot load must not be tried
                "MUJOCO_GL": "egl" if img.name == "sim" else "disable",
                **({CELL_ENV: cell} if named and spec.name != ROUTER else {}),
            },
            "restart": "unless-stopped",
            "healthcheck": {
                "test": ["CMD", "python", "-m", "deploy.health", spec.name],
                **HEALTHCHECK,
            },
        }
        if spec.ports and not named:
            entry["ports"] = [f"127.0.0.1:${{{PORT_ENV}{p}:-{p}}}:{p}" for p in spec.ports]
        if secure:
            entry["environment"][TLS_ENV] = f"{SECRETS_MOUNT}/tls"
        if img.name not in built:  # the first service of each image says how to build it
            built.add(img.name)
            # compose resolves paths from the file's folder: deploy/ for the secure file
            entry["build"] = {
                "context": ".." if secure else ".",
                "dockerfile": "deploy/Dockerfile",
                "target": img.name,
            }
        if spec.name != ROUTER:
            entry["depends_on"] = [ROUTER]
            used = [
                v
                for v, path in VOLUMES.items()
                if any(a == path or a.startswith(path + "/") for a in argv)
            ]
            if used:
                entry["volumes"] = [
                    f"{v}:{VOLUMES[v]}"
                    for v in VOLUMES
                    if v in used or (v == "benchtalk-data" and "benchtalk-state" in used)
                ]
        if secure:
            secrets = f"${{BENCHTALK_SECRETS:-./secrets}}:{SECRETS_MOUNT}:ro"
            entry.setdefault("volumes", []).append(secrets)
        services[f"{spec.name}-{cell}" if named and spec.name != ROUTER else spec.name] = entry
    # version 3.8: Debian 12's docker-compose (1.29) validates it offline, Compose v2 reads it too.
    doc = {"version": "3.8", "services": services, "volumes": {v: {} for v in VOLUMES}}
    header = (
        "# Generated from deploy/stack.yaml by `benchtalk stack compose > compose.yaml`;\n"
        "# the same services with the same commands as `benchtalk stack up`.\n"
    )
    if secure:
        header = (
            "# Generated from deploy/stack.yaml by\n"
            "#   benchtalk stack compose --secure > deploy/compose.secure.yaml\n"
            "# compose.yaml with mutual TLS and access control (deploy/access.json5); each\n"
            "# session's identity is its certificate. Certificates first (never committed):\n"
            "#   python -m deploy.access certs deploy/secrets/tls [--host NAME]\n"
            "#   docker-compose -f deploy/compose.secure.yaml up\n"
            "# BENCHTALK_SECRETS=/path sets another folder than deploy/secrets.\n"
        )
    return header + yaml.safe_dump(doc, sort_keys=False)


def _compose(args) -> int:
    sys.stdout.write(compose_text(secure=args.secure))
    return 0


def runnable() -> dict[str, str]:
    """What `benchtalk run NAME` can start: the router and every service package with a
    __main__, each with the first line of its docstring."""
    import ast

    out = {ROUTER: "the Zenoh router every process connects to (--listen ENDPOINT)"}
    for main in sorted((ROOT / "services").glob("*/__main__.py")):
        init = main.with_name("__init__.py")
        doc = ast.get_docstring(ast.parse(init.read_text())) if init.is_file() else None
        first = (doc or "").split("\n\n")[0].replace("\n", " ").split(". ")[0].rstrip(".")
        first = re.sub(r"^(The )?`?\w+`?( service)?: ", "", first)
        out[main.parent.name] = re.sub(r" \(issue \d+\)", "", first)
    return out


def _run_one(args) -> int:
    names = runnable()
    if args.name is None:
        if args.json:
            print(json.dumps([{"name": n, "about": a} for n, a in names.items()]))
            return EXIT_OK
        width = max(len(n) for n in names)
        print("benchtalk run NAME [-- ARGS]: one of")
        for name, about in names.items():
            print(f"  {name:<{width}}  {about}")
        print("each takes --help: benchtalk run NAME -- --help")
        return EXIT_OK
    if args.name not in names:
        raise CliError(f"unknown service {args.name!r}; there are: {', '.join(names)}")
    argv = (
        [sys.executable, "-m", "deploy.router"]
        if args.name == ROUTER
        else [sys.executable, "-m", f"services.{args.name}"]
    )
    os.execv(sys.executable, [*argv, *args.rest])
    return 0  # not reached


def _where_args(p, what: str) -> None:
    p.add_argument(
        "--out",
        default="benchtalk-out",
        help=f"the stack's output folder (default benchtalk-out){what}",
    )
    p.add_argument(
        "--cell",
        default=None,
        help="the cell's stack (its folder: OUT/CELL; default: the default cell's, OUT)",
    )


def register(sub) -> None:
    p = sub.add_parser(
        "stack",
        help="bring the whole stack up, supervised, see it and stop it from another terminal; "
        "or print compose.yaml",
    )
    s = p.add_subparsers(dest="stack_command", metavar="ACTION", required=True)
    up = s.add_parser("up", help="start the router and every service; Ctrl-C stops them all")
    up.add_argument(
        "--scene",
        default=None,
        help="the cell's scene (default: the cell's in deploy/stack.yaml, else the paper's)",
    )
    up.add_argument(
        "--robot",
        default=None,
        metavar="NAME|FILE",
        help="the cell's arm, a robot file (docs/your-robot.md; default: the cell's in "
        "deploy/stack.yaml, else irb140)",
    )
    up.add_argument("--out", default="benchtalk-out", help="folder for the recording and logs")
    add_connect(
        up,
        cell=False,
        what="the router every service connects to; a router this stack starts listens "
        "there (default {default})",
    )
    up.add_argument(
        "--endpoint", dest="connect", default=argparse.SUPPRESS, help=argparse.SUPPRESS
    )  # the old spelling
    up.add_argument(
        "--detach",
        action="store_true",
        help="run in the background and return once every service is alive (then: stack "
        "status, stack logs, stack down)",
    )
    up.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="with --detach: seconds to wait for every service to be alive (default 120)",
    )
    up.add_argument("--only", default=None, help="comma-separated subset of services")
    up.add_argument(
        "--robot-driver",
        choices=("sim", "ros2"),
        default="sim",
        help="the arm: benchtalk's sim (default), or a ROS 2 robot (docs/ros2.md): each step "
        "a JointTrajectory, done when /joint_states reach its end; no sim runs",
    )
    up.add_argument(
        "--camera",
        default=None,
        metavar="ros2:NAMESPACE",
        help="with --perceive --robot-driver ros2: perception sees through a ROS 2 camera "
        "(NAMESPACE/color/image_raw, .../aligned_depth_to_color/image_raw, .../color/camera_info)",
    )
    up.add_argument(
        "--ros2-bridge",
        action="store_true",
        help="with the sim: the ROS 2 bridge beside it (utterances and replies as "
        "std_msgs/String, /joint_states, each step as a JointTrajectory, markers, the camera)",
    )
    up.add_argument(
        "--ros2-sim-robot",
        action="store_true",
        help="with --robot-driver ros2: the MuJoCo cell is the ROS 2 robot (one machine)",
    )
    up.add_argument(
        "--feed",
        default=None,
        metavar="FILE",
        help="run the feeder too: parts put on a conveyor at a set rate (a feed file, "
        "e.g. deploy/feeds/palletising.yaml)",
    )
    up.add_argument(
        "--mic",
        nargs="?",
        const="default",
        default=None,
        metavar="DEVICE",
        help="the asr service listens on a microphone too: the default input, or DEVICE "
        "(a name or part of one, or an index: `benchtalk listen --devices`)",
    )
    up.add_argument("--log-level", default="INFO")
    up.add_argument(
        "--access",
        action="store_true",
        help="access control (deploy/access.py) with fresh passwords in OUT/access",
    )
    up.add_argument(
        "--cell",
        default=None,
        help="the cell these services form (keys benchtalk/CELL/...; default: the "
        "default cell, keys benchtalk/...)",
    )
    up.add_argument(
        "--router",
        dest="router",
        action="store_true",
        default=None,
        help="start the router (default: unless one already listens on the endpoint)",
    )
    up.add_argument(
        "--no-router",
        dest="router",
        action="store_false",
        help="do not start a router: join the one on the endpoint",
    )
    up.add_argument(
        "--cells",
        default=None,
        help="with --access: comma-separated cells the router's rules and passwords "
        "cover (default: this cell)",
    )
    up.add_argument(
        "--credentials",
        default=None,
        metavar="FILE",
        help="the password file of a router running under access control (join it)",
    )
    up.add_argument(
        "--perceive",
        action="store_true",
        help="the scene is what the cell's camera sees: the perception service "
        "makes it, the sim's own is kept apart for measuring",
    )
    up.add_argument(
        "--station-port",
        type=int,
        default=None,
        metavar="PORT",
        help=f"the operator's page's port on 127.0.0.1 (default {STATION_PORT}; a named "
        "cell's: any free one, 0: any free one; the station's log says which)",
    )
    up.add_argument(
        "--resume",
        action="store_true",
        help="take back the state a previous stack left in OUT/state (the dialogue, "
        "the queue, the cell) instead of starting afresh",
    )
    up.set_defaults(func=_up)

    st = s.add_parser(
        "status", help="the stack running in OUT: its processes and who is alive on the bus"
    )
    _where_args(st, "")
    add_json(st, "one JSON object: running, supervisor, endpoint, cell, out, router, services")
    st.set_defaults(func=_status)
    dn = s.add_parser(
        "down", help="stop the stack running in OUT (started here, elsewhere or detached)"
    )
    _where_args(dn, "")
    dn.add_argument(
        "--timeout",
        type=float,
        default=60.0,
        help="seconds to let the supervisor stop (default 60)",
    )
    dn.set_defaults(func=_down)
    lg = s.add_parser("logs", help="print the logs of the stack's services (OUT/logs)")
    lg.add_argument(
        "service",
        nargs="?",
        default=None,
        help="only this service's (or 'stack', the detached supervisor's)",
    )
    _where_args(lg, "")
    lg.add_argument(
        "-n", "--lines", type=int, default=20, help="the last N lines of each (default 20)"
    )
    lg.add_argument(
        "-f", "--follow", action="store_true", help="keep printing new lines until Ctrl-C"
    )
    lg.set_defaults(func=_logs)

    c = s.add_parser("compose", help="print compose.yaml generated from deploy/stack.yaml")
    c.add_argument(
        "--secure",
        action="store_true",
        help="print deploy/compose.secure.yaml: mutual TLS and access control",
    )
    c.set_defaults(func=_compose)

    r = sub.add_parser(
        "run", help="run one service of the stack in the foreground; without NAME, list them"
    )
    r.add_argument("name", nargs="?", default=None)
    r.add_argument("rest", nargs="*", metavar="ARGS", help="the service's own options (after --)")
    add_json(r, "without NAME: the list as JSON (name, about)")
    r.set_defaults(func=_run_one)
