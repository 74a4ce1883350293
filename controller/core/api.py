"""The core's one entry point: what goes into a tick and what comes out.

`Controller.step(TickInput) -> TickOutput` is the whole interface between the core and whatever
drives it: the fixed-rate service, replay, calibration sweeps and tests. This module does not
know who drives it, nor any transport.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.messages import Command, Event, GoalReply, GoalRequest, RobotState, RobotStatus


@dataclass(frozen=True, slots=True)
class TickInput:
    """Everything one tick of the core may depend on."""

    tick: int  # controller tick index, increasing (it may skip values after an overrun)
    t: float  # controller time, s (the service's clock; the plant's time in lockstep)
    # Each robot's states received since the last tick, oldest first, or (nothing new arrived)
    # the newest one received before; robots may be missing. Old and repeated states are
    # ignored, so handing the same state twice is harmless.
    states: tuple[RobotState, ...]
    plant_alive: bool = True  # False once the plant's liveliness token has gone
    requests: tuple[GoalRequest, ...] = ()  # applied at the start of this tick, in order


@dataclass(frozen=True, slots=True)
class TickOutput:
    """Everything one tick of the core produces."""

    tick: int
    commands: tuple[Command, ...]  # exactly one per robot of the formation, in formation order
    robots: tuple[RobotStatus, ...]  # one per robot, in formation order
    events: tuple[Event, ...]  # mode transitions (and notices) of this tick, in order
    replies: tuple[GoalReply, ...]  # one per request of the input, same order
    min_separation_m: float | None = None  # closest two robot centres this tick (measured)
    pace_mps: float | None = None  # the goal holder's speed cap when the slowest robot binds
