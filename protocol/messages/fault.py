"""Fault injection requests to the plant (`plant/fault` queryable) and their replies.

The fault kinds are those the plant implements; their formulas are in docs/PROTOCOL.md. A real
robot driver may refuse every request (`ok = false`) and stay compliant.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

from protocol.messages import _checks as check

MAX_DURATION_S = 1.0e6


class FaultKind(enum.StrEnum):
    LOE = "loe"  # loss of effectiveness: v_act = (1 - gamma) v (or w, or both: `axis`)
    WHEEL = "wheel"  # one wheel loses effectiveness gamma: bends the path toward it
    STUCK = "stuck"  # actuator output frozen at its value when the fault starts
    RAMP = "ramp"  # loe whose gamma rises linearly from 0 to `gamma` over `ramp_s`
    INTERMITTENT = "intermittent"  # loe switching on for duty*period_s every period_s
    NOISE = "noise"  # zero-mean Gaussian noise on the measured pose
    BIAS = "bias"  # constant offset on the measured pose
    DROP = "drop"  # each state message is not sent with `probability`


class WheelSide(enum.StrEnum):
    LEFT = "left"
    RIGHT = "right"


class LossAxis(enum.StrEnum):
    """Which part of the motion a loss of effectiveness (loe, ramp, intermittent) takes."""

    V = "v"  # translation only: v_act = (1 - gamma) v (the paper's fault; the default)
    W = "w"  # rotation only: w_act = (1 - gamma) w
    BOTH = "both"  # both: the same as both wheels losing gamma


class FaultOp(enum.StrEnum):
    SET = "set"
    CLEAR = "clear"
    LIST = "list"


_GAMMA_KINDS = {FaultKind.LOE, FaultKind.WHEEL, FaultKind.RAMP, FaultKind.INTERMITTENT}
_LOSS_KINDS = {FaultKind.LOE, FaultKind.RAMP, FaultKind.INTERMITTENT}


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One fault on one robot. Fields that the kind does not use must keep their defaults."""

    robot: str
    kind: FaultKind
    gamma: float = 0.0  # loss in [0, 1] (loe, wheel, ramp target, intermittent)
    side: WheelSide | None = None  # wheel only
    ramp_s: float = 0.0  # ramp only: time to reach gamma, s
    period_s: float = 0.0  # intermittent only, s
    duty: float = 0.0  # intermittent only: fraction of the period the fault is on, (0, 1)
    sigma_pos_m: float = 0.0  # noise only: std dev of x and y, m
    sigma_theta_rad: float = 0.0  # noise only: std dev of theta, rad
    bias_x_m: float = 0.0  # bias only
    bias_y_m: float = 0.0
    bias_theta_rad: float = 0.0
    probability: float = 0.0  # drop only, [0, 1]
    at_s: float | None = None  # start at this plant time (exclusive with after_s)
    after_s: float | None = None  # start this long after the plant receives the request
    duration_s: float | None = None  # active for this long, then removed; None = until cleared
    # Added in v1 (absent: v): the axis a loe, ramp or intermittent loss acts on.
    axis: LossAxis = LossAxis.V

    def __post_init__(self) -> None:
        check.name("robot", self.robot)
        check.finite("gamma", self.gamma, 0.0, 1.0)
        check.finite("ramp_s", self.ramp_s, 0.0, MAX_DURATION_S)
        check.finite("period_s", self.period_s, 0.0, MAX_DURATION_S)
        check.finite("duty", self.duty, 0.0, 1.0)
        check.finite("sigma_pos_m", self.sigma_pos_m, 0.0, 1.0)
        check.finite("sigma_theta_rad", self.sigma_theta_rad, 0.0, 1.0)
        check.finite("bias_x_m", self.bias_x_m, -10.0, 10.0)
        check.finite("bias_y_m", self.bias_y_m, -10.0, 10.0)
        check.finite("bias_theta_rad", self.bias_theta_rad, -3.2, 3.2)
        check.finite("probability", self.probability, 0.0, 1.0)
        check.optional_finite("at_s", self.at_s, 0.0, check.TIME_LIMIT_S)
        check.optional_finite("after_s", self.after_s, 0.0, MAX_DURATION_S)
        check.optional_finite("duration_s", self.duration_s, 0.0, MAX_DURATION_S)
        check.require(
            "after_s", self.at_s is None or self.after_s is None, "give at_s or after_s, not both"
        )
        check.require("duration_s", self.duration_s != 0.0, "must be > 0 when given")
        self._check_kind()

    def _check_kind(self) -> None:
        k = self.kind
        if k in _GAMMA_KINDS:
            check.require("gamma", self.gamma > 0.0, f"a {k.value} fault needs gamma in (0, 1]")
        else:
            check.require("gamma", self.gamma == 0.0, f"a {k.value} fault takes no gamma")
        check.require(
            "axis",
            self.axis is LossAxis.V or k in _LOSS_KINDS,
            "axis is for loe, ramp and intermittent only",
        )
        check.require(
            "side",
            (self.side is not None) == (k is FaultKind.WHEEL),
            "side (left or right) is required for a wheel fault and only for it",
        )
        check.require(
            "ramp_s", (self.ramp_s > 0.0) == (k is FaultKind.RAMP), "ramp_s > 0 is for ramp only"
        )
        is_int = k is FaultKind.INTERMITTENT
        check.require(
            "period_s", (self.period_s > 0.0) == is_int, "period_s > 0 is for intermittent only"
        )
        check.require(
            "duty",
            (0.0 < self.duty < 1.0) if is_int else self.duty == 0.0,
            "duty in (0, 1) is for intermittent only",
        )
        check.require(
            "sigma_pos_m",
            k is FaultKind.NOISE or (self.sigma_pos_m == 0.0 and self.sigma_theta_rad == 0.0),
            "sigmas are for noise only",
        )
        if k is FaultKind.NOISE:
            check.require(
                "sigma_pos_m",
                self.sigma_pos_m > 0.0 or self.sigma_theta_rad > 0.0,
                "a noise fault needs sigma_pos_m or sigma_theta_rad > 0",
            )
        check.require(
            "bias_x_m",
            k is FaultKind.BIAS or (self.bias_x_m, self.bias_y_m, self.bias_theta_rad) == (0, 0, 0),
            "biases are for bias only",
        )
        check.require(
            "probability",
            (self.probability > 0.0) == (k is FaultKind.DROP),
            "probability > 0 is for drop only",
        )


