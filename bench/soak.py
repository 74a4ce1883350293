"""A long run of the pair, with routes and faults set and cleared, watching for growth.

    .venv/bin/python -m bench.soak [--minutes 10] [--warmup-s 60] [--sample-s 10]
                                   [--record FILE --record-max-mb 64]

Starts `ftc-plant run` and `ftc-controller run` as separate processes on a free loopback port
and keeps them busy the way an operator would, through the command lines: in turn a route (half a
lap of a 6 m square, onwards) with a loss-of-effectiveness fault (for 6 s, so the controller
detects, compensates and clears it), a `drop` fault (a lossy link), and a `fault clear` with a
new target settling time, one action every 20/3 s. Every
`--sample-s` it samples both processes' resident memory (VmRSS), thread and descriptor counts,
the controller's loop statistics (overruns, compute p99) and the plant's late steps. At the end
both are stopped with SIGINT (exit 0 expected). Prints JSON: the samples, and after the warm-up
the growth of memory (goal: at most 5 MB for each) and the overruns and late steps per minute.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from controller.core.formation import default_formation
from lab.fleet import BIN, Program, free_port, launch, reap
from protocol.codec import decode
from protocol.keys import Keys
from protocol.messages import PlantStatus, Status
from protocol.session import Role, ZenohSettings, open_session

FLEET = "soak"
ROBOTS = default_formation().robots  # the default fleet's, in formation order
# Counter-clockwise around a square, always onwards: a route that turned the leader back into
# its followers would make them collide (pymunk contacts), and collisions read as faults.
SIDE_M = 6.0
ROUTES = (
    ((SIDE_M, 0.0), (SIDE_M, SIDE_M)),
    ((0.0, SIDE_M), (0.0, 0.0)),
)
GOAL_MB = 5.0


def _proc(pid: int) -> dict[str, float]:
    status = Path(f"/proc/{pid}/status").read_text().splitlines()
    fields = dict(line.split(":", 1) for line in status if ":" in line)
    return {
        "rss_mb": round(int(fields["VmRSS"].split()[0]) / 1024, 2),
        "threads": int(fields["Threads"]),
        "fds": len(os.listdir(f"/proc/{pid}/fd")),
    }


class Watch:
    def __init__(self, z: zenoh.Session, keys: Keys) -> None:
        self._status = z.declare_subscriber(keys.controller_status, zenoh.handlers.RingChannel(1))
        self._plant = z.declare_subscriber(keys.plant_status, zenoh.handlers.RingChannel(1))
        self.status: Status | None = None
        self.plant: PlantStatus | None = None

    def poll(self) -> None:
        while (s := self._status.try_recv()) is not None:
            self.status = decode(s.payload.to_bytes(), Status)
        while (s := self._plant.try_recv()) is not None:
            self.plant = decode(s.payload.to_bytes(), PlantStatus)


class Operator:
    """The command lines a user types, on this fleet."""

    def __init__(self, endpoint: str, workdir: Path) -> None:
        self.flags = ["--connect", endpoint, "--fleet", FLEET]
        self.workdir = workdir
        self.failures: list[str] = []
        self._step = 0

    def _run(self, program: str, *args: str) -> None:
        argv = [str(BIN / program), *args, *self.flags]
        out = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        if out.returncode != 0:
            self.failures.append(f"{' '.join(args)}: exit {out.returncode}: {out.stderr.strip()}")

    def act(self) -> None:
        """One operator action; every call does the next one of the cycle."""
        step, self._step = self._step, self._step + 1
        route = ROUTES[(step // 3) % len(ROUTES)]
        robot = ROBOTS[step % len(ROBOTS)]
        if step % 3 == 0:
            path = self.workdir / "route.toml"
            path.write_text("".join(f"[[waypoint]]\nx = {x}\ny = {y}\n\n" for x, y in route))
            self._run("ftc-controller", "route", str(path))
            self._run("ftc-plant", "fault", "set", "--robot", robot, "--kind", "loe",
                      "--gamma", "0.3", "--after", "2", "--duration", "6")  # fmt: skip
        elif step % 3 == 1:
            self._run("ftc-plant", "fault", "set", "--robot", robot, "--kind", "drop",
                      "--probability", "0.3", "--duration", "4")  # fmt: skip
        else:
            self._run("ftc-plant", "fault", "clear")
            self._run("ftc-controller", "target", str(2.0 + 0.5 * (step % 2)))


def sample(t0: float, watch: Watch, plant: Program, controller: Program) -> dict[str, Any]:
    watch.poll()
    status, plant_status = watch.status, watch.plant
    return {
        "t_s": round(time.monotonic() - t0, 1),
        "plant": _proc(plant.pid),
        "controller": _proc(controller.pid),
        "overruns": status.loop.overruns if status else None,
        "compute_p99_us": round(status.loop.compute_p99_us) if status else None,
        "ticks": status.loop.ticks if status else None,
        "late_steps": plant_status.late_steps if plant_status else None,
        "modes": sorted({r.mode.value for r in status.robots}) if status else None,
        "rejected": {r.reason.value: r.count for r in status.rejected} if status else None,
    }


def summarise(samples: list[dict[str, Any]], warmup_s: float) -> dict[str, Any]:
    after = [s for s in samples if s["t_s"] >= warmup_s] or samples[-1:]
    first, last = after[0], after[-1]
    minutes = max(1e-9, (last["t_s"] - first["t_s"]) / 60.0)

    def growth(who: str) -> float:
        return round(last[who]["rss_mb"] - first[who]["rss_mb"], 2)

    def per_minute(key: str) -> float | None:
        if first[key] is None or last[key] is None:
            return None
        return round((last[key] - first[key]) / minutes, 2)

    return {
        "after_warmup_s": first["t_s"],
        "plant_rss_growth_mb": growth("plant"),
        "controller_rss_growth_mb": growth("controller"),
        "plant_rss_max_mb": max(s["plant"]["rss_mb"] for s in after),
        "controller_rss_max_mb": max(s["controller"]["rss_mb"] for s in after),
        "threads": [
            first["plant"]["threads"],
            last["plant"]["threads"],
            first["controller"]["threads"],
            last["controller"]["threads"],
        ],  # fmt: skip
        "fds": [
            first["plant"]["fds"],
            last["plant"]["fds"],
            first["controller"]["fds"],
            last["controller"]["fds"],
        ],  # fmt: skip
        "overruns_per_min": per_minute("overruns"),
        "late_steps_per_min": per_minute("late_steps"),
        "goal_growth_mb": GOAL_MB,
        "goal_met": growth("plant") <= GOAL_MB and growth("controller") <= GOAL_MB,
    }


def soak(args: argparse.Namespace, workdir: Path) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    zflags = ["--fleet", FLEET]
    programs: list[Program] = []
    samples: list[dict[str, Any]] = []
    codes: dict[str, int] = {}
    operator = Operator(endpoint, workdir)
    try:
        plant = launch(
            "plant", [str(BIN / "ftc-plant"), "run", "-l", endpoint, *zflags], workdir / "p.log"
        )
        programs.append(plant)
        with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
            watch = Watch(z, Keys(FLEET))
            argv = [str(BIN / "ftc-controller"), "run", "-e", endpoint, *zflags]
            if args.record:
                argv += ["--record", str(args.record), "--record-max-mb", str(args.record_max_mb)]
            controller = launch("controller", argv, workdir / "c.log")
            programs.append(controller)
            t0 = time.monotonic()
            deadline = t0 + 60 * args.minutes
            next_sample, next_act = t0, t0 + 5.0
            while (now := time.monotonic()) < deadline:
                if not (plant.alive() and controller.alive()):
                    raise SystemExit(f"a program died: see {workdir}")
                if now >= next_sample:
                    samples.append(sample(t0, watch, plant, controller))
                    print(json.dumps(samples[-1]), file=sys.stderr, flush=True)
                    next_sample += args.sample_s
                if now >= next_act:
                    operator.act()
                    next_act += args.act_s
                time.sleep(0.2)
            samples.append(sample(t0, watch, plant, controller))
            codes["controller"], _ = controller.interrupt()
        codes["plant"], _ = plant.interrupt()
    finally:
        reap(programs)
    record_bytes = args.record.stat().st_size if args.record and args.record.exists() else None
    return {
        "minutes": args.minutes,
        "summary": summarise(samples, args.warmup_s),
        "exit_codes": codes,
        "operator_failures": operator.failures,
        "record_bytes": record_bytes,
        "samples": samples,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--warmup-s", type=float, default=60.0)
    parser.add_argument("--sample-s", type=float, default=10.0)
    parser.add_argument("--act-s", type=float, default=20.0 / 3, help="seconds between actions")
    parser.add_argument("--record", type=Path, default=None)
    parser.add_argument("--record-max-mb", type=float, default=64.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        result = soak(args, Path(tmp))
    print(json.dumps(result, indent=2))
    return 0 if result["summary"]["goal_met"] and not result["operator_failures"] else 1


if __name__ == "__main__":
    sys.exit(main())
