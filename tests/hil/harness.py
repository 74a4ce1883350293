"""Hardware-in-the-loop harness: ftc-plant and ftc-controller as separate OS processes on a free
loopback port, driven through the same CLIs a user types, observed through a Zenoh session of the
test's own.

Processes are started with subprocess (fork immediately followed by exec, so nothing of this
process's Zenoh session runs in the child), each in its own process group, and are always reaped:
SIGINT first (asserting a clean exit 0 within the bound), SIGKILL of the whole group if that
fails, also when the test fails.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import zenoh

from lab.fleet import BIN, Program, launch, reap
from protocol.codec import decode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Event, Mode, PlantStatus, RobotTruth, Status
from protocol.session import Role, ZenohSettings, open_session
from tests.netutil import STOP_ALLOWED_S, endpoint, free_port, wait_for

T = TypeVar("T")
M = TypeVar("M", Event, RobotTruth)
MOTION_TICKS = 3000  # 30 s of truths of one robot at 100 Hz


def _decoded(sample: zenoh.Sample, cls: type[M]) -> M | None:
    """A callback's message, or None for bytes that do not decode (the test only listens)."""
    try:
        return decode(sample.payload.to_bytes(), cls)
    except DecodeError:
        return None


@dataclass
class Observer:
    """The test's own Zenoh session: records every Event, the newest Status and PlantStatus."""

    session: zenoh.Session
    keys: Keys
    events: list[Event] = field(default_factory=list)
    arrivals: list[float] = field(default_factory=list)  # time.monotonic() of each event
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._status = self.session.declare_subscriber(
            self.keys.controller_status, zenoh.handlers.RingChannel(1)
        )
        self._plant_status = self.session.declare_subscriber(
            self.keys.plant_status, zenoh.handlers.RingChannel(1)
        )
        self._truth = self.session.declare_subscriber(
            self.keys.all_truths, zenoh.handlers.RingChannel(64)
        )
        self._truths: dict[str, RobotTruth] = {}
        # Each robot's true speed over its last MOTION_TICKS truths, from a callback (the ring
        # above keeps only the newest few truths of all robots).
        self._motion: dict[str, deque[tuple[float, float]]] = {}
        self.session.declare_subscriber(self.keys.all_truths, self._on_truth)
        # Events must not be missed: a callback that only appends under a lock.
        self.session.declare_subscriber(self.keys.controller_event, self._on_event)
        self._latest_status: Status | None = None
        self._latest_plant: PlantStatus | None = None

    def _on_event(self, sample: zenoh.Sample) -> None:
        event = _decoded(sample, Event)
        if event is None:
            return
        with self._lock:
            self.events.append(event)
            self.arrivals.append(time.monotonic())

    def _on_truth(self, sample: zenoh.Sample) -> None:
        truth = _decoded(sample, RobotTruth)
        if truth is None:
            return
        with self._lock:
            motion = self._motion.setdefault(truth.robot, deque(maxlen=MOTION_TICKS))
            motion.append((float(truth.t), abs(float(truth.twist.v))))

    def moving_since(
        self, robot: str, from_t: float, until_t: float, v_min_mps: float
    ) -> float | None:
        """The plant time in [from_t, until_t] since which `robot` has truly moved at
        `v_min_mps` or more without a break (None: not moving at `until_t`, or not seen)."""
        with self._lock:
            motion = list(self._motion.get(robot, ()))
        since: float | None = None
        for t, v in motion:
            if from_t <= t <= until_t:
                since = (t if since is None else since) if v >= v_min_mps else None
        return since

    def event_log(self) -> list[Event]:
        with self._lock:
            return list(self.events)

    def timed_events(self) -> list[tuple[float, Event]]:
        with self._lock:
            return list(zip(self.arrivals, self.events, strict=True))

    def status(self) -> Status | None:
        while (sample := self._status.try_recv()) is not None:
            self._latest_status = decode(sample.payload.to_bytes(), Status)
        return self._latest_status

    def fresh_status(self, timeout_s: float = 5.0) -> Status:
        """A Status published after this call."""
        self._latest_status = None
        return wait_for(self.status, timeout_s, "a controller status")

    def plant_status(self) -> PlantStatus | None:
        while (sample := self._plant_status.try_recv()) is not None:
            self._latest_plant = decode(sample.payload.to_bytes(), PlantStatus)
        return self._latest_plant

    def truths(self) -> dict[str, RobotTruth]:
        while (sample := self._truth.try_recv()) is not None:
            truth = decode(sample.payload.to_bytes(), RobotTruth)
            self._truths[truth.robot] = truth
        return dict(self._truths)

    def alive(self, key: str) -> bool:
        replies = self.session.liveliness().get(key, timeout=1.0)
        return any(r.ok is not None for r in replies)

    def wait_event(self, match: Callable[[Event], bool], timeout_s: float, what: str) -> Event:
        return wait_for(
            lambda: next((e for e in self.event_log() if match(e)), None), timeout_s, what
        )

    def wait_mode(self, robot: str, mode: Mode, timeout_s: float) -> Status:
        def probe() -> Status | None:
            status = self.status()
            if status is None:
                return None
            rows = {r.robot: r for r in status.robots}
            return status if robot in rows and rows[robot].mode is mode else None

        return wait_for(probe, timeout_s, f"{robot} in mode {mode.value}")


