"""Control-loop timing of ftc-controller with the plant running: period error and compute time.

    .venv/bin/python -m bench.loop_jitter [--seconds 60] [--rates 100,1000]

For each rate, starts `ftc-plant run` and `ftc-controller run --rate R --duration S` as separate
processes on a free loopback port, sends the leader a goal so the formation moves, and reads the
controller's last Status: period error |tick start − deadline| and compute time per tick
(p50/p99/max over the last 10 000 ticks: all of them at 100 Hz, the last 10 s at 1 kHz), and
overruns over the whole run. Prints JSON. Goals: 100 Hz p99 period error ≤ 200 µs with 0
overruns; 1 kHz p99 ≤ 150 µs with overruns ≤ 0.1 %. `--rt-priority N` and `--cpu C` are passed
on to the controller (SCHED_FIFO and pinning), to measure the loop as a real-time deployment
would run it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import zenoh

from lab.fleet import BIN, free_port, launch
from protocol.codec import decode, plain
from protocol.keys import Keys
from protocol.messages import Status
from protocol.session import Role, ZenohSettings, open_session

FLEET = "bench"

GOALS = {
    "100_hz": {"period_err_p99_us": 200.0, "overrun_fraction": 0.0},
    "1000_hz": {"period_err_p99_us": 150.0, "overrun_fraction": 0.001},
}


def measure(
    rate_hz: float, seconds: float, workdir: Path, rt: tuple[str, ...] = ()
) -> dict[str, object]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    zflags = ["--fleet", FLEET]
    plant = launch(
        "plant", [str(BIN / "ftc-plant"), "run", "--listen", endpoint, *zflags], workdir / "p.log"
    )
    keys = Keys(FLEET)
    last: Status | None = None
    with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
        sub = z.declare_subscriber(keys.controller_status, zenoh.handlers.RingChannel(1))
        argv = [str(BIN / "ftc-controller"), "run", "--rate", str(rate_hz)]
        argv += ["--duration", str(seconds), "--connect", endpoint, *zflags, *rt]
        controller = launch("controller", argv, workdir / f"c{rate_hz:g}.log")
        time.sleep(2.0)
        subprocess.run(
            [str(BIN / "ftc-controller"), "goal", "6", "0", "--connect", endpoint, *zflags],
            capture_output=True,
            timeout=30,
        )
        deadline = time.monotonic() + seconds + 30
        while controller.alive() and time.monotonic() < deadline:
            if (sample := sub.try_recv()) is not None:
                last = decode(sample.payload.to_bytes(), Status)
            time.sleep(0.05)
        while (sample := sub.try_recv()) is not None:
            last = decode(sample.payload.to_bytes(), Status)
        controller.interrupt()
    plant.interrupt()
    if last is None:
        raise SystemExit(f"no status at {rate_hz:g} Hz: see {workdir}")
    loop = plain(last.loop)
    assert isinstance(loop, dict)
    loop["overrun_fraction"] = last.loop.overruns / max(1, last.loop.ticks + last.loop.overruns)
    return loop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rates", default="100,1000")
    parser.add_argument(
        "--rt-priority", type=int, default=None, help="the controller's SCHED_FIFO priority"
    )
    parser.add_argument("--cpu", type=int, default=None, help="pin the controller to this CPU")
    args = parser.parse_args()
    rt: tuple[str, ...] = ()
    if args.rt_priority is not None:
        rt += ("--rt-priority", str(args.rt_priority))
    if args.cpu is not None:
        rt += ("--cpu", str(args.cpu))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rate in (float(r) for r in args.rates.split(",")):
            results[f"{rate:g}_hz"] = measure(rate, args.seconds, Path(tmp), rt)
    print(
        json.dumps(
            {
                "seconds": args.seconds,
                "controller_flags": list(rt),
                "results": results,
                "goals": GOALS,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
