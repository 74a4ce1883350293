"""Gain resolution (paper §9.4) against hand-computed values from Table 4."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller.core.gains import resolve_gain
from controller.core.table import CoefficientTable, Level, OutOfRangePolicy, builtin_table

T4 = builtin_table()


def test_table4_gamma_02_target_2s() -> None:
    # x = −(1/1.1144)·ln((2.0 − 1.5081)/16.0635) = 3.1282
    r = resolve_gain(T4, 0.2, 2.0, 1.0, 5.0)
    assert r.x == pytest.approx(3.1282, abs=1e-4)
    assert r.x_raw == r.x
    assert r.feasible and not r.saturated and not r.floored and r.in_range
    assert r.predicted_settling_s == pytest.approx(2.0, rel=1e-12)
    # x* = ln(16.0635/0.1)/1.1144 = 4.5577; E = x/y(x) = 3.1282/2.0
    assert r.plateau_gain == pytest.approx(4.5577, abs=1e-4)
    assert r.efficiency == pytest.approx(3.1282 / 2.0, abs=1e-4)


def test_interpolated_midpoint() -> None:
    # γ = 0.5: a = 26.495, b = 1.1406, c = 1.8678 → x = −ln(0.1322/26.495)/1.1406 = 4.6470
    r = resolve_gain(T4, 0.5, 2.0, 1.0, 5.0)
    assert (r.a, r.b, r.c) == pytest.approx((26.495, 1.1406, 1.8678))
    assert r.x == pytest.approx(4.6470, abs=1e-4)
    # γ = 0.3, y = 2.5 s: a = 18.6728, b = 1.1230, c = 1.6023 → x = 2.7026
    assert resolve_gain(T4, 0.3, 2.5, 1.0, 5.0).x == pytest.approx(2.7026, abs=1e-4)


def test_infeasible_target_saturates_at_x_max() -> None:
    r = resolve_gain(T4, 0.8, 2.0, 1.0, 5.0)  # c = 2.1744 > 2.0
    assert not r.feasible and r.saturated
    assert r.x == 5.0 and math.isnan(r.x_raw)
    assert "INFEASIBLE" in r.describe()
    assert resolve_gain(T4, 0.8, 2.1744, 1.0, 5.0).feasible is False  # y_target = c


def test_feasible_but_beyond_x_max_saturates() -> None:
    r = resolve_gain(T4, 0.2, 1.55, 1.0, 5.0)  # needs x = 5.3383
    assert r.feasible and r.saturated and r.x == 5.0
    assert r.x_raw == pytest.approx(5.3383, abs=1e-4)
    assert "SATURATED" in r.describe()


def test_never_below_x_nom() -> None:
    r = resolve_gain(T4, 0.2, 10.0, 1.0, 5.0)  # the table asks 0.5720
    assert r.floored and r.x == 1.0 and r.x_raw == pytest.approx(0.5720, abs=1e-4)
    assert "floored" in r.describe()


def test_out_of_range_policies() -> None:
    clamp = resolve_gain(T4, 0.1, 2.0, 1.0, 5.0, OutOfRangePolicy.CLAMP)
    assert clamp.x == resolve_gain(T4, 0.2, 2.0, 1.0, 5.0).x and not clamp.in_range
    ext = resolve_gain(T4, 0.1, 2.0, 1.0, 5.0, OutOfRangePolicy.EXTRAPOLATE)
    # a = 13.4542, b = 1.1058, c = 1.4139 → x = −ln(0.5861/13.4542)/1.1058 = 2.8337
    assert ext.x == pytest.approx(-math.log((2.0 - 1.4139) / 13.4542) / 1.1058, rel=1e-9)
    assert ext.x == pytest.approx(2.8337, abs=1e-4)
    hi_clamp = resolve_gain(T4, 0.95, 3.0, 1.0, 5.0, OutOfRangePolicy.CLAMP)
    assert hi_clamp.c == 2.1744
    hi_ext = resolve_gain(T4, 0.95, 3.0, 1.0, 5.0, OutOfRangePolicy.EXTRAPOLATE)
    assert hi_ext.c == pytest.approx(2.1744 + 0.75 * (2.1744 - 2.0391))
    assert "policy extrapolate" in hi_ext.describe()


def test_plateau_eps() -> None:
    r = resolve_gain(T4, 0.2, 2.0, 1.0, 5.0, plateau_eps_s=0.01)
    assert r.plateau_gain == pytest.approx(math.log(16.0635 / 0.01) / 1.1144)


@given(
    st.floats(0.0, 1.0),
    st.floats(0.01, 100.0),
    st.sampled_from(OutOfRangePolicy),
)
def test_always_within_bounds(gamma: float, target: float, policy: OutOfRangePolicy) -> None:
    r = resolve_gain(T4, gamma, target, 1.0, 5.0, policy)
    assert 1.0 <= r.x <= 5.0
    assert r.saturated == (r.x == 5.0 and (not r.feasible or r.x_raw > 5.0))
    assert math.isfinite(r.efficiency) and math.isfinite(r.plateau_gain)


def test_each_tier_resolves_from_its_own_curves() -> None:
    table = CoefficientTable(
        (Level(0.4, 12.0, 1.0, 2.5, tier=0), Level(0.4, 3.0, 0.8, 5.8, tier=2)), "tiered"
    )
    leader = resolve_gain(table, 0.4, 6.0, 1.0, 5.0, tier=0)
    follower = resolve_gain(table, 0.4, 6.0, 1.0, 5.0, tier=2)
    assert leader.tier == 0 and follower.tier == 2
    assert leader.x == pytest.approx(-math.log(3.5 / 12.0))
    assert follower.x == pytest.approx(-math.log(0.2 / 3.0) / 0.8)
    assert follower.predicted_settling_s == pytest.approx(6.0)
    assert "tier 2" in follower.describe()
    assert resolve_gain(T4, 0.4, 6.0, 1.0, 5.0, tier=2).tier is None  # untiered: every robot
