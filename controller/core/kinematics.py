"""Unicycle geometry and the robot's actuator limits, as pure functions.

Poses here are `Pose2` records (x m, y m, theta rad), not protocol messages: they are built on every
tick and need no validation. This module knows nothing of robots' names, modes or messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

from controller.core.statics import remainder
from protocol.errors import ConfigError

PI: Final = math.pi
TWO_PI: Final = 2.0 * math.pi
# The core keeps its commands this fraction inside every limit, so that the robot's own limiter,
# recomputing wheel speeds from (v, w) in its own floating point, never finds them over the limit.
DRIVE_TOL: Final = 1e-9  # the plant's actuator passes values within this relative margin of a limit
LIMIT_MARGIN: Final = 1.0e-9


@dataclass(frozen=True, slots=True)
class Pose2:
    """A planar pose: x, y in m (world frame), theta in rad (counter-clockwise from +x)."""

    # A dataclass, not a NamedTuple: the core builds several per robot per tick, and mypyc
    # leaves a NamedTuple's __new__ interpreted, 5 to 10 times slower than a compiled __init__
    # (tools/inits.py writes one for every dataclass of the compiled core).
    x: float
    y: float
    theta: float

    def __reduce__(self) -> tuple[type[Pose2], tuple[float, float, float]]:
        return (Pose2, (self.x, self.y, self.theta))  # as RobotLimits' below


def wrap(angle_rad: float) -> float:
    """The angle folded into [-pi, pi]."""
    # An angle within [-pi, pi] is its own remainder (its quotient by 2 pi rounds to 0, and
    # the tie at pi to the even 0): most angles are folded already, and skip the call.
    if -PI <= angle_rad <= PI:
        return angle_rad
    return remainder(angle_rad, TWO_PI)


def compose(a: Pose2, b: Pose2) -> Pose2:
    """Pose `b`, given in the frame of pose `a`, expressed in the frame `a` is given in."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return Pose2(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, a.theta + b.theta)


