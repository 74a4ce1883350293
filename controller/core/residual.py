"""The residual of one step (paper §8): where the robot is against where the command in effect
should have put it, split along and across the predicted direction of motion.

Predict the pose one step ahead with the command in effect and the plant's Δt, along the
midpoint heading (exact for constant (v, w)), and compare with the measured pose:

    q̂ = q_k + chord·(cos φ, sin φ),  φ = θ_k + w·Δt/2,  chord = v·Δt·sinc(w·Δt/2)
    r = q_{k+1} − q̂;  along = r·h,  lateral = r·h⊥  (h the unit vector at φ)

Under a loss of effectiveness γ, along = −γ·chord and lateral = 0: the paper's projection
γ = −(r·h)/(v·Δt). This module knows nothing of robots, modes, messages or estimation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from controller.core.kinematics import Pose2, arc_step, sinc, wrap
from controller.core.statics import hypot

NORMALISED_MAX: Final = 1.0e9  # the normalised residual is reported up to this (a pose jump)


@dataclass(frozen=True, slots=True)
class Residual:
    """One step's residual, split along and across the predicted direction of motion."""

    chord_m: float  # signed predicted displacement (v·Δt·sinc(w·Δt/2))
    along_m: float  # r·h: negative when the robot fell short
    lateral_m: float  # r·h⊥
    theta_rad: float  # heading residual, wrapped
    normalised: float  # ‖r_xy‖ / (|v|·Δt)
    x_m: float = 0.0  # r in the world frame
    y_m: float = 0.0


def residual(
    prev: Pose2,
    cur: Pose2,
    v_mps: float,
    w_radps: float,
    dt_s: float,
    *,
    before: tuple[float, float] | None = None,
    delay_s: float = 0.0,
) -> Residual:
    """The residual of the step from `prev` to `cur` under command (v, w) for dt (> 0).

    With `delay_s` > 0 the previous command `before` = (v, w) still acts for the first
    `delay_s` of the step (an actuator, or a physics engine, that applies a new command late).
    The predicted displacement D is then that of the two arcs; `along` is measured along D.
    Under a loss of effectiveness the measured displacement is (1 − γ)·D whatever the path,
    since the heading follows w alone, so along = −γ·|D| still.
    """
    if before is None or delay_s <= 0.0:
        half = 0.5 * w_radps * dt_s
        chord = v_mps * dt_s * sinc(half)
        phi = prev.theta + half
        hx, hy = math.cos(phi), math.sin(phi)
        theta_pred = prev.theta + w_radps * dt_s
    else:
        lag = min(delay_s, dt_s)
        mid = arc_step(prev, before[0], before[1], lag)
        end = arc_step(mid, v_mps, w_radps, dt_s - lag)
        dx, dy = end.x - prev.x, end.y - prev.y
        length = hypot(dx, dy)
        signed = before[0] * lag + v_mps * (dt_s - lag)
        sign = 1.0 if signed >= 0.0 else -1.0
        chord = sign * length
        if length > 0.0:
            hx, hy = sign * dx / length, sign * dy / length
        else:
            hx, hy = math.cos(prev.theta), math.sin(prev.theta)
        theta_pred = end.theta
    rx = cur.x - prev.x - chord * hx
    ry = cur.y - prev.y - chord * hy
    along = rx * hx + ry * hy
    lateral = -rx * hy + ry * hx
    scale = abs(v_mps) * dt_s
    norm = min(hypot(rx, ry) / scale, NORMALISED_MAX) if scale > 0.0 else 0.0
    return Residual(chord, along, lateral, wrap(cur.theta - theta_pred), norm, rx, ry)
