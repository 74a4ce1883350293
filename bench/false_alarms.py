"""False alarms in ordinary driving, and detection of real faults in the same driving. JSON.

    .venv/bin/python -m bench.false_alarms [--seeds 20] [--minutes 3] [--fault-seeds 20] [--jobs 2]

Each seed is an in-process lockstep run of the core on the pymunk plant (lab.closedloop) with
randomised ordinary driving (lab.driving): reversals, goals behind and beside the formation,
turns on the spot, new routes mid-route, contact between robots, and stalls of either program
for 0.3–2 s. The healthy runs must raise no DETECTED, COMPENSATED, SATURATED or FAILED event;
the fault runs add one `loe` (γ ∈ [0.1, 0.5], random robot and onset) that must be detected.

Prints: simulated driving hours, false alarms per hour (total and by cause: the robot was in
contact, a stall had ended within 3 s, a goal or route had been sent within 2 s, other), the
notices of contact, detection latency of the real faults (from onset and from the first tick
the faulty robot was commanded to move after it), |γ̂ − γ| when compensated, and misses.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from lab.closedloop import TickRecord, run_closed_loop
from lab.driving import plan_driving
from protocol.messages import Event, Mode, Trigger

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


def run_seed(seed: int, minutes: float, faulty: bool) -> SeedResult:
    plan = plan_driving(seed, minutes * 60.0, fault=faulty)
    scenario = plan.scenario
    moving: dict[int, float] = {}  # plant tick -> commanded v of the faulty robot
    robot = plan.fault[1].robot if plan.fault else None

    def observe(rec: TickRecord) -> None:
        if robot is not None:
            moving[rec.tick] = next(r.v for r in rec.output.robots if r.robot == robot)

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
        first_move = next(
            (k for k in sorted(moving) if k >= onset_tick and abs(moving[k]) >= 0.1), None
        )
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
        }
    contacts = sum(1 for e in events if e.trigger is Trigger.CONTACT)
    return SeedResult(
        seed, faulty, scenario.duration_s, tuple(false), contacts, run.min_separation_m, fault
    )


def _pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=20, help="healthy runs (20)")
    parser.add_argument("--fault-seeds", type=int, default=20, help="runs with one loe (20)")
    parser.add_argument("--minutes", type=float, default=3.0, help="driving per healthy run (3)")
    parser.add_argument("--fault-minutes", type=float, default=1.0, help="per fault run (1)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--first-seed", type=int, default=0)
    args = parser.parse_args()
    jobs = [(args.first_seed + i, args.minutes, False) for i in range(args.seeds)]
    jobs += [
        (args.first_seed + 1000 + i, args.fault_minutes, True) for i in range(args.fault_seeds)
    ]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(run_seed, *zip(*jobs, strict=True)))
    hours = sum(r.seconds for r in results) / 3600.0
    healthy_hours = sum(r.seconds for r in results if not r.faulty) / 3600.0
    alarms = [a for r in results for a in r.false_alarms]
    by_cause: dict[str, int] = {}
    for _, cause, _, _ in alarms:
        by_cause[cause] = by_cause.get(cause, 0) + 1
    faults = [r.fault for r in results if r.fault is not None]
    latency = [float(f["detected_after_s"]) for f in faults if f["detected_after_s"] is not None]  # type: ignore[arg-type]
    moving = [
        float(f["detected_after_moving_s"])  # type: ignore[arg-type]
        for f in faults
        if f["detected_after_moving_s"] is not None
    ]
    errors = [float(f["gamma_error"]) for f in faults if f["gamma_error"] is not None]  # type: ignore[arg-type]
    summary = {
        "seeds": {"healthy": args.seeds, "with_fault": args.fault_seeds},
        "driving_hours": round(hours, 3),
        "healthy_hours": round(healthy_hours, 3),
        "false_alarms": len(alarms),
        "false_alarms_per_hour": round(len(alarms) / hours, 2) if hours else None,
        "false_alarms_by_cause": by_cause,
        "false_alarm_examples": [
            {"seed": r.seed, "robot": a[0], "cause": a[1], "t": a[2], "reason": a[3]}
            for r in results
            for a in r.false_alarms
        ][:20],
        "contact_notices": sum(r.contacts for r in results),
        "min_separation_m": round(min(r.min_separation_m for r in results), 3),
        "faults": {
            "injected": len(faults),
            "missed": sum(1 for f in faults if f["detected_after_s"] is None),
            "latency_s_p50": _pct(latency, 0.5),
            "latency_s_max": max(latency) if latency else None,
            "latency_after_moving_s_p50": _pct(moving, 0.5),
            "latency_after_moving_s_p95": _pct(moving, 0.95),
            "latency_after_moving_s_max": max(moving) if moving else None,
            "gamma_error_mean": round(statistics.fmean(errors), 4) if errors else None,
            "gamma_error_max": max(errors) if errors else None,
            "runs": faults,
        },
    }
    json.dump(summary, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
