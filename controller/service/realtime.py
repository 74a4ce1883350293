"""Process-level real-time settings: CPU affinity, SCHED_FIFO, and keeping the GC out of ticks.

Garbage collection policy: after start-up every object that exists is frozen (`gc.freeze()`, so
collections never traverse the long-lived configuration and Zenoh objects) and automatic
collection is disabled; the loop then calls `collect_in_slack` after each tick, which runs a
young-generation collection only when the time left before the next deadline is comfortably
larger than such a collection takes. A tick therefore never waits for the collector. The loop's
own per-tick allocations are small and acyclic, so reference counting frees nearly all of them
immediately; the young collections only sweep up the occasional cycle.
"""

from __future__ import annotations

import gc
import os

from protocol.errors import ConfigError, FtcError

# A gen-0 collection of a few thousand objects takes ~50-200 µs on these machines.
_GC_SLACK_NS = 2_000_000
_GC_FULL_EVERY = 1000  # young collections per older-generation collection


class RealtimeError(FtcError):
    """The requested real-time setting is not permitted here; the message says why."""


def check_cpu(cpu: int) -> None:
    """ConfigError unless `cpu` is one this process may run on (a value that can never work)."""
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        shown = ", ".join(str(c) for c in allowed)
        raise ConfigError(f"--cpu {cpu}: not a CPU this process may use (allowed: {shown})")


def check_priority(priority: int) -> None:
    """ConfigError unless `priority` is a SCHED_FIFO priority of this system."""
    lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not lo <= priority <= hi:
        raise ConfigError(f"--rt-priority must be in [{lo}, {hi}], got {priority}")


def pin_cpu(cpu: int) -> None:
    try:
        os.sched_setaffinity(0, {cpu})
    except (OSError, ValueError) as exc:
        raise RealtimeError(f"--cpu {cpu}: cannot pin to that CPU: {exc}") from None


def set_fifo_priority(priority: int) -> None:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise RealtimeError(
            f"--rt-priority {priority}: SCHED_FIFO is not permitted for this user "
            "(needs CAP_SYS_NICE or an rtprio limit in /etc/security/limits.conf); "
            "running with the normal scheduler"
        ) from None
    except (OSError, ValueError) as exc:
        raise RealtimeError(f"--rt-priority {priority}: {exc}") from None


class GcPolicy:
    def __init__(self) -> None:
        self._young = 0

    def freeze(self) -> None:
        """Call once, after start-up: freeze what exists and stop automatic collection."""
        gc.collect()
        gc.freeze()
        gc.disable()

    def collect_in_slack(self, slack_ns: int) -> None:
        """Collect the young generation if there is time before the next deadline."""
        if slack_ns < _GC_SLACK_NS or gc.get_count()[0] < 700:
            return
        self._young += 1
        gc.collect(1 if self._young % _GC_FULL_EVERY == 0 else 0)

    def restore(self) -> None:
        gc.enable()
