"""Programs started as a user starts them on a deployment: the shipped `deploy/` configs (copied
beside freshly generated trial certificates), any endpoints, optionally inside a network
namespace; plus the peers a test needs around them (an operator's observer, intruders).

Reuses the HIL harness's `Program` (own process group, SIGINT then SIGKILL, always reaped).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import zenoh

from lab.fleet import STOP_BOUND_S, reap
from protocol import Keys, decode, encode
from protocol.messages import Command, PlantStatus, RobotState, Status, Twist
from tests.hil.harness import Observer, Program
from tests.netutil import wait_for

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
BIN = Path(sys.executable).parent
# Commands an intruder sends carry seq numbers from here: a state whose cmd_seq is this large
# proves an intruder's command reached a robot.
ROGUE_SEQ = 10**12
ROGUE_SESSION = 0xBAD


def make_certs(out: Path, hosts: Sequence[str]) -> Path:
    """Run deploy/gen_certs.py as a user would; returns the folder."""
    argv = [sys.executable, str(DEPLOY / "gen_certs.py"), "--out", str(out)]
    for host in hosts:
        argv += ["--host", host]
    subprocess.run(argv, check=True, capture_output=True, timeout=60)
    return out


def deploy_copy(dest: Path, certs: Path) -> Path:
    """The shipped configs and dictionary in `dest`, with the certificates in `dest/certs`."""
    dest.mkdir(parents=True, exist_ok=True)
    for pattern in ("*.json5", "*.txt"):
        for path in DEPLOY.glob(pattern):
            shutil.copy(path, dest / path.name)
    shutil.copytree(certs, dest / "certs", dirs_exist_ok=True)
    return dest


class Programs:
    """Every program a test starts, reaped at exit; logs in `workdir`, run from `workdir` (not
    the repository: relative paths in the configs must not depend on the current directory)."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.programs: list[Program] = []

    def start(self, name: str, argv: Sequence[str], prefix: Sequence[str] = ()) -> Program:
        log = self.workdir / f"{name}-{len(self.programs)}.log"
        full = [*prefix, str(BIN / argv[0]), *argv[1:]]
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with log.open("wb") as out:
            proc = subprocess.Popen(
                full,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=self.workdir,
                start_new_session=True,
            )
        prog = Program(name, full, log, proc)
        self.programs.append(prog)
        return prog

    def run(
        self, argv: Sequence[str], prefix: Sequence[str] = (), timeout_s: float = 30.0
    ) -> subprocess.CompletedProcess[str]:
        full = [*prefix, str(BIN / argv[0]), *argv[1:]]
        return subprocess.run(
            full, capture_output=True, text=True, timeout=timeout_s, cwd=self.workdir
        )

    def stop_all(self, bound_s: float = STOP_BOUND_S) -> dict[str, int]:
        """SIGINT every program still running, controller first; their exit codes."""
        codes: dict[str, int] = {}
        for prog in sorted(self.programs, key=lambda p: p.name != "controller"):
            if not prog.stopped:
                codes[prog.name], _ = prog.interrupt(bound_s)
        return codes

    def __enter__(self) -> Programs:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        reap(self.programs)
        if exc_type is not None:
            for prog in self.programs:
                tail = prog.tail(20)[-3000:]
                sys.stderr.write(f"--- {prog.name} ({' '.join(prog.argv)})\n{tail}\n")


def wait_log(
    prog: Program,
    text: str,
    timeout_s: float = 20.0,
    match: Callable[[str], bool] = lambda _line: True,
) -> str:
    """The first line of the program's log that contains `text` and satisfies `match`."""

    def probe() -> str | None:
        tail = prog.tail(2000)
        found = next((ln for ln in tail.splitlines() if text in ln and match(ln)), None)
        if found is None and not prog.alive():
            raise AssertionError(f"{prog.name} exited {prog.proc.returncode}:\n{prog.tail()}")
        return found

    return wait_for(probe, timeout_s, f"{text!r} in the log of {prog.name}", every_s=0.05)


