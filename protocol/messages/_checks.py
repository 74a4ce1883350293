"""Value checks shared by the message dataclasses; each raises `InvalidMessage` naming the field.

Types are the codec's business; these functions check values only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import Any, cast

from protocol.errors import InvalidMessage, RejectReason
from protocol.ids import VALID_NAMES, name_problem, str_name_problem

UINT64_MAX = 2**64 - 1
INT64_MAX = 2**63 - 1
# Bounds that no real robot reaches; beyond them a value is garbage, not a measurement.
POSITION_LIMIT_M = 1.0e6
ANGLE_LIMIT_RAD = 1.0e6
SPEED_LIMIT_MPS = 100.0
TURN_RATE_LIMIT_RADPS = 1000.0
TIME_LIMIT_S = 1.0e9
TEXT_MAX_LEN = 512


def finite(field: str, value: float, lo: float = -math.inf, hi: float = math.inf) -> None:
    if not math.isfinite(value):
        raise InvalidMessage(field, RejectReason.NON_FINITE, f"must be finite, got {value!r}")
    if not lo <= value <= hi:
        raise InvalidMessage(
            field, RejectReason.OUT_OF_RANGE, f"must be in [{lo:g}, {hi:g}], got {value!r}"
        )


def optional_finite(
    field: str, value: float | None, lo: float = -math.inf, hi: float = math.inf
) -> None:
    if value is not None:
        finite(field, value, lo, hi)


def integer(field: str, value: int, lo: int, hi: int) -> None:
    if not lo <= value <= hi:
        raise InvalidMessage(
            field, RejectReason.OUT_OF_RANGE, f"must be in [{lo}, {hi}], got {value}"
        )


def name(field: str, value: str) -> None:
    problem = name_problem(value)
    if problem is not None:
        raise InvalidMessage(field, RejectReason.OUT_OF_RANGE, problem)


def text(field: str, value: str) -> None:
    if len(value) > TEXT_MAX_LEN:
        raise InvalidMessage(
            field, RejectReason.OUT_OF_RANGE, f"longer than {TEXT_MAX_LEN} characters"
        )


def unique(field: str, values: Collection[str]) -> None:
    if len(set(values)) != len(values):
        raise InvalidMessage(field, RejectReason.OUT_OF_RANGE, "entries must be unique")


def require(field: str, condition: bool, detail: str) -> None:
    if not condition:
        raise InvalidMessage(field, RejectReason.OUT_OF_RANGE, detail)


# ---- rules as data: the robot streams' messages declare theirs, and both their __post_init__
# and the codec's fast decoders (protocol.compiled) are written from the same declaration.


@dataclass(frozen=True, slots=True)
class Finite:
    """A float field: finite and within [lo, hi] (NON_FINITE, else OUT_OF_RANGE)."""

    field: str
    lo: float = -math.inf
    hi: float = math.inf
    optional: bool = False  # None passes too (a `float | None` field)


@dataclass(frozen=True, slots=True)
class Between:
    """An int field within [lo, hi] (OUT_OF_RANGE)."""

    field: str
    lo: int
    hi: int
    optional: bool = False  # None passes too (an `int | None` field)


@dataclass(frozen=True, slots=True)
class Name:
    """A str field that is a valid robot id (protocol.ids; OUT_OF_RANGE)."""

    field: str
    optional: bool = False  # None passes too (a `str | None` field)


Rule = Finite | Between | Name


def enforce(obj: object, rules: Sequence[Rule]) -> None:
    """Raise InvalidMessage for the first of `rules` that `obj` breaks, in their order."""
    for rule in rules:
        value = getattr(obj, rule.field)
        if value is None and rule.optional:
            continue
        if isinstance(rule, Finite):
            finite(rule.field, value, rule.lo, rule.hi)
        elif isinstance(rule, Between):
            integer(rule.field, value, rule.lo, rule.hi)
        else:
            name(rule.field, value)


def passes(rule: Rule, expr: str, constant: Callable[[object], str]) -> str:
    """A Python expression that is true exactly when the value of `expr` keeps `rule`;
    `constant(value)` names a value in the namespace the expression will run in (the names
    `_str`, `_valid_names` and `_name_problem` for str, protocol.ids.VALID_NAMES and
    protocol.ids.str_name_problem must be there)."""
    if isinstance(rule, Name):
        test = (
            f"(type({expr}) is _str and ({expr} in _valid_names or _name_problem({expr}) is None))"
        )
    else:
        test = f"({constant(rule.lo)} <= {expr} <= {constant(rule.hi)})"
        if isinstance(rule, Finite) and not (math.isfinite(rule.lo) and math.isfinite(rule.hi)):
            test = f"({test} and {expr} - {expr} == 0.0)"  # inf passes an infinite bound
    if rule.optional:
        test = f"({expr} is None or {test})"
    return test


def validator(rules: Sequence[Rule]) -> Callable[[Any], None]:
    """A `__post_init__` for a class whose value rules are `rules`: all of them tested in one
    expression (comparisons are False for nan), and `enforce` for the field and reason only when
    that fails. Its `__rules__` attribute holds `rules` (the fast decoders inline them)."""
    namespace: dict[str, object] = {
        "_rules": tuple(rules),
        "_enforce": enforce,
        "_str": str,
        "_name_problem": str_name_problem,
        "_valid_names": VALID_NAMES,
    }

    def constant(value: object) -> str:
        key = f"_c{len(namespace)}"
        namespace[key] = value
        return key

    test = " and ".join(passes(rule, f"self.{rule.field}", constant) for rule in rules) or "True"
    exec(
        f"def __post_init__(self):\n    if {test}:\n        return\n    _enforce(self, _rules)\n",
        namespace,
    )
    check = cast(Callable[[Any], None], namespace["__post_init__"])
    check.__rules__ = tuple(rules)  # type: ignore[attr-defined]
    return check
