"""The drive plan of one control period, as formulas on floats or on arrays across robots.

plant.world drives each chassis through a kinematic control body so that, at every control step
boundary, the chassis is on the exact arc of the unicycle model (docs/PLANT.md, "Kinematic
fidelity"; the plan itself is explained in plant.world). These are its three formulas (`plan`):

- `start_controls`: the control velocity set before the first physics step of a period;
- `end_controls`: the one set before its last physics step;
- `forward_speed`: the forward speed reported for a chassis' velocity.

Each is written once, over a type `Num` that is either `float` (one robot) or a float array
(every robot at once, elementwise), with the transcendental functions handed in (`Elementwise`).
An array operation does, element by element, the same IEEE operation as the float one, and
numpy's float64 `sin`/`cos` return libm's values on this build (`tests/plant/test_chord.py`
checks both on the same numbers), so the two give the same bits. plant.world picks floats for a
few robots, where numpy's fixed cost per call (~0.4 µs) exceeds a robot's whole formula, and
arrays for many.

This module does not know pymunk, commands, faults, limits, random numbers, Zenoh or the clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Num = TypeVar("Num", float, FloatArray)


def sinc(x: float) -> float:
    """sin(x)/x, with sinc(0) = 1."""
    return math.sin(x) / x if x != 0.0 else 1.0


def sinc_array(x: FloatArray) -> FloatArray:
    """`sinc` of every element (the same division, element by element)."""
    return np.divide(np.sin(x), x, out=np.ones_like(x), where=x != 0.0)


def _cos_array(x: FloatArray) -> FloatArray:
    return np.cos(x)


def _sin_array(x: FloatArray) -> FloatArray:
    return np.sin(x)


@dataclass(frozen=True, slots=True)
class Elementwise(Generic[Num]):
    """cos, sin and sinc on `Num`."""

    cos: Callable[[Num], Num]
    sin: Callable[[Num], Num]
    sinc: Callable[[Num], Num]


ON_FLOATS: Elementwise[float] = Elementwise(math.cos, math.sin, sinc)
ON_ARRAYS: Elementwise[FloatArray] = Elementwise(_cos_array, _sin_array, sinc_array)


@dataclass(frozen=True, slots=True)
class Period:
    """The timing of one control period of N physics steps."""

    dt_s: float  # one physics step
    period_s: float  # the control period, N dt
    half_period_s: float  # period_s / 2
    rest_per_s: float  # 1 / ((N - 1) dt): the steps after the first

    @classmethod
    def of(cls, physics_dt_s: float, substeps: int) -> Period:
        period_s = physics_dt_s * substeps
        return cls(physics_dt_s, period_s, 0.5 * period_s, 1.0 / ((substeps - 1) * physics_dt_s))


@dataclass(frozen=True, slots=True)
class Plan(Generic[Num]):
    """The three formulas on `Num`, for one period's timing (see `plan`)."""

    start_controls: Callable[[Num, Num, Num, Num, Num, Num], tuple[Num, Num, Num, Num, Num]]
    end_controls: Callable[[Num, Num, Num, Num], tuple[Num, Num]]
    forward_speed: Callable[[Num, Num, Num, Num], Num]


def plan(f: Elementwise[Num], p: Period) -> Plan[Num]:
    """The formulas with `f` and `p` bound (closures: the per-robot path calls them once per
    robot and period, and reads their constants as locals)."""
    cos, sin, sinc_of = f.cos, f.sin, f.sinc
    dt_s, period_s, half_period_s, rest_per_s = p.dt_s, p.period_s, p.half_period_s, p.rest_per_s

    def start_controls(
        v: Num, w: Num, theta: Num, vx: Num, vy: Num, w_body: Num
    ) -> tuple[Num, Num, Num, Num, Num]:
        """Before step 1 of a period delivering (v, w), the chassis at heading `theta` moving
        at (vx, vy, w_body): (w T / 2, chord speed, control vx, control vy, control w).

        Step 1 moves the chassis with the velocity it has; steps 2..N cover the rest of the
        arc's chord. (w * (T/2) is (w/2) * T: halving is exact, so both round the same product.)
        """
        half = w * half_period_s
        speed = v * sinc_of(half)  # chord length / period
        chord = speed * period_s
        toward = theta + half
        return (
            half,
            speed,
            (chord * cos(toward) - vx * dt_s) * rest_per_s,
            (chord * sin(toward) - vy * dt_s) * rest_per_s,
            (w * period_s - w_body * dt_s) * rest_per_s,
        )

    def end_controls(theta: Num, w_body: Num, half: Num, speed: Num) -> tuple[Num, Num]:
        """Before step N: the control (vx, vy) along the heading the chassis will have after
        it, turned by w T / 2, at the chord speed (the velocity the next period starts from)."""
        heading = theta + w_body * dt_s + half
        return speed * cos(heading), speed * sin(heading)

    def forward_speed(theta: Num, vx: Num, vy: Num, w: Num) -> Num:
        """The velocity's component along the chord direction of the current turn (heading +
        w T / 2), divided by the chord factor sinc(w T / 2): in free motion, the delivered v."""
        half = w * half_period_s
        heading = theta + half
        return (vx * cos(heading) + vy * sin(heading)) / sinc_of(half)

    return Plan(start_controls, end_controls, forward_speed)
