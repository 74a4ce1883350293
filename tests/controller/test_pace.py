"""The formation's pace (controller.core.pace): the goal holder's speed at which every
compensated robot can deliver its place's motion, straight and in turns."""

from __future__ import annotations

import math

import pytest

from controller.core.kinematics import RobotLimits
from controller.core.pace import CURVATURE_SPEED_MIN_MPS, Demand, pace_mps
from protocol.messages import FaultClass, FaultReport

LIMITS = RobotLimits()  # 1 m/s straight, track 0.3 m
MARGIN = 0.8


def wheel(side: str, gamma: float) -> FaultReport:
    cls = FaultClass.WHEEL_LEFT if side == "left" else FaultClass.WHEEL_RIGHT
    left, right = (gamma, 0.0) if side == "left" else (0.0, gamma)
    return FaultReport(cls, gamma_left=left, gamma_right=right)


def test_nothing_asked_is_no_pace() -> None:
    assert pace_mps(0.4, [], LIMITS, MARGIN) == math.inf


@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.5])
def test_driving_straight_the_pace_is_the_margin_of_the_deliverable_speed(gamma: float) -> None:
    demand = Demand(0.4, 0.0, gamma, None)
    got = pace_mps(0.4, [demand], LIMITS, MARGIN)
    assert got == pytest.approx(MARGIN * LIMITS.v_max_mps * (1.0 - gamma))


def test_a_place_outside_a_turn_slows_the_holder_by_its_speed_over_the_holders() -> None:
    """The holder at 0.3 m/s on a 1.5 m radius; a place 1.5 m further out moves at 0.6 m/s."""
    holder_v, w = 0.3, 0.2
    straight = pace_mps(holder_v, [Demand(holder_v, 0.0, 0.4, None)], LIMITS, MARGIN)
    outer = Demand(0.6, w, 0.4, None)
    inner = Demand(0.15, w, 0.4, None)
    got = pace_mps(holder_v, [outer, inner], LIMITS, MARGIN)
    # the outer place's wheels: 0.6/(1 − 0.4) + 0.2·0.15 = 1.03 m/s at the holder's 0.3 m/s
    assert got == pytest.approx(MARGIN * LIMITS.v_max_mps * holder_v / (0.6 / 0.6 + 0.03))
    assert got < straight / 1.9


def test_a_weak_wheel_on_the_outside_of_a_turn_slows_the_holder_more() -> None:
    holder_v, v, w = 0.3, 0.3, 0.5  # the place turns left: its right wheel is the outer one
    weak_outer = pace_mps(holder_v, [Demand(v, w, 0.0, wheel("right", 0.4))], LIMITS, MARGIN)
    weak_inner = pace_mps(holder_v, [Demand(v, w, 0.0, wheel("left", 0.4))], LIMITS, MARGIN)
    assert weak_outer < weak_inner
    outer_rim = (v + 0.5 * w * LIMITS.track_m) / 0.6
    assert weak_outer == pytest.approx(MARGIN * LIMITS.v_max_mps * holder_v / outer_rim)


def test_a_holder_too_slow_to_read_its_curvature_gets_the_straight_line_pace() -> None:
    holder_v = 0.5 * CURVATURE_SPEED_MIN_MPS
    demand = Demand(0.5, 1.0, 0.5, None)  # a place that moves (the frame spins), ignored
    assert pace_mps(holder_v, [demand], LIMITS, MARGIN) == pytest.approx(MARGIN * 0.5)


def test_a_loss_at_one_is_bounded_not_a_division_by_zero() -> None:
    got = pace_mps(0.3, [Demand(0.3, 0.0, 1.0, None)], LIMITS, MARGIN)
    assert 0.0 < got < 0.1
