"""Fixed-rate pacing on absolute deadlines, with a clock passed in so tests can fake it.

Tick k is due at start + k·T. The pacer sleeps until shortly before the deadline, then spins the
last stretch (sleep alone wakes up to ~100 µs late on Linux). A tick that starts late but before
the next deadline runs at once; when one or more whole deadlines have passed, they are counted as
overruns and skipped, never run back to back (as ros2_control's controller manager does), so a
stall does not turn into a burst of catch-up commands. `SlackJob` schedules work that is not
part of any tick (the 10 Hz Status) into the time between ticks. This module knows nothing of
what a tick or a job does.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int: ...

    def sleep_ns(self, duration_ns: int) -> None: ...


class SystemClock:
    """CLOCK_MONOTONIC: never jumps with NTP or the date."""

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_ns(self, duration_ns: int) -> None:
        if duration_ns > 0:
            time.sleep(duration_ns / 1e9)


@dataclass(frozen=True, slots=True)
class TickSlot:
    tick: int
    deadline_ns: int
    start_ns: int  # when the pacer let the tick start
    skipped: int  # deadlines skipped just before this tick (overruns)

    @property
    def lateness_ns(self) -> int:
        return self.start_ns - self.deadline_ns


class Pacer:
    """Hands out tick slots on absolute deadlines. `wait()` blocks until the next one is due."""

    def __init__(self, period_ns: int, clock: Clock, *, spin_ns: int = 150_000) -> None:
        if period_ns <= 0:
            raise ValueError(f"period must be > 0 ns, got {period_ns}")
        self.period_ns = period_ns
        self._clock = clock
        self._spin_ns = max(0, min(spin_ns, period_ns // 2))
        self._start_ns = clock.now_ns()
        self._next_tick = 0
        self.overruns = 0

    @property
    def start_ns(self) -> int:
        return self._start_ns

    def deadline_ns(self, tick: int) -> int:
        return self._start_ns + tick * self.period_ns

    def wait(self) -> TickSlot:
        tick = self._next_tick
        deadline = self.deadline_ns(tick)
        now = self._clock.now_ns()
        skipped = 0
        if now >= deadline + self.period_ns:
            skipped = (now - deadline) // self.period_ns
            tick += skipped
            deadline = self.deadline_ns(tick)
            self.overruns += skipped
        elif now < deadline:
            self._clock.sleep_ns(deadline - self._spin_ns - now)
            while (now := self._clock.now_ns()) < deadline:
                pass  # the last ~150 µs: sleeping here would overshoot the deadline
        self._next_tick = tick + 1
        return TickSlot(tick, deadline, now, skipped)


class SlackJob:
    """A periodic job run between ticks, never in the way of the next one if it can help it.

    Due every `period_ns` (from its last run). `due(now, slack)` says whether to run it now:
    when it is due and the slack before the next deadline exceeds the longest of its last
    `memory` runs; or, whatever the slack, once it is a whole period overdue (a loop with no
    slack left still reports). `slack_ns=None`: no deadline to keep (lockstep), due is enough.
    """

    def __init__(self, period_ns: int, *, memory: int = 8) -> None:
        if period_ns <= 0:
            raise ValueError(f"period must be > 0 ns, got {period_ns}")
        self.period_ns = period_ns
        self._next_ns: int | None = None  # None: never ran, due at once
        self._costs_ns: deque[int] = deque(maxlen=memory)

    def due(self, now_ns: int, slack_ns: int | None) -> bool:
        if self._next_ns is None:
            return True
        if now_ns < self._next_ns:
            return False
        if slack_ns is None or now_ns - self._next_ns >= self.period_ns:
            return True
        return slack_ns > max(self._costs_ns, default=0)

    def ran(self, start_ns: int, end_ns: int) -> None:
        """The job ran from `start_ns` to `end_ns`: next due a period after it started."""
        self._next_ns = start_ns + self.period_ns
        self._costs_ns.append(end_ns - start_ns)
