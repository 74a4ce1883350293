"""N fleets of 5 robots through one Zenoh router on this machine. Prints JSON.

    .venv/bin/python -m bench.fleets [--fleets 8] [--seconds 20] [--rate 100] [--rt-priority N]

Starts `deploy/router.py`, then per fleet `fN` an `ftc-plant run` and an `ftc-controller run`,
every one a client of the router (`--mode client -e ROUTER --fleet fN`, docs/DEPLOY.md), sends
each fleet's leader a goal through its controller's goal queryable so that every formation
drives, and measures for `--seconds`:

- per fleet: ticks and overruns of its controller over the window (from its Status at the start
  and the end of the window), its period error and compute time p99 (last Status), and the
  steps its plant started late (`late_steps` of its PlantStatus, over the window);
- a fault (`loe`, gamma 0.4, on F1 of fleet f0) injected two seconds into the window, through the
  plant's queryable: the time from the plant's reply (plus the wait for the next control step)
  to the controller's first DETECTED event for F1, as seen here (wall clock), and the speed F1
  was commanded in its controller's last Status before (a standing robot shows no LoE);
- the router's CPU over the window (from /proc), the plants' and controllers' together, and this
  process's own (`bench`: what watching every fleet costs the machine they share);
- that no fleet received another's commands: every Command seen in the window (queued, decoded
  after it: `Watch`) on `ftc/fN/robot/*/cmd` carries fleet fN's controller session, and every
  plant follows its own fleet's controller, with no other controller session seen and no
  `session_conflict` counted.

`--rt-priority N` runs every controller with SCHED_FIFO priority N (`ftc-controller run
--rt-priority`), as a real-time deployment runs its control loops; the plants, the router and
this process keep the normal scheduler. Where SCHED_FIFO is not permitted the controllers run
anyway, on the normal one: `controllers_on_sched_fifo` says how many did get it (each one's
main thread, read with `sched_getscheduler`).

Goal (issue 18): 8 fleets at 100 Hz with 0 overruns on 2 cores, or the measured limit.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import zenoh

from lab.fleet import BIN, Program, free_port, launch, reap
from protocol.codec import decode
from protocol.errors import DecodeError, RejectReason
from protocol.keys import Keys
from protocol.messages import (
    Command,
    Event,
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    GoalOp,
    GoalReply,
    GoalRequest,
    Mode,
    PlantStatus,
    Status,
    Waypoint,
)
from protocol.query import ask
from protocol.session import Role, ZenohSettings, open_session

REPO = Path(__file__).resolve().parent.parent
GOAL = {"fleets": 8, "rate_hz": 100.0, "overruns_total": 0}  # the docstring's goal
FAULTY_ROBOT = "F1"
FAULT_AFTER_S = 2.0


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process `pid` so far (0.0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Watch:
    """What this client sees of every fleet: newest Status and PlantStatus, the events (callbacks
    that only note, under a lock), and the sessions of the commands on each fleet's keys.

    The commands, 500 a second per fleet, are the only busy stream: taken in callbacks and
    decoded as they came, they cost this process 0.1 cores of the two the fleets share. So they
    queue in Zenoh (a FIFO, no Python per sample) from `watch_commands` on, and are decoded by
    `command_sessions` after the window. The queue is made larger than the window can fill:
    full, it would stall this session's receiving."""

    def __init__(self, z: zenoh.Session) -> None:
        self.lock = threading.Lock()
        self.status: dict[str, Status] = {}
        self.plant: dict[str, PlantStatus] = {}
        self.events: list[tuple[float, str, Event]] = []
        self.undecodable = 0
        self._z = z
        self._commands: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]] | None = None
        self._subs = [
            z.declare_subscriber("ftc/*/controller/status", self._on_status),
            z.declare_subscriber("ftc/*/plant/status", self._on_plant),
            z.declare_subscriber("ftc/*/controller/event", self._on_event),
        ]

    def watch_commands(self, capacity: int) -> None:
        """Queue every command from now on (at most `capacity` of them)."""
        self._commands = self._z.declare_subscriber(
            "ftc/*/robot/*/cmd", zenoh.handlers.FifoChannel(capacity)
        )

    def command_sessions(self) -> dict[str, Counter[int]]:
        """Stop queueing; the controller sessions of the queued commands, counted by fleet."""
        assert self._commands is not None, "watch_commands first"
        sub, self._commands = self._commands, None
        sessions: dict[str, Counter[int]] = {}
        while (sample := sub.try_recv()) is not None:
            if (cmd := self._decoded(sample, Command)) is not None:
                sessions.setdefault(self._fleet(sample), Counter())[cmd.session] += 1
        sub.undeclare()  # type: ignore[no-untyped-call]
        return sessions

    @staticmethod
    def _fleet(sample: zenoh.Sample) -> str:
        return str(sample.key_expr).split("/")[1]

    def _decoded(self, sample: zenoh.Sample, cls: type[Any]) -> Any:
        """The sample's message, or None (counted) when it does not decode."""
        try:
            return decode(sample.payload.to_bytes(), cls)
        except DecodeError:
            with self.lock:
                self.undecodable += 1
            return None

    def _on_status(self, sample: zenoh.Sample) -> None:
        if (status := self._decoded(sample, Status)) is not None:
            with self.lock:
                self.status[self._fleet(sample)] = status

    def _on_plant(self, sample: zenoh.Sample) -> None:
        if (plant := self._decoded(sample, PlantStatus)) is not None:
            with self.lock:
                self.plant[self._fleet(sample)] = plant

    def _on_event(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        if (event := self._decoded(sample, Event)) is not None:
            with self.lock:
                self.events.append((now, self._fleet(sample), event))


def zflags(endpoint: str, fleet: str) -> list[str]:
    return ["--mode", "client", "-e", endpoint, "--fleet", fleet]


def wait_until(check: object, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():  # type: ignore[operator]
        if time.monotonic() > deadline:
            raise SystemExit(f"timed out waiting for {what}")
        time.sleep(0.1)


def inject_fault(z: zenoh.Session, fleet: str) -> tuple[float, float]:
    """Set the fault through the plant's queryable; (monotonic time of the reply, plant seconds
    from the reply until the fault takes effect: at most one control step)."""
    spec = FaultSpec(robot=FAULTY_ROBOT, kind=FaultKind.LOE, gamma=0.4)
    reply = ask(z, Keys(fleet).plant_fault, FaultRequest(FaultOp.SET, spec), FaultReply, 10.0)
    replied = time.monotonic()
    if reply is None or not reply.ok or reply.fault is None:
        raise SystemExit(f"fault set failed: {reply}")
    return replied, max(0.0, reply.fault.start_t - reply.t)


def send_goals(z: zenoh.Session, names: list[str]) -> int:
    """Each fleet's leader the goal (6, 0), through its controller's goal queryable, as
    `ftc-controller goal 6 0` sends it; how many were refused or not answered. From this
    session, not one client process a fleet: on an overloaded machine (the point of this bench)
    those took seconds to start and exit (one over a minute), and the first fleets' formations
    had arrived, standing still, by the time the fault went in (an LoE no motion can show)."""
    request = GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(6.0, 0.0, 0.0),))
    refused = 0
    for name in names:
        reply = ask(z, Keys(name).controller_goal, request, GoalReply, 10.0)
        refused += reply is None or not reply.ok
    return refused


