"""False alarms of the two real programs in real time: a long back-and-forth route. JSON.

    .venv/bin/python -m bench.false_alarms_realtime [--minutes 10] [--stalls]

Starts `ftc-plant run` and `ftc-controller run` as processes on a free loopback port, sends the
leader along a route of waypoints alternating (4, 0) and (0, 0) (re-sent when it is done), and
counts every event that puts a robot in a fault mode (none may: no fault is injected). With
`--stalls`, every 60 s one of the two programs is stopped with SIGSTOP for 1 s. Prints the
events by trigger, the contact notices, the closest robot centres (ground truth) and both
programs' exit codes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from lab.fleet import BIN, free_port, launch, reap
from protocol.codec import decode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Event, Mode, RobotTruth
from protocol.session import Role, ZenohSettings, open_session

FAULT_MODES = (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.FAILED)
FLEET = "bench"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--stalls", action="store_true", help="SIGSTOP a program 1 s a minute")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="ftc-fa-"))
    ep = f"tcp/127.0.0.1:{free_port()}"
    flags = ["--fleet", FLEET]
    route = work / "route.toml"
    route.write_text(
        "".join(f"[[waypoint]]\nx = {4.0 if i % 2 == 0 else 0.0}\ny = 0.0\n\n" for i in range(40))
    )
    events: list[Event] = []
    lock = threading.Lock()
    closest = [math.inf]

    def on_event(sample: zenoh.Sample) -> None:
        try:
            event = decode(sample.payload.to_bytes(), Event)
        except DecodeError:
            return
        with lock:
            events.append(event)

    truths: dict[str, RobotTruth] = {}

    def on_truth(sample: zenoh.Sample) -> None:
        truth = decode(sample.payload.to_bytes(), RobotTruth)
        with lock:
            truths[truth.robot] = truth
            pts = [(t.pose.x, t.pose.y) for t in truths.values()]
            for i in range(len(pts)):
                for j in range(i + 1, len(pts)):
                    d = math.hypot(pts[i][0] - pts[j][0], pts[i][1] - pts[j][1])
                    closest[0] = min(closest[0], d)

    keys = Keys(FLEET)
    plant = launch("plant", [str(BIN / "ftc-plant"), "run", "-l", ep, *flags], work / "plant.log")
    programs = [plant]
    stalls = 0
    try:
        with open_session(ZenohSettings(connect=(ep,), fleet=FLEET), Role.CONNECTOR) as z:
            z.declare_subscriber(keys.controller_event, on_event)
            z.declare_subscriber(keys.all_truths, on_truth)
            time.sleep(1.0)
            ctl = launch(
                "controller",
                [str(BIN / "ftc-controller"), "run", "-e", ep, *flags],
                work / "controller.log",
            )
            programs.append(ctl)
            time.sleep(2.0)
            start = time.monotonic()
            next_route = start
            next_stall = start + 60.0
            while time.monotonic() - start < args.minutes * 60.0:
                now = time.monotonic()
                if now >= next_route:
                    os.system(
                        f"{BIN / 'ftc-controller'} route {route} -e {ep} --fleet {FLEET} >/dev/null"
                    )
                    next_route = now + 150.0  # 40 legs of 4 m take longer; re-send anyway
                if args.stalls and now >= next_stall:
                    victim = programs[stalls % 2]
                    os.killpg(victim.pid, signal.SIGSTOP)
                    time.sleep(1.0)
                    os.killpg(victim.pid, signal.SIGCONT)
                    stalls += 1
                    next_stall = now + 60.0
                time.sleep(0.2)
    finally:
        codes = {}
        for prog in reversed(programs):
            if prog.alive():
                codes[prog.name], _ = prog.interrupt()
        reap(programs)
    with lock:
        faults = [e for e in events if e.to_mode in FAULT_MODES and e.from_mode is not e.to_mode]
        by_trigger: dict[str, int] = {}
        for e in events:
            key = e.trigger.value if e.trigger else "?"
            by_trigger[key] = by_trigger.get(key, 0) + 1
        print(
            json.dumps(
                {
                    "minutes": args.minutes,
                    "stalls": stalls,
                    "false_alarms": len(faults),
                    "false_alarm_examples": [
                        {"robot": e.robot, "t": e.t, "reason": e.reason[:160]} for e in faults[:10]
                    ],
                    "events_by_trigger": by_trigger,
                    "closest_centres_m": round(closest[0], 3),
                    "exit_codes": codes,
                    "logs": str(work),
                },
                indent=2,
            )
        )


if __name__ == "__main__":
    main()