def inverse(a: Pose2) -> Pose2:
    """The pose `i` with compose(a, i) == identity."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return Pose2(-c * a.x - s * a.y, s * a.x - c * a.y, -a.theta)


def sinc(x: float) -> float:
    """sin(x)/x, 1 at 0."""
    if abs(x) < 1.0e-4:
        return 1.0 - x * x / 6.0
    return math.sin(x) / x


def arc_step(pose: Pose2, v_mps: float, w_radps: float, dt_s: float) -> Pose2:
    """Exact unicycle motion for constant (v, w) during dt: the chord of the arc.

    The chord has length v*dt*sinc(w*dt/2) and points along the midpoint heading
    theta + w*dt/2; for w = 0 this is the paper's Euler step q + J(theta)[v, w]*dt.
    """
    half = 0.5 * w_radps * dt_s
    chord = v_mps * dt_s * sinc(half)
    heading = pose.theta + half
    return Pose2(
        pose.x + chord * math.cos(heading),
        pose.y + chord * math.sin(heading),
        pose.theta + w_radps * dt_s,
    )


@dataclass(frozen=True, slots=True)
class RobotLimits:
    """A differential-drive robot's actuator, as the plant models it (docs/PROTOCOL.md, FaultKind).

    Defaults are the simulated robot's: they make the controller's commands exactly what the
    plant can deliver, so a healthy robot shows no residual.
    """

    wheel_radius_m: float = field(default=0.05, metadata={"unit": "m", "doc": "wheel radius r"})
    track_m: float = field(
        default=0.30, metadata={"unit": "m", "doc": "distance L between the wheels"}
    )
    wheel_speed_max_radps: float = field(
        default=20.0,
        metadata={"unit": "rad/s", "doc": "wheel speed limit (1.0 m/s straight, 6.67 rad/s spin)"},
    )
    wheel_accel_max_radps2: float = field(
        default=40.0,
        metadata={
            "unit": "rad/s²",
            "doc": "wheel acceleration limit (2 m/s² straight), applied per control period",
        },
    )

    def __post_init__(self) -> None:
        for name in (
            "wheel_radius_m",
            "track_m",
            "wheel_speed_max_radps",
            "wheel_accel_max_radps2",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"limits.{name} must be a finite number > 0, got {value!r}")

    def __reduce__(self) -> tuple[type[RobotLimits], tuple[float, float, float, float]]:
        # Rebuilt through __init__ and its checks: pickle's default sets the fields one by one,
        # which a frozen class compiled by mypyc (controller.native) refuses. The calibration
        # hands its workers configurations, limits included.
        return (
            RobotLimits,
            (
                self.wheel_radius_m,
                self.track_m,
                self.wheel_speed_max_radps,
                self.wheel_accel_max_radps2,
            ),
        )

    @property
    def v_max_mps(self) -> float:
        """Top forward speed, driving straight."""
        return self.wheel_radius_m * self.wheel_speed_max_radps

    @property
    def w_max_radps(self) -> float:
        """Top turn rate, spinning in place."""
        return 2.0 * self.wheel_radius_m * self.wheel_speed_max_radps / self.track_m

    def wheel_speeds(self, v_mps: float, w_radps: float) -> tuple[float, float]:
        """(right, left) wheel speeds in rad/s for a body twist."""
        half = 0.5 * w_radps * self.track_m
        return (v_mps + half) / self.wheel_radius_m, (v_mps - half) / self.wheel_radius_m

    def saturate(self, v_mps: float, w_radps: float) -> tuple[float, float]:
        """Scale (v, w) down together until both wheels are within the speed limit.

        Keeping the ratio w/v keeps the curvature: the robot follows the same path, slower.
        """
        right, left = self.wheel_speeds(v_mps, w_radps)
        peak = max(abs(right), abs(left))
        limit = self.wheel_speed_max_radps * (1.0 - LIMIT_MARGIN)
        if peak <= limit:
            return v_mps, w_radps
        scale = limit / peak
        return v_mps * scale, w_radps * scale

    def limit_accel(
        self, v_mps: float, w_radps: float, prev_v_mps: float, prev_w_radps: float, dt_s: float
    ) -> tuple[float, float]:
        """Move from the previous command toward (v, w) no faster than the wheel acceleration limit.

        The change of both wheels is scaled by one factor, so the change keeps its direction in
        wheel space. If the previous command and the target are within the speed limits, so is the
        result (it lies on the segment between them).
        """
        right, left = self.wheel_speeds(v_mps - prev_v_mps, w_radps - prev_w_radps)
        peak = max(abs(right), abs(left))
        step = self.wheel_accel_max_radps2 * dt_s * (1.0 - LIMIT_MARGIN)
        if peak <= step:
            return v_mps, w_radps
        scale = step / peak
        return prev_v_mps + (v_mps - prev_v_mps) * scale, prev_w_radps + (
            w_radps - prev_w_radps
        ) * scale

    def deliver(
        self, v_mps: float, w_radps: float, prev_v_mps: float, prev_w_radps: float, dt_s: float
    ) -> tuple[float, float]:
        """What a drive with these limits delivers for a command, from the motion it delivered
        the step before: the plant's actuator rule (docs/PLANT.md), with its tolerance (a limit
        is exceeded only beyond 1e-9 relative). The predictor needs it when the plant applied
        a command that this core's limiter did not shape from the plant's last one (the plant
        skips a command when two arrive within one of its steps)."""
        right, left = self.wheel_speeds(v_mps, w_radps)
        peak = max(abs(right), abs(left))
        if peak > self.wheel_speed_max_radps * (1.0 + DRIVE_TOL):
            scale = self.wheel_speed_max_radps / peak
            v_mps, w_radps = v_mps * scale, w_radps * scale
        right, left = self.wheel_speeds(v_mps - prev_v_mps, w_radps - prev_w_radps)
        peak = max(abs(right), abs(left))
        step = self.wheel_accel_max_radps2 * dt_s
        if peak <= step * (1.0 + DRIVE_TOL):
            return v_mps, w_radps
        scale = step / peak
        return prev_v_mps + (v_mps - prev_v_mps) * scale, prev_w_radps + (
            w_radps - prev_w_radps
        ) * scale

    def within_speed(self, v_mps: float, w_radps: float) -> bool:
        """True when both wheel speeds are within the limit."""
        right, left = self.wheel_speeds(v_mps, w_radps)
        return max(abs(right), abs(left)) <= self.wheel_speed_max_radps

    def within_accel(
        self, v_mps: float, w_radps: float, prev_v_mps: float, prev_w_radps: float, dt_s: float
    ) -> bool:
        """True when the change from the previous command is within the acceleration limit."""
        right, left = self.wheel_speeds(v_mps - prev_v_mps, w_radps - prev_w_radps)
        return max(abs(right), abs(left)) <= self.wheel_accel_max_radps2 * dt_s