@dataclass(frozen=True, slots=True)
class ActiveFault:
    """A fault the plant holds: scheduled (start_t in the future) or in effect."""

    id: int
    spec: FaultSpec
    start_t: float  # plant time it takes effect, s
    end_t: float | None  # plant time it is removed, s; None = until cleared

    def __post_init__(self) -> None:
        check.integer("id", self.id, 1, check.INT64_MAX)
        check.finite("start_t", self.start_t, 0.0, check.TIME_LIMIT_S)
        check.optional_finite("end_t", self.end_t, 0.0, 2 * check.TIME_LIMIT_S)


@dataclass(frozen=True, slots=True)
class FaultRequest:
    """Ask the plant to set, clear or list faults."""

    TYPE: ClassVar[str] = "fault_request"

    op: FaultOp
    spec: FaultSpec | None = None  # set only
    robot: str | None = None  # clear only: None clears every robot
    fault_id: int | None = None  # clear only: clear just this fault

    def __post_init__(self) -> None:
        check.require("spec", (self.spec is not None) == (self.op is FaultOp.SET), "set needs spec")
        if self.robot is not None:
            check.name("robot", self.robot)
        if self.fault_id is not None:
            check.integer("fault_id", self.fault_id, 1, check.INT64_MAX)
        check.require(
            "robot",
            self.op is FaultOp.CLEAR or (self.robot is None and self.fault_id is None),
            "robot and fault_id are for clear only",
        )


@dataclass(frozen=True, slots=True)
class FaultReply:
    """The plant's answer. `ok = false` means refused, and `reason` says why."""

    TYPE: ClassVar[str] = "fault_reply"

    ok: bool
    reason: str  # empty when ok
    t: float  # plant time when the request was handled, s
    fault: ActiveFault | None = None  # set: the fault accepted
    faults: tuple[ActiveFault, ...] = ()  # list: every fault held; clear: those removed

    def __post_init__(self) -> None:
        check.text("reason", self.reason)
        check.finite("t", self.t, 0.0, check.TIME_LIMIT_S)
