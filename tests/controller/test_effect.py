"""A loss near 1 (controller.core.effect): every rule that compensates a loss divides by the
same `kept(γ̂)`, so that all of them take the same largest compensation, and none jumps back to
no compensation at γ̂ = 1."""

from __future__ import annotations

import pytest

from controller.core.accommodate import invert
from controller.core.config import CoreConfig
from controller.core.effect import KEEP_MIN, kept
from controller.core.kinematics import RobotLimits
from controller.core.law import LawOutput
from controller.core.pace import Demand, pace_mps
from controller.core.shaper import CommandShaper
from protocol.messages import FaultClass, FaultReport

NEAR_ONE = (0.9, 0.93, 0.999, 1.0, 1.5)


def test_what_a_drive_keeps() -> None:
    assert kept(0.0) == 1.0
    assert kept(0.3) == 1.0 - 0.3  # the same float as before: nothing changes below 0.9
    assert kept(-0.2) == 1.0 + 0.2  # a negative estimate is not floored
    assert all(kept(loss) == KEEP_MIN for loss in NEAR_ONE)


@pytest.mark.parametrize("loss", NEAR_ONE)
def test_every_compensation_takes_a_loss_near_one_as_its_largest(loss: float) -> None:
    limits = RobotLimits()
    shaper = CommandShaper(CoreConfig())
    far = LawOutput(0.4, 0.2, 3.0, 0.1)  # far from the goal: the stopping cap does not bind

    def drive(gamma: float) -> tuple[float, float]:
        return shaper.drive(far, gamma, holder=False, cancel=True)

    assert drive(loss) == drive(0.9)
    assert drive(loss) == pytest.approx((0.4 / KEEP_MIN, 0.2))
    assert shaper.leader_cap(loss, pace_mps=0.02) == shaper.leader_cap(0.9, pace_mps=0.02)
    assert shaper.leader_cap(loss, pace_mps=0.02) == pytest.approx(0.02 / KEEP_MIN)
    near = LawOutput(0.4, 0.0, 0.01, 0.0)  # 1 cm to go: the stopping cap binds
    assert shaper.drive(near, loss, holder=False) == shaper.drive(near, 0.9, holder=False)
    demand, at_fail = Demand(0.4, 0.0, loss, None), Demand(0.4, 0.0, 0.9, None)
    assert pace_mps(0.4, [demand], limits, 0.8) == pace_mps(0.4, [at_fail], limits, 0.8)
    rotation = FaultReport(FaultClass.LOE_ROTATION, gamma_w=min(loss, 1.0))
    assert invert(0.3, 0.2, rotation, limits.track_m) == (0.3, pytest.approx(0.2 / KEEP_MIN))
