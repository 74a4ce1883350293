"""Which samples are evidence, and decisions that stand on their statistics: contact, push,
gaps and reference jumps on the kinematic model; the detection margin; sustained FAILED; the
frozen-actuator test."""

from __future__ import annotations

import math
import random

import pytest

from controller.core.api import TickInput
from controller.core.config import Law
from controller.core.controller import Controller
from controller.core.formation import Formation, FormationNode
from controller.core.kinematics import Pose2
from controller.core.screen import Exclusion, SampleScreen, nearest_neighbours
from controller.core.stuck import StuckTest
from protocol.messages import GoalOp, GoalRequest, Mode, Trigger, Waypoint
from tests.controller.sim import KinematicPlant, loe_at, run_lockstep, solo


def _brute(poses: dict[str, Pose2], within: float) -> dict[str, tuple[str, float]]:
    out: dict[str, tuple[str, float]] = {}
    for a, pa in poses.items():
        best = min(
            ((math.hypot(pb.x - pa.x, pb.y - pa.y), b) for b, pb in poses.items() if b != a),
            default=None,
        )
        if best is not None and best[0] < within:
            out[a] = (best[1], best[0])
    return out


@pytest.mark.parametrize("seed", range(10))
def test_nearest_neighbours_equal_the_brute_force_answer(seed: int) -> None:
    """Small fleets and large ones (from ARRAY_MIN_POINTS on the pairs are found on arrays),
    with robots on top of each other and ties in distance."""
    rng = random.Random(seed)
    side = 3.0 if seed < 5 else 8.0
    poses = {
        f"R{i}": Pose2(rng.uniform(-side, side), rng.uniform(-side, side), 0.0)
        for i in range(rng.randint(2, 60) if seed < 5 else rng.randint(64, 250))
    }
    poses["R1"] = poses["R0"]  # one place, two robots
    poses["T0"], poses["T1"] = Pose2(20.0, 20.0, 0.0), Pose2(20.3, 20.0, 0.0)
    poses["T2"] = Pose2(20.6, 20.0, 0.0)  # T1's two neighbours as near: the smaller id wins
    ids = list(poses)
    xs, ys = [p.x for p in poses.values()], [p.y for p in poses.values()]
    assert nearest_neighbours(ids, xs, ys, 0.45) == _brute(poses, 0.45)


def test_contact_holds_samples_back_until_after_the_robots_part() -> None:
    screen = SampleScreen(contact_holdoff_ticks=20, transient_holdoff_ticks=10)
    assert screen.excluded(5) is None
    assert screen.contact(10, "F2") is True  # a contact begins
    assert screen.contact(11, "F2") is False  # and goes on
    assert screen.excluded(11) is Exclusion.CONTACT
    screen.contact(30, None)  # parted at tick 30: the hold-off counts from the last contact
    assert screen.excluded(31) is Exclusion.CONTACT and screen.excluded(12) is Exclusion.CONTACT
    assert screen.excluded(11 + 20) is Exclusion.CONTACT
    assert screen.excluded(11 + 21) is None


def test_a_push_is_found_against_the_lateral_scale_and_a_noisier_sensor_is_learnt() -> None:
    screen = SampleScreen(20, 10, push_sigma=8.0, push_min_m=5e-4, scale_ticks=100, warmup=25)
    rng = random.Random(1)
    tick = 0
    for _ in range(100):  # a quiet sensor: 0.1 mm of lateral noise
        tick += 1
        assert not screen.lateral(tick, rng.gauss(0.0, 1e-4))
    tick += 1
    assert screen.lateral(tick, 3e-3)  # 3 mm sideways in one tick: pushed
    assert screen.excluded(tick + 20) is Exclusion.PUSH and screen.excluded(tick + 21) is None
    # The sensor becomes noisy (σ = 5 mm): after a few samples taken as pushes, the scale has
    # followed and the noise is noise.
    pushed = [screen.lateral(tick + 30 + i, rng.gauss(0.0, 5e-3)) for i in range(300)]
    assert sum(pushed[:10]) >= 1 and sum(pushed[100:]) == 0


def test_robots_driving_through_each_other_are_not_faulty() -> None:
    """The kinematic plant has no collisions: two robots swap places through each other, and
    every sample while they overlap is excluded (announced by a `contact` notice)."""
    ctl, plant = solo(goal=Waypoint(3.0, 0.0), safety=False, law=Law.PAPER)
    # A second robot is not in the formation: its pose reaches the core only through the
    # states, so build a two-robot formation instead.
    ctl = Controller(
        ctl.config,
        Formation((FormationNode("R"), FormationNode("S", "R", dx=-3.0, dy=0.0))),
        ctl.table,
        session=99,
    )
    plant = KinematicPlant(
        {"R": Pose2(0, 0, 0), "S": Pose2(3.0, 0.0, math.pi)}, limits=plant.limits
    )
    trace = run_lockstep(ctl, plant, 600)
    notices = [e for e in trace.events() if e.trigger is Trigger.CONTACT]
    assert {e.robot for e in notices} == {"R", "S"}
    assert all(e.from_mode is e.to_mode for e in notices)
    assert trace.transitions() == []


