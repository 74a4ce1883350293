"""Loopback helpers for tests that open real Zenoh sessions."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

from tools.fleet import free_port

__all__ = ["endpoint", "free_port", "wait_for"]
T = TypeVar("T")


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
