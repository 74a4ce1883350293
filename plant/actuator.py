"""The differential-drive actuator: from a commanded (v, w) to the motion the robot delivers.

Per robot and per control step, in this order (docs/PLANT.md, "Actuator"):

1. wheel speeds  w_R = (v + w*L/2)/r,  w_L = (v - w*L/2)/r;
2. speed limit: when max(|w_R|, |w_L|) exceeds the wheel-speed limit, both wheels are scaled by
   the same factor, so the curvature w/v is kept;
3. acceleration limit: when a wheel's change from the previous step's limited speed exceeds
   (acceleration limit) * (control period), the change of both wheels is scaled by the same
   factor (the brake limit replaces the acceleration limit while braking on a command timeout);
4. back to (v, w), then the actuator faults of the robot, in the order they were set.

The delivered motion is constant over each control step: the controller's discrete model
q(k+1) = arc(q(k), v_k, w_k, T) holds exactly when it applies the same limits to its commands,
and then every limit here is inactive (values within 1e-9 relative of a limit pass unchanged, so
a controller that computes the same limit with other rounding never triggers a re-scaling).

`DriveLimiters` runs steps 1-3 for every robot of a scene at once, on arrays indexed by robot
(the simulator's path); `DriveLimiter` is the same for one robot, on floats (the ROS 2 bridge's).
Both do the same IEEE operations in the same order on each robot's numbers: they agree bit for
bit.

This module does not know pymunk, Zenoh, the clock, random numbers or the fault book's
scheduling: it receives the faults in effect and the time since each started.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import FunctionType

import numpy as np
import numpy.typing as npt

from plant.scene import RobotSpec

FloatArray = npt.NDArray[np.float64]

# A limit is exceeded only beyond this relative margin (see the module docstring).
LIMIT_REL_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class Motion:
    """A body-frame velocity pair: v forward in m/s, w counter-clockwise in rad/s."""

    v_mps: float
    w_radps: float


STOP = Motion(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Wheels:
    """Wheel angular speeds, rad/s (positive drives the robot forward)."""

    right_radps: float
    left_radps: float


@dataclass(frozen=True, slots=True)
class DriveLimits:
    """The geometry and limits of one robot's drive, taken from its `RobotSpec`."""

    wheel_radius_m: float
    track_m: float
    wheel_speed_limit_radps: float
    wheel_accel_limit_radps2: float
    brake_accel_limit_radps2: float

    @classmethod
    def of(cls, spec: RobotSpec) -> DriveLimits:
        return cls(
            spec.wheel_radius_m,
            spec.track_m,
            spec.wheel_speed_limit_radps,
            spec.wheel_accel_limit_radps2,
            spec.brake_accel_limit_radps2,
        )

    def wheels(self, motion: Motion) -> Wheels:
        half = 0.5 * motion.w_radps * self.track_m
        return Wheels(
            (motion.v_mps + half) / self.wheel_radius_m, (motion.v_mps - half) / self.wheel_radius_m
        )

    def motion(self, wheels: Wheels) -> Motion:
        r = self.wheel_radius_m
        return Motion(
            0.5 * r * (wheels.right_radps + wheels.left_radps),
            r * (wheels.right_radps - wheels.left_radps) / self.track_m,
        )


def _excess(v_mps: float, w_radps: float, cap_radps: float, limits: DriveLimits) -> float | None:
    """None when max(|w_R|, |w_L|) of (v, w) (a motion or a change of motion) is within
    `cap_radps` (with the relative margin), else the factor that brings it down to the cap."""
    half = 0.5 * w_radps * limits.track_m
    peak = max(abs(v_mps + half), abs(v_mps - half)) / limits.wheel_radius_m
    if peak <= cap_radps * (1.0 + LIMIT_REL_TOL):
        return None
    return cap_radps / peak


# Whether this module runs compiled (plant.native): a function mypyc compiled is a built-in,
# not a Python function. The compiled limits on floats cost less than numpy's call on arrays.
COMPILED = not isinstance(_excess, FunctionType)


