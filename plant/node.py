"""The Zenoh node around the simulator: the plant side of docs/PROTOCOL.md.

Declared on the session it is given:
- per robot: a `RobotState` publisher (congestion DROP, priority REAL_TIME) and a `RobotTruth`
  publisher (DROP, DATA_LOW), whose truths are encoded and put only while a subscriber matches
  it (Zenoh's matching listener tells);
- one `Command` subscriber on `robot/*/cmd` whose callback only hands each sample to an
  `Intake` (protocol.intake): payloads over the command size limit are counted `oversize` from
  their length, at most 32 per robot key wait between two steps (older ones are counted
  `overflow`), and every step decodes what waits. So a flood costs the loop a bounded amount per
  step and every message is either decoded or counted. In lockstep the same callback wakes the
  wait for commands;
- liveliness subscribers on `alive/controller` (in lockstep its appearance starts tick 0) and
  `alive/controller/*`: when the obeyed controller's token goes, another controller session may
  take over at once (`Simulator.controller_lost`); the loss is marked in the intake, in the
  order of the commands, so the departed controller's last commands are taken first;
- the `plant/fault` queryable on a `RingChannel` polled by the loop: every query gets exactly
  one `FaultReply`, handled between steps so that it never races the physics; a burst beyond
  the ring's capacity drops the oldest queries, which Zenoh then finalises with no reply;
- `PlantStatus` on `plant/status` every 0.5 s of wall time, and the liveliness tokens
  `alive/plant` and `alive/plant/{session}`.

Real time: tick k's commands are taken and its states published at start + k * T, then the
step to k+1 is computed and the loop sleeps until k+1 is due; late ticks are counted.
Lockstep: before tick 0 the plant waits for the controller's liveliness token `alive/controller`
(a controller declares its state subscribers before its token, so no state is lost), then for
each tick publishes the states and a `TickDone` listing them, and waits until every robot holds
a command with `tick` >= k, or `lockstep_timeout_s` (counted), before stepping.

Nothing a peer sends can stop the loop: payloads go through the intake, the codec (which raises
only DecodeError), the simulator's session and seq rules and the fault service, and every
refusal is counted by reason. Callbacks never block and never call Zenoh.

This module does not know the command line or signals: `run` takes a `stop()` predicate.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from ftccli.timerslack import precise_sleeps
from plant.fault_service import answer
from plant.pacing import SLICE_S, Deadlines
from plant.sim import Simulator
from protocol import DecodeError, Keys, RejectReason, encode
from protocol.codec import decoder
from protocol.intake import Intake
from protocol.messages import Command, PlantStatus, RejectCount, TickDone
from protocol.publishers import plant_status_publisher, state_publisher, tick_publisher
from protocol.query import ENCODING
from protocol.receive import RejectCounters

log = logging.getLogger("ftc-plant")
_GONE, _BACK = "gone", "back"  # intake marks: a controller's liveliness token went, came

QUERY_RING = 32  # fault queries buffered between two steps
QUERIES_PER_STEP = 16
# After a wake-up that found no new command, poll again this soon: the wake-up callback and
# the ring channels are separate subscribers, so a wake-up may run ahead of its sample.
_REPOLL_S = 0.001
_decode_command = decoder(Command)  # the codec's whole decode, in one call per command


def _matching(publisher: zenoh.Publisher) -> bool:
    # zenoh 1.10 returns a MatchingStatus object (always truthy) where its stub says bool.
    status: object = publisher.matching_status
    return bool(getattr(status, "matching", status))


class _Declared(Protocol):
    def undeclare(self) -> Any: ...


@dataclass(frozen=True, slots=True)
class NodeOptions:
    lockstep: bool = False
    lockstep_timeout_s: float = 1.0
    duration_s: float | None = None  # stop after this much plant time; None: until stopped
    status_period_s: float = 0.5
    late_tolerance_s: float | None = None  # None: 10 % of the control period


@dataclass(frozen=True, slots=True)
class Counters:
    """What the node counted, as published in `PlantStatus`."""

    late_steps: int
    lockstep_timeouts: int
    rejected: tuple[RejectCount, ...]


class PlantNode:
    """Serves one `Simulator` on one Zenoh session. Use `run`, then `close` (in a finally)."""

    def __init__(
        self,
        sim: Simulator,
        session: zenoh.Session,
        keys: Keys,
        options: NodeOptions,
    ) -> None:
        self.sim = sim
        self.keys = keys
        self.options = options
        self._known = frozenset(sim.robots)
        self._cmd_keys = {robot: keys.cmd(robot) for robot in sim.robots}
        self._rejected = RejectCounters()  # what the node refuses; the simulator counts its own
        self._late_steps = 0
        self._lockstep_timeouts = 0
        self._answered = dict.fromkeys(sim.robots, -1)  # newest accepted Command.tick per robot
        self._obeyed: int | None = None  # the controller session `_answered` belongs to
        self._wake = threading.Event()
        self._controller_up = threading.Event()
        self._next_status = 0.0
        drop = zenoh.CongestionControl.DROP
        self._state_pubs = {r: state_publisher(session, keys, r) for r in sim.robots}
        self._truth_pubs = {
            r: session.declare_publisher(
                keys.truth(r),
                encoding=ENCODING,
                congestion_control=drop,
                priority=zenoh.Priority.DATA_LOW,
            )
            for r in sim.robots
        }
        # Whether anyone subscribes to a robot's truth, kept by Zenoh's matching listeners: an
        # answer per robot and tick from `matching_status` cost ~60 µs of a ~600 µs tick's CPU.
        self._truth_read: dict[str, bool] = {}
        self._truth_listeners = [
            self._watch_truth(robot, pub) for robot, pub in self._truth_pubs.items()
        ]
        self._status_pub = plant_status_publisher(session, keys)
        self._tick_pub = tick_publisher(session, keys) if options.lockstep else None
        # Every command key through one bounded front door, drained each step: newest wins (the
        # simulator keeps the newest per robot), a stalled step or a flood drops old commands
        # (counted) instead of blocking Zenoh, and every message is seen or counted.
        self._intake = Intake(
            keys,
            sim.robots,
            Command,
            on_arrival=self._wake.set if options.lockstep else None,
        )
        self._cmd_sub = session.declare_subscriber(
            keys.all_cmds, zenoh.handlers.Callback(self._on_command)
        )
        self._queries = session.declare_queryable(
            keys.plant_fault, zenoh.handlers.RingChannel(QUERY_RING)
        )
        self._controller_token = session.liveliness().declare_subscriber(
            keys.alive_controller, zenoh.handlers.Callback(self._on_controller), history=True
        )
        self._controller_sessions = session.liveliness().declare_subscriber(
            keys.all_alive_controller_sessions,
            zenoh.handlers.Callback(self._on_controller),
            history=True,
        )
        self._token = session.liveliness().declare_token(keys.alive_plant)
        self._session_token = session.liveliness().declare_token(
            keys.alive_plant_session(sim.session)
        )

    def _watch_truth(self, robot: str, pub: zenoh.Publisher) -> _Declared:
        def on_change(status: zenoh.MatchingStatus) -> None:
            self._truth_read[robot] = status.matching

        listener = pub.declare_matching_listener(zenoh.handlers.Callback(on_change))
        # The status now, unless a change was already reported (which is newer).
        self._truth_read.setdefault(robot, _matching(pub))
        return listener

    # ---- callbacks: Zenoh threads; only note, never block, never call Zenoh ----------------

    def _on_command(self, sample: zenoh.Sample) -> None:
        self._intake.offer(str(sample.key_expr), sample.payload)

    def _on_controller(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        session = self.keys.session_of(key)
        if sample.kind == zenoh.SampleKind.PUT:
            if key == self.keys.alive_controller:
                self._controller_up.set()
            elif session is not None:
                self._intake.mark(f"{_BACK} {session}")
        else:  # in the order of the commands: those before it were the departed one's
            self._intake.mark(_GONE if session is None else f"{_GONE} {session}")

    # ---- inputs ----------------------------------------------------------------------------

    def _reject(self, reason: RejectReason) -> None:
        self._rejected.count(reason)

    def _take_commands(self) -> bool:
        """Offer every command that arrived to the simulator; True if any arrived."""
        items, refused = self._intake.drain()
        for reason, n in refused.items():
            self._rejected.count(reason, n)
        for key, payload in items:
            if payload is None:  # a mark: a controller's token went or came
                what, _, session = key.partition(" ")
                if what == _BACK:
                    self.sim.controller_back(int(session))
                else:
                    self.sim.controller_lost(int(session) if session else None)
                continue
            try:
                cmd = _decode_command(payload, self._known)
            except DecodeError as exc:
                self._reject(exc.reason)
                continue
            if key != self._cmd_keys[cmd.robot]:  # naming another (known) robot than its key
                self._reject(RejectReason.UNKNOWN_ROBOT)
                continue
            if self.sim.command(cmd) is not None:
                continue  # refused (and counted by the simulator) or held
            if self.sim.controller_session != self._obeyed:
                self._obeyed = self.sim.controller_session
                self._answered = dict.fromkeys(self.sim.robots, -1)  # a new controller's ticks
                log.info("obeying controller session %016x", self._obeyed)
            if cmd.tick > self._answered[cmd.robot]:
                self._answered[cmd.robot] = cmd.tick
        return any(payload is not None for _, payload in items)

    def _serve_queries(self) -> None:
        for _ in range(QUERIES_PER_STEP):
            query = self._queries.try_recv()
            if query is None:
                return
            with query:  # drop() on exit finalises the query for the querier
                payload = query.payload.to_bytes() if query.payload is not None else b""
                result = answer(payload, self.sim.faults, self.sim.t)
                if result.rejected is not None:
                    self._reject(result.rejected)
                try:
                    query.reply(self.keys.plant_fault, encode(result.reply), encoding=ENCODING)
                except zenoh.ZError:
                    pass  # the querier went away; nothing to answer

    # ---- outputs ---------------------------------------------------------------------------

    def counters(self) -> Counters:
        counts = {r.reason: r.count for r in self._rejected.snapshot()}
        for r in self.sim.rejected.snapshot():
            counts[r.reason] = counts.get(r.reason, 0) + r.count
        return Counters(
            self._late_steps,
            self._lockstep_timeouts,
            tuple(RejectCount(r, counts[r]) for r in RejectReason if counts.get(r)),
        )

    def status(self) -> PlantStatus:
        counters = self.counters()
        return PlantStatus(
            session=self.sim.session,
            tick=self.sim.tick,
            t=self.sim.t,
            lockstep=self.options.lockstep,
            late_steps=counters.late_steps,
            lockstep_timeouts=counters.lockstep_timeouts,
            active_faults=len(self.sim.faults),
            rejected=counters.rejected,
            controller_session=self.sim.controller_session,
            other_controller_session=self.sim.other_controller_session,
        )

    def _publish_tick(self) -> None:
        sent: list[str] = []
        for state in self.sim.states():
            self._state_pubs[state.robot].put(encode(state))
            sent.append(state.robot)
        if self._tick_pub is not None:
            done = TickDone(self.sim.session, self.sim.tick, self.sim.t, tuple(sent))
            self._tick_pub.put(encode(done))
        # Ground truth is for analysis tools, usually absent: skip the encoding nobody reads.
        if any(self._truth_read.values()):
            read = self._truth_read
            for truth in self.sim.truths():
                if read[truth.robot]:
                    self._truth_pubs[truth.robot].put(encode(truth))

    def _publish_status(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now >= self._next_status:
            self._status_pub.put(encode(self.status()))
            self._next_status = now + self.options.status_period_s

    def _done(self) -> bool:
        duration = self.options.duration_s
        return duration is not None and self.sim.t >= duration - 1e-9

    # ---- loops -----------------------------------------------------------------------------

    def run(self, stop: Callable[[], bool]) -> None:
        """Serve until `stop()` or the duration; returns with the last status published."""
        try:
            if self.options.lockstep:
                self._run_lockstep(stop)
            else:
                self._run_real_time(stop)
        finally:
            self._publish_status(force=True)

    def _run_real_time(self, stop: Callable[[], bool]) -> None:
        # Steps start within the machine's wake-up of their deadline, not up to Linux's default
        # timer slack (50 µs) later: median lateness 161-191 against 203-236 µs.
        if not precise_sleeps():
            log.info("timer slack not settable here: steps may start up to 50 µs later")
        period = self.sim.control_period_s
        tolerance = self.options.late_tolerance_s
        deadlines = Deadlines(period, 0.1 * period if tolerance is None else tolerance)
        first = self.sim.tick
        while not stop():
            self._take_commands()
            self._serve_queries()
            self._publish_tick()
            self._publish_status()
            if self._done():
                return
            self.sim.step()
            if deadlines.wait(self.sim.tick - first, stop) and not stop():
                self._late_steps += 1

    def _run_lockstep(self, stop: Callable[[], bool]) -> None:
        log.info("lockstep: waiting for %s", self.keys.alive_controller)
        while not stop() and not self._controller_up.wait(SLICE_S):
            self._serve_queries()
            self._publish_status()
        while not stop():
            self._serve_queries()
            self._publish_tick()
            self._publish_status()
            if self._done():
                # The last round completes like every other before the token goes: the
                # controller has ticked on the last states, so every lockstep run ends alike.
                self._wait_for_commands(stop)
                return
            answered = self._wait_for_commands(stop)
            if stop():
                return
            if not answered:
                self._lockstep_timeouts += 1
            self.sim.step()

    def _wait_for_commands(self, stop: Callable[[], bool]) -> bool:
        """Wait until every robot holds a command answering this tick; False on timeout."""
        tick = self.sim.tick
        deadline = time.monotonic() + self.options.lockstep_timeout_s
        woke = False
        while True:
            self._wake.clear()  # before draining: a command arriving now wakes the next wait
            fresh = self._take_commands()
            self._serve_queries()
            if all(t >= tick for t in self._answered.values()):
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or stop():
                return False
            wait_s = _REPOLL_S if woke and not fresh else SLICE_S
            woke = self._wake.wait(min(remaining, wait_s))

    def close(self) -> None:
        """Undeclare everything (the liveliness token first, so peers see the plant go)."""
        entities: tuple[_Declared, ...] = (
            self._session_token,
            self._token,
            self._controller_token,
            self._controller_sessions,
            self._queries,
            self._cmd_sub,
            self._status_pub,
            *((self._tick_pub,) if self._tick_pub is not None else ()),
            *self._truth_listeners,
            *self._truth_pubs.values(),
            *self._state_pubs.values(),
        )
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # already gone with the session
