"""Detection and estimation on synthetic sequences from the paper's kinematic model.

Goals (the issue): no fault → never DETECTED over 10 000 ticks, noise-free and with pose noise
σ = 1 mm, 0.2°; γ ∈ {0.1, 0.2, 0.5} while moving at ≥ 0.2 m/s → DETECTED within 3 ticks of the
onset without noise, and γ̂ within 0.01 (no noise) / 0.03 (noise) after 50 excited ticks.
Checked twice: on the estimator alone (turning paths, several speeds) and through the
Controller in closed loop with the tiny kinematic plant.
"""

from __future__ import annotations

import math

import pytest

from controller.core.channel import make_estimator
from controller.core.config import CoreConfig
from controller.core.gains import resolve_gain
from controller.core.table import builtin_table
from lab.core_bench import SIGMA_POS_M, SIGMA_THETA_RAD, drive_slalom
from protocol.messages import Mode
from tests.controller.sim import loe_at, run_lockstep, solo

DT = 0.01
CFG = CoreConfig()


@pytest.mark.parametrize("v", [0.1, 0.2, 0.5, 1.0])
@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
def test_estimator_no_false_alarm_10000_ticks(v: float, noise: bool) -> None:
    est = make_estimator(CFG)
    declared, gammas = drive_slalom(est, 10_000, v, noise=noise, seed=int(v * 10))
    assert declared is None
    assert max(gammas.values()) < CFG.detect_threshold


@pytest.mark.parametrize("gamma", [0.1, 0.2, 0.5])
@pytest.mark.parametrize("v", [0.2, 0.5])
def test_estimator_detects_within_3_ticks_and_estimates(gamma: float, v: float) -> None:
    est = make_estimator(CFG)
    onset = 200  # first faulty sample
    declared, gammas = drive_slalom(est, 300, v, gamma=gamma, onset=onset)
    assert declared is not None and onset <= declared <= onset + 2  # the 3rd faulty sample
    assert gammas[onset + 49] == pytest.approx(gamma, abs=0.01)


@pytest.mark.parametrize("gamma", [0.1, 0.2, 0.5])
@pytest.mark.parametrize("seed", range(4))
def test_estimator_under_noise(gamma: float, seed: int) -> None:
    est = make_estimator(CFG)
    onset = 200
    declared, gammas = drive_slalom(est, 300, 0.2, gamma=gamma, onset=onset, noise=True, seed=seed)
    assert declared is not None and onset <= declared < onset + 50
    assert gammas[onset + 49] == pytest.approx(gamma, abs=0.03)


# --- through the Controller, closed loop -------------------------------------------------------


def _modes(trace: object) -> set[Mode]:
    return {r.mode for o in trace.outputs for r in o.robots}


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
def test_controller_never_detects_without_fault(noise: bool) -> None:
    # a 10 m circle of waypoints: straight runs at 1 m/s, slow-downs near each waypoint, turns
    from protocol.messages import GoalOp, GoalRequest, Waypoint

    route = tuple(
        Waypoint(10 * math.sin(2 * math.pi * i / 24), 10 - 10 * math.cos(2 * math.pi * i / 24))
        for i in range(1, 24 * 4)
    )
    sigma = (SIGMA_POS_M, SIGMA_THETA_RAD) if noise else (0.0, 0.0)
    ctl, plant = solo(sigma_pos_m=sigma[0], sigma_theta_rad=sigma[1], seed=3)
    trace = run_lockstep(ctl, plant, 10_000, requests={0: (GoalRequest(GoalOp.ROUTE, route),)})
    assert trace.transitions() == []
    assert _modes(trace) == {Mode.NOMINAL}
    assert len(ctl.route) < len(route)  # it did drive the circle
    assert max(o.robots[0].gamma_est for o in trace.outputs) < CFG.detect_threshold


@pytest.mark.parametrize("gamma", [0.1, 0.2, 0.5])
@pytest.mark.parametrize("v_max", [0.2, 1.0])
def test_controller_detects_within_3_ticks_then_compensates(gamma: float, v_max: float) -> None:
    ctl, plant = solo(v_max_mps=v_max)
    k0 = 300  # the step k0 -> k0+1 is the first faulty one
    trace = run_lockstep(ctl, plant, k0 + 60, schedule=loe_at({k0: {"R": gamma}}))
    events = trace.transitions()
    assert [e.to_mode for e in events] == [Mode.DETECTED, Mode.COMPENSATED]
    detected, compensated = events
    assert detected.tick - k0 <= 3
    res = resolve_gain(builtin_table(), compensated.gamma_est, 2.0, 1.0, 5.0)
    assert compensated.gain == res.x
    assert compensated.gamma_est == pytest.approx(gamma, abs=0.01)
    status = trace.outputs[k0 + 50].robots[0]
    assert status.gamma_est == pytest.approx(gamma, abs=0.01)
    assert status.mode is Mode.COMPENSATED and status.gain == res.x


@pytest.mark.parametrize("gamma", [0.1, 0.2, 0.5])
def test_controller_estimate_under_noise(gamma: float) -> None:
    ctl, plant = solo(
        v_max_mps=0.2, sigma_pos_m=SIGMA_POS_M, sigma_theta_rad=SIGMA_THETA_RAD, seed=11
    )
    k0 = 300
    trace = run_lockstep(ctl, plant, k0 + 51, schedule=loe_at({k0: {"R": gamma}}))
    events = trace.transitions()
    assert events and events[0].to_mode is Mode.DETECTED
    assert k0 < events[0].tick <= k0 + 50
    assert trace.outputs[k0 + 50].robots[0].gamma_est == pytest.approx(gamma, abs=0.03)
