"""What each fault kind does, as formulas (docs/PROTOCOL.md, enum `FaultKind`).

Actuator faults map the limited motion (v, w) of a control step to the delivered one, applied in
the order they were set; `elapsed_s` is the plant time from the fault's start to the start of
the step, which is when ramp and intermittent faults are evaluated:

- loe:           v' = (1 - g) v, w' = w (axis v, the default); v' = v, w' = (1 - g) w (axis w);
                 both scaled by (1 - g) (axis both)
- wheel:         the wheel on `side` turns at (1 - g) of its speed; (v', w') from the wheels
- stuck:         (v', w') = the stage's input on the last step before the fault took effect
- ramp:          loe (on its axis) with g(t) = gamma * min(1, elapsed / ramp_s)
- intermittent:  loe (on its axis) with g = gamma while (elapsed mod period_s) < duty * period_s,
                 else 0

Measurement faults change what is published for one tick, in the order they were set:
noise adds N(0, sigma_pos^2) to x and y and N(0, sigma_theta^2) to theta (three standard
normals drawn per fault and tick, in that order), bias adds its offsets, drop draws one uniform
and withholds the state when it is below `probability`.

This module does not know pymunk, Zenoh, the clock or how faults are scheduled; its only random
numbers come from the generator it is handed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant.actuator import DriveLimits, Motion, Wheels
from plant.faults import HeldFault
from protocol.messages import FaultKind, FaultSpec, LossAxis, WheelSide

# Phase comparisons of intermittent faults tolerate float round-off of whole control steps.
_PHASE_EPS_S = 1e-9


def loss_at(spec: FaultSpec, elapsed_s: float) -> float:
    """The loss g of a loe, ramp or intermittent fault `elapsed_s` after its start (acting on
    the fault's `axis`)."""
    if spec.kind is FaultKind.RAMP:
        return spec.gamma * min(1.0, elapsed_s / spec.ramp_s)
    if spec.kind is FaultKind.INTERMITTENT:
        phase_s = math.fmod(elapsed_s, spec.period_s)
        return spec.gamma if phase_s < spec.duty * spec.period_s - _PHASE_EPS_S else 0.0
    return spec.gamma


def weaken_wheel(motion: Motion, side: WheelSide, gamma: float, limits: DriveLimits) -> Motion:
    """The motion with one wheel delivering (1 - gamma) of its speed."""
    wheels = limits.wheels(motion)
    keep = 1.0 - gamma
    if side is WheelSide.LEFT:
        wheels = Wheels(wheels.right_radps, keep * wheels.left_radps)
    else:
        wheels = Wheels(keep * wheels.right_radps, wheels.left_radps)
    return limits.motion(wheels)


def lose(motion: Motion, axis: LossAxis, loss: float) -> Motion:
    """The motion with (1 - loss) of it delivered on `axis`."""
    keep = 1.0 - loss
    v = keep * motion.v_mps if axis is not LossAxis.W else motion.v_mps
    w = keep * motion.w_radps if axis is not LossAxis.V else motion.w_radps
    return Motion(v, w)


class FaultedDrive:
    """Applies one robot's actuator faults to its limited motion, step after step.

    Holds what a `stuck` fault needs: the input of each stuck stage on the previous step (so that
    the fault freezes what the actuator was delivering when it took effect) and the frozen value.
    A stuck fault set for the next step, and so never evaluated before, freezes the motion this
    robot delivered on the last step: being the newest fault, that is exactly its stage's input.
    """

    __slots__ = ("limits", "period_s", "delivered", "_last_input", "_frozen")

    def __init__(self, limits: DriveLimits, period_s: float) -> None:
        self.limits = limits
        self.period_s = period_s
        self.delivered = Motion(0.0, 0.0)  # output of the last step, faults applied
        self._last_input: dict[int, Motion] = {}
        self._frozen: dict[int, Motion] = {}

    @property
    def remembers(self) -> bool:
        """Whether a stuck fault's memory is held (the drive must see every step until it is
        dropped, even a step without faults)."""
        return bool(self._last_input)

    def apply(self, limited: Motion, faults: Sequence[HeldFault], tick: int) -> Motion:
        """The motion delivered on step `tick` -> `tick`+1 under `faults` (in the order set)."""
        if not faults and not self._last_input:
            self.delivered = limited
            return limited
        motion = limited
        stuck_ids: list[int] = []
        for held in faults:
            spec = held.spec
            kind = spec.kind
            if kind is FaultKind.STUCK:
                stuck_ids.append(held.id)
                if held.active_at(tick):
                    frozen = self._frozen.get(held.id)
                    if frozen is None:
                        frozen = self._last_input.get(held.id, self.delivered)
                        self._frozen[held.id] = frozen
                    self._last_input[held.id] = motion
                    motion = frozen
                else:
                    self._last_input[held.id] = motion
                continue
            if not held.active_at(tick):
                continue
            if kind is FaultKind.WHEEL:
                assert spec.side is not None  # FaultSpec guarantees it for wheel faults
                motion = weaken_wheel(motion, spec.side, spec.gamma, self.limits)
            elif kind in (FaultKind.LOE, FaultKind.RAMP, FaultKind.INTERMITTENT):
                elapsed_s = (tick - held.start_tick) * self.period_s
                loss = loss_at(spec, elapsed_s)
                if loss:
                    motion = lose(motion, spec.axis, loss)
        if self._last_input and self._last_input.keys() != set(stuck_ids):
            # A stuck fault was cleared or expired: forget it.
            keep = set(stuck_ids)
            self._last_input = {k: v for k, v in self._last_input.items() if k in keep}
            self._frozen = {k: v for k, v in self._frozen.items() if k in keep}
        self.delivered = motion
        return motion


@dataclass(frozen=True, slots=True)
class Measurement:
    """A measured planar pose, and whether its message is withheld."""

    x_m: float
    y_m: float
    theta_rad: float
    dropped: bool


def measure(
    x_m: float,
    y_m: float,
    theta_rad: float,
    faults: Sequence[HeldFault],
    tick: int,
    rng: np.random.Generator,
) -> Measurement:
    """The pose published for tick `tick` under `faults`, drawing from `rng` in a fixed order."""
    dropped = False
    for held in faults:
        spec = held.spec
        kind = spec.kind
        if kind in (FaultKind.NOISE, FaultKind.BIAS, FaultKind.DROP) and held.active_at(tick):
            if kind is FaultKind.NOISE:
                n = rng.standard_normal(3)
                x_m += spec.sigma_pos_m * float(n[0])
                y_m += spec.sigma_pos_m * float(n[1])
                theta_rad += spec.sigma_theta_rad * float(n[2])
            elif kind is FaultKind.BIAS:
                x_m += spec.bias_x_m
                y_m += spec.bias_y_m
                theta_rad += spec.bias_theta_rad
            elif float(rng.random()) < spec.probability:
                dropped = True
    return Measurement(x_m, y_m, theta_rad, dropped)