def test_a_reference_jump_is_predicted_exactly_and_excludes_nothing() -> None:
    """A goal behind the robot asks for a reversal at the acceleration limit: the predictor
    models the limits the jump meets, so the residual stays zero and every sample counts."""
    ctl, plant = solo(goal=Waypoint(3.0, 0.0))
    requests = {200: (GoalRequest(GoalOp.GOAL, (Waypoint(-2.0, 1.0),)),)}
    trace = run_lockstep(ctl, plant, 700, requests=requests)
    assert trace.transitions() == []
    assert max(r.residual for o in trace.outputs for r in o.robots) < 1e-9
    assert ctl.excluded("R") is None


def test_states_lost_in_bursts_make_no_fault() -> None:
    ctl, plant = solo()
    for k in range(900):
        states = plant.states()
        if k % 7 in (3, 4) or 400 <= k < 430:  # lost states, and a 0.3 s silence
            states = ()
        out = ctl.step(TickInput(k, k * 0.01, states))
        plant.receive(out.commands)
        plant.advance()
        assert all(e.to_mode is not Mode.DETECTED for e in out.events)


def test_a_detection_needs_the_margin_of_its_standard_error_and_says_so() -> None:
    """Under noise, the first ticks of evidence rest on few samples: the fit must clear the
    threshold by 3 standard errors, and the message reports that fit, never one below it."""
    ctl, plant = solo(v_max_mps=0.2, sigma_pos_m=1e-3, sigma_theta_rad=3.5e-3, seed=4)
    trace = run_lockstep(ctl, plant, 420, schedule=loe_at({300: {"R": 0.1}}))
    detected = [e for e in trace.transitions() if e.to_mode is Mode.DETECTED]
    assert len(detected) == 1
    fit, se = (float(x) for x in detected[0].reason.split("fit ")[1].split(" over")[0].split(" ± "))
    assert fit - 3 * se >= 0.05


def test_a_burst_of_no_motion_is_not_a_failure() -> None:
    """A robot held for 0.15 s (γ = 1, e.g. blocked) is detected, but FAILED needs γ̂ ≥ γ_fail
    for 25 excited ticks: it comes back without ever failing."""
    ctl, plant = solo()
    trace = run_lockstep(ctl, plant, 700, schedule=loe_at({300: {"R": 1.0}, 315: {"R": 0.0}}))
    modes = [e.to_mode for e in trace.transitions()]
    assert Mode.DETECTED in modes and Mode.FAILED not in modes
    assert ctl.mode("R") is Mode.NOMINAL


def test_the_stuck_test_separates_a_frozen_actuator_from_a_loss() -> None:
    def feed(
        test: StuckTest, measured: list[tuple[float, float]], predicted: list[tuple[float, float]]
    ) -> bool:
        return any(test.add(*m, *p) for m, p in zip(measured, predicted, strict=True))

    ramp = [(0.5 + 0.005 * i, 0.02 * i) for i in range(20)]  # the commands move away
    frozen = [(0.5, 0.0)] * 20
    loss = [(0.6 * v, w) for v, w in ramp]  # a loss of effectiveness follows, scaled
    noisy = [(0.5 + 0.01 * (-1) ** i, 0.0) for i in range(20)]  # a twist noisier than tolerance

    def fresh() -> StuckTest:
        return StuckTest(15, 0.002, 0.01, 0.03, 0.1, confirm=3)

    # One lost command at the start of a turn: the twist holds one sample, then follows.
    turn = [(0.5, 0.0)] * 15 + [(0.5, -0.3)] * 5
    late = [(0.5, 0.0)] * 16 + [(0.5, -0.3)] * 4
    assert not feed(fresh(), late, turn)
    assert feed(fresh(), [(0.5, 0.0)] * 20, turn)  # it never follows: frozen
    assert feed(fresh(), frozen, ramp)
    assert not feed(fresh(), loss, ramp)
    assert not feed(fresh(), noisy, ramp)
    assert not feed(fresh(), frozen, frozen)  # a steady command: nothing to tell, no harm


def test_a_stuck_actuator_is_found_within_0_3_s_of_the_command_moving_and_never_compensated() -> (
    None
):
    ctl, plant = solo(goal=Waypoint(20.0, 0.0))
    for k in range(500):
        if k == 200:
            plant.robots["R"].stuck = True  # cruising at 1 m/s, frozen
        reqs = (GoalRequest(GoalOp.GOAL, (Waypoint(4.0, 3.0),)),) if k == 250 else ()
        out = ctl.step(TickInput(k, k * 0.01, plant.states(), requests=reqs))
        plant.receive(out.commands)
        plant.advance()
        for e in out.events:
            if e.from_mode is not e.to_mode:
                assert e.trigger is Trigger.STUCK and e.to_mode is Mode.FAILED, e
                assert (e.tick - 250) * 0.01 <= 0.3
    assert ctl.mode("R") is Mode.FAILED
