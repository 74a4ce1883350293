"""The demo's run: two programs, a route, the Figure 2 faults through the CLI, live output.

Knows nothing of the analysis: it returns where the recording is and what was injected when.
"""

from __future__ import annotations

import json
import queue
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from lab.fleet import BIN, Program, free_port, launch, reap
from protocol.codec import decode, from_plain
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import ActiveFault, Event, Status
from protocol.session import Role, ZenohSettings, open_session

FLEET = "demo"
# The paper's Figure 2 pattern: (robot, γ, seconds after the route starts).
FIGURE_2 = (("L", 0.5, 1.0), ("F1", 0.1, 2.0), ("F2", 0.2, 3.0), ("F3", 0.1, 4.0), ("F4", 0.5, 5.0))
ROUTE = ((2.0, 0.0, 0.0), (3.5, 1.0, 0.0), (5.0, 1.0, 0.0))  # m, m, rad
ROUTE_LEAD_S = 3.0  # at least this long to schedule the five faults before the route
# Then the leg the promise speaks of (RobotStatus.predicted_settling_s: a goal step from a
# formation at rest, with the faults): once the V is at rest on the route's end, a goal 1 m
# further, whose settling every robot reports. At rest: measured at 19 s with compensation,
# 30 s without; the step waits for it, from STEP_AT_S, at most until STEP_LATEST_S.
STEP_AT_S = 20.0  # s after the route starts
STEP_LATEST_S = 32.0
STEP = (6.0, 1.0, 0.0)  # m, m, rad: 1 m beyond the last waypoint, same heading


@dataclass(frozen=True, slots=True)
class DemoOptions:
    duration_s: float
    seed: int
    lockstep: bool
    out: Path
    strategy: str = "table"  # the controller's --strategy


@dataclass
class DemoRun:
    options: DemoOptions
    recording: Path
    route_t0: float  # plant time the route was sent (the scenario's t = 0)
    faults: dict[str, ActiveFault] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    clean_exit: bool = False


def _cli(program: str, *args: str, endpoint: str) -> subprocess.CompletedProcess[str]:
    argv = [str(BIN / program), *args, "--connect", endpoint, "--fleet", FLEET]
    return subprocess.run(argv, capture_output=True, text=True, timeout=30)


def _must(proc: subprocess.CompletedProcess[str], what: str) -> str:
    if proc.returncode != 0:
        raise SystemExit(f"demo: {what} failed ({proc.returncode}): {proc.stderr.strip()}")
    return proc.stdout


def _wait(what: str, probe: object, timeout_s: float = 30.0) -> object:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = probe()  # type: ignore[operator]
        if value:
            return value
        time.sleep(0.05)
    raise SystemExit(f"demo: timed out waiting for {what}")


