"""One seed of the false-alarm benchmark: ordinary driving (lab.driving) in lockstep
(lab.closedloop), the false alarms it raised with their likely cause, and how a real fault in
the same driving was found. `bench/false_alarms.py` runs many and prints the summary.

This module knows nothing of processes, the command line or JSON.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from controller.core.config import CoreConfig
from lab.closedloop import TickRecord, run_closed_loop
from lab.driving import ROBOTS, plan_driving
from protocol.messages import Event, FaultKind, FaultSpec, Mode, Trigger

FAULT_MODES = (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.FAILED)
PERIOD_S = 0.01


@dataclass(frozen=True, slots=True)
class SeedResult:
    seed: int
    faulty: bool
    seconds: float
    false_alarms: tuple[tuple[str, str, float, str], ...]  # (robot, cause, t, reason)
    contacts: int
    min_separation_m: float
    fault: dict[str, object] | None


def _cause(event: Event, events: list[Event], stalls_end: list[float], sent: list[float]) -> str:
    recent = [
        e
        for e in events
        if e.robot == event.robot and e.trigger is Trigger.CONTACT and 0 <= event.t - e.t <= 2.0
    ]
    if recent:
        return "contact"
    if any(0 <= event.t - t <= 3.0 for t in stalls_end):
        return "stall"
    if any(0 <= event.t - t <= 2.0 for t in sent):
        return "reference"
    return "other"


def run_seed(
    seed: int,
    minutes: float,
    faulty: bool,
    config: CoreConfig | None = None,
    noise_sigma_m: float = 0.0,
) -> SeedResult:
    """One seed; `noise_sigma_m` > 0 on a healthy seed: that much pose noise (a `noise` fault
    from the start) on one robot, which must raise no fault mode either."""
    plan = plan_driving(seed, minutes * 60.0, fault=faulty)
    scenario = plan.scenario
    if config is not None:
        scenario = dataclasses.replace(scenario, config=config)
    if noise_sigma_m > 0.0 and not faulty:
        noisy = ROBOTS[seed % len(ROBOTS)]
        noise = FaultSpec(noisy, FaultKind.NOISE, sigma_pos_m=noise_sigma_m)
        scenario = dataclasses.replace(scenario, faults=((1, noise), *scenario.faults))
    # plant tick -> the faulty robot was commanded to move and its samples were evidence
    moving: dict[int, bool] = {}
    robot = plan.fault[1].robot if plan.fault else None

    def observe(rec: TickRecord) -> None:
        if robot is not None:
            v = next(r.v for r in rec.output.robots if r.robot == robot)
            moving[rec.tick] = abs(v) >= 0.1 and rec.core.excluded(robot) is None

    run = run_closed_loop(scenario, observe if faulty else None)
    events = list(run.events)
    stalls_end = [(s.start_tick + s.ticks) * PERIOD_S for s in scenario.stalls]
    sent = [tick * PERIOD_S for tick, _ in scenario.requests]
    onset_t = run.fault_ticks[0][0] * PERIOD_S if run.fault_ticks else None
    false = []
    for e in events:
        if e.to_mode not in FAULT_MODES or e.from_mode is e.to_mode:
            continue
        if robot == e.robot and onset_t is not None and e.t >= onset_t:
            continue
        false.append((e.robot, _cause(e, events, stalls_end, sent), e.t, e.reason[:160]))
    fault: dict[str, object] | None = None
    if plan.fault is not None and onset_t is not None:
        spec = plan.fault[1]
        detected = next(
            (
                e
                for e in events
                if e.robot == spec.robot and e.to_mode is Mode.DETECTED and e.t >= onset_t
            ),
            None,
        )
        resolved = next(
            (
                e
                for e in events
                if e.robot == spec.robot
                and e.to_mode in (Mode.COMPENSATED, Mode.SATURATED)
                and e.t >= onset_t
            ),
            None,
        )
        onset_tick = run.fault_ticks[0][0]
        first_move = next((k for k in sorted(moving) if k >= onset_tick and moving[k]), None)
        fault = {
            "robot": spec.robot,
            "gamma": spec.gamma,
            "onset_t": round(onset_t, 3),
            "detected_after_s": None if detected is None else round(detected.t - onset_t, 3),
            "detected_after_moving_s": None
            if detected is None or first_move is None
            else round(detected.t - first_move * PERIOD_S, 3),
            "gamma_error": None
            if resolved is None
            else round(abs(resolved.gamma_est - spec.gamma), 4),
            "observable": first_move is not None,
        }
    contacts = sum(1 for e in events if e.trigger is Trigger.CONTACT)
    return SeedResult(
        seed, faulty, scenario.duration_s, tuple(false), contacts, run.min_separation_m, fault
    )
