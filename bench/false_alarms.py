"""False alarms in ordinary driving, and detection of real faults in the same driving. JSON.

    .venv/bin/python -m bench.false_alarms [--seeds 20] [--minutes 3] [--fault-seeds 20] [--jobs 2]
                                           [--noise-sigma M]

Each seed is an in-process lockstep run of the core on the pymunk plant (lab.closedloop) with
randomised ordinary driving (lab.driving): reversals, goals behind and beside the formation,
turns on the spot, new routes mid-route, contact between robots, and stalls of either program
for 0.3–2 s. The healthy runs must raise no DETECTED, COMPENSATED, SATURATED or FAILED event;
the fault runs add one `loe` (γ ∈ [0.1, 0.5], random robot and onset) that must be detected.
`--noise-sigma M` puts M of pose noise on one robot of every healthy run: still no fault mode.

Prints: simulated driving hours, false alarms per hour (total and by cause: the robot was in
contact, a stall had ended within 3 s, a goal or route had been sent within 2 s, other), the
notices of contact, detection latency of the real faults (from onset, and from the first tick
after it at which the faulty robot was commanded to move and its samples were evidence, i.e.
not in contact), |γ̂ − γ| when compensated, and misses.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor

from lab.alarms import run_seed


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
    parser.add_argument(
        "--noise-sigma",
        type=float,
        default=0.0,
        metavar="M",
        help="pose noise σ (m) on one robot of each healthy run, from the start (0: none)",
    )
    args = parser.parse_args()
    jobs = [
        (args.first_seed + i, args.minutes, False, None, args.noise_sigma)
        for i in range(args.seeds)
    ]
    jobs += [
        (args.first_seed + 1000 + i, args.fault_minutes, True, None, 0.0)
        for i in range(args.fault_seeds)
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
        "noise_sigma_m": args.noise_sigma,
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
            # A fault on a robot that was never moving and free of contact after the onset is
            # not observable (pinned against another robot to the end of the run): not a miss.
            "missed": sum(
                1 for f in faults if f["detected_after_s"] is None and f["observable"] is True
            ),
            "never_observable": sum(1 for f in faults if f["observable"] is False),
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
