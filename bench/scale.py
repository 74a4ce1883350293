"""Core step time against formation size: 5, 50 and 500 robots.

    .venv/bin/python -m bench.scale [--ticks 400]

Formations are binary trees (robot i follows robot (i-1)//2; the places a 1 m grid), driven in
closed loop by a kinematic plant with noisy poses; only `Controller.step` is timed, under the
collector policy of `ftc-controller run` (controller.service.realtime.GcPolicy: no collection
inside a step; young ones between steps that leave a 100 Hz tick the time). Prints JSON with the
median and p99 per size, the cost per robot, and whether 500 robots fit a 10 ms tick.
Goals: cost grows no faster than linearly; 500 robots within 10 ms.

The steps above run back to back, with the core's code and data hot in the caches. A loop at
100 Hz idles 10 ms between its ticks, and on a shared machine the caches are others' by then:
`paced_100hz` times the 5-robot step with a 10 ms sleep before each (untimed), the step as
`ftc-controller run` at its default rate meets it, and `paced_vs_back_to_back` the ratio of the
medians. `spun`: the same with the idle time spent spinning on the clock instead (10 ms, and the
1 ms of a 1 kHz loop): the thread keeps its CPU throughout, so what the step then finds cold is
neither the sleep's nor the wake-up's doing, but whatever else ran on the same cores and caches
meanwhile (on these virtual machines, the host's other work).

How much of the 5-robot p99 is the step's own work, and how much the machine's: `own_work`
replays the ticks of that run into fresh controllers `REPLAYS` times and keeps each tick's
fastest (lab.core_bench.replayed_best; the core is deterministic, so each replay does the same
work). An interrupt or another process on the core is in some replays of a tick, and rarely in
all. It does so pinned to each CPU in turn (`by_cpu`): on these virtual machines one of the two
CPUs has run the same steps 1.6-1.8 times slower than the other for minutes at a time, and
which one it is changes, so an unpinned run's figures depend on where it lands. The goal is
read on `sizes`, what a loop on this machine sees.

A robot in a fault mode costs more than a nominal one: on every sample its isolation fits run
on the window since the onset (controller.core.isolation). `faulty`: the 5-robot step, back to
back, with two followers' drives delivering only 1 − γ of their commands (γ = 0.3) from the
first tick, timed over the ticks both are in a fault mode (`fault_mode_ticks` of them);
`faulty_vs_nominal` the ratio of its median to the nominal 5-robot one.
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

import controller
from controller.core.api import TickInput, TickOutput
from controller.core.formation import Formation, FormationNode
from lab.core_bench import WARMUP_TICKS, replayed_best, step_samples
from protocol.messages import Mode

SIZES = (5, 50, 500)
PAUSE_S = 0.01  # the idle time of a 100 Hz loop between ticks, near enough
SPUN_S = (PAUSE_S, 0.001)  # `spun`: idle times spent spinning (a 100 Hz and a 1 kHz loop's)
FAULTY = ("R2", "R4")  # two followers of tree(5)
FAULTY_GAMMA = 0.3
FAULT_MODES = frozenset({Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED})
REPLAYS = 7  # `own_work`: each tick's fastest of this many replays


def tree(n: int) -> Formation:
    """A binary tree of `n` robots (robot i follows robot (i-1)//2) whose places fill a square
    grid 1 m apart behind the root: every place distinct, as a formation must be."""
    side = math.ceil(math.sqrt(n))

    def spot(i: int) -> tuple[float, float]:
        return -float(i // side), float(i % side) - (side - 1) / 2.0

    nodes = [FormationNode("R0")]
    for i in range(1, n):
        parent = (i - 1) // 2
        (x, y), (px, py) = spot(i), spot(parent)
        nodes.append(FormationNode(f"R{i}", f"R{parent}", x - px, y - py))
    return Formation(tuple(nodes))


def own_work(recorded: list[TickInput]) -> dict[str, dict[str, float]]:
    """`replayed_best` of the recorded 5-robot ticks on each CPU this process may run on, pinned
    to it in turn (where the system can pin; else on whichever it is given, as "any")."""
    if not hasattr(os, "sched_setaffinity"):
        return {"any": _percentiles(replayed_best(tree(SIZES[0]), recorded, REPLAYS))}
    cpus = sorted(os.sched_getaffinity(0))
    out = {}
    try:
        for cpu in cpus:
            os.sched_setaffinity(0, {cpu})
            out[str(cpu)] = _percentiles(replayed_best(tree(SIZES[0]), recorded, REPLAYS))
    finally:
        os.sched_setaffinity(0, cpus)
    return out


def _percentiles(us: list[float]) -> dict[str, float]:
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=400)
    args = parser.parse_args()
    if args.ticks <= WARMUP_TICKS:
        parser.error(f"--ticks must be more than the {WARMUP_TICKS} warm-up ticks, not timed")
    rows = {}
    recorded: list[TickInput] = []
    for n in SIZES:
        ticks = args.ticks if n <= 50 else max(150, args.ticks // 4)
        us = np.array(step_samples(tree(n), ticks, inputs=recorded if n == SIZES[0] else None))
        rows[n] = {
            "ticks": len(us),
            "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)),
            "median_us_per_robot": float(np.median(us)) / n,
        }
    paced = np.array(step_samples(tree(SIZES[0]), max(150, args.ticks // 2), pause_s=PAUSE_S))
    paced_row = {
        "ticks": len(paced),
        "median_us": float(np.median(paced)),
        "p99_us": float(np.percentile(paced, 99)),
    }
    spun = {
        f"{round(idle_s * 1e3)}ms": _percentiles(
            step_samples(tree(SIZES[0]), max(150, args.ticks // 2), pause_s=idle_s, spin=True)
        )
        for idle_s in SPUN_S
    }
    own_row = {"replays": REPLAYS, "by_cpu": own_work(recorded)}
    outputs: list[TickOutput] = []
    faulty_us = step_samples(
        tree(SIZES[0]), args.ticks, losses=dict.fromkeys(FAULTY, FAULTY_GAMMA), outputs=outputs
    )
    in_fault = [
        us
        for us, out in zip(faulty_us, outputs, strict=True)
        if all(r.mode in FAULT_MODES for r in out.robots if r.robot in FAULTY)
    ]
    faulty_row = {
        "robots": SIZES[0],
        "faulty": list(FAULTY),
        "gamma": FAULTY_GAMMA,
        "fault_mode_ticks": len(in_fault),
        "median_us": float(np.median(in_fault)) if in_fault else math.nan,
        "p99_us": float(np.percentile(in_fault, 99)) if in_fault else math.nan,
    }
    per_robot = [rows[n]["median_us_per_robot"] for n in SIZES]
    print(
        json.dumps(
            {
                "core": controller.CORE.label,
                "sizes": rows,
                "paced_100hz": {"robots": SIZES[0], **paced_row},
                "paced_vs_back_to_back": paced_row["median_us"] / rows[SIZES[0]]["median_us"],
                "spun": {"robots": SIZES[0], **spun},
                "own_work": {"robots": SIZES[0], **own_row},
                "faulty": faulty_row,
                "faulty_vs_nominal": faulty_row["median_us"] / rows[SIZES[0]]["median_us"],
                "growth_500_vs_5_per_robot": per_robot[-1] / per_robot[0],
                "no_faster_than_linear": per_robot[-1] <= 1.5 * per_robot[0],
                "fits_10ms_tick_500": rows[500]["p99_us"] <= 10_000.0,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
