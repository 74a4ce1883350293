"""protocol.build: messages built without __init__ are the messages __init__ builds."""

from __future__ import annotations

import dataclasses

import pytest

from protocol.build import constructor
from protocol.errors import InvalidMessage
from protocol.messages import Command, FaultClass, FaultReport, Mode, RobotStatus, Twist

STATUS = {
    "robot": "F2",
    "mode": Mode.COMPENSATED,
    "ref": "F1",
    "gamma_est": 0.4,
    "gain": 2.5,
    "residual": 0.1,
    "error_m": 0.03,
    "settled": False,
    "v": 0.3,
    "w": -0.2,
    "fault": FaultReport(FaultClass.LOE, 0.4),
}


def test_built_by_keyword_with_defaults_equals_init() -> None:
    make = constructor(RobotStatus)
    built, made = make(**STATUS), RobotStatus(**STATUS)  # type: ignore[arg-type]
    assert type(built) is RobotStatus
    assert (built, repr(built), hash(built)) == (made, repr(made), hash(made))
    assert built.predicted_settling_s is None and built.link is None  # the defaults
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.gain = 1.0  # type: ignore[misc]


def test_built_positionally_equals_init() -> None:
    make_command, make_twist = constructor(Command), constructor(Twist)
    built = make_command("F1", 7, 3, 2, make_twist(0.5, -0.25))
    assert built == Command("F1", 7, 3, 2, Twist(0.5, -0.25))
    assert type(built.twist) is Twist


@pytest.mark.parametrize(("field", "value"), [("gamma_est", 1.5), ("v", float("nan"))])
def test_refused_as_init_refuses(field: str, value: float) -> None:
    bad = {**STATUS, field: value}
    with pytest.raises(InvalidMessage) as built:
        constructor(RobotStatus)(**bad)
    with pytest.raises(InvalidMessage) as made:
        RobotStatus(**bad)  # type: ignore[arg-type]
    assert (built.value.field, built.value.reason) == (made.value.field, made.value.reason)
