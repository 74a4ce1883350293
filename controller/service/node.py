"""The fixed-rate controller service: one core step per tick between the wire and the core.

Per tick: take the newest state of every robot without blocking, collect goal requests, run the
core once, publish one Command per robot (congestion DROP), the tick's Events (BLOCK: never
dropped) and the goal replies; optionally record the tick. Real time runs on absolute deadlines
(`pacing`); lockstep runs a tick once every robot's state of the plant's next tick is in, or
the plant announces (`TickDone`) that a tick's states are out. Status goes out at 10 Hz between
ticks: in real time only in the slack before the next deadline when the slack holds what the
last few cost (building one takes ~0.2-1 ms, most of a 1 kHz period: sent inside a tick, every
hundredth tick started late), and at once if it is a whole status period overdue.
This module owns time and the wire; every decision about robots belongs to the core.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import zenoh

from controller.core.api import TickInput, TickOutput
from controller.service.goals import GoalDesk
from controller.service.inbox import RateLimitedLog, StateInbox
from controller.service.pacing import Pacer, SlackJob, SystemClock, TickSlot
from controller.service.realtime import GcPolicy
from controller.service.stats import LoopStatistics
from controller.service.takeover import TakeoverDesk
from ftccli.timerslack import precise_sleeps
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    CMD_TIMEOUT_BIT,
    Command,
    Event,
    GoalRequest,
    RobotState,
    Status,
    Strategy,
    TickDone,
    Twist,
)
from protocol.query import ENCODING
from protocol.receive import RejectCounters

log = logging.getLogger(__name__)


class Core(Protocol):
    """What the service needs of the core (controller.core.controller.Controller)."""

    @property
    def robots(self) -> tuple[str, ...]: ...

    @property
    def strategy(self) -> Strategy: ...

    @property
    def target_settling_s(self) -> float: ...

    def step(self, inputs: TickInput) -> TickOutput: ...


class TickSink(Protocol):
    """Where each tick's inputs and outputs go besides the wire (the recorder)."""

    def write_tick(self, inputs: TickInput, outputs: TickOutput) -> None: ...


@dataclass(frozen=True, slots=True)
class ServiceOptions:
    rate_hz: float = 100.0
    lockstep: bool = False
    # Lockstep: how long to wait for a state the plant's TickDone lists but that has not arrived
    # (never, with an ordered link; a guard, logged, so a broken plant cannot hang the loop).
    lockstep_wait_s: float = 5.0
    duration_s: float | None = None
    status_hz: float = 10.0
    # A formation robot with no state this long after the plant's first is probably not in
    # the plant's scene: warn (it stays STALE, commanded to stop).
    missing_warn_s: float = 2.0
    # Requests applied with the first tick (`run --route`), as if asked then: recorded, so a
    # replay sees them, and answered to nobody.
    initial_requests: tuple[GoalRequest, ...] = ()


@dataclass(frozen=True, slots=True)
class RunSummary:
    ticks: int
    overruns: int
    rejected: int
    successor: int | None = None  # the controller session this one stood down for


