"""Rolling timing statistics of a fixed-rate loop: period error and compute time.

Samples go into preallocated ring buffers (no allocation per tick); percentiles are computed
only when a snapshot is asked for (10 Hz), off the per-tick path. A snapshot partitions each
window once around the ranks it needs (the two neighbours of the p50 and p99 ranks, and the
last for the maximum) and interpolates linearly between neighbours, as `np.percentile`'s
default does: the same values to float round-off, at less than half its cost (~80 µs instead of
~190 µs for both windows of 10 000 samples here: `np.percentile` partitions a copy per call and
adds its own overhead, and the snapshot runs between the ticks of a 1 kHz loop). Knows nothing
of Zenoh.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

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
            p = c = (0.0, 0.0, 0.0)
        else:
            p = _p50_p99_max(self._period_err_us[:n])
            c = _p50_p99_max(self._compute_us[:n])
        return LoopStats(
            rate_hz=float(self.rate_hz),
            ticks=self.ticks,
            overruns=self.overruns,
            period_err_p50_us=p[0],
            period_err_p99_us=p[1],
            period_err_max_us=p[2],
            compute_p50_us=c[0],
            compute_p99_us=c[1],
            compute_max_us=c[2],
        )


def _p50_p99_max(samples: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    """The 50th and 99th percentiles (linear between the neighbouring ranks) and the maximum."""
    n = len(samples)
    ranks = [q * (n - 1) for q in (0.50, 0.99)]
    below = [int(r) for r in ranks]
    kth = sorted({*below, *(min(b + 1, n - 1) for b in below), n - 1})
    ordered = np.partition(samples, kth)
    out = []
    for rank, lo in zip(ranks, below, strict=True):
        a, b = float(ordered[lo]), float(ordered[min(lo + 1, n - 1)])
        out.append(a + (b - a) * (rank - lo))
    return out[0], out[1], float(ordered[n - 1])
