"""The formation control law (paper §5; the equations with their signs restored: docs/METHOD.md §3).

    e = q_d − q
    ψ = wrap(atan2(e_y, e_x) − θ)   if ‖e_xy‖ ≥ ε   (turn toward the desired point)
        wrap(θ_d − θ)               otherwise        (align with the desired heading)
    v = x·k1·(cos θ·e_x + sin θ·e_y)
    w = x·k3·ψ

The leader uses the same law toward its waypoint (Decision 2). Limits are applied afterwards by
the caller (kinematics.RobotLimits). This module knows nothing of robots' names or modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.core.kinematics import Pose2, wrap
from controller.core.statics import atan2, hypot


@dataclass(frozen=True, slots=True)
class LawOutput:
    v_mps: float  # forward speed before limits
    w_radps: float  # turn rate before limits
    distance_m: float  # ‖e_xy‖
    psi_rad: float  # the heading error used


def control(
    pose: Pose2, desired: Pose2, k1: float, k3: float, gain: float, epsilon_m: float
) -> LawOutput:
    """The command that drives `pose` toward `desired` with scalar gain `gain` (x)."""
    ex = desired.x - pose.x
    ey = desired.y - pose.y
    distance = hypot(ex, ey)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    if distance >= epsilon_m:
        psi = wrap(atan2(ey, ex) - pose.theta)
    else:
        psi = wrap(desired.theta - pose.theta)
    return LawOutput(gain * k1 * (c * ex + s * ey), gain * k3 * psi, distance, psi)
