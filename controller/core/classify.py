"""The decision rules that turn the isolation fits of a detected fault into a `FaultReport`.

An actuator fault is the hypothesis of controller.core.isolation that leaves the least residual,
provided (docs/CONTROLLER.md, "Telling faults apart"):

* **it explains the fault**: what it leaves per point is within `explain_sigma`² of the noise
  floor, or it explains at least `explain_fraction` of the motion missing. A fault no
  hypothesis explains (a frozen drive, a collision, two faults at once) is `unknown`;
* **no other class comes close**: every hypothesis whose residual is within `z`² point
  variances of the best (a χ²₁ difference below z² is what noise alone gives) must name the
  same class. Driving straight, `loe` and `both` (both wheels) predict the same thing and both
  name `loe`; spinning on the spot `both` and `loe_rotation` predict the same and name
  different classes: `unknown` until the robot translates.

Each identified loss is clamped to [0, 1]; γ_ω of a `loe` is reported only once the samples
have turned enough to tell it (its standard error below `identify_se`).

This module knows nothing of robots, modes or time; it only reads fits and returns reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from controller.core.isolation import Fits, Hypothesis
from controller.core.statics import isfinite
from protocol.messages import FaultClass, FaultReport

_CLASS = {
    Hypothesis.LOE: FaultClass.LOE,
    Hypothesis.BOTH: FaultClass.LOE,
    Hypothesis.LOE_ROTATION: FaultClass.LOE_ROTATION,
    Hypothesis.WHEEL_LEFT: FaultClass.WHEEL_LEFT,
    Hypothesis.WHEEL_RIGHT: FaultClass.WHEEL_RIGHT,
}
_TIE_BREAK = {h: h.value for h in Hypothesis}  # equal fits: the first by name, reproducibly
# Below this a per-point variance is floating point or physics-engine noise (1 µm).
_FLOOR_M: Final = 1.0e-6


@dataclass(frozen=True, slots=True)
class Rules:
    z: float = 3.0  # margin between the best class and any other, in standard deviations
    explain_sigma: float = 3.0  # the best fit leaves at most this many noise floors per point
    explain_fraction: float = 0.97  # ... or explains at least this fraction of the deficit
    identify_se: float = 0.03  # a secondary loss is reported once its standard error is below


def clamp01(x: float) -> float:
    return min(max(x, 0.0), 1.0) if isfinite(x) else 0.0


def held(report: FaultReport, before: FaultReport | None) -> FaultReport:
    """The report to show after `report`: a class decided `before` is held while the evidence
    cannot tell (`unknown` never overrides it), and changes only to another decided class."""
    if report.fault_class is FaultClass.UNKNOWN and before is not None:
        return before
    return report


def classify(fits: Fits, noise_floor_m: float, rules: Rules) -> FaultReport:
    """The actuator class the fits support (see the module docs), or `unknown`."""
    dof = max(2 * fits.points - 2 * fits.segments - 1, 1)
    seen = {h: f for h, f in fits.by.items() if f.energy_m2 > 0.0}
    if not seen:
        return FaultReport(FaultClass.UNKNOWN)
    best_h = min(seen, key=lambda h: (seen[h].rss_m2, _TIE_BREAK[h]))
    best = seen[best_h]
    noise_var = max(noise_floor_m, _FLOOR_M) ** 2
    point_var = max(best.rss_m2 / dof, noise_var)
    explained = 1.0 - best.rss_m2 / fits.total_m2 if fits.total_m2 > 0.0 else 0.0
    fits_noise = best.rss_m2 / dof <= rules.explain_sigma**2 * noise_var
    if best.gamma <= 0.0 or not (fits_noise or explained >= rules.explain_fraction):
        return FaultReport(FaultClass.UNKNOWN)
    margin = rules.z**2 * point_var
    rivals = {_CLASS[h] for h, f in fits.by.items() if f.rss_m2 - best.rss_m2 <= margin}
    rivals.add(_CLASS[best_h])
    if len(rivals) > 1:
        return FaultReport(FaultClass.UNKNOWN)
    cls = _CLASS[best_h]
    se = best.se if isfinite(best.se) else None
    if cls is FaultClass.LOE:
        turned = fits.gamma_w_se <= rules.identify_se
        gamma_v = clamp01(fits.gamma_v if turned else seen[Hypothesis.LOE].gamma)
        gamma_w = clamp01(fits.gamma_w) if turned else None
        return FaultReport(cls, gamma_v=gamma_v, gamma_w=gamma_w, se=se)
    if cls is FaultClass.LOE_ROTATION:
        return FaultReport(cls, gamma_v=clamp01(fits.gamma_v), gamma_w=clamp01(best.gamma), se=se)
    left, right = clamp01(fits.gamma_left), clamp01(fits.gamma_right)
    return FaultReport(cls, gamma_v=(left + right) / 2.0, gamma_left=left, gamma_right=right, se=se)
