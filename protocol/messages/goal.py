"""Requests to the controller's `controller/goal` queryable: the leader's goal, its route, and
the target settling time; and the controller's replies."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from protocol.messages import _checks as check

MAX_WAYPOINTS = 256
MAX_TARGET_SETTLING_S = 3600.0


class GoalOp(enum.StrEnum):
    GOAL = "goal"  # one waypoint: drive the leader there
    ROUTE = "route"  # a list of waypoints, visited in order
    TARGET = "target"  # change the target settling time y_target
    GET = "get"  # change nothing, report the current goal and target
    RESET = "reset"  # re-test one robot from NOMINAL: the operator's way back from FAILED


@dataclass(frozen=True, slots=True)
class Waypoint:
    """A pose for the leader, world frame: x, y in m; theta in rad (heading on arrival)."""

    x: float
    y: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        check.finite("x", self.x, -check.POSITION_LIMIT_M, check.POSITION_LIMIT_M)
        check.finite("y", self.y, -check.POSITION_LIMIT_M, check.POSITION_LIMIT_M)
        check.finite("theta", self.theta, -check.ANGLE_LIMIT_RAD, check.ANGLE_LIMIT_RAD)


@dataclass(frozen=True, slots=True)
class GoalRequest:
    TYPE: ClassVar[str] = "goal_request"

    op: GoalOp
    waypoints: tuple[Waypoint, ...] = ()  # goal: exactly 1; route: 1..256
    target_settling_s: float | None = None  # target only
    robot: str | None = None  # reset only: which robot (additive in v1)

    def __post_init__(self) -> None:
        n = len(self.waypoints)
        if self.op is GoalOp.GOAL:
            check.require("waypoints", n == 1, f"goal takes exactly one waypoint, got {n}")
        elif self.op is GoalOp.ROUTE:
            check.require(
                "waypoints", 1 <= n <= MAX_WAYPOINTS, f"route takes 1-{MAX_WAYPOINTS}, got {n}"
            )
        else:
            check.require("waypoints", n == 0, f"{self.op.value} takes no waypoints")
        check.require(
            "target_settling_s",
            (self.target_settling_s is not None) == (self.op is GoalOp.TARGET),
            "target_settling_s is required for target and only for it",
        )
        check.optional_finite(
            "target_settling_s", self.target_settling_s, 0.0, MAX_TARGET_SETTLING_S
        )
        check.require("target_settling_s", self.target_settling_s != 0.0, "must be > 0 when given")
        check.require(
            "robot",
            (self.robot is not None) == (self.op is GoalOp.RESET),
            "robot is required for reset and only for it",
        )
        if self.robot is not None:
            check.name("robot", self.robot)


@dataclass(frozen=True, slots=True)
class GoalReply:
    TYPE: ClassVar[str] = "goal_reply"

    ok: bool
    reason: str  # empty when ok
    tick: int  # controller tick when the request was applied
    waypoints: tuple[Waypoint, ...]  # the leader's route now in force (remaining waypoints)
    target_settling_s: float  # y_target now in force, s

    def __post_init__(self) -> None:
        check.text("reason", self.reason)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("target_settling_s", self.target_settling_s, 0.0, MAX_TARGET_SETTLING_S)
