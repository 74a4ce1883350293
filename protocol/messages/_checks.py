"""Value checks shared by the message dataclasses; each raises `InvalidMessage` naming the field.

Types are the codec's business; these functions check values only.
"""

from __future__ import annotations

import math
from collections.abc import Collection

from protocol.errors import InvalidMessage, RejectReason
from protocol.ids import name_problem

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
