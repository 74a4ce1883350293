"""Each fault moves (or mis-measures) the robot exactly as its formula says."""

from __future__ import annotations

import math
import statistics

import pytest

from plant.actuator import Motion
from plant.sim import Simulator
from protocol.messages import FaultKind, FaultSpec, LossAxis, WheelSide
from tests.plant.helpers import Driver, T, spaced_scene

pytestmark = pytest.mark.timeout(60)


def moving(v: float = 0.5, w: float = 0.0) -> tuple[Simulator, Driver]:
    sim = Simulator(spaced_scene(), seed=5)
    driver = Driver(sim)
    driver.ramp_to(v, w)
    return sim, driver


def speed_over_last_step(sim: Simulator, before: tuple[float, float]) -> float:
    pose = sim.truths()[0].pose
    return math.hypot(pose.x - before[0], pose.y - before[1]) / T


def test_loe_scales_translation_only() -> None:
    sim, driver = moving(0.5, 0.4)
    fault = sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.LOE, gamma=0.3))
    assert fault.start_t == sim.t  # takes effect on the next step
    before = sim.truths()[0].pose
    driver.run(0.5, 0.4, 1)
    m = sim.motions()[0]  # a field at a time: the compiled Motion takes only floats
    assert (m.v_mps, m.w_radps) == (pytest.approx(0.35), 0.4)
    assert speed_over_last_step(sim, (before.x, before.y)) == pytest.approx(0.35, rel=1e-4)
    assert sim.truths()[0].pose.theta - before.theta == pytest.approx(0.4 * T)
    state = sim.states()[0]
    assert state.twist.v == pytest.approx(0.35) and state.twist.w == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("axis", "v_keep", "w_keep"), [(LossAxis.W, 1.0, 0.7), (LossAxis.BOTH, 0.7, 0.7)]
)
def test_loe_on_an_axis_scales_that_axis(axis: LossAxis, v_keep: float, w_keep: float) -> None:
    sim, driver = moving(0.5, 0.4)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.LOE, gamma=0.3, axis=axis))
    before = sim.truths()[0].pose
    driver.run(0.5, 0.4, 1)
    m = sim.motions()[0]
    assert (m.v_mps, m.w_radps) == (pytest.approx(0.5 * v_keep), pytest.approx(0.4 * w_keep))
    assert speed_over_last_step(sim, (before.x, before.y)) == pytest.approx(0.5 * v_keep, rel=1e-4)
    assert sim.truths()[0].pose.theta - before.theta == pytest.approx(0.4 * w_keep * T)


def test_ramp_on_rotation_rises_on_w_alone() -> None:
    sim, driver = moving(0.5, 0.4)
    sim.set_fault(
        FaultSpec(robot="R0", kind=FaultKind.RAMP, gamma=0.6, ramp_s=0.5, axis=LossAxis.W)
    )
    for k in range(60):
        driver.run(0.5, 0.4, 1)
        m = sim.motions()[0]
        assert m.v_mps == pytest.approx(0.5)
        assert m.w_radps == pytest.approx(0.4 * (1 - 0.6 * min(1.0, k * T / 0.5)))


@pytest.mark.parametrize(("side", "sign"), [(WheelSide.LEFT, 1.0), (WheelSide.RIGHT, -1.0)])
def test_wheel_fault_bends_the_path_toward_the_weak_side(side: WheelSide, sign: float) -> None:
    sim, driver = moving(0.5, 0.0)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.WHEEL, gamma=0.5, side=side))
    driver.run(0.5, 0.0, 100)
    # Wheels 10 and 5 rad/s: v = 0.05 * 15 / 2, w = +-0.05 * 5 / 0.3 (toward the weak wheel).
    m = sim.motions()[0]
    assert m.v_mps == pytest.approx(0.375) and m.w_radps == pytest.approx(sign * 0.05 * 5 / 0.3)
    pose = sim.truths()[0].pose
    assert sign * pose.y > 0.1  # the robot (heading +x) veered to the weak side
    assert pose.theta == pytest.approx(sign * 0.05 * 5 / 0.3 * 100 * T)


def test_stuck_freezes_the_output_it_had_when_it_started() -> None:
    sim, driver = moving(0.5, 0.2)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.STUCK))
    driver.run(0.0, -1.0, 50)  # the command changes, the actuator does not
    assert sim.motions()[0] == Motion(0.5, 0.2)
    sim.faults.clear(robot="R0")
    driver.run(0.0, -1.0, 1)
    assert sim.motions()[0] != Motion(0.5, 0.2)


def test_scheduled_stuck_freezes_the_value_of_the_step_before_it() -> None:
    sim = Simulator(spaced_scene(), seed=5)
    driver = Driver(sim)
    fault = sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.STUCK, at_s=0.2))
    driver.run(1.0, 0.0, 20)  # accelerating at 0.02 m/s per step until t = 0.2 s
    assert sim.t == pytest.approx(fault.start_t)
    frozen = sim.motions()[0]
    driver.run(1.0, 0.0, 20)
    assert frozen.v_mps == pytest.approx(0.4)
    assert sim.motions()[0] == frozen