class JsonLines:
    """The JSON lines a streaming CLI (`ftc-controller status --watch --json`) writes to its log,
    read as they come."""

    def __init__(self, prog: Program) -> None:
        self.prog = prog
        self.items: list[dict[str, Any]] = []
        self._offset = 0
        self._partial = ""
        self._cursor = 0

    def poll(self) -> list[dict[str, Any]]:
        if self.prog.log.exists():
            with self.prog.log.open("r", errors="replace") as f:
                f.seek(self._offset)
                chunk = f.read()
                self._offset = f.tell()
            lines = (self._partial + chunk).split("\n")
            self._partial = lines.pop()
            self.items += [json.loads(line) for line in lines if line.startswith("{")]
        return self.items

    def wait(self, match: Callable[[dict[str, Any]], bool], timeout_s: float, what: str) -> Any:
        """The first line after the one the previous wait returned that matches."""

        def probe() -> dict[str, Any] | None:
            items = self.poll()
            for index in range(self._cursor, len(items)):
                if match(items[index]):
                    self._cursor = index + 1
                    return items[index]
            return None

        return wait_for(probe, timeout_s, what, every_s=0.05)


class Counting:
    """Counts every sample a session receives on some keys (an intruder listening in)."""

    def __init__(self, session: zenoh.Session, keys: Sequence[str]) -> None:
        self.count = 0
        self._lock = threading.Lock()
        self._subs = [session.declare_subscriber(k, self._on) for k in keys]

    def _on(self, _sample: zenoh.Sample) -> None:
        with self._lock:
            self.count += 1


def attack(session: zenoh.Session, keys: Keys, robot: str, duration_s: float) -> int:
    """Drive `robot` hard with valid commands (seq >= ROGUE_SEQ) and garbage, at 50 Hz."""
    pub = session.declare_publisher(keys.cmd(robot))
    sent = 0
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        cmd = Command(robot, ROGUE_SESSION, ROGUE_SEQ + sent, 10**9, Twist(0.8, 2.0))
        pub.put(encode(cmd))
        pub.put(b"\xc1 not msgpack")
        sent += 1
        time.sleep(0.02)
    pub.undeclare()
    return sent


class StateWatch:
    """The newest PlantStatus and the largest cmd_seq seen in one robot's states."""

    def __init__(self, session: zenoh.Session, keys: Keys, robot: str) -> None:
        self.max_cmd_seq = -1
        self.states = 0
        self._lock = threading.Lock()
        self._status: PlantStatus | None = None
        self._state_sub = session.declare_subscriber(keys.state(robot), self._on_state)
        self._status_sub = session.declare_subscriber(keys.plant_status, self._on_status)

    def _on_state(self, sample: zenoh.Sample) -> None:
        state = decode(sample.payload.to_bytes(), RobotState)
        with self._lock:
            self.states += 1
            self.max_cmd_seq = max(self.max_cmd_seq, state.cmd_seq)

    def _on_status(self, sample: zenoh.Sample) -> None:
        status = decode(sample.payload.to_bytes(), PlantStatus)
        with self._lock:
            self._status = status

    def fresh_status(self, timeout_s: float = 5.0) -> PlantStatus:
        """A PlantStatus published after this call (the plant publishes at 2 Hz)."""
        with self._lock:
            self._status = None

        def probe() -> PlantStatus | None:
            with self._lock:
                return self._status

        return wait_for(probe, timeout_s, "a fresh plant status", every_s=0.05)

    def rejected(self, timeout_s: float = 5.0) -> dict[str, int]:
        return {r.reason.value: r.count for r in self.fresh_status(timeout_s).rejected}


def formation_reaches(observer: Observer, x: float, y: float, timeout_s: float) -> Status:
    """Wait until the leader's true position is within 5 cm of (x, y) and every robot is within
    10 cm of its place in the formation; the Status that showed it."""

    def probe() -> Status | None:
        truth = observer.truths().get("L")
        status = observer.status()
        if truth is None or status is None or not status.robots:
            return None
        if math.hypot(truth.pose.x - x, truth.pose.y - y) > 0.05:
            return None
        return status if all(r.error_m < 0.10 for r in status.robots) else None

    return wait_for(probe, timeout_s, f"the formation at ({x:.2f}, {y:.2f})", every_s=0.05)


def leader_position(observer: Observer, timeout_s: float = 10.0) -> tuple[float, float]:
    truth = wait_for(lambda: observer.truths().get("L"), timeout_s, "the leader's truth")
    return truth.pose.x, truth.pose.y
