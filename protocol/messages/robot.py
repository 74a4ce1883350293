"""Messages between a robot (or the plant standing in for it) and the controller.

Pure data: no I/O, no encoding. Every instance is valid, because construction validates.

The types here carry the robot streams (100 Hz per robot, decoded and built on every tick), so
each `__post_init__` first tests all its rules in one expression and calls the `_checks`
functions, which name the field and reason, only when that test fails: the same rules, with
one function call in the common case instead of one per field. Keep the two halves in step
(tests/protocol/test_codec_fast.py refuses every field out of range, one at a time).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from protocol.ids import str_name_problem
from protocol.messages import _checks as check
from protocol.messages._checks import (
    ANGLE_LIMIT_RAD,
    INT64_MAX,
    POSITION_LIMIT_M,
    SPEED_LIMIT_MPS,
    TIME_LIMIT_S,
    TURN_RATE_LIMIT_RADPS,
    UINT64_MAX,
)


class StateFlag(enum.IntFlag):
    """Bits of `RobotState.flags`. Unknown bits are reserved: senders send 0, receivers ignore."""

    NONE = 0
    CMD_TIMEOUT = 1  # no fresh Command within the robot's timeout: it is braking to a stop


@dataclass(frozen=True, slots=True)
class Pose:
    """Planar pose in the world frame: x, y in m; theta in rad (any finite value, not wrapped)."""

    x: float
    y: float
    theta: float

    def __post_init__(self) -> None:
        # Chained comparisons are False for nan, so nan and +-inf take the slow path.
        if (
            -POSITION_LIMIT_M <= self.x <= POSITION_LIMIT_M
            and -POSITION_LIMIT_M <= self.y <= POSITION_LIMIT_M
            and -ANGLE_LIMIT_RAD <= self.theta <= ANGLE_LIMIT_RAD
        ):
            return
        check.finite("x", self.x, -check.POSITION_LIMIT_M, check.POSITION_LIMIT_M)
        check.finite("y", self.y, -check.POSITION_LIMIT_M, check.POSITION_LIMIT_M)
        check.finite("theta", self.theta, -check.ANGLE_LIMIT_RAD, check.ANGLE_LIMIT_RAD)


@dataclass(frozen=True, slots=True)
class Twist:
    """Body-frame velocity: v forward in m/s, w counter-clockwise in rad/s."""

    v: float
    w: float

    def __post_init__(self) -> None:
        if (
            -SPEED_LIMIT_MPS <= self.v <= SPEED_LIMIT_MPS
            and -TURN_RATE_LIMIT_RADPS <= self.w <= TURN_RATE_LIMIT_RADPS
        ):
            return
        check.finite("v", self.v, -check.SPEED_LIMIT_MPS, check.SPEED_LIMIT_MPS)
        check.finite("w", self.w, -check.TURN_RATE_LIMIT_RADPS, check.TURN_RATE_LIMIT_RADPS)


@dataclass(frozen=True, slots=True)
class RobotState:
    """What a robot measured at the end of control step `tick` (plant -> controller)."""

    TYPE: ClassVar[str] = "robot_state"

    robot: str
    session: int  # random 64-bit id of this plant incarnation
    seq: int  # per robot and session, +1 per message produced (gaps mean lost messages)
    tick: int  # plant control-step index
    t: float  # plant time, s
    pose: Pose
    twist: Twist  # measured
    cmd_seq: int  # seq of the Command in effect during the last step; -1 if none
    flags: int = 0  # StateFlag bits

    def __post_init__(self) -> None:
        if (
            type(self.robot) is str
            and str_name_problem(self.robot) is None
            and 0 <= self.session <= UINT64_MAX
            and 0 <= self.seq <= INT64_MAX
            and 0 <= self.tick <= INT64_MAX
            and 0.0 <= self.t <= TIME_LIMIT_S
            and -1 <= self.cmd_seq <= INT64_MAX
            and 0 <= self.flags <= UINT64_MAX
        ):
            return
        check.name("robot", self.robot)
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("seq", self.seq, 0, check.INT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
        check.integer("cmd_seq", self.cmd_seq, -1, check.INT64_MAX)
        check.integer("flags", self.flags, 0, check.UINT64_MAX)

    @property
    def state_flags(self) -> StateFlag:
        """The known flag bits; reserved bits are dropped here, as the versioning rule says."""
        return StateFlag(self.flags & int(StateFlag.CMD_TIMEOUT))


@dataclass(frozen=True, slots=True)
class Command:
    """Velocity set-point for one robot (controller -> plant)."""

    TYPE: ClassVar[str] = "command"

    robot: str
    session: int  # random 64-bit id of this controller incarnation
    seq: int  # per robot and session, +1 per command
    tick: int  # newest RobotState tick the controller had for this command (-1: none yet)
    # Nested, like RobotState.twist: a top-level `v` would collide with the protocol version.
    twist: Twist

    def __post_init__(self) -> None:
        if (
            type(self.robot) is str
            and str_name_problem(self.robot) is None
            and 0 <= self.session <= UINT64_MAX
            and 0 <= self.seq <= INT64_MAX
            and -1 <= self.tick <= INT64_MAX
        ):
            return
        check.name("robot", self.robot)
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("seq", self.seq, 0, check.INT64_MAX)
        check.integer("tick", self.tick, -1, check.INT64_MAX)


@dataclass(frozen=True, slots=True)
class RobotTruth:
    """Noise-free pose and velocity of a simulated robot, for analysis only (plant -> tools)."""

    TYPE: ClassVar[str] = "robot_truth"

    robot: str
    session: int
    tick: int
    t: float
    pose: Pose
    twist: Twist

    def __post_init__(self) -> None:
        if (
            type(self.robot) is str
            and str_name_problem(self.robot) is None
            and 0 <= self.session <= UINT64_MAX
            and 0 <= self.tick <= INT64_MAX
            and 0.0 <= self.t <= TIME_LIMIT_S
        ):
            return
        check.name("robot", self.robot)
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)


@dataclass(frozen=True, slots=True)
class TickDone:
    """Lockstep only: the plant has published every state of tick `tick` (plant -> controller).

    It follows the states on the same link and priority, so a receiver holding it holds those
    states too. `robots` lists whose states were sent: a robot under a `drop` fault is absent,
    and the controller must not wait for it (nor fall back to a wall-clock timeout).
    """

    TYPE: ClassVar[str] = "tick_done"

    session: int  # plant incarnation
    tick: int
    t: float  # plant time of the tick's states, s
    robots: tuple[str, ...]  # the robots whose state of this tick was published

    def __post_init__(self) -> None:
        for robot in self.robots:
            if type(robot) is not str or str_name_problem(robot) is not None:
                break
        else:  # every name valid, so hashable
            if (
                0 <= self.session <= UINT64_MAX
                and 0 <= self.tick <= INT64_MAX
                and 0.0 <= self.t <= TIME_LIMIT_S
                and len(set(self.robots)) == len(self.robots)
            ):
                return
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
        for robot in self.robots:
            check.name("robots", robot)
        check.unique("robots", list(self.robots))