class _Watch:
    """The demo's own Zenoh session: events as they come, the newest status."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.events: queue.SimpleQueue[Event] = queue.SimpleQueue()
        self._status = session.declare_subscriber(
            keys.controller_status, zenoh.handlers.RingChannel(1)
        )
        session.declare_subscriber(keys.controller_event, self._on_event)
        self._session, self._keys = session, keys
        self.status: Status | None = None

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            self.events.put(decode(sample.payload.to_bytes(), Event))
        except DecodeError:
            pass

    def poll(self) -> Status | None:
        while (sample := self._status.try_recv()) is not None:
            self.status = decode(sample.payload.to_bytes(), Status)
        return self.status

    def alive(self, key: str) -> bool:
        return any(r.ok is not None for r in self._session.liveliness().get(key, timeout=0.5))


def _schedule(out: Path) -> Path:
    path = out / "faults.toml"
    path.write_text(
        "".join(
            f'[[fault]]\nrobot = "{r}"\nkind = "loe"\ngamma = {g}\nat_s = {t}\n\n'
            for r, g, t in FIGURE_2
        )
    )
    return path


def _print_event(e: Event, t0: float) -> None:
    print(
        f"  t={e.t - t0:6.2f} s  {e.robot:<3} {e.from_mode.value:>11} -> {e.to_mode.value:<11}"
        f" γ̂={e.gamma_est:.3f} x={e.gain:.3f}  ({e.reason.split(':')[0]})",
        flush=True,
    )


def _print_status(s: Status, elapsed_s: float) -> None:
    rows = "  ".join(
        f"{r.robot}:{r.mode.value[:4]} γ̂{r.gamma_est:.2f} x{r.gain:.2f}" for r in s.robots
    )
    print(f"[t={elapsed_s:5.1f}] {rows}", flush=True)


def _plant_now(endpoint: str) -> tuple[float, float, list[object]]:
    """(plant time, time.monotonic() when the plant said it, the faults it holds)."""
    listing = _must(_cli("ftc-plant", "fault", "list", "--json", endpoint=endpoint), "list")
    wire = json.loads(listing)
    return float(wire["t"]), time.monotonic(), list(wire["faults"])


def _inject(endpoint: str, t0: float) -> dict[str, ActiveFault]:
    """The Figure 2 faults at plant times t0 + 1 ... t0 + 5, through the fault CLI (the five
    commands run side by side: each takes about a second to start)."""
    procs = {}
    for robot, gamma, after in FIGURE_2:
        at = f"{t0 + after:.3f}"
        args = ("--robot", robot, "--kind", "loe", "--gamma", str(gamma), "--at", at, "--json")
        argv = [str(BIN / "ftc-plant"), "fault", "set", *args, "--connect", endpoint]
        procs[robot] = subprocess.Popen(
            [*argv, "--fleet", FLEET], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
    faults = {}
    for robot, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=30)
        if proc.returncode != 0:
            raise SystemExit(f"demo: fault set {robot} failed: {stderr.strip()}")
        faults[robot] = from_plain(ActiveFault, json.loads(stdout)["fault"])
    return faults


def run_demo(options: DemoOptions) -> DemoRun:
    out = options.out
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys(FLEET)
    zflags = ["--fleet", FLEET]
    plant_args = ["run", "--seed", str(options.seed), "--listen", endpoint, *zflags]
    recording = out / "controller.ftcrec"
    ctl_args = ["run", "--record", str(recording), "--connect", endpoint, *zflags]
    ctl_args += ["--strategy", options.strategy]
    route = out / "route.toml"
    route.write_text(
        "".join(f"[[waypoint]]\nx = {x}\ny = {y}\ntheta = {th}\n\n" for x, y, th in ROUTE)
    )
    if options.lockstep:
        # The route from the controller's first tick, which is plant tick 0: the fault
        # schedule's plant times are then the scenario's times (t = 0 at the route).
        plant_args += ["--lockstep", "--fault-schedule", str(_schedule(out))]
        ctl_args += ["--lockstep", "--route", str(route)]
    mode = "lockstep" if options.lockstep else "real time"
    print(
        f"demo: plant and controller on {endpoint}, seed {options.seed}, {mode}, strategy "
        f"{options.strategy}; -> {out}/"
    )
    programs = [launch("plant", [str(BIN / "ftc-plant"), *plant_args], out / "plant.log")]
    run = DemoRun(options, recording, 0.0)
    try:
        with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
            watch = _Watch(z, keys)
            _wait("the plant", lambda: watch.alive(keys.alive_plant))
            ctl_argv = [str(BIN / "ftc-controller"), *ctl_args]
            programs.append(launch("controller", ctl_argv, out / "controller.log"))
            _wait("the controller", lambda: watch.alive(keys.alive_controller))
            if options.lockstep:
                # The plant applies the schedule itself; scenario time is plant time.
                _, _, held = _plant_now(endpoint)
                for wire in held:
                    fault = from_plain(ActiveFault, wire)
                    run.faults[fault.spec.robot] = fault
            else:
                _wait("the robots", lambda: (s := watch.poll()) is not None and len(s.robots) == 5)
                # Schedule the faults first (each CLI call takes ~0.5 s), at plant times counted
                # from a route start a few seconds ahead, then send the route at that time.
                # How long a goal request takes to reach the controller: time a harmless one
                # (the target it already has), so that the route can be sent that much early.
                asked = time.monotonic()
                target = f"{watch.poll().target_settling_s:g}"  # type: ignore[union-attr]
                _must(_cli("ftc-controller", "target", target, endpoint=endpoint), "target")
                route_latency_s = time.monotonic() - asked
                now_t, now_wall, _ = _plant_now(endpoint)
                # Five commands side by side, then the route: slower on a busy machine.
                lead_s = max(ROUTE_LEAD_S, 2.0 + 5.0 * route_latency_s)
                run.route_t0 = now_t + lead_s
                run.faults = _inject(endpoint, run.route_t0)
                # The request lands about three quarters into the command's run (it then closes
                # its session): send it that much before the route is due.
                early_s = 0.75 * route_latency_s
                time.sleep(max(0.0, now_wall + lead_s - early_s - time.monotonic()))
                _must(_cli("ftc-controller", "route", str(route), endpoint=endpoint), "route")
            print(f"demo: leader on its route {' -> '.join(str(w[:2]) for w in ROUTE)}")
            for robot, fault in run.faults.items():
                start = fault.start_t - run.route_t0
                print(
                    f"demo: fault {fault.id}: loe γ={fault.spec.gamma:g} on {robot} "
                    f"at t={start:.2f} s"
                )
            _follow(run, watch, programs, endpoint)
            codes = [programs[1].interrupt()[0], programs[0].interrupt()[0]]
            while not watch.events.empty():
                run.events.append(watch.events.get())
            run.clean_exit = codes == [0, 0]
            print(f"demo: stopped both (exit codes: controller {codes[0]}, plant {codes[1]})")
    finally:
        reap(programs)
    return run


def _follow(run: DemoRun, watch: _Watch, programs: list[Program], endpoint: str) -> None:
    """Print events as they come and a status line a second, until the scenario is over:
    duration_s of wall time from the route in real time, of plant time in lockstep (Status.t is
    the plant's time there), however fast that runs. At STEP_AT_S, the goal step."""
    started = time.monotonic()
    next_line = 0.0
    step: subprocess.Popen[str] | None = None
    while True:
        status = watch.poll()
        while not watch.events.empty():
            event = watch.events.get()
            run.events.append(event)
            _print_event(event, run.route_t0)
        lockstep = run.options.lockstep
        elapsed = (status.t if status else 0.0) if lockstep else time.monotonic() - started
        if status is not None and time.monotonic() >= next_line:
            _print_status(status, elapsed)
            next_line = time.monotonic() + 1.0
        at_rest = status is not None and all(r.settled for r in status.robots)
        due = elapsed >= STEP_LATEST_S or (elapsed >= STEP_AT_S and at_rest)
        if step is None and due and elapsed < run.options.duration_s:
            x, y, theta = STEP
            print(f"demo: the formation at rest; a goal step to ({x}, {y}): the promised leg")
            argv = [str(BIN / "ftc-controller"), "goal", str(x), str(y), str(theta)]
            step = subprocess.Popen(
                [*argv, "--connect", endpoint, "--fleet", FLEET],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
        if elapsed >= run.options.duration_s:
            if step is not None and step.wait(timeout=30) != 0:
                raise SystemExit(
                    f"demo: the goal step failed: {step.stderr.read() if step.stderr else ''}"
                )
            return
        if not all(p.alive() for p in programs):
            raise SystemExit(
                f"demo: a program stopped unexpectedly; see the logs in {run.options.out}"
            )
        time.sleep(0.02)
