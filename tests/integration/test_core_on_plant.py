"""The controller core on the real pymunk plant, in-process and in lockstep (no Zenoh): the
two halves agree on the kinematics, so a healthy fleet never looks faulty."""

from __future__ import annotations

import dataclasses

import pytest

from controller.core.api import TickInput
from controller.core.config import CoreConfig, Law
from controller.core.controller import Controller
from controller.core.formation import default_formation
from controller.core.table import builtin_table
from lab.calibration.experiment import Setup, Trial, run_trial
from plant.scene import default_scene
from plant.sim import Simulator
from protocol.messages import (
    Event,
    FaultKind,
    FaultSpec,
    GoalOp,
    GoalRequest,
    Mode,
    RobotState,
    Trigger,
    Waypoint,
    WheelSide,
)

pytestmark = pytest.mark.timeout(120)
GOAL = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(4.0, 0.0),)),)


def _run(
    seed: int,
    ticks: int,
    double_every: int = 0,
    miss_every: int = 0,
    fault: tuple[int, FaultSpec] | None = None,
    late_every: int = 0,
) -> tuple[list[Event], Controller]:
    """Lockstep, except that every `double_every`-th plant step the core runs twice (the plant
    skips the first command), every `miss_every`-th it does not run at all (the plant holds
    the last command for two steps and the core never sees one state), and every
    `late_every`-th it runs one step late, seeing that step's states and the next one's
    together: what real time does."""
    sim = Simulator(default_scene(), seed=seed, session=1)
    core = Controller(CoreConfig(), default_formation(), builtin_table(), 7)
    events: list[Event] = []
    tick = 0
    held: tuple[RobotState, ...] = ()
    for k in range(ticks):
        if fault is not None and k == fault[0]:
            sim.set_fault(fault[1])
        steps = 2 if double_every and k % double_every == 0 else 1
        if miss_every and k % miss_every == miss_every - 1:
            steps = 0
        if late_every and k % late_every == late_every - 1:
            held, steps = sim.states(), 0
        for _ in range(steps):
            states, held = held + sim.states(), ()
            out = core.step(TickInput(tick, sim.t, states, True, GOAL if k == 0 else ()))
            tick += 1
            for cmd in out.commands:
                sim.command(cmd)  # the plant keeps the newest: the first of two is skipped
            events.extend(out.events)
        sim.step()
    return events, core


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_healthy_formation_converges_without_false_detection(seed: int) -> None:
    events, core = _run(seed, 1800)
    assert events == []
    assert all(core.mode(r) is Mode.NOMINAL for r in core.robots)


def test_commands_the_plant_skips_are_not_mistaken_for_a_fault() -> None:
    """In real time two commands can arrive within one plant step; the plant applies the newest
    from the motion it delivered last, so its acceleration limit can shape the jump. The
    predictor models that (tracking.RobotTrack.drive), or this reads as a loss of ~7 %."""
    events, _ = _run(2, 600, double_every=3)
    assert [e for e in events if e.to_mode is Mode.DETECTED] == []


@pytest.mark.parametrize(("seed", "double_every", "miss_every"), [(0, 2, 7), (5, 3, 6)])
def test_a_lost_state_while_the_drive_lags_its_commands_is_not_a_fault(
    seed: int, double_every: int, miss_every: int
) -> None:
    """Skipped commands (two in one plant step) during a ramp leave the drive behind the
    commands; a lost state then hides by how much. Restarting the drive model from the command
    in effect read that lag as a loss of 0.12 under load, and declared it (seen in HIL). The
    model restarts from a base that matches the measured twist, or holds its samples back."""
    events, core = _run(seed, 600, double_every=double_every, miss_every=miss_every)
    assert [e for e in events if e.to_mode is Mode.DETECTED] == []
    assert all(core.mode(r) is Mode.NOMINAL for r in core.robots)


