"""Which plant tick each sample of an estimator began at: the bookkeeping that maps an
estimator's sample index to the plant's clock and back (onsets are located by index, reported
and shared between channels by tick). This module knows nothing but integers.
"""

from __future__ import annotations


def push(ticks: list[int], tick: int, window: int) -> None:
    ticks.append(tick)
    if len(ticks) > window + 1:
        del ticks[0]


def tick_of(ticks: list[int], count: int, index: int) -> int:
    """The plant tick of sample `index` of an estimator that has taken `count` samples, the
    last len(`ticks`) of which began at `ticks` (-1 if none)."""
    first = count - len(ticks)
    i = min(max(index - first, 0), len(ticks) - 1)
    return ticks[i] if ticks else -1


def index_at(ticks: list[int], count: int, tick: int) -> int:
    """The index of the first sample beginning at or after plant tick `tick` (`count`: none)."""
    first = count - len(ticks)
    for i, t in enumerate(ticks):
        if t >= tick:
            return first + i
    return count
