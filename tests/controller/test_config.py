"""CoreConfig: documented defaults, replace() re-validates, clear errors."""

from __future__ import annotations

import dataclasses

import pytest

from controller.core.config import CoreConfig, describe_fields
from controller.core.kinematics import RobotLimits
from controller.core.table import OutOfRangePolicy
from protocol.errors import ConfigError
from protocol.messages import Strategy, Waypoint


def test_defaults() -> None:
    c = CoreConfig()
    assert c.rate_hz == pytest.approx(100.0)
    assert c.strategy is Strategy.TABLE and c.out_of_range is OutOfRangePolicy.CLAMP
    assert c.gamma_fail == 0.9 and c.target_settling_s == 7.5
    assert c.limits == RobotLimits()


def test_every_field_is_documented_with_a_unit() -> None:
    for cls in (CoreConfig, RobotLimits):
        for name, _default, unit, doc in describe_fields(cls):
            assert unit and len(doc) > 10, name


def test_replace_works_and_validates() -> None:
    c = dataclasses.replace(CoreConfig(), k1=2.0, initial_goal=Waypoint(1.0, 2.0))
    assert c.k1 == 2.0 and c.initial_goal == Waypoint(1.0, 2.0)
    with pytest.raises(ConfigError, match="k1"):
        dataclasses.replace(c, k1=-1.0)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"period_s": 0.0}, "period_s"),
        ({"x_nom": 6.0}, "x_nom"),
        ({"detect_threshold": 0.01}, "clear_threshold < detect_threshold"),
        ({"gamma_fail": 1.5}, "gamma_fail <= 1"),
        ({"window_ticks": 1}, "window_ticks"),
        ({"detect_ticks": 0}, "detect_ticks"),
        ({"detect_ticks": True}, "detect_ticks"),
        ({"v_min_mps": float("nan")}, "v_min_mps"),
        ({"strategy": "table"}, "strategy"),
        ({"x_max": 2e6}, "x_max"),
        ({"target_settling_s": 4000.0}, "target_settling_s"),
        ({"noise_warmup_ticks": -1}, "noise_warmup_ticks"),
        ({"detect_min_m": -1.0}, "detect_min_m"),
        ({"initial_goal": (1.0, 2.0)}, "initial_goal"),
    ],
)
def test_invalid(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        CoreConfig(**changes)  # type: ignore[arg-type]