def test_a_fault_is_estimated_exactly_when_the_core_misses_and_doubles_ticks() -> None:
    """After a gap the drive model restarts from the command in effect, not from the measured
    twist (which a loss of effectiveness shrinks): γ̂ stays on the truth at high gain."""
    spec = FaultSpec("F4", FaultKind.LOE, gamma=0.4)
    _, core = _run(2, 700, double_every=7, miss_every=5, fault=(300, spec))
    assert core.mode("F4") is Mode.COMPENSATED
    resolution = core.resolution("F4")
    assert resolution is not None and abs(resolution.gamma - 0.4) <= 0.01


@pytest.mark.parametrize("late_every", [0, 2, 3])
def test_a_weak_wheel_is_detected_at_once_when_states_arrive_two_at_a_time(
    late_every: int,
) -> None:
    """In real time the loop's phase against the plant's often hands the core two states of a
    robot at once. Each is a residual sample: keeping only the newest broke the drive model's
    chain, and under a weak wheel (which changes the turn rate too) the model could not resync
    while turning, so detection waited for the turn to end (0.3-0.9 s late in HIL)."""
    spec = FaultSpec("F2", FaultKind.WHEEL, gamma=0.4, side=WheelSide.LEFT)
    events, core = _run(2, 260, fault=(111, spec), late_every=late_every)
    detected = [e for e in events if e.to_mode is Mode.DETECTED]
    assert [e.robot for e in detected] == ["F2"], detected
    assert detected[0].t - 1.11 <= 0.06, detected[0]
    assert core.mode("F2") is Mode.COMPENSATED


@pytest.mark.parametrize("seed", [0, 1])
def test_states_arriving_two_at_a_time_raise_no_false_alarm(seed: int) -> None:
    events, core = _run(seed, 900, late_every=3, double_every=5)
    assert events == []
    assert all(core.mode(r) is Mode.NOMINAL for r in core.robots)


def test_more_gain_never_settles_slower() -> None:
    """The paper's premise — settling time falls toward a floor as the gain rises — holds on
    the real plant only because commands never ask for more speed than the robot can shed in
    the distance (or heading) left: without that cap, x = 5 overshot and looped (10.6 s against
    4.8 s at x = 3.75) and x = 6 never settled."""
    paper = dataclasses.replace(CoreConfig(), law=Law.PAPER)
    setup = Setup(default_scene(), default_formation(), base=paper)
    times = [run_trial(setup, Trial(0.2, x, 0)).leg.formation_s for x in (2.0, 3.75, 5.0, 6.0)]
    assert all(b <= a + 0.05 for a, b in zip(times, times[1:], strict=False)), times


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_turning_through_the_followers_on_the_pymunk_plant_is_contact_not_a_fault(
    seed: int,
) -> None:
    """A goal behind the formation with the paper's law and no safety layer: the leader turns
    round through its followers, which it touches (the physics pushes them). Before contact
    was excluded this gave a loss of 0.3–0.9 on two or three robots per seed, and once FAILED
    the leader."""
    from lab.closedloop import Scenario, run_closed_loop

    bare = dataclasses.replace(CoreConfig(), law=Law.PAPER, safety=False)
    behind = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(-3.0, 0.0),)),)
    run = run_closed_loop(
        Scenario(seed=seed, duration_s=15.0, requests=((0, behind[0]),), config=bare)
    )
    assert [e for e in run.events if e.from_mode is not e.to_mode] == []
    assert any(e.trigger is Trigger.CONTACT for e in run.events)
    assert run.min_separation_m < 0.39  # they did touch


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_safety_layer_keeps_every_pair_apart_in_the_same_turn(seed: int) -> None:
    """The same goal behind with the defaults (tracking law, safety layer): no pair of robot
    centres ever closer than the clearance, so no contact at all, and no fault."""
    from lab.closedloop import Scenario, run_closed_loop

    behind = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(-3.0, 0.0),)),)
    run = run_closed_loop(Scenario(seed=seed, duration_s=15.0, requests=((0, behind[0]),)))
    assert [e for e in run.events if e.from_mode is not e.to_mode] == []
    assert not any(e.trigger is Trigger.CONTACT for e in run.events)
    assert run.min_separation_m >= CoreConfig().safety_clearance_m
