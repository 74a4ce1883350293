"""How long the default calibration takes (the issue's budget: under 2 minutes on 2 cores).
Prints JSON.

    .venv/bin/python -m bench.calibrate_time                 # the defaults of `calibrate`
    .venv/bin/python -m bench.calibrate_time --seeds 3 --jobs 2
    .venv/bin/python -m bench.calibrate_time --levels 0.4 --gains 1,2,3,4 --seeds 1  # smoke

Runs exactly what `ftc-controller calibrate` runs (lab.calibration.sweep.calibrate with
the command's defaults), once: the machine is shared, so run it once or twice, not in a loop.
Reported: wall seconds, trials, simulated seconds (every trial's measured leg; a trial stops
early once the formation is at rest), trials per second, and whether the budget was met.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence

from controller.core.formation import default_formation
from lab.calibration.experiment import Setup
from lab.calibration.sweep import Grid, calibrate
from lab.cli import calibrate as command
from lab.cli._calibration import parse_gains, parse_levels
from plant.scene import default_scene

BUDGET_S = 120.0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--levels", default=command.DEFAULT_LEVELS)
    parser.add_argument("--gains", default=command.DEFAULT_GAINS)
    parser.add_argument("--seeds", type=int, default=command.DEFAULT_SEEDS)
    parser.add_argument("--horizon", type=float, default=command.DEFAULT_HORIZON_S)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args(argv)
    grid = Grid(parse_levels(args.levels), parse_gains(args.gains), args.seeds)
    setup = Setup(
        default_scene(),
        default_formation(),
        horizon_s=args.horizon,
        goal_ahead_m=command.DEFAULT_GOAL_AHEAD_M,
    )
    start = time.perf_counter()
    cal = calibrate(setup, grid, jobs=args.jobs)
    wall_s = time.perf_counter() - start
    simulated_s = sum(r.leg.duration_s for r in cal.results)
    report = {
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "jobs": args.jobs,
        "levels": list(grid.levels),
        "gains": len(grid.gains),
        "seeds": grid.seeds,
        "horizon_s": args.horizon,
        "trials": len(cal.results),
        "wall_s": round(wall_s, 2),
        "simulated_s": round(simulated_s, 1),
        "trials_per_s": round(len(cal.results) / wall_s, 2),
        "real_time_factor": round(simulated_s / wall_s, 1),
        "budget_s": BUDGET_S,
        "within_budget": wall_s < BUDGET_S,
        "fitted": cal.ok,
    }
    json.dump(report, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
