"""`python -m tools.demo [--duration S] [--seed N] [--lockstep] [--out DIR]`: `make demo`.

Starts `ftc-plant run` and `ftc-controller run` as two processes on a free loopback port, sends
the leader along a route with `ftc-controller route`, injects the paper's Figure 2 faults with
`ftc-plant fault set` while both run (leader γ = 0.5 at 1 s, F1 0.1 at 2 s, F2 0.2 at 3 s, F3 0.1
at 4 s, F4 0.5 at 5 s, counted from the route), shows the controller's events and modes live,
stops both cleanly, and writes the run to runs/<timestamp>/: the controller's recording, the
programs' logs, report.md with the per-robot table, PNG plots, and run.mcap (the recording with
the live view's channels, for Foxglove: `ftc-controller export`) with faults.json beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from datetime import datetime
from pathlib import Path

from tools.demo.mcap import write_mcap
from tools.demo.report import analyse, write_report
from tools.demo.scenario import DemoOptions, run_demo


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="make demo ARGS=...", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=45.0,
        # Long enough for the compensated formation to settle after the goal step at 22 s
        # (measured: ... s), and for the one without to finish the route (... s); a run
        # shorter than the step's time has no step.
        help="seconds after the route starts (default 45)",
    )
    parser.add_argument("--seed", type=int, default=2, help="the plant's seed (initial poses)")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="plant and controller in lockstep (faults from a schedule file)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="run directory (default runs/<timestamp>)"
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--no-compare",
        action="store_true",
        help="skip the second run without compensation (--strategy off, lockstep)",
    )
    args = parser.parse_args(argv)
    if args.duration < 6.0:
        parser.error("--duration must be at least 6 s: the last fault comes at 5 s")
    out = args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    options = DemoOptions(duration_s=args.duration, seed=args.seed, lockstep=args.lockstep, out=out)
    run = run_demo(options)
    result = analyse(run)
    without = None
    clean = run.clean_exit
    if not args.no_compare:
        print("\ndemo: the same scenario without compensation (--strategy off, in lockstep)")
        off_options = dataclasses.replace(
            options, lockstep=True, out=out / "without-compensation", strategy="off"
        )
        off_options.out.mkdir(parents=True, exist_ok=True)
        off_run = run_demo(off_options)
        without = analyse(off_run)
        clean = clean and off_run.clean_exit
    report = write_report(run, result, plots=not args.no_plots, without=without)
    write_mcap(run)
    print()
    print(f"with compensation (strategy {options.strategy}):")
    print(result.table_markdown())
    if without is not None:
        print("without compensation (strategy off):")
        print(without.table_markdown())
    print(f"\nrun written to {out}/ (report: {report})")
    return 0 if clean else 1


if __name__ == "__main__":
    sys.exit(main())
