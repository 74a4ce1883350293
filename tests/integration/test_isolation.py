"""Every fault class told apart on the pymunk plant, in-process and in lockstep: one trial per
class of bench/isolation.py (lab.isolation), the formation driving a loop of straights and
corners while one robot gets the fault."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.core.config import CoreConfig
from controller.core.modes import NOTICES, TRANSITIONS
from lab.closedloop import Scenario, TickRecord, run_closed_loop
from lab.isolation import CLASSES, ROBOTS, route, run_trial
from protocol.messages import (
    FaultClass,
    FaultKind,
    FaultSpec,
    GoalOp,
    GoalRequest,
    Mode,
    Trigger,
    Waypoint,
)
from tests.strategies import fault_specs

TABLE = {(t.source, t.trigger, t.target) for t in TRANSITIONS}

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


@pytest.mark.parametrize(
    ("seed", "truth"), [(4, FaultClass.LOE), (302, FaultClass.WHEEL_RIGHT)], ids=["loe", "wheel"]
)
def test_an_outer_follower_with_a_large_loss_keeps_its_place_in_a_sustained_turn(
    seed: int, truth: FaultClass
) -> None:
    """An outer follower (F3 at γ_v 0.49; F4 with γ_R 0.50) whose place moves faster than the
    goal holder in a turn: a pace read off the straight-line speed fell 1.25 and 1.29 m behind;
    the pace at the holder's curvature keeps it as close as the same trial without the fault."""
    trial = run_trial(seed, truth, paired=True)
    assert trial.isolated is truth and trial.size >= 0.49
    assert trial.error_end_fault_free_m is not None
    assert trial.error_end_m - trial.error_end_fault_free_m <= 0.05


def test_a_frozen_turn_rate_under_a_drifting_command_is_no_loss_on_rotation() -> None:
    """A drive frozen while its turn-rate command drifts 0.0025 rad/s a tick (seed 403, F3):
    within stuck_min_change for 0.3 s, and read as a loss on rotation of 0.07 at first. A twist
    that has not moved since before the onset is held `unknown` until the stuck test decides."""
    trial = run_trial(403, FaultClass.STUCK, after_s=3.0)
    assert trial.isolated is FaultClass.STUCK and trial.final is FaultClass.STUCK
    assert trial.false_alarms == ()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.integers(0, 150), fault_specs(), st.sampled_from(ROBOTS)), max_size=4),
    st.integers(0, 2**16),
)
def test_no_combination_of_plant_faults_makes_the_core_raise_or_exceed_the_limits(
    faults: list[tuple[int, FaultSpec, str]], seed: int
) -> None:
    """Any faults of any kind on any robots, at once: the core never raises, every command is
    within the robot's limits, every event is a row of the table, and every report validates."""
    limits = CoreConfig().limits
    request = GoalRequest(GoalOp.ROUTE, waypoints=(Waypoint(2.0, 0.0), Waypoint(2.0, 1.5)))
    scenario = Scenario(
        seed=seed,
        duration_s=2.0,
        requests=((5, request),),
        faults=tuple((tick, dataclasses.replace(spec, robot=rid)) for tick, spec, rid in faults),
    )

    def observe(rec: TickRecord) -> None:
        for c in rec.output.commands:
            assert limits.within_speed(c.twist.v, c.twist.w)
        for e in rec.output.events:
            if e.trigger not in NOTICES:
                assert (e.from_mode, e.trigger, e.to_mode) in TABLE

    run_closed_loop(scenario, observe)


def test_a_sensor_bias_is_subtracted_so_the_robot_keeps_its_true_place() -> None:
    """Issue 15's example: a bias of -0.2 m used to leave the real robot 0.2 m out of its place
    while the controller showed it nominal. Now the step is held and subtracted: the robot ends
    where the same run without the bias puts it (ground truth)."""
    request = GoalRequest(GoalOp.ROUTE, waypoints=(Waypoint(3.0, 0.0), Waypoint(3.0, 2.0)))
    bias = FaultSpec("F2", FaultKind.BIAS, bias_x_m=-0.2)
    ends: list[dict[str, tuple[float, float]]] = []
    for faults in (((300, bias),), ()):
        scenario = Scenario(seed=3, duration_s=8.0, requests=((5, request),), faults=faults)
        last: dict[str, tuple[float, float]] = {}

        def observe(rec: TickRecord, last: dict[str, tuple[float, float]] = last) -> None:
            last.update({t.robot: (t.pose.x, t.pose.y) for t in rec.truths})

        run = run_closed_loop(scenario, observe)
        ends.append(last)
        if faults:
            detected = [e for e in run.events if e.robot == "F2" and e.to_mode is Mode.DETECTED]
            assert detected and detected[0].fault is not None
            assert detected[0].fault.fault_class is FaultClass.SENSOR_BIAS
            assert detected[0].fault.bias_x_m == pytest.approx(-0.2, abs=1e-3)
    (fx, fy), (hx, hy) = ends[0]["F2"], ends[1]["F2"]
    assert abs(fx - hx) < 0.02 and abs(fy - hy) < 0.02


def test_a_heading_that_turns_noisy_is_no_loss_on_rotation() -> None:
    """Heading noise alone (σ_θ = 5 mrad, no position noise) from the middle of a route: the
    lateral residual, the translation channel's floor, does not see it; the rotation channel's
    own floor and its screen must, or every turn reads as a loss on rotation."""
    request = GoalRequest(GoalOp.ROUTE, waypoints=route(np.random.default_rng(3)))
    noise = FaultSpec("F2", FaultKind.NOISE, sigma_theta_rad=0.005)
    scenario = Scenario(seed=3, duration_s=12.0, requests=((50, request),), faults=((700, noise),))
    run = run_closed_loop(scenario)
    assert not [e for e in run.events if e.to_mode is Mode.DETECTED]


def test_an_intermittent_loss_is_held_compensated_and_clears_once_it_stops() -> None:
    """A loss of 0.4 on for 1 s and off for 1 s (11 s in all): it used to be detected,
    compensated and cleared every period, six times. A fault detected again soon after it
    cleared recurs: the next clear needs a longer clean run, so the robot stays compensated
    through the off phases, the report counts the recurrences, and it clears once the loss is
    gone for good."""
    request = GoalRequest(GoalOp.ROUTE, waypoints=route(np.random.default_rng(3)))
    spec = FaultSpec(
        "F2", FaultKind.INTERMITTENT, gamma=0.4, period_s=2.0, duty=0.5, duration_s=11.0
    )
    scenario = Scenario(seed=3, duration_s=25.0, requests=((50, request),), faults=((400, spec),))
    recurring: list[float] = []

    def observe(rec: TickRecord) -> None:
        row = next(r for r in rec.output.robots if r.robot == "F2")
        if row.fault is not None and row.fault.recurrences:
            recurring.append(rec.t)

    run = run_closed_loop(scenario, observe)
    mine = [e for e in run.events if e.from_mode is not e.to_mode]
    assert all(e.robot == "F2" for e in mine), mine
    modes = [e.to_mode for e in mine]
    assert modes == [Mode.DETECTED, Mode.COMPENSATED, Mode.NOMINAL] * 2, mine
    assert recurring and recurring[0] < 8.5 and recurring[-1] < 17.0  # held, then gone
    cleared = mine[-1]
    assert cleared.trigger is Trigger.CLEAR and 15.0 < cleared.t < 15.0 + 4.0 + 1.0
