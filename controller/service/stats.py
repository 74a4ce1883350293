"""Rolling timing statistics of a fixed-rate loop: period error and compute time.

Samples go into preallocated ring buffers (no allocation per tick); percentiles are computed
only when a snapshot is asked for (10 Hz), off the per-tick path. Knows nothing of Zenoh.
"""

from __future__ import annotations

import numpy as np

from protocol.messages import LoopStats


class LoopStatistics:
    def __init__(self, rate_hz: float, window: int = 10_000) -> None:
        self.rate_hz = rate_hz
        self._period_err_us = np.zeros(window)
        self._compute_us = np.zeros(window)
        self._n = 0
        self.ticks = 0
        self.overruns = 0

    def record(self, lateness_ns: int, compute_ns: int, skipped: int = 0) -> None:
        i = self._n % len(self._compute_us)
        self._period_err_us[i] = abs(lateness_ns) / 1e3
        self._compute_us[i] = compute_ns / 1e3
        self._n += 1
        self.ticks += 1
        self.overruns += skipped

    def snapshot(self) -> LoopStats:
        n = min(self._n, len(self._compute_us))
        if n == 0:
            p = np.zeros(3)
            c = np.zeros(3)
        else:
            period = self._period_err_us[:n]
            compute = self._compute_us[:n]
            p = np.array([*np.percentile(period, [50, 99]), period.max()])
            c = np.array([*np.percentile(compute, [50, 99]), compute.max()])
        return LoopStats(
            rate_hz=float(self.rate_hz),
            ticks=self.ticks,
            overruns=self.overruns,
            period_err_p50_us=float(p[0]),
            period_err_p99_us=float(p[1]),
            period_err_max_us=float(p[2]),
            compute_p50_us=float(c[0]),
            compute_p99_us=float(c[1]),
            compute_max_us=float(c[2]),
        )
