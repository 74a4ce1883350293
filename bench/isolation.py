"""Fault isolation and identification: how often the controller names the right fault, how
well it sizes it, how fast, and whether a healthy robot is ever named. JSON.

    .venv/bin/python -m bench.isolation [--trials 10] [--jobs 2] [--first-seed 0]

Each trial (lab.isolation) is an in-process lockstep run of the core on the pymunk plant: the
formation drives a loop of straights and corners, and one fault of a class drawn in turn
(`--trials` per class: loe, loe on rotation alone, a weak left or right wheel, stuck, a
sensor bias of 5–20 cm, sensor noise σ 5–10 mm, drops 30–60 %; γ in [0.2, 0.5]) starts on a
random robot at a random time, or none (fault-free trials). The class isolated is the first
class other than `unknown` the faulty robot's `RobotStatus.fault` shows after the onset.

Prints: the confusion matrix (true class → class isolated, "none" for never), per-class
accuracy, |γ̂ − γ| at the end of the trial for the γ classes, time to isolation from the onset
and while moving (the time after the onset the robot was commanded to move: to turn, for
loe_rotation; to change its motion, for stuck), the faulty robot's mean path error over the
last 2 s (a follower's distance to its place, the goal holder's distance from its route; for
fault-free trials: a drawn robot's) and, for the actuator losses, what the fault adds to it
against the same trial without the fault, and the false alarms: any fault mode or fault class
reported on a robot without a fault.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

from lab.isolation import CLASSES, Trial, run_trial
from protocol.messages import FaultClass

# Classes whose accommodation must take the bend out of the path: their trials are run a
# second time without the fault, and the path errors compared.
PAIRED = (FaultClass.LOE_ROTATION, FaultClass.WHEEL_LEFT, FaultClass.WHEEL_RIGHT, FaultClass.LOE)


def _name(cls: object) -> str:
    return "none" if cls is None else str(getattr(cls, "value", cls))


def _pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def summarise(trials: list[Trial]) -> dict[str, object]:
    confusion: dict[str, dict[str, int]] = {}
    per_class: dict[str, dict[str, object]] = {}
    for truth in CLASSES:
        mine = [t for t in trials if t.truth is truth]
        if not mine:
            continue
        row: dict[str, int] = {}
        for t in mine:
            row[_name(t.isolated)] = row.get(_name(t.isolated), 0) + 1
        confusion[_name(truth)] = row
        correct = [t for t in mine if t.isolated is truth]
        times = [t.isolated_after_s for t in correct if t.isolated_after_s is not None]
        moving = [
            t.isolated_after_moving_s for t in correct if t.isolated_after_moving_s is not None
        ]
        errors = [t.gamma_error for t in mine if t.gamma_error is not None]
        place = [t.error_end_m for t in mine]
        extra = [
            t.error_end_m - t.error_end_fault_free_m
            for t in mine
            if t.error_end_fault_free_m is not None
        ]
        per_class[_name(truth)] = {
            "trials": len(mine),
            "accuracy": round(len(correct) / len(mine), 3),
            "final_accuracy": round(sum(t.final is truth for t in mine) / len(mine), 3),
            "isolated_after_s_p50": _pct(times, 0.5),
            "isolated_after_s_max": max(times, default=None),
            "isolated_after_moving_s_p50": _pct(moving, 0.5),
            "isolated_after_moving_s_p95": _pct(moving, 0.95),
            "isolated_after_moving_s_max": max(moving, default=None),
            "gamma_error_mean": round(sum(errors) / len(errors), 4) if errors else None,
            "gamma_error_max": max(errors, default=None),
            "error_end_m_mean": round(sum(place) / len(place), 4),
            "error_end_m_max": max(place),
        }
        if extra:  # the same trials without the fault: what the fault adds to the path error
            per_class[_name(truth)]["error_end_m_added_mean"] = round(sum(extra) / len(extra), 4)
            per_class[_name(truth)]["error_end_m_added_max"] = round(max(extra), 4)
    alarms = [(t.seed, *a) for t in trials for a in t.false_alarms]
    return {
        "trials": len(trials),
        "confusion": confusion,
        "per_class": per_class,
        "false_alarms": len(alarms),
        "false_alarm_examples": [
            {"seed": s, "robot": r, "what": w, "t": t} for s, r, w, t in alarms[:20]
        ],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=10, help="trials per class (10)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--first-seed", type=int, default=0)
    args = parser.parse_args()
    jobs = [
        (args.first_seed + 100 * k + i, truth, 6.0, truth in PAIRED)
        for k, truth in enumerate(CLASSES)
        for i in range(args.trials)
    ]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        trials = list(pool.map(run_trial, *zip(*jobs, strict=True)))
    print(json.dumps(summarise(trials), indent=2))


if __name__ == "__main__":
    main()
