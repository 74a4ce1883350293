"""Which pairs of points may be near each other: a grid, so that a fleet's pair search costs
time in proportion to the robots and their near neighbours rather than to every pair.

`near_pairs(xs, ys, within_m)` returns every pair i < j whose points lie in the same or
adjacent cells of a grid a little wider than `within_m`, in the order the double loop over all
pairs would visit them. It is a superset of the pairs closer than `within_m`: the caller still
measures each pair itself, with its own arithmetic, so what it computes from the pairs that
matter is exactly what the double loop would have computed (the safety barrier's constraint
rows and their order, hence its floating-point result, do not change).

The guarantee rests on the cell index `floor(x / cell)` being off by no more than the rounding
of one division: the cells are `1 + _MARGIN` times `within_m` wide, so two points `within_m`
apart are never two cells apart, as long as the coordinates are finite and not so large (or
the cells so small) that the division's rounding approaches the margin. Outside that, every
pair is returned: slower, never wrong.

`near_pair_arrays` is the same search on numpy arrays, for fleets large enough that the
loop over every candidate pair costs more than numpy's fixed cost per call: the same pairs in
the same order, as two index arrays.

`closest_distance_m` and `least_hypot` give the closest two points' distance, the same float
as `math.hypot`'s least over every pair, calling it only for the pairs whose squared distance
is within 1e-9 of the least (a call costs ~0.1 µs; a square, a few nanoseconds compiled).

This module knows nothing of robots, poses or commands.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from controller.core.statics import hypot, isfinite

IndexArray = npt.NDArray[np.intp]
FloatArray = npt.NDArray[np.float64]
# Pairs as a tuple, which the compiled core iterates and unpacks in C (a Sequence's items go
# through Python's iterator protocol, each pair's unpacking too).
Pairs = tuple[tuple[int, int], ...]

# Cells this much wider than the distance they must catch: a pair `within_m` apart is at most
# one cell apart even when both cell indices round the wrong way.
_MARGIN: Final = 1e-6
# The grid is trusted for coordinates up to this size and cells at least _MIN_CELL_M wide:
# there the division's relative rounding (2^-53 of |x| / cell, a few 1e-8 at the extremes) stays
# far below _MARGIN.
_MAX_COORD_M: Final = 1e6
_MIN_CELL_M: Final = 1e-2
# Up to this many points every pair is cheaper than building the grid.
_GRID_MIN_POINTS: Final = 12
# From this many points the callers search on arrays (`near_pair_arrays`): below, numpy's fixed
# cost per call is more than the loop over the pairs. Measured on bench.scale's formations
# for the safety barrier: even at 64 robots, 13 % faster at 128, 42 % at 500 (6.8 against
# 11.7 ms a tick).
ARRAY_MIN_POINTS: Final = 64
_AROUND = tuple((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1))
# A point's column of cells and the two beside it, as offsets of the column's index.
_COLUMNS: Final = np.array([[-1], [0], [1]], dtype=np.int64)


def _every_pair(n: int) -> Pairs:
    return tuple((i, j) for i in range(n) for j in range(i + 1, n))


# A small fleet's pairs are the same tuple each tick: made once.
_SMALL = tuple(_every_pair(n) for n in range(_GRID_MIN_POINTS + 1))


def _all_pairs(n: int) -> Pairs:
    return _SMALL[n] if n < len(_SMALL) else _every_pair(n)


def _grid_pairs(xs: Sequence[float], ys: Sequence[float], within_m: float) -> Pairs | None:
    """near_pairs' answer from the grid, or None where the grid is not trusted."""
    cell = within_m * (1.0 + _MARGIN)
    if not (isfinite(cell) and cell >= _MIN_CELL_M) or not all(
        isfinite(v) and abs(v) <= _MAX_COORD_M for v in (*xs, *ys)
    ):
        return None
    keys = [(math.floor(x / cell), math.floor(y / cell)) for x, y in zip(xs, ys, strict=True)]
    grid: dict[tuple[int, int], list[int]] = {}
    for i, key in enumerate(keys):
        grid.setdefault(key, []).append(i)
    pairs: list[tuple[int, int]] = []
    for i, (kx, ky) in enumerate(keys):
        # i's partners after it, from its cell and the eight around, in ascending order: the
        # pairs come out as the double loop visits them, with no sort of the whole list
        later = [j for dx, dy in _AROUND for j in grid.get((kx + dx, ky + dy), ()) if j > i]
        later.sort()
        pairs.extend((i, j) for j in later)
    return tuple(pairs)


