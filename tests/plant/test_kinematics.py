"""Kinematic fidelity: a healthy robot moves exactly as the unicycle model says.

The plant lands on the exact arc of constant (v, w) at every control step (to float round-off,
far below the 1e-6 m the controller needs). The Euler prediction q + J(theta)[v, w] T that the
paper writes differs from the arc by the chord's turn, |v| w T^2 / 2 sideways; the midpoint
form q + J(theta + w T / 2)[v, w] T is within |v| T (w T)^2 / 24 of it.
"""

from __future__ import annotations

import math

import pytest

from plant.actuator import Motion
from plant.sim import Simulator
from tests.plant.helpers import Driver, T, arc, spaced_scene

pytestmark = pytest.mark.timeout(60)

ARC_TOL_M = 1e-9  # what the plant achieves is ~1e-13; the contract is 1e-6
CASES = [(0.5, 0.0), (0.5, 1.0), (-0.3, 0.5), (0.6, -2.0), (0.0, 1.5), (1.0, 0.0)]


def _pose(sim: Simulator, i: int = 0) -> tuple[float, float, float]:
    truth = sim.truths()[i]
    return truth.pose.x, truth.pose.y, truth.pose.theta


@pytest.mark.parametrize(("v", "w"), CASES)
def test_constant_command_follows_the_arc_every_period(v: float, w: float) -> None:
    sim = Simulator(spaced_scene(), seed=1)
    driver = Driver(sim)
    driver.ramp_to(v, w)
    assert sim.motions()[0] == Motion(v, w)
    for _ in range(50):
        before = _pose(sim)
        driver.run(v, w, 1)
        x, y, theta = _pose(sim)
        ex, ey, etheta = arc(*before, v, w, T)
        assert math.hypot(x - ex, y - ey) < ARC_TOL_M
        assert abs(theta - etheta) < 1e-12
        # The midpoint prediction is within 1e-6 m too; Euler only when w = 0.
        mid = before[2] + 0.5 * w * T
        mx, my = before[0] + v * T * math.cos(mid), before[1] + v * T * math.sin(mid)
        assert math.hypot(x - mx, y - my) < 1e-6
        euler = math.hypot(
            x - before[0] - v * T * math.cos(before[2]), y - before[1] - v * T * math.sin(before[2])
        )
        assert euler == pytest.approx(abs(v) * abs(w) * T * T / 2, rel=1e-3, abs=1e-12)
        state = sim.states()[0]
        assert state.twist.v == pytest.approx(v, abs=1e-12)
        assert state.twist.w == pytest.approx(w, abs=1e-12)


def test_a_feasible_command_step_shows_with_no_lag() -> None:
    """A command change within the limits is on the new arc at the very next control step."""
    sim = Simulator(spaced_scene(), seed=1)
    driver = Driver(sim)
    driver.ramp_to(0.5, 0.2)
    for v, w in [(0.51, 0.25), (0.50, 0.2), (0.49, 0.15), (0.49, 0.1)]:
        before = _pose(sim)
        driver.run(v, w, 1)
        x, y, theta = _pose(sim)
        ex, ey, etheta = arc(*before, v, w, T)
        assert math.hypot(x - ex, y - ey) < ARC_TOL_M
        assert abs(theta - etheta) < 1e-12


def test_an_infeasible_step_follows_the_documented_acceleration_limit() -> None:
    """From rest to 1 m/s: each wheel gains at most 40 rad/s^2 * T = 0.4 rad/s per step,
    i.e. 0.02 m/s; the pose is on the arc of the limited motion, so the actuator lag is the
    limiter's and nothing else."""
    sim = Simulator(spaced_scene(), seed=1)
    driver = Driver(sim)
    for k in range(1, 61):
        before = _pose(sim)
        driver.run(1.0, 0.0, 1)
        delivered = sim.motions()[0]
        assert delivered.v_mps == pytest.approx(min(1.0, 0.02 * k), abs=1e-12)
        x, y, _ = _pose(sim)
        ex, ey, _ = arc(*before, delivered.v_mps, delivered.w_radps, T)
        assert math.hypot(x - ex, y - ey) < ARC_TOL_M


def test_other_control_rates_and_physics_steps_keep_the_arc() -> None:
    for period, dt in [(0.02, 0.001), (0.01, 0.002), (0.05, 0.0025)]:
        sim = Simulator(spaced_scene(), seed=1, control_period_s=period, physics_dt_s=dt)
        driver = Driver(sim)
        driver.ramp_to(0.4, 0.7, steps=200)
        before = _pose(sim)
        driver.run(0.4, 0.7, 1)
        x, y, theta = _pose(sim)
        ex, ey, etheta = arc(*before, 0.4, 0.7, period)
        assert math.hypot(x - ex, y - ey) < ARC_TOL_M
        assert abs(theta - etheta) < 1e-12
