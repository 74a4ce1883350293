"""The paper's settling time (§11): the time after which an error stays below 2 % of its initial
value. Pure functions of a series; shared by the controller's `settled` flag, tests, calibration
and analysis. This module knows nothing of robots.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def settling_time(
    times_s: Sequence[float], errors: Sequence[float], fraction: float = 0.02
) -> float:
    """Seconds from the first sample until |error| stays at or below `fraction`·|errors[0]|.

    The answer is the time of the first sample after the last one above the band, minus the
    first sample's time; 0.0 when the series never leaves the band; NaN when the last sample is
    still above it (never settled within the series) or the series is empty.
    Raises ValueError when the two series differ in length.
    """
    if len(times_s) != len(errors):
        raise ValueError(f"times_s has {len(times_s)} samples, errors {len(errors)}")
    if not errors:
        return math.nan
    band = fraction * abs(errors[0])
    last_out = -1
    for i, e in enumerate(errors):
        if not abs(e) <= band:  # NaN errors count as outside
            last_out = i
    if last_out == len(errors) - 1:
        return math.nan
    return float(times_s[last_out + 1] - times_s[0])


class SettleTracker:
    """Online version for a live error: settled once below the band and until it leaves it.

    The band is `fraction` of the error at the last disturbance (`reset`), never narrower than
    `floor_m` so that a tiny initial error does not ask for a precision the sensors lack.
    """

    __slots__ = ("_band", "_fraction", "_floor", "_pending", "settled")

    def __init__(self, fraction: float = 0.02, floor_m: float = 0.0) -> None:
        self._fraction = fraction
        self._floor = floor_m
        self._band = math.inf
        self._pending = True  # the next error sets the band
        self.settled = False

    def reset(self) -> None:
        """A disturbance (goal change, mode change): the next error is the new reference."""
        self._pending = True
        self.settled = False

    def update(self, error: float, held: bool = False) -> bool:
        """Settled: `error` within the band, and not `held` back (a follower whose reference
        has not settled yet has not either)."""
        if self._pending:
            self._band = max(self._fraction * abs(error), self._floor)
            self._pending = False
        self.settled = not held and abs(error) <= self._band
        return self.settled