def saturate(motion: Motion, limits: DriveLimits) -> Motion:
    """Scale (v, w) so that no wheel exceeds its speed limit; the curvature is kept."""
    scale = _excess(motion.v_mps, motion.w_radps, limits.wheel_speed_limit_radps, limits)
    if scale is None:
        return motion
    return Motion(motion.v_mps * scale, motion.w_radps * scale)


def limit_change(
    target: Motion, previous: Motion, max_wheel_step_radps: float, limits: DriveLimits
) -> Motion:
    """Move from `previous` toward `target` by at most `max_wheel_step_radps` on either wheel.

    Scaling both wheels' change by one factor is the same as scaling (dv, dw) by it, because
    the wheel speeds are linear in (v, w): the transient keeps its direction in (v, w).
    """
    dv = target.v_mps - previous.v_mps
    dw = target.w_radps - previous.w_radps
    scale = _excess(dv, dw, max_wheel_step_radps, limits)
    if scale is None:
        return target
    return Motion(previous.v_mps + dv * scale, previous.w_radps + dw * scale)


class DriveLimiter:
    """Steps 1-3 for one robot: keeps the previous step's limited motion (initially at rest),
    as two floats (`previous` is it as a Motion)."""

    __slots__ = ("limits", "_accel_step", "_brake_step", "_v_mps", "_w_radps")

    def __init__(self, limits: DriveLimits, control_period_s: float) -> None:
        self.limits = limits
        self._accel_step = limits.wheel_accel_limit_radps2 * control_period_s
        self._brake_step = limits.brake_accel_limit_radps2 * control_period_s
        self._v_mps = self._w_radps = 0.0

    @property
    def previous(self) -> Motion:
        return Motion(self._v_mps, self._w_radps)

    @previous.setter
    def previous(self, motion: Motion) -> None:
        self._v_mps, self._w_radps = motion.v_mps, motion.w_radps

    def limit(self, target: Motion, *, braking: bool) -> Motion:
        """The motion the drive can deliver this step toward `target` (before any fault)."""
        return Motion(*self.limit_floats(target.v_mps, target.w_radps, braking))

    def limit_floats(self, v: float, w: float, braking: bool) -> tuple[float, float]:
        """`limit` on floats: saturate, then limit_change, written out (this runs per robot
        and step, and a Motion per stage cost more than the arithmetic)."""
        limits = self.limits
        speed_scale = _excess(v, w, limits.wheel_speed_limit_radps, limits)
        if speed_scale is not None:
            v, w = v * speed_scale, w * speed_scale
        previous_v, previous_w = self._v_mps, self._w_radps
        dv, dw = v - previous_v, w - previous_w
        scale = _excess(dv, dw, self._brake_step if braking else self._accel_step, limits)
        if scale is not None:
            v, w = previous_v + dv * scale, previous_w + dw * scale
        self._v_mps, self._w_radps = v, w
        return v, w


def _peak_array(
    v_mps: FloatArray, w_radps: FloatArray, half_track_m: FloatArray, radius_m: FloatArray
) -> FloatArray:
    """`_excess`'s max(|w_R|, |w_L|) of every robot. (w * (L/2) is (w/2) * L: halving is
    exact, so both round the same product.)"""
    half = w_radps * half_track_m
    return np.maximum(np.abs(v_mps + half), np.abs(v_mps - half)) / radius_m


