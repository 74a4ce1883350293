"""The formation's pace: how fast the goal holder may drive so that every compensated robot can
still deliver the motion of its place.

A fault takes part of what a robot's wheels deliver. Driving straight every place moves with the
holder, and the holder is held to `margin` of the slowest robot's deliverable speed,
v_max·(1 − γ̂). In a turn that is not enough: the frame turns with the holder, so a place on the
outside of the turn moves faster than the holder (by 1 + κ·d for an outward offset d at the
holder's curvature κ), and a weak wheel on the outside of a turn carries more than its share.
An outer follower held to the straight-line pace fell 0.9–1.3 m behind in a sustained turn.

Every place's twist scales with the holder's speed along a path of given curvature, so the pace
is the holder's speed times the largest factor by which every robot's place motion can be scaled
with the wheel speeds that deliver it, through the robot's fault, within `margin` of the wheels'
limit. The wheel speeds come from the same inversion the robot is commanded through
(controller.core.accommodate), or from 1/(1 − γ̂) on translation for a loss the gain
compensates. This module knows nothing of modes, robots' names or messages beyond `FaultReport`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Final

from controller.core.accommodate import INVERTED, invert
from controller.core.effect import kept
from controller.core.kinematics import RobotLimits
from protocol.messages import FaultReport

# Below this holder speed its curvature is not measured (a start, a turn on the spot): a place
# is then taken to move as the holder does, straight.
CURVATURE_SPEED_MIN_MPS: Final = 0.05


@dataclass(frozen=True, slots=True)
class Demand:
    """What one compensated robot's place asks of it at the holder's measured speed."""

    v_mps: float  # the place's speed along its path
    w_radps: float  # the place's turn rate (the frame's)
    loss: float  # the translation loss its gain compensates (0 when its command is inverted)
    fault: FaultReport | None  # its command is inverted through this when the class is


def _wheel_peak_mps(v_mps: float, w_radps: float, demand: Demand, limits: RobotLimits) -> float:
    """The faster wheel's rim speed the robot is commanded to deliver (v, ω)."""
    fault = demand.fault
    if fault is not None and fault.fault_class in INVERTED:
        v_mps, w_radps = invert(v_mps, w_radps, fault, limits.track_m)
    else:
        v_mps /= kept(demand.loss)
    half = 0.5 * w_radps * limits.track_m
    return max(abs(v_mps + half), abs(v_mps - half))


def pace_mps(
    holder_v_mps: float,
    demands: Iterable[Demand],
    limits: RobotLimits,
    margin: float,
) -> float:
    """The holder's delivered-speed cap at which every demand stays within `margin` of the
    wheels' limit (math.inf when nothing asks for one)."""
    wheel_max = margin * limits.v_max_mps
    turning = abs(holder_v_mps) >= CURVATURE_SPEED_MIN_MPS
    pace = math.inf
    for demand in demands:
        if turning:
            peak = _wheel_peak_mps(demand.v_mps, demand.w_radps, demand, limits)
            per_holder = peak / abs(holder_v_mps)
        else:
            per_holder = _wheel_peak_mps(1.0, 0.0, demand, limits)
        if per_holder > 0.0:
            pace = min(pace, wheel_max / per_holder)
    return pace