def measure(
    fleets: int, seconds: float, rate_hz: float, workdir: Path, rt_priority: int | None = None
) -> dict[str, object]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    names = [f"f{i}" for i in range(fleets)]
    programs: list[Program] = []
    router = launch(
        "router", [sys.executable, str(REPO / "deploy" / "router.py"), "-l", endpoint],
        workdir / "router.log",
    )  # fmt: skip
    programs.append(router)
    try:
        wait_until(lambda: "ftc router:" in router.tail(), 20.0, "the router")
        for name in names:
            programs.append(
                launch(
                    f"plant-{name}",
                    [str(BIN / "ftc-plant"), "run", *zflags(endpoint, name)],
                    workdir / f"plant-{name}.log",
                )
            )
            programs.append(
                launch(
                    f"controller-{name}",
                    [
                        str(BIN / "ftc-controller"),
                        "run",
                        "--rate",
                        str(rate_hz),
                        *zflags(endpoint, name),
                        *(("--rt-priority", str(rt_priority)) if rt_priority is not None else ()),
                    ],
                    workdir / f"controller-{name}.log",
                )  # fmt: skip
            )
        with open_session(ZenohSettings(mode="client", connect=(endpoint,)), Role.CONNECTOR) as z:
            watch = Watch(z)

            def all_controlling() -> bool:
                with watch.lock:
                    return all(
                        (s := watch.status.get(n)) is not None and s.plant_session is not None
                        for n in names
                    )

            wait_until(all_controlling, 60.0 + 5.0 * fleets, "every controller driving its plant")
            on_fifo = sum(
                os.sched_getscheduler(p.pid) == os.SCHED_FIFO
                for p in programs
                if p.name.startswith("controller-")
            )
            goal_failures = send_goals(z, names)
            time.sleep(1.0)
            with watch.lock:
                before = {n: watch.status[n].loop for n in names}
                plants_before = {n: p.late_steps for n, p in watch.plant.items()}
            # Twice what the window's commands can be (robots x rate x seconds), and 10 s more.
            watch.watch_commands(round(2 * fleets * 5 * rate_hz * (seconds + 10.0)))
            cpu_before = {p.name: cpu_s(p.pid) for p in programs}
            cpu_before["bench"] = cpu_s(os.getpid())
            start = time.monotonic()
            time.sleep(FAULT_AFTER_S)
            replied, pending_s = inject_fault(z, names[0])
            with watch.lock:  # its last Status: was it driving when the fault went in?
                shown = watch.status[names[0]].robots
            speed = max((abs(r.v) for r in shown if r.robot == FAULTY_ROBOT), default=0.0)
            time.sleep(max(0.0, seconds - (time.monotonic() - start)))
            time.sleep(0.3)  # one more Status per controller (10 Hz)
            wall = time.monotonic() - start
            cpu_after = {p.name: cpu_s(p.pid) for p in programs}
            cpu_after["bench"] = cpu_s(os.getpid())
            with watch.lock:
                after = {n: watch.status[n] for n in names}
                plants = dict(watch.plant)
                events = list(watch.events)
            cmd_sessions = watch.command_sessions()
            with watch.lock:
                undecodable = watch.undecodable
    finally:
        reap(programs)

    late = {n: p.late_steps - plants_before.get(n, 0) for n, p in plants.items() if n in after}
    per_fleet = {}
    for n in names:
        loop = after[n].loop
        per_fleet[n] = {
            "ticks": loop.ticks - before[n].ticks,
            "overruns": loop.overruns - before[n].overruns,
            "period_err_p99_us": loop.period_err_p99_us,
            "period_err_max_us": loop.period_err_max_us,
            "compute_p99_us": loop.compute_p99_us,
            "plant_late_steps": late.get(n),
        }
    detected = [
        at
        for at, fleet, e in events
        if fleet == names[0] and e.robot == FAULTY_ROBOT and e.to_mode is Mode.DETECTED
        and at >= replied
    ]  # fmt: skip
    false_alarms = [
        f"{fleet}/{e.robot}"
        for _, fleet, e in events
        if e.to_mode is Mode.DETECTED and not (fleet == names[0] and e.robot == FAULTY_ROBOT)
    ]
    foreign_cmds = sum(
        count
        for fleet, sessions in cmd_sessions.items()
        for session, count in sessions.items()
        if fleet in after and session != after[fleet].session
    )
    foreign_plants = [
        n
        for n in names
        if (p := plants.get(n)) is None
        or p.controller_session != after[n].session
        or p.other_controller_session is not None
        or any(r.reason is RejectReason.SESSION_CONFLICT and r.count for r in p.rejected)
    ]
    share = {name: (cpu_after[name] - cpu_before[name]) / wall for name in cpu_before}
    overruns = [after[n].loop.overruns - before[n].overruns for n in names]
    return {
        "fleets": fleets,
        "robots_per_fleet": 5,
        "rate_hz": rate_hz,
        "window_s": round(wall, 2),
        "per_fleet": per_fleet,
        "overruns_total": sum(overruns),
        "fleets_with_overruns": sum(1 for o in overruns if o),
        "period_err_p99_us_worst": max(after[n].loop.period_err_p99_us for n in names),
        "controller_rt_priority": rt_priority,
        "controllers_on_sched_fifo": on_fifo,
        "plant_late_steps_total": sum(late.values()),
        "fault_detection": {
            "fleet": names[0],
            "robot": FAULTY_ROBOT,
            "commanded_speed_at_fault_m_s": round(speed, 3),  # ~0: standing, nothing to see
            "detected": bool(detected),
            "latency_ms": round((min(detected) - replied - pending_s) * 1e3, 1)
            if detected
            else None,
        },
        "false_alarms_elsewhere": false_alarms,
        "goals_refused": goal_failures,
        "events_of_the_faulty_fleet": [
            f"{e.robot} {e.from_mode.value}->{e.to_mode.value} ({e.reason})"
            for _, fleet, e in events
            if fleet == names[0]
        ][:20],
        "cpu_cores": {
            "router": round(share["router"], 3),
            "plants": round(sum(v for k, v in share.items() if k.startswith("plant-")), 3),
            "controllers": round(
                sum(v for k, v in share.items() if k.startswith("controller-")), 3
            ),
            "bench": round(share["bench"], 3),  # this process: the watcher of every fleet
        },
        "isolation": {
            "commands_seen": sum(sum(c.values()) for c in cmd_sessions.values()),
            "commands_with_a_foreign_session": foreign_cmds,
            "plants_not_following_their_own_controller": foreign_plants,
            "undecodable_messages": undecodable,
        },
        "machine_cpus": os.cpu_count(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fleets", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument(
        "--rt-priority", type=int, default=None, help="the controllers' SCHED_FIFO priority"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = measure(args.fleets, args.seconds, args.rate, Path(tmp), args.rt_priority)
    result["goal"] = GOAL
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
