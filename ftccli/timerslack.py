"""How late a fixed-rate loop's sleeps may end: Linux's timer slack, per thread.

Linux lets the timer of a sleeping thread of the normal scheduler expire up to the thread's
timer slack late (50 µs by default), so that wake-ups near each other can be served together.
A loop that sleeps to an absolute deadline wants it met: on these machines a sleep woke a median
106 µs late with the default slack and 52–56 µs late with 1 ns (the rest is the virtual
machine's own wake-up), and in `ftc-controller run` at 1 kHz, whose pacer spins the last 150 µs,
that took the period error's p99 from 209–327 µs to 0.6–51 µs (`bench.loop_jitter`, two
alternating pairs of 30 s runs). `precise_sleeps()` sets the calling thread's slack to 1 ns
(`prctl(PR_SET_TIMERSLACK)`): it costs a wake-up the kernel could otherwise have merged with
another, nothing else. It is the thread's own: threads it starts afterwards inherit it, the
others keep theirs, so a loop calls it on the thread that sleeps to the deadlines, once that
thread's helpers are started. SCHED_FIFO threads have no slack anyway. Both programs' real-time
loops call it: the controller's pacer (which then spins the last 150 µs) and the plant's steps,
which started 161–191 µs after their deadlines (median, five alternating pairs of 20 s at
100 Hz) against 203–236 µs.

Where `prctl` is not there (not Linux) it does nothing and says so. This module knows nothing
of the loops that call it.
"""

from __future__ import annotations

import ctypes
import sys

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
PRECISE_NS = 1  # 0 would mean "back to the process's default", not "none"


def _prctl(option: int, value: int) -> int:
    libc = ctypes.CDLL(None, use_errno=True)
    result: int = libc.prctl(option, ctypes.c_ulong(value), 0, 0, 0)
    return result


def timer_slack_ns() -> int | None:
    """The calling thread's timer slack, or None where there is none to read."""
    if not sys.platform.startswith("linux"):
        return None
    return _prctl(_PR_GET_TIMERSLACK, 0)


def precise_sleeps() -> bool:
    """Set the calling thread's timer slack to 1 ns; False where that cannot be done."""
    if not sys.platform.startswith("linux"):
        return False
    return _prctl(_PR_SET_TIMERSLACK, PRECISE_NS) == 0 and timer_slack_ns() == PRECISE_NS
