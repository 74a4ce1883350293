"""protocol.build: messages built without __init__ are the messages __init__ builds."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.build import constructor
from protocol.errors import InvalidMessage
from protocol.messages import Command, FaultClass, FaultReport, Mode, RobotStatus, Twist
from tests import strategies as s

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


def _records() -> st.SearchStrategy[object]:
    """Valid records of every class that declares its rules as data, nested ones included."""
    return st.one_of(
        s.poses, s.twists, s.robot_states, s.commands, s.truths, s.robot_statuses, s.messages
    )


def _verdict(make: Callable[..., object], kwargs: dict[str, object]) -> tuple[object, ...]:
    try:
        return ("ok", repr(make(**kwargs)))
    except InvalidMessage as exc:
        return ("refused", exc.field, exc.reason, str(exc))
    except TypeError as exc:  # a comparison with a value of the wrong type, as __init__'s
        return ("type", str(exc))


EDGES = (
    math.nan, math.inf, -math.inf, 1e300, -1e300, -1, 2**64, 2**63, -(2**63) - 1, 0, 0.5,
    "", "F 1", "x" * 80, "F1", None, True,
)  # fmt: skip


@settings(max_examples=300)
@given(_records(), st.data())
def test_inline_rules_refuse_exactly_what_init_refuses(record: object, data: st.DataObject) -> None:
    """A class with RULES is checked inline on the arguments, its __post_init__ called only
    when they fail: the same verdict as __init__'s, for any value put in any ruled field."""
    cls = type(record)
    rules = cls.__dict__.get("RULES", ())
    if not rules:
        return
    kwargs = {f.name: getattr(record, f.name) for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    rule = data.draw(st.sampled_from(rules))
    kwargs[rule.field] = data.draw(st.sampled_from(EDGES))
    assert _verdict(constructor(cls), kwargs) == _verdict(cls, kwargs)
