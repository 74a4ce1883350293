"""Messages between a robot (or the plant standing in for it) and the controller.

Pure data: no I/O, no encoding. Every instance is valid, because construction validates.

The types of the robot streams (100 Hz per robot, built and decoded on every tick) declare
their value rules as data, `RULES`: their `__post_init__` is written from it (`_checks.validator`:
one expression for all rules, the field and reason named only when it fails), and so are the
codec's fast decoders (protocol.compiled), which test the rules inline. One declaration, two
uses: tests/protocol/test_codec_fast.py breaks every rule, one at a time. TickDone's rules (a
tuple of distinct names) are not of those kinds: its `__post_init__` is written out in the
same shape, one test for all and the precise checks when it fails.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from protocol.ids import VALID_NAMES, str_name_problem
from protocol.messages import _checks as check
from protocol.messages._checks import (
    ANGLE_LIMIT_RAD,
    INT64_MAX,
    POSITION_LIMIT_M,
    SPEED_LIMIT_MPS,
    TIME_LIMIT_S,
    TURN_RATE_LIMIT_RADPS,
    UINT64_MAX,
    Between,
    Finite,
    Name,
    validator,
)


class StateFlag(enum.IntFlag):
    """Bits of `RobotState.flags`. Unknown bits are reserved: senders send 0, receivers ignore."""

    NONE = 0
    CMD_TIMEOUT = 1  # no fresh Command within the robot's timeout: it is braking to a stop


# The bit as a plain int, for the per-state tests on the hot paths (`flags & CMD_TIMEOUT_BIT`):
# an IntFlag operation builds enum members, and `state_flags` two of them per state.
CMD_TIMEOUT_BIT = int(StateFlag.CMD_TIMEOUT)


@dataclass(frozen=True, slots=True)
class Pose:
    """Planar pose in the world frame: x, y in m; theta in rad (any finite value, not wrapped)."""

    x: float
    y: float
    theta: float

    RULES = (
        Finite("x", -POSITION_LIMIT_M, POSITION_LIMIT_M),
        Finite("y", -POSITION_LIMIT_M, POSITION_LIMIT_M),
        Finite("theta", -ANGLE_LIMIT_RAD, ANGLE_LIMIT_RAD),
    )

    def __post_init__(self) -> None:
        _check_pose(self)


_check_pose = validator(Pose.RULES)


@dataclass(frozen=True, slots=True)
class Twist:
    """Body-frame velocity: v forward in m/s, w counter-clockwise in rad/s."""

    v: float
    w: float

    RULES = (
        Finite("v", -SPEED_LIMIT_MPS, SPEED_LIMIT_MPS),
        Finite("w", -TURN_RATE_LIMIT_RADPS, TURN_RATE_LIMIT_RADPS),
    )

    def __post_init__(self) -> None:
        _check_twist(self)


_check_twist = validator(Twist.RULES)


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

    RULES = (
        Name("robot"),
        Between("session", 0, UINT64_MAX),
        Between("seq", 0, INT64_MAX),
        Between("tick", 0, INT64_MAX),
        Finite("t", 0.0, TIME_LIMIT_S),
        Between("cmd_seq", -1, INT64_MAX),
        Between("flags", 0, UINT64_MAX),
    )

    def __post_init__(self) -> None:
        _check_robot_state(self)

    @property
    def state_flags(self) -> StateFlag:
        """The known flag bits; reserved bits are dropped here, as the versioning rule says."""
        return StateFlag(self.flags & CMD_TIMEOUT_BIT)


_check_robot_state = validator(RobotState.RULES)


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

    RULES = (
        Name("robot"),
        Between("session", 0, UINT64_MAX),
        Between("seq", 0, INT64_MAX),
        Between("tick", -1, INT64_MAX),
    )

    def __post_init__(self) -> None:
        _check_command(self)


_check_command = validator(Command.RULES)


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

    RULES = (
        Name("robot"),
        Between("session", 0, UINT64_MAX),
        Between("tick", 0, INT64_MAX),
        Finite("t", 0.0, TIME_LIMIT_S),
    )

    def __post_init__(self) -> None:
        _check_robot_truth(self)


_check_robot_truth = validator(RobotTruth.RULES)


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
            if type(robot) is not str or (
                robot not in VALID_NAMES and str_name_problem(robot) is not None
            ):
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