def test_ramp_rises_linearly_to_its_gamma() -> None:
    sim, driver = moving(0.5)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.RAMP, gamma=0.6, ramp_s=0.5))
    seen = []
    for _ in range(80):
        driver.run(0.5, 0.0, 1)
        seen.append(sim.motions()[0].v_mps)
    for k, v in enumerate(seen):
        assert v == pytest.approx(0.5 * (1 - 0.6 * min(1.0, k * T / 0.5)))


def test_intermittent_switches_with_period_and_duty() -> None:
    sim, driver = moving(0.5)
    sim.set_fault(
        FaultSpec(robot="R0", kind=FaultKind.INTERMITTENT, gamma=0.5, period_s=0.1, duty=0.3)
    )
    seen = []
    for _ in range(30):
        driver.run(0.5, 0.0, 1)
        seen.append(sim.motions()[0].v_mps)
    expected = [0.25 if k % 10 < 3 else 0.5 for k in range(30)]
    assert seen == pytest.approx(expected)


def test_faults_apply_in_the_order_they_were_set() -> None:
    sim, driver = moving(0.5)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.LOE, gamma=0.5))
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.STUCK))
    driver.run(0.5, 0.0, 1)
    # stuck froze the loe stage's output of the last step... which had no loe yet: 0.5 m/s,
    # and then nothing after it changes that.
    assert sim.motions()[0].v_mps == pytest.approx(0.5)
    sim.faults.clear()
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.STUCK))
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.LOE, gamma=0.5))
    driver.run(0.5, 0.0, 1)
    assert sim.motions()[0].v_mps == pytest.approx(0.25)  # loe acts on the frozen output


def test_duration_removes_the_fault() -> None:
    sim, driver = moving(0.5)
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.LOE, gamma=0.5, duration_s=0.1))
    speeds = []
    for _ in range(12):
        driver.run(0.5, 0.0, 1)
        speeds.append(sim.motions()[0].v_mps)
    assert speeds == pytest.approx([0.25] * 10 + [0.5] * 2)
    assert sim.faults.list() == ()


def test_noise_has_the_requested_statistics_and_leaves_the_truth_alone() -> None:
    sim = Simulator(spaced_scene(), seed=11)
    sim.set_fault(
        FaultSpec(robot="R0", kind=FaultKind.NOISE, sigma_pos_m=0.01, sigma_theta_rad=0.02)
    )
    errors: list[tuple[float, float, float]] = []
    for _ in range(4000):
        sim.step()
        state, truth = sim.states()[0], sim.truths()[0]
        assert (truth.pose.x, truth.pose.y, truth.pose.theta) == sim.world.pose(0)
        errors.append(
            (
                state.pose.x - truth.pose.x,
                state.pose.y - truth.pose.y,
                state.pose.theta - truth.pose.theta,
            )
        )
    n = len(errors)
    for axis, sigma in ((0, 0.01), (1, 0.01), (2, 0.02)):
        values = [e[axis] for e in errors]
        assert abs(statistics.fmean(values)) < 4 * sigma / math.sqrt(n)
        assert statistics.stdev(values) == pytest.approx(sigma, rel=0.05)
    assert statistics.correlation([e[0] for e in errors], [e[1] for e in errors]) < 0.06


def test_bias_offsets_the_measured_pose_exactly() -> None:
    sim, driver = moving(0.5, 0.3)
    sim.set_fault(
        FaultSpec(robot="R0", kind=FaultKind.BIAS, bias_x_m=0.1, bias_y_m=-0.2, bias_theta_rad=0.05)
    )
    driver.run(0.5, 0.3, 1)
    state, truth = sim.states()[0], sim.truths()[0]
    assert state.pose.x == truth.pose.x + 0.1
    assert state.pose.y == truth.pose.y - 0.2
    assert state.pose.theta == truth.pose.theta + 0.05
    assert sim.motions()[0] == Motion(0.5, 0.3)  # the robot itself is healthy


def test_drop_withholds_states_at_its_rate_and_seq_shows_the_gaps() -> None:
    sim = Simulator(spaced_scene(2), seed=3)
    sim.set_fault(FaultSpec(robot="R1", kind=FaultKind.DROP, probability=0.3))
    sent = 0
    seqs = []
    n = 4000
    for _ in range(n):
        sim.step()
        states = sim.states()
        assert states[0].robot == "R0"  # R0 is never dropped
        if len(states) == 2:
            sent += 1
            seqs.append(states[1].seq)
    rate = 1 - sent / n
    assert abs(rate - 0.3) < 3 * math.sqrt(0.3 * 0.7 / n)
    assert seqs == sorted(seqs) and seqs[-1] - seqs[0] + 1 > len(seqs)  # gaps, never reused
    assert all(s.seq == s.tick for s in sim.states())


def test_sensor_fault_set_now_first_shows_in_the_next_state() -> None:
    sim, driver = moving(0.5)
    before = sim.states()[0]
    sim.set_fault(FaultSpec(robot="R0", kind=FaultKind.BIAS, bias_x_m=1.0))
    assert sim.states()[0] == before  # what was measured stays measured
    driver.run(0.5, 0.0, 1)
    assert sim.states()[0].pose.x == sim.truths()[0].pose.x + 1.0
