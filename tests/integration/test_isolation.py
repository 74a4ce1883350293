"""Every fault class told apart on the pymunk plant, in-process and in lockstep: one trial per
class of bench/isolation.py (lab.isolation), the formation driving a loop of straights and
corners while one robot gets the fault."""

from __future__ import annotations

import pytest

from lab.isolation import CLASSES, run_trial
from protocol.messages import FaultClass

pytestmark = pytest.mark.timeout(60)

GAMMA = {
    FaultClass.LOE: "gamma_v",
    FaultClass.LOE_ROTATION: "gamma_w",
    FaultClass.WHEEL_LEFT: "gamma_left",
    FaultClass.WHEEL_RIGHT: "gamma_right",
}


@pytest.mark.parametrize("truth", CLASSES, ids=lambda c: "none" if c is None else c.value)
def test_the_class_is_isolated_and_sized_and_no_other_robot_is_named(
    truth: FaultClass | None,
) -> None:
    k = CLASSES.index(truth)
    trial = run_trial(100 * k, truth, after_s=3.0)
    assert trial.false_alarms == ()
    assert trial.isolated is truth and trial.final is truth
    if truth is None:
        return
    assert trial.isolated_after_moving_s is not None and trial.isolated_after_moving_s <= 0.5
    if truth in GAMMA:
        assert trial.gamma_error is not None and trial.gamma_error <= 0.03


def test_a_compensated_weak_wheel_leaves_no_bend_in_the_path() -> None:
    """The command inverted through the identified wheel: the robot keeps its place as well as
    in the same trial without the fault."""
    trial = run_trial(
        100 * CLASSES.index(FaultClass.WHEEL_LEFT), FaultClass.WHEEL_LEFT, paired=True
    )
    assert trial.error_end_fault_free_m is not None
    assert trial.error_end_m - trial.error_end_fault_free_m <= 0.05
