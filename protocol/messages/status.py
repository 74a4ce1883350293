"""What the controller and the plant report about themselves: status snapshots and mode events."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from protocol.errors import RejectReason
from protocol.messages import _checks as check
from protocol.messages.diagnosis import FaultReport


class Mode(enum.StrEnum):
    """The controller's mode for one robot. The transition table lives in controller.core.modes."""

    NOMINAL = "nominal"
    DETECTED = "detected"
    COMPENSATED = "compensated"
    SATURATED = "saturated"
    FAILED = "failed"
    STALE = "stale"


class Trigger(enum.StrEnum):
    """What an `Event` reports: the trigger of a mode transition, or a notice (`contact`) that
    leaves the mode as it is. The transition table lives in controller.core.modes."""

    DETECT = "detect"  # the detector's evidence held, with the margin its standard error needs
    COMPENSATE = "compensate"  # gain resolved and the target is met within x_max
    SATURATE = "saturate"  # gain resolved but the target needs more than x_max
    CLEAR = "clear"  # γ̂ below clear_threshold for clear_ticks excited ticks
    FAIL = "fail"  # γ̂ ≥ γ_fail, sustained while commanded to move
    STUCK = "stuck"  # the actuator's output no longer follows the commands: frozen
    LOSE = "lose"  # no fresh state within stale_timeout_s, or the plant is gone
    RESUME = "resume"  # fresh state again: back to the mode held before STALE
    RESET = "reset"  # the plant restarted (new session): the estimator starts over
    RECOVER = "recover"  # a FAILED robot's probe move showed it healthy
    OPERATOR = "operator"  # an operator's reset request (`ftc-controller reset`)
    CONTACT = "contact"  # notice: touching another robot; its samples are not evidence
    SETTLED = "settled"  # notice: a compensated robot settled (achieved_settling_s says when)
    PACE = "pace"  # notice: the formation's speed follows what its weakest robot can deliver


class Strategy(enum.StrEnum):
    TABLE = "table"  # the paper's method: gain from the interpolated coefficient table
    INVERSE = "inverse"  # the command divided by (1 − γ̂): the loss cancelled within the limits
    OFF = "off"  # no compensation, for comparison


@dataclass(frozen=True, slots=True)
class LinkQuality:
    """How one robot's states reach the controller, over the last second of its clock."""

    rate_hz: float  # states received per second
    lost: int  # states missing in that second (gaps in their seq)
    age_s: float | None  # time since the newest state arrived, s; None before any
    cmd_timeout: bool  # the newest state flags cmd_timeout: our commands do not reach the robot

    def __post_init__(self) -> None:
        check.finite("rate_hz", self.rate_hz, 0.0, 1.0e6)
        check.integer("lost", self.lost, 0, check.INT64_MAX)
        if self.age_s is not None:
            check.finite("age_s", self.age_s, 0.0, check.TIME_LIMIT_S)


@dataclass(frozen=True, slots=True)
class RobotStatus:
    robot: str
    mode: Mode
    ref: str | None  # the robot whose pose this one's reference is built from; None: a goal
    gamma_est: float  # windowed estimate of the translation loss, [0, 1]
    gain: float  # scalar gain x in force
    residual: float  # normalised residual of the last excited tick (dimensionless)
    error_m: float  # distance to the desired position, m
    settled: bool  # error below 2 % of its value at the last disturbance, and staying there
    v: float  # last commanded forward speed, m/s
    w: float  # last commanded turn rate, rad/s
    # Additive in v1: what the gain in force promises (the model's settling time; nil unless
    # COMPENSATED or SATURATED), s.
    predicted_settling_s: float | None = None
    # Filled by the service (the core does not see the wire); None in the core's own output.
    link: LinkQuality | None = None
    # Additive in v1: the fault the controller isolated on this robot (nil: none, or an older
    # controller).
    fault: FaultReport | None = None

    # The core builds one per robot and tick: as data, its rules are tested in one expression
    # (protocol.messages._checks.validator), and inline by the codec's fast decoders.
    RULES = (
        check.Name("robot"),
        check.Name("ref", optional=True),
        check.Finite("gamma_est", 0.0, 1.0),
        check.Finite("gain", 0.0, 1.0e6),
        check.Finite("residual", 0.0),
        check.Finite("error_m", 0.0),
        check.Finite("v", -check.SPEED_LIMIT_MPS, check.SPEED_LIMIT_MPS),
        check.Finite("w", -check.TURN_RATE_LIMIT_RADPS, check.TURN_RATE_LIMIT_RADPS),
        check.Finite("predicted_settling_s", 0.0, optional=True),
    )

    def __post_init__(self) -> None:
        _check_robot_status(self)


_check_robot_status = check.validator(RobotStatus.RULES)


@dataclass(frozen=True, slots=True)
class LoopStats:
    """Timing of a fixed-rate loop over its recent window (times in microseconds)."""

    rate_hz: float
    ticks: int
    overruns: int  # deadlines missed and skipped
    period_err_p50_us: float  # |actual start - deadline|
    period_err_p99_us: float
    period_err_max_us: float
    compute_p50_us: float  # time inside one tick's work
    compute_p99_us: float
    compute_max_us: float

    def __post_init__(self) -> None:
        check.finite("rate_hz", self.rate_hz, 0.0, 1.0e6)
        check.integer("ticks", self.ticks, 0, check.INT64_MAX)
        check.integer("overruns", self.overruns, 0, check.INT64_MAX)
        for name in (
            "period_err_p50_us",
            "period_err_p99_us",
            "period_err_max_us",
            "compute_p50_us",
            "compute_p99_us",
            "compute_max_us",
        ):
            check.finite(name, getattr(self, name), 0.0)


