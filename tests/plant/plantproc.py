"""Run `ftc-plant` as a subprocess on a free loopback port, and its CLI against it.

Subprocesses are started with Popen before the test opens any Zenoh session of its own (Zenoh
is not fork-safe), always reaped (SIGINT, then kill), and their stderr goes to a file so that a
full pipe can never stall them.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from tests.netutil import endpoint, free_port, wait_for

BIN = Path(sys.executable).parent
PLANT = str(BIN / "ftc-plant")
READY = "ftc-plant: "  # the start-up line, printed once the session is open


@dataclass
class PlantProcess:
    proc: subprocess.Popen[bytes]
    endpoint: str
    log: Path

    def stderr(self) -> str:
        return self.log.read_text(encoding="utf-8", errors="replace")

    def interrupt(self, sig: int = signal.SIGINT) -> tuple[int, float]:
        """Send `sig`; return the exit code and how long the plant took to exit."""
        start = time.monotonic()
        self.proc.send_signal(sig)
        code = self.proc.wait(timeout=20)
        return code, time.monotonic() - start


def cli(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [PLANT, *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


@contextmanager
def running_plant(tmp_path: Path, *args: str) -> Iterator[PlantProcess]:
    ep = endpoint(free_port())
    log = tmp_path / f"plant-{ep.rsplit(':', 1)[1]}.log"
    with log.open("w") as err:
        # --duration bounds an orphan's life should the test process die without reaping it.
        proc = subprocess.Popen(
            [PLANT, "run", "--listen", ep, "--duration", "600", *args],
            stdout=subprocess.DEVNULL,
            stderr=err,
        )
    plant = PlantProcess(proc, ep, log)
    try:
        wait_for(
            lambda: True if READY in plant.stderr() or proc.poll() is not None else None,
            30.0,
            "the plant's start-up line",
        )
        assert proc.poll() is None, f"the plant exited early:\n{plant.stderr()}"
        yield plant
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
