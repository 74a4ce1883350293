"""Accommodation of the faults the paper's gain cannot fix: the command inverted through the
identified fault, so that the faulty drive delivers what the law asked for.

A loss on translation (`loe`) is the paper's fault: its gain resolution stays as it is
(controller.core.gains). A loss on rotation or a weak wheel bends the path; raising the scalar
gain x raises both the speed and the turn rate and cannot straighten it. Dividing the command
by the drive's identified effectiveness can, within the robot's limits (applied after this):

    loe_rotation   ω_c = ω / (1 − γ_ω)
    wheel faults   v_R,c = v_R / (1 − γ_R),  v_L,c = v_L / (1 − γ_L)   (v_R,L = v ± ω·L/2)

The residuals still compare what the robot does with what it was commanded, so the estimates
of the fault are unchanged by the inversion. This module knows nothing of modes, gains or
messages beyond `FaultReport`.
"""

from __future__ import annotations

from typing import Final

from controller.core.effect import kept
from protocol.messages import FaultClass, FaultReport

INVERTED: Final = frozenset(
    {FaultClass.LOE_ROTATION, FaultClass.WHEEL_LEFT, FaultClass.WHEEL_RIGHT}
)


def _keep(gamma: float | None) -> float:
    return kept(gamma or 0.0)  # never below KEEP_MIN: a loss near 1 is a failure


def invert(
    v_mps: float, w_radps: float, report: FaultReport, track_m: float
) -> tuple[float, float]:
    """The command that makes a drive with fault `report` deliver (v, ω); unchanged for a
    class that is not inverted."""
    cls = report.fault_class
    if cls is FaultClass.LOE_ROTATION:
        return v_mps, w_radps / _keep(report.gamma_w)
    if cls not in INVERTED:
        return v_mps, w_radps
    half = 0.5 * track_m
    right = (v_mps + w_radps * half) / _keep(report.gamma_right)
    left = (v_mps - w_radps * half) / _keep(report.gamma_left)
    return 0.5 * (right + left), (right - left) / track_m
