"""The grid's pair search gives what the double loop over every pair gives: every pair within
the distance, in the same order, and the same closest distance to the bit."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from controller.core.pairs import (
    _grid_pairs,
    closest_distance_m,
    least_hypot,
    near_pair_arrays,
    near_pairs,
)


def _points(seed: int) -> tuple[list[float], list[float], float]:
    rnd = random.Random(seed)
    n = rnd.randint(0, 60)
    side = rnd.choice([0.5, 5.0, 40.0, 1e4, 1e7])  # 1e7: beyond the grid's trusted range
    within = rnd.choice([0.005, 0.5, 2.0, 2.3])  # 0.005: cells too small to trust
    xs = [rnd.uniform(-side, side) for _ in range(n)]
    ys = [rnd.uniform(-side, side) for _ in range(n)]
    if seed % 3 == 0:  # on the cells' edges and exactly `within` apart
        xs = [within * round(x / within) for x in xs]
        ys = [within * round(y / within) for y in ys]
    return xs, ys, within


@pytest.mark.parametrize("seed", range(60))
def test_the_grid_finds_what_every_pair_finds(seed: int) -> None:
    xs, ys, within = _points(seed)
    n = len(xs)
    pairs = near_pairs(xs, ys, within)
    assert list(pairs) == sorted(set(pairs))
    found = set(pairs)
    closest = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = xs[i] - xs[j], ys[i] - ys[j]
            if dx * dx + dy * dy <= within * within:
                assert (i, j) in found
            closest = min(closest, math.hypot(dx, dy))
    assert closest_distance_m(xs, ys, within) == closest
    assert closest_distance_m(xs, ys, within, pairs) == closest
    # Measured by the caller, not listed (the safety barrier on arrays): the same float, also
    # when no near pair is within `within` and the grid must grow.
    near_best = min((math.hypot(xs[i] - xs[j], ys[i] - ys[j]) for i, j in pairs), default=math.inf)
    counted = closest_distance_m(xs, ys, within, near_best_m=near_best, near_count=len(pairs))
    assert counted == closest


@pytest.mark.parametrize("seed", range(60))
def test_the_grid_on_arrays_finds_the_same_pairs_in_the_same_order(seed: int) -> None:
    """The same grid as the loop's (which near_pairs uses from _GRID_MIN_POINTS points on)."""
    xs, ys, within = _points(seed)
    found = near_pair_arrays(np.array(xs), np.array(ys), within)
    grid = _grid_pairs(xs, ys, within)
    if found is None:  # not trusted, or fewer than two points
        assert grid is None or len(xs) < 2
        return
    assert grid is not None
    assert list(zip(found[0].tolist(), found[1].tolist(), strict=True)) == list(grid)


def test_far_apart_points_still_give_their_distance() -> None:
    # no pair within the first grid's width: it is widened until one is
    assert closest_distance_m([0.0, 30.0, 0.0] * 5, [0.0, 0.0, 45.0] * 5, 1.0) == 0.0
    xs = [10.0 * i for i in range(20)]
    assert closest_distance_m(xs, [0.0] * 20, 1.0) == 10.0
    assert closest_distance_m([1.0], [2.0], 1.0) == math.inf


def test_non_finite_coordinates_fall_back_to_every_pair() -> None:
    xs = [float(i) for i in range(20)] + [math.nan, math.inf]
    ys = [0.0] * 22
    assert (0, 21) in near_pairs(xs, ys, 0.5)
    assert closest_distance_m(xs, ys, 0.5) == 1.0


@pytest.mark.parametrize("seed", range(40))
def test_least_hypot_is_the_least_of_every_hypot(seed: int) -> None:
    """Measured with hypot only near the least squared distance: the same float as hypot over
    every pair, at any scale (subnormal squares and 1e200 included), with ties, coincident
    points and non-finite coordinates."""
    rnd = random.Random(seed)
    scale = rnd.choice([1e-170, 1e-150, 1e-5, 1.0, 3.0, 1e150, 1e200])
    n = rnd.randint(0, 12)
    xs = [scale * rnd.choice([rnd.uniform(-1, 1), 0.5, -0.5, 0.25]) for _ in range(n)]
    ys = [scale * rnd.choice([rnd.uniform(-1, 1), 0.5, 0.0]) for _ in range(n)]
    if n > 2 and seed % 4 == 0:
        xs[1], ys[1] = xs[0], ys[0]
    if n > 2 and seed % 5 == 0:
        xs[2] = rnd.choice([math.inf, -math.inf, math.nan])
    pairs = tuple((i, j) for i in range(n) for j in range(i + 1, n))
    every = math.inf
    for i, j in pairs:
        every = min(every, math.hypot(xs[i] - xs[j], ys[i] - ys[j]))
    assert repr(least_hypot(xs, ys, pairs)) == repr(every)
