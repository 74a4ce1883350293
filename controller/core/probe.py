"""The way back from FAILED: a short, slow, straight probe move, now and then.

A FAILED robot is stopped and bypassed, so it gives no evidence of recovery by itself. Every
`interval_s` of plant time (doubling after each failed probe, up to `interval_max_s`) and only
when no other robot is within `clearance_m`, it is commanded straight ahead at `speed_mps` for
`duration_s` (0.15 m/s for 0.4 s: about 5 cm), then to stop. The estimator and the stuck test
watch the move from a fresh start; the caller decides from them whether the robot recovered.

This module knows nothing of estimators, modes or messages: it only schedules the move.
"""

from __future__ import annotations

import enum


class ProbePhase(enum.Enum):
    WAITING = "waiting"  # until the next probe is due
    DRIVING = "driving"  # commanded forward
    DONE = "done"  # the move is over: the caller evaluates, then calls `result`


class Probe:
    """The probe schedule of one FAILED robot. Times are plant times, s."""

    __slots__ = ("_interval", "_interval_max", "_duration", "_wait", "phase", "_next_t", "_end_t")

    def __init__(self, interval_s: float, interval_max_s: float, duration_s: float) -> None:
        self._interval = interval_s
        self._interval_max = interval_max_s
        self._duration = duration_s
        self._wait = interval_s
        self.phase = ProbePhase.WAITING
        self._next_t = 0.0
        self._end_t = 0.0

    def arm(self, t: float) -> None:
        """The robot became FAILED at plant time `t`: the first probe is due one interval on."""
        self._wait = self._interval
        self.phase = ProbePhase.WAITING
        self._next_t = t + self._wait

    def drive(self, t: float, clear: bool) -> bool:
        """Whether to command the probe's forward speed at plant time `t` (`clear`: no robot
        within the clearance). Starts a due probe, ends one whose time is up."""
        if self.phase is ProbePhase.WAITING and t >= self._next_t and clear:
            self.phase = ProbePhase.DRIVING
            self._end_t = t + self._duration
            return True
        if self.phase is ProbePhase.DRIVING:
            if t < self._end_t:
                return True
            self.phase = ProbePhase.DONE
        return False

    def result(self, t: float, healthy: bool) -> None:
        """After DONE: schedule the next probe (later each time) unless the robot recovered."""
        if healthy:
            self.phase = ProbePhase.WAITING
            return
        self._wait = min(2.0 * self._wait, self._interval_max)
        self.phase = ProbePhase.WAITING
        self._next_t = t + self._wait