class DriveLimiters:
    """Steps 1-3 for every robot at once (robot i's limits are `limits[i]`); keeps the previous
    step's limited motion of each (initially at rest).

    From `batch_min` robots on, numpy over arrays indexed by robot: limits rarely act (a
    controller that knows them stays within them), so each stage tests all robots at once and
    scales only when one of them exceeds its limit. Below, one `DriveLimiter` per robot on
    floats, cheaper than numpy's fixed cost per call for a few robots. Same bits either way."""

    __slots__ = (
        "_radius_m", "_half_track_m", "_speed_cap", "_speed_bound", "_accel_step",
        "_accel_bound", "_brake_step", "_brake_bound", "previous_v_mps", "previous_w_radps",
        "_each",
    )  # fmt: skip

    def __init__(
        self, limits: Sequence[DriveLimits], control_period_s: float, batch_min: int
    ) -> None:
        self._each = (
            None
            if len(limits) >= batch_min
            else [DriveLimiter(lim, control_period_s) for lim in limits]
        )

        def column(values: Sequence[float]) -> FloatArray:
            return np.array(values, dtype=np.float64)

        self._radius_m = column([lim.wheel_radius_m for lim in limits])
        self._half_track_m = column([0.5 * lim.track_m for lim in limits])
        # The bounds are `_excess`'s `cap * (1 + LIMIT_REL_TOL)`, the steps `DriveLimiter`'s.
        self._speed_cap = column([lim.wheel_speed_limit_radps for lim in limits])
        self._accel_step = column(
            [lim.wheel_accel_limit_radps2 * control_period_s for lim in limits]
        )
        self._brake_step = column(
            [lim.brake_accel_limit_radps2 * control_period_s for lim in limits]
        )
        margin = 1.0 + LIMIT_REL_TOL
        self._speed_bound = self._speed_cap * margin
        self._accel_bound = self._accel_step * margin
        self._brake_bound = self._brake_step * margin
        self.previous_v_mps = np.zeros(len(limits))
        self.previous_w_radps = np.zeros(len(limits))

    def limit(
        self, v_mps: Sequence[float], w_radps: Sequence[float], braking: Sequence[bool] | None
    ) -> tuple[list[float], list[float]]:
        """The motion each drive can deliver this step toward its target (v_mps[i], w_radps[i])
        (before any fault). `braking[i]`: robot i brakes to a stop on a command timeout (its
        target is (0, 0) and its brake limit applies); None: no robot brakes."""
        if self._each is not None:
            return self._limit_each(v_mps, w_radps, braking)
        if braking is None:
            v, w = np.array(v_mps), np.array(w_radps)
            step, bound = self._accel_step, self._accel_bound
        else:
            stops = np.array(braking)
            v = np.where(stops, 0.0, v_mps)
            w = np.where(stops, 0.0, w_radps)
            step = np.where(stops, self._brake_step, self._accel_step)
            bound = np.where(stops, self._brake_bound, self._accel_bound)
        half_track, radius = self._half_track_m, self._radius_m
        peak = _peak_array(v, w, half_track, radius)
        over = peak > self._speed_bound
        if over.any():
            scale = np.divide(self._speed_cap, peak, out=np.ones_like(peak), where=over)
            v = np.where(over, v * scale, v)
            w = np.where(over, w * scale, w)
        previous_v, previous_w = self.previous_v_mps, self.previous_w_radps
        dv, dw = v - previous_v, w - previous_w
        peak = _peak_array(dv, dw, half_track, radius)
        over = peak > bound
        if over.any():
            scale = np.divide(step, peak, out=np.ones_like(peak), where=over)
            v = np.where(over, previous_v + dv * scale, v)
            w = np.where(over, previous_w + dw * scale, w)
        self.previous_v_mps, self.previous_w_radps = v, w
        return v.tolist(), w.tolist()

    def _limit_each(
        self, v_mps: Sequence[float], w_radps: Sequence[float], braking: Sequence[bool] | None
    ) -> tuple[list[float], list[float]]:
        assert self._each is not None
        out_v: list[float] = []
        out_w: list[float] = []
        if braking is None:
            for limiter, v, w in zip(self._each, v_mps, w_radps, strict=True):
                v, w = limiter.limit_floats(v, w, False)
                out_v.append(v)
                out_w.append(w)
        else:
            for limiter, v, w, stop in zip(self._each, v_mps, w_radps, braking, strict=True):
                v, w = (
                    limiter.limit_floats(0.0, 0.0, True)
                    if stop
                    else limiter.limit_floats(v, w, False)
                )
                out_v.append(v)
                out_w.append(w)
        return out_v, out_w
