"""Loopback helpers for tests that open real Zenoh sessions."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

from lab.fleet import STOP_BOUND_S, free_port

__all__ = ["LOADED_MARGIN_S", "STOP_ALLOWED_S", "endpoint", "free_port", "wait_for"]
T = TypeVar("T")

# Wall-clock allowance on top of a bound the programs promise on an idle machine: the suite
# must pass on a loaded 2-core machine (three processes, a CPU hog beside them), where a
# process may wait its turn for a second. Behaviour is asserted on plant or controller time.
LOADED_MARGIN_S = 3.0
# The programs promise exit 0 within STOP_BOUND_S of SIGINT/SIGTERM on an idle machine.
STOP_ALLOWED_S = STOP_BOUND_S + LOADED_MARGIN_S


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def wait_for(
    probe: Callable[[], T | None], timeout_s: float, what: str, every_s: float = 0.01
) -> T:
    """Poll `probe` until it returns something other than None; fail the test after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = probe()
        if value is not None:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(every_s)