def near_pair_arrays(
    xs: FloatArray, ys: FloatArray, within_m: float
) -> tuple[IndexArray, IndexArray] | None:
    """`near_pairs`' answer from the same grid, as index arrays (i, j): i < j, sorted by i,
    then j; None where the grid is not trusted (the caller then takes `near_pairs`).

    The cell of each point is `floor(x / cell)` as in `_grid_pairs` (the same IEEE division
    and floor, elementwise); the points are sorted by cell, and every point's partners in the
    three columns of cells around it are found by binary search, a range per column."""
    cell = within_m * (1.0 + _MARGIN)
    if not (isfinite(cell) and cell >= _MIN_CELL_M) or len(xs) < 2:
        return None
    if not (np.all(np.abs(xs) <= _MAX_COORD_M) and np.all(np.abs(ys) <= _MAX_COORD_M)):
        return None  # also catches NaN, which no comparison passes
    kx = np.floor(xs / cell).astype(np.int64)
    ky = np.floor(ys / cell).astype(np.int64)
    kx -= kx.min() - 1  # from 1, so that a neighbour's column never wraps into another
    ky -= ky.min() - 1
    width = int(ky.max()) + 2
    ids = kx * width + ky
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    n = len(xs)
    # The three cells (kx + dx, ky - 1 .. ky + 1) of each column are consecutive ids: one
    # range of the sorted points each, for every point and column at once (column-major).
    base = (ids[np.newaxis, :] + _COLUMNS * width).ravel()
    lo = np.searchsorted(sorted_ids, base - 1, side="left")
    counts = np.searchsorted(sorted_ids, base + 1, side="right") - lo
    firsts = np.cumsum(counts) - counts  # where each range starts among all candidates
    run = np.arange(int(counts.sum())) - np.repeat(firsts, counts)
    i = np.repeat(np.tile(np.arange(n), 3), counts)
    j = order[np.repeat(lo, counts) + run]
    later = j > i
    # Each pair comes once (its two cells are in one column), so one sort of i * n + j puts
    # them in the double loop's order.
    key = i[later] * n + j[later]
    key.sort()
    return (key // n).astype(np.intp), (key % n).astype(np.intp)


def near_pairs(xs: Sequence[float], ys: Sequence[float], within_m: float) -> Pairs:
    """Every pair (i, j), i < j, sorted, that may be closer than `within_m` (see the module
    docs): all pairs closer than that, and some farther ones."""
    pairs = None if len(xs) <= _GRID_MIN_POINTS else _grid_pairs(xs, ys, within_m)
    return _all_pairs(len(xs)) if pairs is None else pairs


def closest_distance_m(
    xs: list[float],
    ys: list[float],
    start_m: float,
    near: Pairs | None = None,
    near_best_m: float | None = None,
    near_count: int | None = None,
) -> float:
    """The smallest `hypot(xs[i] - xs[j], ys[i] - ys[j])` over every pair i < j (inf for
    fewer than two points), the same float as the double loop's minimum: over the pairs a grid
    of `start_m` finds (`near`, when the caller has them already, and `near_best_m` their
    minimum, when it has measured them too), the grid doubled until it holds a pair within its
    width (no pair outside it can then be closer) or spans every point (then it holds every
    pair). `near_count` with `near_best_m` and no `near`: the caller measured that many near
    pairs without listing them (on arrays); they are listed here only if the grid must grow."""
    n = len(xs)
    if n < 2:
        return math.inf
    every = n * (n - 1) // 2
    if near is None and near_best_m is not None and near_count is not None:
        if near_best_m <= start_m or near_count == every:
            return near_best_m
        near_best_m = None  # the grid must grow: from its first pairs, listed
    within = start_m
    pairs = near_pairs(xs, ys, within) if near is None else near
    best = near_best_m
    while True:
        if best is None:
            best = least_hypot(xs, ys, pairs)
        if best <= within or len(pairs) == every:
            return best
        within *= 2.0
        grid = _grid_pairs(xs, ys, within)
        spans = grid is not None and within >= max(max(xs) - min(xs), max(ys) - min(ys))
        pairs = _all_pairs(n) if grid is None or spans else grid
        best = None


# Squared distances within this relative band of the least hold the pair `math.hypot` finds
# closest: its rounding and the square's are ~1e-16, so a pair outside is farther for both.
_BAND: Final = 1.0 + 1e-9
# Below this a squared distance may be subnormal (or 0 for a distance that is not), where the
# band's argument fails: then every pair is measured.
_TINY_M2: Final = 1e-280


def least_hypot(xs: list[float], ys: list[float], pairs: Pairs) -> float:
    """The least `hypot(xs[i] - xs[j], ys[i] - ys[j])` over `pairs` (inf for none), the same
    float as over every pair, with `hypot` (~0.1 µs a call) only on the pairs whose squared
    distance is near the least. Lists, not sequences: compiled, a list's item is read in C."""
    least2 = math.inf
    for i, j in pairs:
        dx, dy = xs[i] - xs[j], ys[i] - ys[j]
        least2 = min(least2, dx * dx + dy * dy)
    within2 = least2 * _BAND if least2 >= _TINY_M2 else math.inf
    best = math.inf
    for i, j in pairs:
        dx, dy = xs[i] - xs[j], ys[i] - ys[j]
        if dx * dx + dy * dy <= within2 or not within2 < math.inf:
            best = min(best, hypot(dx, dy))
    return best