class Rig:
    """One plant endpoint, the programs around it and an observer. Use as a context manager."""

    def __init__(self, workdir: Path, fleet: str = "hil") -> None:
        self.workdir = workdir
        self.fleet = fleet
        self.port = free_port()
        self.endpoint = endpoint(self.port)
        self.keys = Keys(fleet)
        self.programs: list[Program] = []
        self._observer_session: zenoh.Session | None = None
        self._observer: Observer | None = None

    # -- programs ---------------------------------------------------------------------------

    def _zenoh_flags(self, listen: bool) -> list[str]:
        flags = ["--fleet", self.fleet]
        return flags + (["--listen", self.endpoint] if listen else ["--connect", self.endpoint])

    def start(self, name: str, program: str, args: Sequence[str], listen: bool) -> Program:
        log = self.workdir / f"{name}-{len(self.programs)}.log"
        prog = launch(name, [str(BIN / program), *args, *self._zenoh_flags(listen)], log)
        self.programs.append(prog)
        return prog

    def start_plant(self, *args: str) -> Program:
        return self.start("plant", "ftc-plant", ["run", *args], listen=True)

    def start_controller(self, *args: str) -> Program:
        return self.start("controller", "ftc-controller", ["run", *args], listen=False)

    def cli(
        self, program: str, *args: str, timeout_s: float = 30.0
    ) -> subprocess.CompletedProcess[str]:
        argv = [str(BIN / program), *args, *self._zenoh_flags(listen=False)]
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)

    def cli_local(self, program: str, *args: str) -> subprocess.CompletedProcess[str]:
        """A command that needs no Zenoh (gains, replay)."""
        argv = [str(BIN / program), *args]
        return subprocess.run(argv, capture_output=True, text=True, timeout=60)

    def plant_cli(self, *args: str) -> subprocess.CompletedProcess[str]:
        return self.cli("ftc-plant", *args)

    def controller_cli(self, *args: str) -> subprocess.CompletedProcess[str]:
        return self.cli("ftc-controller", *args)

    # -- observation ------------------------------------------------------------------------

    @property
    def observer(self) -> Observer:
        if self._observer is None:
            settings = ZenohSettings(connect=(self.endpoint,), fleet=self.fleet)
            self._observer_session = open_session(settings, Role.CONNECTOR)
            self._observer = Observer(self._observer_session, self.keys)
        return self._observer

    def wait_alive(self, which: str, timeout_s: float = 20.0) -> None:
        key = self.keys.alive_plant if which == "plant" else self.keys.alive_controller
        wait_for(lambda: True if self.observer.alive(key) else None, timeout_s, f"{which} token")

    def wait_gone(self, which: str, timeout_s: float = 10.0) -> None:
        key = self.keys.alive_plant if which == "plant" else self.keys.alive_controller
        wait_for(lambda: None if self.observer.alive(key) else True, timeout_s, f"{which} gone")

    # -- teardown ---------------------------------------------------------------------------

    def stop_all(self) -> dict[str, int]:
        """SIGINT every program still running, controller first; returns their exit codes."""
        codes: dict[str, int] = {}
        for prog in sorted(self.programs, key=lambda p: p.name != "controller"):
            if not prog.stopped:
                code, took = prog.interrupt()
                codes[f"{prog.name}-{prog.pid}"] = code
                assert took <= STOP_ALLOWED_S, f"{prog.name} took {took:.2f} s to stop"
        return codes

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        try:
            reap(self.programs)
        finally:
            if self._observer_session is not None:
                self._observer_session.close()
        if exc_type is not None:
            for prog in self.programs:
                sys.stderr.write(f"--- {prog.name} ({' '.join(prog.argv)})\n{prog.tail()}\n")


def assert_clean_exit(codes: dict[str, int], programs: Sequence[Program]) -> None:
    assert all(code == 0 for code in codes.values()), codes
    for prog in programs:
        assert prog.group_gone(), f"{prog.name} left processes behind"


def first(items: Sequence[T], match: Callable[[T], bool]) -> T | None:
    return next((item for item in items if match(item)), None)