class ControllerNode:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        core: Core,
        session_id: int,
        options: ServiceOptions,
        sink: TickSink | None = None,
    ) -> None:
        self._z = session
        self._keys = keys
        self._core = core
        self._session_id = session_id
        self._options = options
        self._sink = sink
        self.counters = RejectCounters()
        # Lockstep wakes when a state arrives that may complete a tick (one per robot of the
        # formation since the last take), or when the plant's TickDone arrives; the callbacks
        # only count and set a flag. Not on every state: a wake-up per state would cost a
        # thread switch each for nothing.
        self._arrived = threading.Event()
        self._states_in = 0  # formation states queued (Zenoh's thread counts them)
        self._states_taken = 0  # how many of them had arrived at the last take
        self._inbox = StateInbox(
            session,
            keys,
            core.robots,
            self.counters,
            on_arrival=self._on_state if options.lockstep else None,
        )
        self._goals = GoalDesk(session, keys, self.counters)
        self._takeover = TakeoverDesk(session, keys, session_id, self.counters)
        self._cmd_pubs = {
            robot: session.declare_publisher(
                keys.cmd(robot),
                encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.REAL_TIME,
            )
            for robot in core.robots
        }
        self._status_pub = session.declare_publisher(
            keys.controller_status,
            encoding=ENCODING,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        self._event_pub = session.declare_publisher(
            keys.controller_event,
            encoding=ENCODING,
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.DATA_HIGH,
        )
        self._plant_alive = True
        self._liveliness = session.liveliness().declare_subscriber(
            keys.alive_plant, zenoh.handlers.RingChannel(16), history=True
        )
        # Lockstep's TickDone (needed when a state is missing): the callback only keeps its
        # bytes and wakes the loop (a bounded deque: a flood cannot grow it).
        self._robots = frozenset(core.robots)
        self._tick_done: deque[bytes] = deque(maxlen=64)
        self._wakeup = (
            session.declare_subscriber(keys.plant_tick, self._on_tick_done)
            if options.lockstep
            else None
        )
        self._token = session.liveliness().declare_token(keys.alive_controller)
        self._session_token = session.liveliness().declare_token(
            keys.alive_controller_session(session_id)
        )
        self._stats = LoopStatistics(options.rate_hz)
        self._gc = GcPolicy()
        self._last_cmd: dict[str, Command] = {}
        self._last_output: TickOutput | None = None
        self._initial: tuple[GoalRequest, ...] = options.initial_requests
        self._last_t = 0.0
        self._status_job = SlackJob(round(1e9 / options.status_hz))
        self._plant_seen_at: float | None = None  # monotonic time of the first state
        self._missing_warned: set[str] = set()
        self._timeout_log = RateLimitedLog()

    # -- the loop ----------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> RunSummary:
        """Tick until `stop` is set, the duration is over or another controller takes over, then
        command every robot to zero."""
        self._gc.freeze()
        try:
            if self._options.lockstep:
                self._run_lockstep(stop)
            else:
                self._run_realtime(stop)
        finally:
            self._gc.restore()
            self._stop_robots()
        return RunSummary(
            self._stats.ticks, self._stats.overruns, self.counters.total, self._takeover.successor
        )

    def _stopping(self, stop: threading.Event) -> bool:
        return stop.is_set() or self._takeover.poll()

    def _run_realtime(self, stop: threading.Event) -> None:
        # This thread's sleeps end within the machine's wake-up of the time asked, not up to
        # Linux's default timer slack of 50 µs later: the pacer spins only the last 150 µs.
        if not precise_sleeps():
            log.info("timer slack not settable here: sleeps may end up to 50 µs later")
        clock = SystemClock()
        period_ns = round(1e9 / self._options.rate_hz)
        pacer = Pacer(period_ns, clock)
        end_tick = self._end_tick()
        while not self._stopping(stop):
            slot = pacer.wait()
            if end_tick is not None and slot.tick >= end_tick:
                break
            t = (slot.deadline_ns - pacer.start_ns) / 1e9
            self._tick(slot.tick, t, slot, self._inbox.drain())
            next_deadline_ns = pacer.deadline_ns(slot.tick + 1)
            self._status_in_slack(next_deadline_ns - clock.now_ns())
            self._gc.collect_in_slack(next_deadline_ns - clock.now_ns())

    def _run_lockstep(self, stop: threading.Event) -> None:
        """A tick per plant tick, started by its states or its `TickDone`, never by a timer:
        whatever the machine's load, tick k sees exactly the states the plant sent for k, so
        two runs are identical. The states of a tick prove the plant was alive when it sent
        them, so those ticks run with plant_alive=True whenever its token's DELETE happens to
        arrive; a DELETE with no tick left to answer runs one more tick, with
        plant_alive=False, so the robots still go STALE at once."""
        answered = -1
        last_t = 0.0
        mourned = False
        started = time.monotonic()
        while not self._stopping(stop):
            if self._options.duration_s is not None:
                if time.monotonic() - started >= self._options.duration_s:
                    break
            self._arrived.wait(timeout=0.05)
            self._arrived.clear()
            self._poll_liveliness()
            due = self._next_tick(answered, stop)
            if due is None:
                if not self._plant_alive and not mourned and answered >= 0:
                    answered += 1
                    self._tick(answered, last_t, None, (), plant_alive=False)
                    self._status_if_due()
                    mourned = True
                continue
            tick, last_t, states = due
            self._tick(tick, last_t, None, states, plant_alive=True)
            self._status_if_due()
            answered, mourned = tick, False

    def _next_tick(
        self, answered: int, stop: threading.Event
    ) -> tuple[int, float, tuple[RobotState, ...]] | None:
        """The tick after `answered` to run now, its plant time and its states, or None.

        The plant's TickDone for it, or, sooner, the states alone: once every robot of the
        formation has sent its state of one tick after `answered`, nothing the TickDone could
        add is missing (it would name those robots, or more, not ours), so the tick runs
        without waiting one more message and thread switch for it, and the TickDone, when it
        comes, is of a tick already answered. Either way the tick sees exactly the states the
        plant sent for it. A robot whose state the plant did not send (a `drop` fault) leaves
        the formation's states incomplete: then only the TickDone, which lists who was sent,
        starts the tick."""
        if (done := self._newest_tick_done(answered)) is not None:
            self._states_taken = self._states_in
            return done.tick, done.t, self._states_of(done, stop)
        whole = self._inbox.whole_tick()
        if whole is None or whole[0] <= answered:
            return None
        self._states_taken = self._states_in
        return whole[0], whole[1], self._inbox.take()

    def _newest_tick_done(self, answered: int) -> TickDone | None:
        """The newest valid `TickDone` after tick `answered`; bad ones are counted."""
        newest: TickDone | None = None
        while self._tick_done:
            payload = self._tick_done.popleft()
            try:
                done = decode(payload, TickDone)
            except DecodeError as exc:
                self.counters.count(exc.reason)
                continue
            if done.tick > answered and (newest is None or done.tick > newest.tick):
                newest = done
        return newest

    def _states_of(self, done: TickDone, stop: threading.Event) -> tuple[RobotState, ...]:
        """The inbox once it holds every state `done` lists for this formation. They were
        received before `done` (same link, same priority), so this is immediate; the bounded
        wait only guards against a plant that breaks that order, and is logged."""
        wanted = [r for r in done.robots if r in self._robots]
        deadline = time.monotonic() + self._options.lockstep_wait_s
        while True:
            ticks = self._inbox.collect()
            if all(ticks.get(r, -1) >= done.tick for r in wanted) or stop.is_set():
                return self._inbox.take()
            if time.monotonic() >= deadline:
                log.warning(
                    "lockstep: tick %d: states of %s announced but not received after %g s",
                    done.tick,
                    ", ".join(r for r in wanted if ticks.get(r, -1) < done.tick),
                    self._options.lockstep_wait_s,
                )
                return self._inbox.take()
            time.sleep(0.0005)

    def _on_state(self) -> None:
        # Zenoh's thread: only count, and wake the loop when this may be a tick's last state.
        # A count lost to a race (two links' threads at once) or a spurious wake-up costs only
        # time: the loop decides from the states themselves, and the TickDone still comes.
        self._states_in += 1
        if self._states_in - self._states_taken >= len(self._robots):
            self._arrived.set()

    def _on_tick_done(self, sample: zenoh.Sample) -> None:
        # Zenoh's thread: only keep the bytes (bounded) and wake the loop.
        self._tick_done.append(sample.payload.to_bytes())
        self._arrived.set()

    def _end_tick(self) -> int | None:
        if self._options.duration_s is None:
            return None
        return max(1, round(self._options.duration_s * self._options.rate_hz))

    def _tick(
        self,
        tick: int,
        t: float,
        slot: TickSlot | None,
        states: tuple[RobotState, ...],
        plant_alive: bool | None = None,
    ) -> None:
        begin = time.perf_counter_ns()
        self._poll_liveliness()
        initial, self._initial = self._initial, ()
        requests = initial + self._goals.collect(tick, self._core.target_settling_s)
        alive = self._plant_alive if plant_alive is None else plant_alive
        inputs = TickInput(tick=tick, t=t, states=states, plant_alive=alive, requests=requests)
        out = self._core.step(inputs)
        for cmd in out.commands:
            self._cmd_pubs[cmd.robot].put(encode(cmd))
            self._last_cmd[cmd.robot] = cmd
        for event in out.events:
            self._publish_event(event)
        self._goals.answer(out.replies[len(initial) :])
        self._watch_robots(states)
        if self._sink is not None:
            self._sink.write_tick(inputs, out)
        self._last_output, self._last_t = out, t
        compute_ns = time.perf_counter_ns() - begin
        if slot is not None:
            self._stats.record(slot.lateness_ns, compute_ns, slot.skipped)
        else:
            self._stats.record(0, compute_ns)

    def _status_if_due(self) -> None:
        """Send the Status if its time has come (lockstep: no deadline to keep)."""
        self._status_in_slack(None)

    def _status_in_slack(self, slack_ns: int | None) -> None:
        """Send the Status if `SlackJob` says so for `slack_ns` before the next deadline."""
        begin = time.monotonic_ns()
        if self._status_job.due(begin, slack_ns):
            self._status_pub.put(encode(self.status()))
            self._status_job.ran(begin, time.monotonic_ns())

    def _publish_event(self, event: Event) -> None:
        log.info(
            "tick %d t=%.3f %s: %s -> %s (%s) gamma=%.3f gain=%.3f",
            event.tick,
            event.t,
            event.robot,
            event.from_mode.value,
            event.to_mode.value,
            event.reason,
            event.gamma_est,
            event.gain,
        )
        self._event_pub.put(encode(event))

    def _poll_liveliness(self) -> None:
        # Only a DELETE with no newer PUT marks the plant dead: a driver that never declared the
        # token still runs, on the staleness timeout alone.
        while (sample := self._liveliness.try_recv()) is not None:
            self._plant_alive = sample.kind == zenoh.SampleKind.PUT
            if not self._plant_alive:
                self._inbox.plant_lost()

    def _watch_robots(self, states: tuple[RobotState, ...]) -> None:
        """Say what the Status shows: a robot that never reports, a robot not obeying."""
        now = time.monotonic()
        if states and self._plant_seen_at is None:
            self._plant_seen_at = now
        seen = {s.robot for s in states}
        if self._plant_seen_at is not None and now - self._plant_seen_at >= (
            self._options.missing_warn_s
        ):
            for robot in self._core.robots:
                if robot not in seen and robot not in self._missing_warned:
                    self._missing_warned.add(robot)
                    log.warning(
                        "robot %s of the formation: no state %.1f s after the plant's first "
                        "(plant session %s sends %s): is it in the plant's scene? It stays "
                        "stale, commanded to stop",
                        robot,
                        self._options.missing_warn_s,
                        f"{self._inbox.plant_session:016x}" if self._inbox.plant_session else "?",
                        ", ".join(sorted(seen)) or "nothing",
                    )
        if self._stats.ticks <= 50:
            return
        for state in states:  # the bit itself: `state_flags` builds two enums per state
            if state.flags & CMD_TIMEOUT_BIT:
                self._timeout_log.warn(
                    f"{state.robot} reports a command timeout: our commands do not reach it "
                    "(lost on the way, or refused by the plant: another controller in charge?)"
                )

    def status(self) -> Status:
        out = self._last_output
        robots = out.robots if out else ()
        return Status(
            session=self._session_id,
            tick=out.tick if out else 0,
            t=self._last_t,
            plant_session=self._inbox.plant_session,
            strategy=self._core.strategy,
            target_settling_s=self._core.target_settling_s,
            robots=tuple(dataclasses.replace(r, link=self._inbox.link(r.robot)) for r in robots),
            loop=self._stats.snapshot(),
            rejected=self.counters.snapshot(),
            other_plant_session=self._inbox.other_plant_session,
        )

    def _stop_robots(self) -> None:
        """One zero command to every robot, so none keeps driving on a dead controller's word."""
        for robot in self._core.robots:
            last = self._last_cmd.get(robot)
            seq = last.seq + 1 if last else 0
            tick = last.tick if last else -1
            zero = Command(robot, self._session_id, seq, tick, Twist(0.0, 0.0))
            self._cmd_pubs[robot].put(encode(zero))
        self._status_pub.put(encode(self.status()))
