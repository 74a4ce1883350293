"""Instructions the core executes per tick, counted by valgrind: a figure the machine's load does
not move. Prints JSON.

    .venv/bin/python -m bench.instructions [--ticks 400]

On these shared virtual machines the wall time of the same 5-robot step moves by half from one
run to the next (0.43 against 0.80 ms median, minutes apart), so a change of a few per cent
cannot be seen in `bench.scale`. The instructions a CPU executes for the same work do not
depend on the load: counted by `valgrind --tool=callgrind` as below, two runs of the same code
from the same environment give the same count, to the instruction (from another environment,
within 0.02 %: its size moves the heap's addresses, and with them what objects hashed by
identity collide with).

For each case (the 5-robot formation of `bench.scale`, and the same with two followers
compensating a loss of 0.3, its `faulty` row), a child process under callgrind records the
TickInputs of `lab.core_bench.step_samples`' closed loop for `--ticks` ticks and replays them
into a fresh controller, which then takes exactly the steps the loop's took (the core is
deterministic). Callgrind counts only inside `functools.reduce` (`--toggle-collect`; the core
never calls it), through which the child replays the ticks after the warm-up (`WARMUP_TICKS`,
which `bench.scale` does not time either): the count is those steps' own, with no start-up,
import or stand-in plant in it. The child runs with one hash seed and the collector frozen and
off, as the controller's loop has it. Reported per tick and per robot-tick, with the wall time
of the callgrind runs (about a minute for both, side by side).
Needs valgrind (Debian's package); without it, says so and exits 2.
"""

from __future__ import annotations

import argparse
import functools
import gc
import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import controller
from bench.scale import FAULTY, FAULTY_GAMMA, tree
from controller.core.api import TickInput
from lab.core_bench import WARMUP_TICKS, make_controller, step_samples

ROBOTS = 5
CASES = {"nominal": {}, "faulty": dict.fromkeys(FAULTY, FAULTY_GAMMA)}
_COLLECTED = re.compile(r"Collected : (\d+)")


def child(case: str, ticks: int) -> None:
    """The work a callgrind run counts: record the closed loop, replay it, the ticks after the
    warm-up through `functools.reduce` (the only place callgrind counts in). With the collector
    frozen and off, as `ftc-controller run` has it (controller.service.realtime)."""
    formation = tree(ROBOTS)
    inputs: list[TickInput] = []
    step_samples(formation, ticks, losses=CASES[case], inputs=inputs)  # turns the collector on
    gc.collect()
    gc.freeze()
    gc.disable()
    ctl = make_controller(formation)
    for inp in inputs[:WARMUP_TICKS]:
        ctl.step(inp)
    functools.reduce(lambda _, inp: ctl.step(inp), inputs[WARMUP_TICKS:], None)


def counted(case: str, ticks: int) -> int:
    """Instructions of the measured steps of one child run under callgrind."""
    argv = [
        "valgrind",
        "--tool=callgrind",
        "--callgrind-out-file=/dev/null",
        "--collect-atstart=no",
        "--toggle-collect=functools_reduce",
        sys.executable,
        "-m",
        "bench.instructions",
        "--child",
        case,
        str(ticks),
    ]
    # One hash seed for every child: the order of sets and dicts of strings, and with it the
    # instructions their lookups take, is the same in every run.
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    proc = subprocess.run(argv, capture_output=True, text=True, check=False, env=env)
    found = _COLLECTED.search(proc.stderr)
    if proc.returncode != 0 or found is None:
        raise SystemExit(f"callgrind run of {case} failed: {proc.stderr[-1500:]}")
    if int(found.group(1)) == 0:  # the symbol was not found: nothing was counted
        raise SystemExit("callgrind counted nothing in functools_reduce: no symbols for Python?")
    return int(found.group(1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=400)
    parser.add_argument("--child", nargs=2, metavar=("CASE", "TICKS"), help="internal")
    args = parser.parse_args()
    if args.child is not None:
        child(args.child[0], int(args.child[1]))
        return 0
    if shutil.which("valgrind") is None:
        print("bench.instructions needs valgrind (apt install valgrind)", file=sys.stderr)
        return 2
    if args.ticks <= WARMUP_TICKS:
        print(f"--ticks must exceed the {WARMUP_TICKS} warm-up ticks", file=sys.stderr)
        return 2
    measured = args.ticks - WARMUP_TICKS
    start = time.monotonic()
    with ThreadPoolExecutor(2) as pool:  # one child per core
        counts = dict(zip(CASES, pool.map(lambda c: counted(c, args.ticks), CASES), strict=True))
    rows = {
        case: {
            "instructions_per_tick": round(n / measured),
            "instructions_per_robot_tick": round(n / measured / ROBOTS),
        }
        for case, n in counts.items()
    }
    took = round(time.monotonic() - start, 1)
    out = {
        "core": controller.CORE.label,  # the child inherits this environment, FTC_CORE too
        "robots": ROBOTS,
        "ticks_measured": measured,
        "cases": rows,
        "callgrind_wall_s": took,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
