"""The actuator model's formulas, one limit at a time."""

from __future__ import annotations

import pytest

from plant.actuator import (
    DriveLimiter,
    DriveLimits,
    Motion,
    Wheels,
    limit_change,
    saturate,
)
from plant.scene import RobotSpec

pytestmark = pytest.mark.timeout(30)

LIMITS = DriveLimits.of(RobotSpec("R"))  # r 0.05 m, L 0.30 m, 20 rad/s, 40 and 400 rad/s^2


def test_wheel_speeds_round_trip() -> None:
    wheels = LIMITS.wheels(Motion(0.5, 1.0))
    assert wheels == Wheels((0.5 + 0.15) / 0.05, (0.5 - 0.15) / 0.05)
    back = LIMITS.motion(wheels)
    assert back.v_mps == pytest.approx(0.5, abs=1e-15)
    assert back.w_radps == pytest.approx(1.0, abs=1e-15)


def test_speed_limit_is_one_metre_per_second_straight() -> None:
    assert RobotSpec("R").max_speed_mps == pytest.approx(1.0)
    assert saturate(Motion(2.0, 0.0), LIMITS) == Motion(1.0, 0.0)
    assert saturate(Motion(-3.0, 0.0), LIMITS) == Motion(-1.0, 0.0)


def test_saturation_keeps_the_curvature() -> None:
    out = saturate(Motion(1.0, 2.0), LIMITS)  # right wheel (1 + 0.3)/0.05 = 26 rad/s
    assert out.w_radps / out.v_mps == pytest.approx(2.0)
    assert max(abs(w) for w in (LIMITS.wheels(out).right_radps, LIMITS.wheels(out).left_radps)) == (
        pytest.approx(20.0)
    )


def test_values_within_the_limits_pass_unchanged_bit_for_bit() -> None:
    m = Motion(0.3141592653589793, -0.2718281828459045)
    assert saturate(m, LIMITS) is m
    assert limit_change(m, Motion(0.31, -0.27), 0.4, LIMITS) is m
    # At the limit give or take round-off: unchanged too.
    edge = Motion(0.02 * (1 + 1e-12), 0.0)
    assert limit_change(edge, Motion(0.0, 0.0), 0.4, LIMITS) is edge


def test_acceleration_limit_scales_both_wheel_changes_together() -> None:
    out = limit_change(Motion(1.0, 1.0), Motion(0.0, 0.0), 0.4, LIMITS)
    # Wheel changes 26 and 14 rad/s scaled by 0.4/26: the (dv, dw) direction is kept.
    assert out.w_radps / out.v_mps == pytest.approx(1.0)
    wheels = LIMITS.wheels(out)
    assert max(abs(wheels.right_radps), abs(wheels.left_radps)) == pytest.approx(0.4)


def test_limiter_uses_the_brake_limit_when_braking() -> None:
    limiter = DriveLimiter(LIMITS, 0.01)
    limiter.previous = Motion(1.0, 0.0)
    # (A field at a time: the compiled Motion takes only floats, not pytest.approx.)
    for braking, v in ((False, 0.98), (True, 0.78)):
        out = limiter.limit(Motion(0.0, 0.0), braking=braking)
        assert (out.v_mps, out.w_radps) == (pytest.approx(v), 0.0)
    steps = 0
    while limiter.previous != Motion(0.0, 0.0):
        limiter.limit(Motion(0.0, 0.0), braking=True)
        steps += 1
    assert steps == 4  # 0.78 m/s at 0.2 m/s per 10 ms step
