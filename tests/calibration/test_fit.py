"""The fitter of y = a·e^(−b·x) + c: recovery of known coefficients, SSE/RMSE as defined, and
clear, typed failures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lab.calibration.experiment import Leg, Trial, TrialResult
from lab.calibration.fit import MIN_POINTS, FitError, fit_exp_decay
from lab.calibration.sweep import FitRange, best_gain, fit_level

GAINS = np.arange(0.5, 6.0 + 1e-9, 0.25)  # the default sweep: 23 gains


def model(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    return a * np.exp(-b * x) + c


@pytest.mark.parametrize(
    ("a", "b", "c"),
    [(16.0635, 1.1144, 1.5081), (31.9441, 0.6521, 2.1744), (5.0, 3.0, 0.0), (40.0, 0.3, 10.0)],
)
def test_noise_free_recovery_is_exact(a: float, b: float, c: float) -> None:
    f = fit_exp_decay(GAINS, model(GAINS, a, b, c))
    assert_allclose((f.a, f.b, f.c), (a, b, c), rtol=1e-6, atol=1e-8)
    assert f.sse < 1e-12
    assert f.points == GAINS.size
    assert not f.b_at_bound


@pytest.mark.parametrize("seed", range(5))
def test_recovery_under_noise(seed: int) -> None:
    # σ = 0.2 s on settling times of 3–13 s. Over 200 seeds the worst relative error was
    # 9 % on a, 10 % on b and 0.20 s on c: the tolerances below hold with margin.
    rng = np.random.default_rng(seed)
    y = model(GAINS, 20.0, 1.2, 3.0) + rng.normal(0.0, 0.2, GAINS.size)
    f = fit_exp_decay(GAINS, y)
    assert_allclose(f.a, 20.0, rtol=0.15)
    assert_allclose(f.b, 1.2, rtol=0.15)
    assert_allclose(f.c, 3.0, atol=0.25)
    # the noise is what is left: RMSE close to σ
    assert_allclose(f.rmse, 0.2, rtol=0.5)


def test_more_points_fit_tighter() -> None:
    rng = np.random.default_rng(7)
    x = np.repeat(GAINS, 8)
    y = model(x, 20.0, 1.2, 3.0) + rng.normal(0.0, 0.2, x.size)
    f = fit_exp_decay(x, y)
    assert_allclose((f.a, f.b, f.c), (20.0, 1.2, 3.0), rtol=0.05, atol=0.05)


def test_sse_and_rmse_are_the_direct_computation() -> None:
    rng = np.random.default_rng(3)
    y = model(GAINS, 12.0, 0.9, 2.0) + rng.normal(0.0, 0.3, GAINS.size)
    f = fit_exp_decay(GAINS.tolist(), y.tolist())
    residuals = [yi - f.predict(xi) for xi, yi in zip(GAINS, y, strict=True)]
    sse = math.fsum(r * r for r in residuals)
    assert f.sse == pytest.approx(sse, rel=1e-12)
    # MATLAB's convention, the paper's Table 2: RMSE = sqrt(SSE / (n - 3))
    assert f.rmse == pytest.approx(math.sqrt(sse / (GAINS.size - 3)), rel=1e-12)


def test_table_2_follows_the_same_rmse_convention() -> None:
    # SSE / RMSE^2 = n - 3 = 17 for every level of the paper's Table 2 (20 points each)
    for sse, rmse in ((2.3525, 0.3720), (4.0741, 0.4895), (8.3241, 0.6992), (5.1503, 0.5504)):
        assert sse / rmse**2 == pytest.approx(17.0, abs=0.05)


def test_least_squares_optimum() -> None:
    # no small change of (a, b, c) lowers the SSE
    rng = np.random.default_rng(11)
    y = model(GAINS, 25.0, 1.5, 4.0) + rng.normal(0.0, 0.3, GAINS.size)
    f = fit_exp_decay(GAINS, y)

    def sse(a: float, b: float, c: float) -> float:
        r = y - model(GAINS, a, b, c)
        return float(np.dot(r, r))

    for da, db, dc in ((1e-3, 0, 0), (0, 1e-4, 0), (0, 0, 1e-3)):
        for sign in (1, -1):
            assert sse(f.a + sign * da, f.b + sign * db, f.c + sign * dc) >= f.sse - 1e-12


def test_floor_is_never_negative() -> None:
    y = model(GAINS, 10.0, 0.5, -2.0)  # a true floor below zero
    f = fit_exp_decay(GAINS, y)
    assert f.c == 0.0 and f.a > 0 and f.b > 0


@pytest.mark.parametrize(
    ("xs", "ys", "message"),
    [
        ([1.0, 2.0, 3.0], [5.0, 3.0, 2.0], f"3 points, need at least {MIN_POINTS}"),
        ([], [], "0 points"),
        ([1.0, 1.0, 2.0, 2.0], [5.0, 5.1, 3.0, 3.1], "2 distinct gains"),
        ([1.0, 2.0, 3.0, 4.0], [5.0, math.nan, 2.0, 1.0], "finite"),
        ([1.0, 2.0, 3.0, 4.0, 5.0], [1.0, 2.0, 3.0, 4.0, 5.0], "does not fall"),
    ],
)
def test_clear_failures(xs: list[float], ys: list[float], message: str) -> None:
    with pytest.raises(FitError, match=message):
        fit_exp_decay(xs, ys)


def _result(gamma: float, gain: float, seed: int, settling: float) -> TrialResult:
    leg = Leg(("L",), (settling,), (1.0,), (0.0,), (frozenset(),), (gain,), 10.0, True)
    return TrialResult(Trial(gamma, gain, seed), leg)


def test_level_with_too_few_settled_points_keeps_the_reason() -> None:
    results = [_result(0.8, x, 0, y) for x, y in ((1, math.nan), (2, math.nan), (3, 9.0), (4, 8.0))]
    lv = fit_level(0.8, results)
    assert lv.fit is None
    assert lv.never_settled == 2 and lv.used == 2
    assert "2 points, need at least 4" in lv.error and "2 of 4 runs settled" in lv.error
    with pytest.raises(FitError, match="level γ = 0.8: 2 points"):
        lv.level()


def test_falling_range_leaves_out_gains_beyond_the_best() -> None:
    xs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    ys = [10.0, 6.0, 4.5, 4.0, 5.0, 9.0]  # overshoot beyond x = 4
    results = [_result(0.2, x, 0, y) for x, y in zip(xs, ys, strict=True)]
    assert best_gain(xs, ys) == 4.0
    falling = fit_level(0.2, results)
    assert falling.cut_gain == 4.0 and falling.used == 4 and falling.past_cut == 2
    assert falling.fit is not None and falling.fit.points == 4
    every = fit_level(0.2, results, fit_range=FitRange.ALL)
    assert every.used == 6 and every.past_cut == 0
    assert every.fit is not None and every.fit.rmse > falling.fit.rmse


def test_best_gain_needs_every_seed_settled() -> None:
    xs = [1.0, 1.0, 2.0, 2.0]
    assert best_gain(xs, [5.0, 6.0, 3.0, math.nan]) == 1.0
    assert math.isnan(best_gain(xs, [math.nan, 6.0, 3.0, math.nan]))
