"""How well the V holds its shape in motion, per control law, with and without a fault. JSON.

    .venv/bin/python -m bench.motion [--seeds 3]

Each run (lab.motion, in-process lockstep on the pymunk plant) forms the V at rest, then sends
the leader round a loop of straights and corners at its speed cap; the shape error of a tick is
the largest error of the pairwise distances between robots (ground truth), measured from 1.5 s
after the route starts, or from 3 s after the onset of a `loe` γ = 0.4 on F2. Goals: mean
≤ 5 cm, p95 ≤ 15 cm, for the default law, with and without the fault; and the closest two robots
came.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys

from controller.core.config import Law
from lab.motion import shape_run


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    out: dict[str, object] = {"goal": {"mean_m": 0.05, "p95_m": 0.15}}
    for law in Law:
        for name, fault in (("no fault", None), ("loe 0.4 on F2", ("F2", 0.4, 5.0))):
            errors: list[float] = []
            closest = []
            for seed in range(args.seeds):
                run = shape_run(law=law, fault=fault, seed=seed)
                errors += run.shape_error_m
                closest.append(run.min_separation_m)
            mean = statistics.fmean(errors)
            p95 = _pct(errors, 0.95)
            out[f"{law.value}, {name}"] = {
                "ticks": len(errors),
                "shape_error_mean_m": round(mean, 4),
                "shape_error_p95_m": round(p95, 4),
                "shape_error_max_m": round(max(errors), 4),
                "min_separation_m": round(min(closest), 3),
                "goal_met": mean <= 0.05 and p95 <= 0.15,
            }
    json.dump(out, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
