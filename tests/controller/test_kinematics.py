"""Geometry and actuator limits, against closed forms."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller.core.kinematics import (
    LIMIT_MARGIN,
    Pose2,
    RobotLimits,
    arc_step,
    compose,
    inverse,
    wrap,
)
from protocol.errors import ConfigError

LIM = RobotLimits()
speeds = st.floats(-5.0, 5.0, allow_nan=False)
turns = st.floats(-20.0, 20.0, allow_nan=False)


def test_default_limits_are_the_plants() -> None:
    assert LIM.v_max_mps == pytest.approx(1.0)
    assert LIM.w_max_radps == pytest.approx(20 / 3)
    assert LIM.wheel_speeds(1.0, 0.0) == pytest.approx((20.0, 20.0))


def test_wrap() -> None:
    assert wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap(-7.0) == pytest.approx(-7.0 + 2 * math.pi)
    assert abs(wrap(1e5)) <= math.pi


EDGES = (0.0, -0.0, math.pi, -math.pi, 5e-324, math.tau, -math.tau, 1e300, math.nan)


@given(st.floats(allow_nan=True, allow_infinity=False) | st.sampled_from(EDGES))
def test_wrap_is_the_remainder_bit_for_bit(angle: float) -> None:
    # The fast path for angles already in [-pi, pi] must give what math.remainder gives: the
    # same bits, the sign of a zero included, and nan for nan.
    folded = math.remainder(angle, math.tau)
    if math.isnan(folded):
        assert math.isnan(wrap(angle))
    else:
        assert math.copysign(1.0, wrap(angle)) == math.copysign(1.0, folded)
        assert wrap(angle) == folded


def test_wrap_either_side_of_pi() -> None:
    for edge in (math.nextafter(math.pi, 0.0), math.pi, math.nextafter(math.pi, 4.0)):
        assert wrap(edge) == math.remainder(edge, math.tau)
        assert wrap(-edge) == math.remainder(-edge, math.tau)
    assert wrap(math.nextafter(math.pi, 4.0)) < 0.0  # past pi: folded to the other side


def test_compose_and_inverse() -> None:
    a = Pose2(1.0, 2.0, math.pi / 2)
    b = Pose2(-1.0, 1.0, 0.3)
    c = compose(a, b)
    assert (c.x, c.y, c.theta) == pytest.approx((0.0, 1.0, math.pi / 2 + 0.3))
    ident = compose(a, inverse(a))
    assert (ident.x, ident.y, ident.theta) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_arc_step_is_exact_for_a_circle() -> None:
    # quarter circle of radius 1 in 100 steps
    pose = Pose2(0.0, 0.0, 0.0)
    for _ in range(100):
        pose = arc_step(pose, math.pi / 2, math.pi / 2, 0.01)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-12)


def test_arc_step_straight_is_the_papers_euler_step() -> None:
    p = arc_step(Pose2(1.0, 1.0, 0.5), 0.3, 0.0, 0.1)
    assert (p.x, p.y) == pytest.approx((1 + 0.03 * math.cos(0.5), 1 + 0.03 * math.sin(0.5)))


@given(speeds, turns)
def test_saturation_keeps_curvature_and_limits(v: float, w: float) -> None:
    sv, sw = LIM.saturate(v, w)
    assert LIM.within_speed(sv, sw)
    # Commands are kept a hair (LIMIT_MARGIN) inside the limit, so that the plant's own
    # limiter, fed the same numbers, never rescales them.
    inner = RobotLimits(wheel_speed_max_radps=LIM.wheel_speed_max_radps * (1 - LIMIT_MARGIN))
    if inner.within_speed(v, w):
        assert (sv, sw) == (v, w)
    else:
        assert sv * w == pytest.approx(sw * v, abs=1e-9)  # same ratio
        assert abs(sv) <= abs(v) and abs(sw) <= abs(w)


@given(speeds, turns, speeds, turns)
def test_acceleration_limit(v: float, w: float, pv: float, pw: float) -> None:
    pv, pw = LIM.saturate(pv, pw)
    tv, tw = LIM.saturate(v, w)
    nv, nw = LIM.limit_accel(tv, tw, pv, pw, 0.01)
    assert LIM.within_accel(nv, nw, pv, pw, 0.01)
    assert LIM.within_speed(nv, nw)


def test_acceleration_limit_numbers() -> None:
    # 40 rad/s² · 0.01 s · 0.05 m = 0.02 m/s per step, straight
    assert LIM.limit_accel(1.0, 0.0, 0.0, 0.0, 0.01) == pytest.approx((0.02, 0.0))
    assert LIM.limit_accel(0.01, 0.0, 0.0, 0.0, 0.01) == (0.01, 0.0)


@pytest.mark.parametrize("field", ["wheel_radius_m", "track_m", "wheel_speed_max_radps"])
def test_limits_validate(field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        RobotLimits(**{field: 0.0})  # type: ignore[arg-type]
