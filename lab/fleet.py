"""Running ftc-plant and ftc-controller as separate processes, for the demo and the HIL tests.

Each program runs in its own process group (so a kill takes its children too), with its output
in a log file, and is stopped with SIGINT (it promises exit 0 within 2 s) or SIGKILL. Processes
are started with subprocess, which forks and immediately execs: nothing of the caller's Zenoh
session runs in the child. This module knows nothing of what the programs do.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

BIN = Path(sys.executable).parent
STOP_BOUND_S = 2.0  # the programs promise exit 0 within 2 s of SIGINT


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def launch(name: str, argv: Sequence[str], log: Path) -> Program:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with log.open("wb") as out:
        proc = subprocess.Popen(
            list(argv), stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
    return Program(name, list(argv), log, proc)


@dataclass
class Program:
    name: str
    argv: list[str]
    log: Path
    proc: subprocess.Popen[bytes]
    stopped: bool = False

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 40) -> str:
        text = self.log.read_text(errors="replace") if self.log.exists() else ""
        return "\n".join(text.splitlines()[-lines:])

    def interrupt(self, bound_s: float = STOP_BOUND_S) -> tuple[int, float]:
        """SIGINT, wait for exit; returns (exit code, seconds taken). Kills on timeout."""
        start = time.monotonic()
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout=bound_s + 3.0)
        except subprocess.TimeoutExpired:
            self.kill()
            raise TimeoutError(
                f"{self.name} ignored SIGINT for {bound_s + 3.0} s\n{self.tail()}"
            ) from None
        self.stopped = True
        return code, time.monotonic() - start

    def kill(self) -> None:
        """SIGKILL the program's whole process group and reap it."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=10)
        self.stopped = True

    def group_gone(self) -> bool:
        try:
            os.killpg(self.proc.pid, 0)
        except ProcessLookupError:
            return True
        return False


def reap(programs: Sequence[Program]) -> None:
    """Stop every program still running (SIGINT, then SIGKILL of its group if it hangs) and
    make sure no process of their groups is left. Never raises: for teardown paths."""
    try:
        for prog in programs:
            if not prog.stopped:
                try:
                    prog.interrupt()
                except TimeoutError:
                    pass  # interrupt() has killed it
    finally:
        for prog in programs:
            if not prog.group_gone():
                prog.kill()
