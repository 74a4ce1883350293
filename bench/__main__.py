"""Every benchmark, one after the other, and one JSON summary: `make bench`.

    .venv/bin/python -m bench [--quick] [--only NAME ...]

Each benchmark runs as its own process (so one cannot warm the caches of the next, and a crash
is reported, not fatal) and prints JSON; the summary holds each one's JSON under its name, or
its exit code and the tail of its error output. `--quick` shortens the long ones (for a smoke
run; the numbers in the docs come from the full run). Speed goals are measured here, never
asserted in tests: `goals` in the summary (bench/goals.py) says, for each, the figure measured
and whether it held, and the same is printed as a table on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time

from bench import goals

# name -> (arguments after `python`, the same shortened for --quick)
BENCHES: dict[str, tuple[list[str], list[str]]] = {
    "codec": (["-m", "bench.codec"], ["-m", "bench.codec", "--rounds", "5", "--number", "500"]),
    "scale": (["-m", "bench.scale"], ["-m", "bench.scale", "--ticks", "200"]),
    "instructions": (
        ["-m", "bench.instructions"],
        ["-m", "bench.instructions", "--ticks", "150"],
    ),
    "plant_rtf": (["-m", "bench.plant_rtf"], ["-m", "bench.plant_rtf", "--seconds", "3"]),
    "latency": (["bench/latency.py"], ["bench/latency.py", "--ticks", "500"]),
    "loop_jitter": (
        ["-m", "bench.loop_jitter", "--seconds", "30"],
        ["-m", "bench.loop_jitter", "--seconds", "5"],
    ),
    "false_alarms": (
        ["-m", "bench.false_alarms"],
        ["-m", "bench.false_alarms", "--seeds", "2", "--fault-seeds", "2", "--minutes", "1"],
    ),
    "fleets": (["-m", "bench.fleets"], ["-m", "bench.fleets", "--fleets", "2", "--seconds", "5"]),
    # The same with the controllers on SCHED_FIFO, as a real-time deployment runs them.
    "fleets_rt": (
        ["-m", "bench.fleets", "--rt-priority", "50"],
        ["-m", "bench.fleets", "--fleets", "2", "--seconds", "5", "--rt-priority", "50"],
    ),
    "isolation": (
        ["-m", "bench.isolation", "--trials", "12"],
        ["-m", "bench.isolation", "--trials", "1"],
    ),
    "motion": (["-m", "bench.motion"], ["-m", "bench.motion", "--seeds", "1"]),
    "promise": (["-m", "bench.promise"], ["-m", "bench.promise"]),
}


def run_one(argv: list[str]) -> dict[str, object]:
    start = time.monotonic()
    proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True)
    took = round(time.monotonic() - start, 1)
    if proc.returncode != 0:
        return {"error": proc.returncode, "stderr": proc.stderr[-2000:], "seconds": took}
    try:
        result: dict[str, object] = json.loads(proc.stdout)
    except json.JSONDecodeError:
        return {"error": "no JSON on stdout", "stdout": proc.stdout[-2000:], "seconds": took}
    return {"result": result, "seconds": took}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="shortened runs (a smoke test)")
    parser.add_argument("--only", nargs="*", choices=sorted(BENCHES), default=None)
    args = parser.parse_args()
    names = args.only or list(BENCHES)
    summary: dict[str, object] = {}
    for name in names:
        full, quick = BENCHES[name]
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        summary[name] = run_one(quick if args.quick else full)
    verdicts = goals.verdicts(summary)
    summary["goals"] = [dataclasses.asdict(v) for v in verdicts]
    print(goals.table(verdicts), file=sys.stderr)
    json.dump(summary, sys.stdout, indent=2)
    print()
    return 1 if any("error" in v for v in summary.values() if isinstance(v, dict)) else 0


if __name__ == "__main__":
    raise SystemExit(main())
