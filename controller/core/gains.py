"""Gain resolution (paper §9.4) and its diminishing-returns diagnostics (§13).

Given the estimated loss γ̂ and the target settling time y_target, solve
y_target = a·e^(−b·x) + c for the scalar gain x, with (a, b, c) interpolated from the table:

    x = −(1/b)·ln((y_target − c)/a)            only when y_target > c

then keep x within [x_nom, x_max]. This module knows nothing of robots or modes: it is a pure
function of its arguments, shared by the controller, `ftc-controller gains` and calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.core.table import CoefficientTable, OutOfRangePolicy

DEFAULT_PLATEAU_EPS_S = 0.1


@dataclass(frozen=True, slots=True)
class GainResolution:
    """Everything gain resolution found for one (γ, y_target).

    `saturated` is True when the gain in force is x_max because the target cannot be met with a
    gain within limits: either no finite gain can (y_target ≤ c, `feasible` False) or the gain
    needed exceeds x_max. `floored` is True when the table asked for less than x_nom.
    """

    gamma: float  # the loss asked for
    target_settling_s: float  # y_target, s
    a: float  # s
    b: float  # 1/gain
    c: float  # s
    in_range: bool  # γ within the table's levels (else `policy` applied)
    policy: OutOfRangePolicy
    x_raw: float  # −(1/b)·ln((y_target − c)/a); NaN when infeasible
    x: float  # the gain in force, within [x_nom, x_max]
    x_nom: float
    x_max: float
    feasible: bool  # y_target > c
    saturated: bool  # x = x_max and the target is not met
    floored: bool  # x_raw < x_nom: x_nom already meets the target
    predicted_settling_s: float  # y(x), s: what the model expects at the gain in force
    plateau_gain: float  # x* = (1/b)·ln(a/ε_y): beyond it y(x) is within ε_y of its floor c
    plateau_eps_s: float  # ε_y, s
    efficiency: float  # E(x) = x / y(x), 1/s
    tier: int | None = None  # the formation tier whose curves were read (None: untiered)

    def describe(self) -> str:
        """A few human-readable lines (what `ftc-controller gains` prints)."""
        where = "in range" if self.in_range else f"out of range, policy {self.policy.value}"
        if self.tier is not None:
            where += f", tier {self.tier}"
        if not self.feasible:
            verdict = f"INFEASIBLE (y_target {self.target_settling_s:g} s <= c {self.c:.4f} s)"
        elif self.saturated:
            verdict = f"SATURATED (needs x = {self.x_raw:.4f} > x_max {self.x_max:g})"
        elif self.floored:
            verdict = f"floored at x_nom (table asks x = {self.x_raw:.4f})"
        else:
            verdict = "feasible"
        return "\n".join(
            (
                f"gamma          {self.gamma:.4f} ({where})",
                f"coefficients   a = {self.a:.4f} s, b = {self.b:.4f}, c = {self.c:.4f} s",
                f"y_target       {self.target_settling_s:g} s -> {verdict}",
                f"gain x         {self.x:.4f} (x_nom {self.x_nom:g}, x_max {self.x_max:g})",
                f"predicted y(x) {self.predicted_settling_s:.4f} s",
                f"plateau x*     {self.plateau_gain:.4f} (eps_y {self.plateau_eps_s:g} s)",
                f"efficiency E   {self.efficiency:.4f} 1/s (x / y(x))",
            )
        )


def resolve_gain(
    table: CoefficientTable,
    gamma: float,
    target_settling_s: float,
    x_nom: float,
    x_max: float,
    policy: OutOfRangePolicy = OutOfRangePolicy.CLAMP,
    *,
    plateau_eps_s: float = DEFAULT_PLATEAU_EPS_S,
    tier: int | None = None,
) -> GainResolution:
    """Resolve the gain for loss `gamma` and target settling time `target_settling_s` (s), from
    the curves of formation tier `tier` (None: the table's first; table.CoefficientTable.of_tier).

    Never raises for finite arguments with 0 < x_nom <= x_max, target > 0, eps > 0: an
    infeasible target is reported (`feasible` False, x = x_max), not refused.
    """
    co = table.coefficients(gamma, policy, tier)
    a, b, c = co.a, co.b, co.c
    feasible = target_settling_s > c
    if feasible:
        x_raw = -math.log((target_settling_s - c) / a) / b
        saturated = x_raw > x_max
        floored = x_raw < x_nom
        x = min(max(x_raw, x_nom), x_max)
    else:
        x_raw = math.nan
        saturated, floored = True, False
        x = x_max
    y = a * math.exp(-b * x) + c
    return GainResolution(
        gamma=gamma,
        target_settling_s=target_settling_s,
        a=a,
        b=b,
        c=c,
        in_range=co.in_range,
        policy=policy,
        x_raw=x_raw,
        x=x,
        x_nom=x_nom,
        x_max=x_max,
        feasible=feasible,
        saturated=saturated,
        floored=floored,
        predicted_settling_s=y,
        plateau_gain=math.log(a / plateau_eps_s) / b,
        plateau_eps_s=plateau_eps_s,
        efficiency=x / y,
        tier=table.of_tier(tier)[0].tier,
    )
