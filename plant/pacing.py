"""Wall-clock pacing of the real-time plant: absolute deadlines, late steps counted.

Tick k is due at start + k * period. `Deadlines.wait(k)` sleeps until then (in slices, so that a
stop request is seen within `SLICE_S`) and reports whether tick k starts late, that is more
than `late_tolerance_s` after its deadline. Late ticks are not skipped: the plant runs them back
to back until it has caught up, so that plant time keeps tracking wall time, and counts each.

This module knows only the monotonic clock: nothing of the simulator or of Zenoh.
"""

from __future__ import annotations

import time
from collections.abc import Callable

SLICE_S = 0.05  # longest single sleep: bounds how long a stop request can go unseen


class Deadlines:
    """Absolute deadlines of a fixed-rate loop. Never spins: it sleeps or it is late."""

    def __init__(
        self,
        period_s: float,
        late_tolerance_s: float,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.period_s = period_s
        self.late_tolerance_s = late_tolerance_s
        self._clock = clock
        self._sleep = sleep
        self._start = clock()

    def restart(self) -> None:
        """Make tick 0 due now."""
        self._start = self._clock()

    def due(self, tick: int) -> float:
        return self._start + tick * self.period_s

    def wait(self, tick: int, stop: Callable[[], bool]) -> bool:
        """Sleep until tick `tick` is due (or `stop()`); True when it starts late."""
        deadline = self.due(tick)
        now = self._clock()
        while now < deadline and not stop():
            self._sleep(min(deadline - now, SLICE_S))
            now = self._clock()
        return now > deadline + self.late_tolerance_s
