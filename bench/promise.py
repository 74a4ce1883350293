"""Does the controller keep its settling-time promise? JSON.

    .venv/bin/python -m bench.promise [--law tracking] [--target 6]

Each run is the calibration's own experiment (lab.calibration: a healthy V at rest, then a goal
`goal_ahead_m` ahead with a `loe` γ appearing at the same tick), except that the fault is on one
robot only and the controller detects, estimates and compensates it at runtime (strategy `table`,
the shipped table of the law, whose curves are per formation tier). `predicted_s` is the promise
in force (RobotStatus.predicted_settling_s), `achieved_s` what the controller itself reported
when the robot came to rest in its place (the `settled` event's achieved_settling_s, measured
from its compensation), `arrival_s` the same robot's arrival measured on the plant's ground truth
by the rule the table was fitted with (2 % of the 1 m step, from the goal step). The goal:
achieved within ±20 % of predicted, or the robot SATURATED (the promise is then a floor it cannot
meet). `not_slower` counts the runs within the promise's upper bound alone (achieved ≤ 1.2 ×
predicted).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

from controller.core.config import CoreConfig, Law
from controller.files import choose_table
from lab.calibration.studies import Arm, CompensationTrial, run_compensation
from lab.cli.calibrate import setups_from_source
from protocol.messages import Mode, Strategy

LEVELS = (0.2, 0.4, 0.6)
ROBOTS = ("L", "F1", "F3")  # the leader, a tier-1 and a tier-2 follower
BAND = 0.2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--law", choices=[law.value for law in Law], default=Law.TRACKING.value)
    parser.add_argument("--target", type=float, default=CoreConfig().target_settling_s)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    law = Law(args.law)
    table = choose_table(None, law)
    # The leg the table was calibrated on, as its source says (settle floor, horizon, goal),
    # with the fault found and compensated at runtime instead of held.
    setups, _ = setups_from_source(table.source)
    calibrated = dataclasses.replace(next(iter(setups.values())), robot=None)
    base = dataclasses.replace(CoreConfig(), law=law, target_settling_s=args.target)
    setup = dataclasses.replace(calibrated, base=base)
    arm = Arm("table (shipped)", Strategy.TABLE, table, law)
    runs: list[dict[str, object]] = []
    for gamma in LEVELS:
        for robot in ROBOTS:
            result = run_compensation(setup, CompensationTrial(gamma, args.seed, arm, (robot,)))
            leg = result.leg
            i = leg.robots.index(robot)
            predicted, reported = leg.predicted_s[i], leg.achieved_s[i]
            achieved = math.nan if reported is None else reported
            saturated = Mode.SATURATED in leg.modes[i]
            ratio = (
                achieved / predicted
                if predicted is not None and predicted > 0.0 and math.isfinite(achieved)
                else None
            )
            runs.append(
                {
                    "gamma": gamma,
                    "robot": robot,
                    "gain": round(leg.max_gain[i], 3),
                    "saturated": saturated,
                    "predicted_s": None if predicted is None else round(predicted, 3),
                    "achieved_s": round(achieved, 3) if math.isfinite(achieved) else None,
                    "arrival_s": round(leg.arrival_s[i], 3)
                    if math.isfinite(leg.arrival_s[i])
                    else None,
                    "ratio": None if ratio is None else round(ratio, 3),
                    "kept": saturated or (ratio is not None and abs(ratio - 1.0) <= BAND),
                    "not_slower": saturated or (ratio is not None and ratio <= 1.0 + BAND),
                }
            )
    json.dump(
        {
            "law": law.value,
            "target_s": args.target,
            "goal": f"achieved within ±{BAND:.0%} of predicted, or SATURATED",
            "kept": sum(bool(r["kept"]) for r in runs),
            "not_slower": sum(bool(r["not_slower"]) for r in runs),
            "runs": runs,
        },
        sys.stdout,
        indent=2,
    )
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