@dataclass(frozen=True, slots=True)
class RejectCount:
    reason: RejectReason
    count: int

    def __post_init__(self) -> None:
        check.integer("count", self.count, 0, check.INT64_MAX)


@dataclass(frozen=True, slots=True)
class Status:
    """Controller snapshot, published at 10 Hz on `controller/status`."""

    TYPE: ClassVar[str] = "status"

    session: int  # controller incarnation
    tick: int
    t: float  # controller time since start, s (plant time in lockstep)
    plant_session: int | None  # the plant incarnation being controlled, None before any state
    strategy: Strategy
    target_settling_s: float
    robots: tuple[RobotStatus, ...]
    loop: LoopStats
    rejected: tuple[RejectCount, ...]  # messages dropped, by reason (only non-zero counts)
    # Additive in v1: the closest two robot centres are this tick (measured), m, and the goal
    # holder's speed cap when the slowest robot holds the formation back (nil otherwise), m/s.
    min_separation_m: float | None = None
    pace_mps: float | None = None
    # The newest other plant session seen on the fleet (its states refused as session_conflict
    # while the followed plant is in charge). Added in v1: optional.
    other_plant_session: int | None = None

    def __post_init__(self) -> None:
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
        check.optional_finite("min_separation_m", self.min_separation_m, 0.0)
        check.optional_finite("pace_mps", self.pace_mps, 0.0, check.SPEED_LIMIT_MPS)
        if self.plant_session is not None:
            check.integer("plant_session", self.plant_session, 0, check.UINT64_MAX)
        if self.other_plant_session is not None:
            check.integer("other_plant_session", self.other_plant_session, 0, check.UINT64_MAX)
        check.finite("target_settling_s", self.target_settling_s, 0.0)
        check.unique("robots", [r.robot for r in self.robots])
        check.unique("rejected", [r.reason.value for r in self.rejected])

    def robot(self, robot: str) -> RobotStatus:
        """The status row of `robot`; KeyError when the controller does not know it."""
        for row in self.robots:
            if row.robot == robot:
                return row
        raise KeyError(robot)

    def rejected_count(self, reason: RejectReason) -> int:
        return next((r.count for r in self.rejected if r.reason is reason), 0)


@dataclass(frozen=True, slots=True)
class Event:
    """One mode transition (or notice) of one robot, published reliably on `controller/event`."""

    TYPE: ClassVar[str] = "event"

    session: int  # controller incarnation
    seq: int  # per controller session, +1 per event
    tick: int
    t: float
    robot: str
    from_mode: Mode
    to_mode: Mode
    reason: str
    gamma_est: float  # the estimate at the transition
    gain: float  # the gain x in force after the transition
    # Additive in v1 (nil from older controllers): the trigger, so that nobody parses `reason`.
    # A notice (`contact`, `settled`, `pace`) has from_mode == to_mode.
    trigger: Trigger | None = None
    # `settled` notices: how long the compensated robot took to settle, s (the promise is
    # RobotStatus.predicted_settling_s).
    achieved_settling_s: float | None = None
    # Additive in v1: the fault isolated on the robot at the transition (nil: none known).
    fault: FaultReport | None = None

    def __post_init__(self) -> None:
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("seq", self.seq, 0, check.INT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
        check.name("robot", self.robot)
        check.text("reason", self.reason)
        check.finite("gamma_est", self.gamma_est, 0.0, 1.0)
        check.finite("gain", self.gain, 0.0, 1.0e6)
        check.optional_finite("achieved_settling_s", self.achieved_settling_s, 0.0)


@dataclass(frozen=True, slots=True)
class PlantStatus:
    """Plant snapshot, published at 2 Hz on `plant/status`."""

    TYPE: ClassVar[str] = "plant_status"

    session: int
    tick: int
    t: float
    lockstep: bool
    late_steps: int  # real-time steps that started after their deadline
    lockstep_timeouts: int  # lockstep ticks advanced without every robot's command
    active_faults: int
    rejected: tuple[RejectCount, ...]
    # The controller session the robots obey, and the newest other one seen (its commands are
    # refused as session_conflict while the obeyed one is in charge). Added in v1: optional.
    controller_session: int | None = None
    other_controller_session: int | None = None

    def __post_init__(self) -> None:
        check.integer("session", self.session, 0, check.UINT64_MAX)
        check.integer("tick", self.tick, 0, check.INT64_MAX)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
        check.integer("late_steps", self.late_steps, 0, check.INT64_MAX)
        check.integer("lockstep_timeouts", self.lockstep_timeouts, 0, check.INT64_MAX)
        check.integer("active_faults", self.active_faults, 0, check.INT64_MAX)
        check.unique("rejected", [r.reason.value for r in self.rejected])
        for name in ("controller_session", "other_controller_session"):
            value = getattr(self, name)
            if value is not None:
                check.integer(name, value, 0, check.UINT64_MAX)

    def rejected_count(self, reason: RejectReason) -> int:
        return next((r.count for r in self.rejected if r.reason is reason), 0)
