"""The false-alarm benchmark's driving, at reduced length: ordinary driving with reversals,
goals behind and beside, turns on the spot, contact and stalls of either program raises no
fault; a real loss in the same driving is found within 0.3 s of the robot moving, free."""

from __future__ import annotations

import pytest

from lab.alarms import run_seed
from lab.closedloop import Scenario, Stall, StallSide, run_closed_loop
from lab.driving import Manoeuvre, plan_driving
from protocol.messages import GoalOp, GoalRequest, Mode, Trigger, Waypoint

pytestmark = pytest.mark.timeout(120)


def test_a_plan_is_a_function_of_its_seed_and_covers_every_manoeuvre() -> None:
    a, b = plan_driving(7, 300.0, fault=True), plan_driving(7, 300.0, fault=True)
    assert a == b
    assert {kind for _, kind in a.manoeuvres} == set(Manoeuvre)
    assert {s.side for s in a.scenario.stalls} == set(StallSide)
    assert all(30 <= s.ticks <= 200 for s in a.scenario.stalls)  # 0.3-2 s
    assert a.fault is not None and 0.1 <= a.fault[1].gamma <= 0.5


@pytest.mark.parametrize("seed", [3, 11])
def test_ordinary_driving_raises_no_false_alarm(seed: int) -> None:
    result = run_seed(seed, 0.75, faulty=False)
    assert result.false_alarms == ()
    assert result.contacts > 0  # the driving does bring robots into contact


def test_a_real_loss_in_the_same_driving_is_found_at_once() -> None:
    result = run_seed(1001, 0.75, faulty=True)
    assert result.false_alarms == ()
    fault = result.fault
    assert fault is not None and fault["observable"] is True
    assert fault["detected_after_moving_s"] is not None
    assert float(fault["detected_after_moving_s"]) <= 0.3  # type: ignore[arg-type]
    assert float(fault["gamma_error"]) <= 0.03  # type: ignore[arg-type]


def test_closed_loop_runs_reproduce_exactly_with_stalls() -> None:
    scenario = Scenario(
        seed=4,
        duration_s=8.0,
        requests=((10, GoalRequest(GoalOp.GOAL, (Waypoint(2.0, 0.0),))),),
        stalls=(Stall(StallSide.CONTROLLER, 250, 60), Stall(StallSide.PLANT, 500, 80)),
    )
    a, b = run_closed_loop(scenario), run_closed_loop(scenario)
    assert a.events == b.events and a.min_separation_m == b.min_separation_m
    lost = [e for e in a.events if e.trigger is Trigger.LOSE]
    assert {e.robot for e in lost} == {"L", "F1", "F2", "F3", "F4"}  # the plant's stall
    assert all(a.core.mode(r) is Mode.NOMINAL for r in a.core.robots)
    assert a.ticks == 800  # a resumed plant catches up with real time
