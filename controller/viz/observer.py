"""The live view's observer: subscribes to the fleet on Zenoh and logs Frames to Foxglove.

What it reads, and how (docs/PROTOCOL.md):
- states and ground truth of every robot: one ring buffer each on `robot/*/state` and
  `robot/*/truth`, drained once per frame, newest per robot wins;
- `controller/status` and `controller/event`: ring buffers too, every message logged (events are
  rare: the ring holds a thousand, far more than a frame can see);
- `plant/status`, to notice when the number of faults the plant holds changes;
- the plant's faults and the leader's remaining route by asking (`fault list`, `goal get`) once
  a second and when the fault count changes. The asks are sent without waiting: the reply is
  picked up by a later frame. (A `goal get` is a request like any other, so a controller's
  recording holds it; it changes nothing.)

Nothing here can stall the Zenoh session: every subscriber is a ring buffer (a full ring drops
its oldest sample; Zenoh's receive thread never waits for this process), no callback runs
Python code, and the only thing the frame loop hands its data to is Foxglove's server, whose
log calls queue per client and drop the oldest data for a client that does not keep up. A slow
or flapping viewer therefore costs that viewer messages, never the observer its samples.
Every message goes through protocol.codec; bad ones are dropped and counted by reason.

Knows nothing of Foxglove itself (it is handed a `FleetChannels`) nor of the control law.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import TypeVar

import zenoh

from controller.core.formation import Formation
from controller.viz.channels import FleetChannels
from controller.viz.documents import StatusDocuments, faults_document
from controller.viz.frame import FrameBuilder, StatusView, in_force
from protocol.codec import decode, encode
from protocol.errors import DecodeError, RejectReason
from protocol.keys import Keys
from protocol.messages import (
    ActiveFault,
    Event,
    FaultOp,
    FaultReply,
    FaultRequest,
    GoalOp,
    GoalReply,
    GoalRequest,
    Message,
    PlantStatus,
    RobotState,
    RobotTruth,
    Status,
    Waypoint,
)
from protocol.query import ENCODING
from protocol.receive import RejectCounters, StreamGate

M = TypeVar("M", bound=Message)
log = logging.getLogger("ftc-controller.view")
ASK_EVERY_S = 1.0  # route and faults: they change rarely, a second of lag is fine to look at
ASK_TIMEOUT_S = 2.0
FAULTS_EVERY_S = 1.0  # the faults document again, for a viewer that connected since
REPORT_EVERY_S = 10.0


@dataclass(frozen=True, slots=True)
class ObserverStats:
    frames: int  # frames logged
    states: int  # states accepted
    statuses: int
    events: int
    rejected: int  # messages dropped by the decoder or the sequence check
    frame_work_p50_us: float  # time of one frame's drain, build and log
    frame_work_max_us: float
    late_frames: int  # frames that started a whole period late


class _Ask:
    """One request in flight, sent without waiting; `poll` picks up its reply, if any yet."""

    def __init__(self, session: zenoh.Session, key: str, payload: bytes) -> None:
        # A FIFO, not a ring: zenoh 1.10 drops a ring's buffered reply when the query ends
        # (measured). One queryable answers once; 64 places cannot fill, so it never blocks.
        self._replies = session.get(
            key,
            zenoh.handlers.FifoChannel(64),
            payload=payload,
            encoding=ENCODING,
            timeout=ASK_TIMEOUT_S,
        )
        self.sent = time.monotonic()

        self.done = False  # answered, or finished without an answer (nobody there)

    def poll(self) -> bytes | None:
        """The reply's payload once it is there (then `done`); None while waiting or when the
        query ended without a good reply."""
        if self.done:
            return None
        try:
            reply = self._replies.try_recv()
        except zenoh.ZError:  # the query is over and its ring is gone: no queryable answered
            self.done = True
            return None
        if reply is None:
            return None
        self.done = True
        return reply.ok.payload.to_bytes() if reply.ok is not None else None

    def stale(self) -> bool:
        """Worth asking again: answered, over, or past its timeout."""
        return self.done or time.monotonic() - self.sent > ASK_TIMEOUT_S


class Observer:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        formation: Formation,
        channels: FleetChannels,
        documents: StatusDocuments,
        rate_hz: float,
    ) -> None:
        self._session = session
        self._keys = keys
        self._robots = formation.robots
        self._channels = channels
        self._documents = documents
        self._period_s = 1.0 / rate_hz
        self._builder = FrameBuilder(formation)
        self.counters = RejectCounters()
        ring = 16 * len(self._robots) + 64  # a few frames' worth of every robot's messages
        self._states_sub = session.declare_subscriber(
            keys.all_states, zenoh.handlers.RingChannel(ring)
        )
        # The same session and sequence rules as the controller's (one plant followed).
        self._gate = StreamGate(self.counters)
        self._newest_states: dict[str, RobotState] = {}
        self._truths_sub = session.declare_subscriber(
            keys.all_truths, zenoh.handlers.RingChannel(ring)
        )
        self._status_sub = session.declare_subscriber(
            keys.controller_status, zenoh.handlers.RingChannel(16)
        )
        self._event_sub = session.declare_subscriber(
            keys.controller_event, zenoh.handlers.RingChannel(1024)
        )
        self._plant_sub = session.declare_subscriber(
            keys.plant_status, zenoh.handlers.RingChannel(1)
        )
        self._truths: dict[str, RobotTruth] = {}
        self._status: StatusView | None = None
        self._route: tuple[Waypoint, ...] = ()
        self._held: tuple[ActiveFault, ...] = ()  # every fault the plant holds
        self._fault_count: int | None = None
        self._shown_faults: tuple[ActiveFault, ...] | None = None
        self._faults_logged_at = 0.0
        self._ask_route: _Ask | None = None
        self._ask_faults: _Ask | None = None
        self._next_ask = 0.0
        self._t_s = 0.0  # newest plant time seen
        self._drawn: tuple[tuple[str, int], ...] = ()  # (robot, seq) of the last frame's states
        self._frames = self._accepted = self._statuses = self._events = self._late = 0
        self._work_us: deque[float] = deque(maxlen=1000)  # the newest frames' work times
        self._work_max_us = 0.0

    # -- the loop -------------------------------------------------------------------------------

    def run(self, stop: threading.Event, on_report: Callable[[ObserverStats], None]) -> None:
        """Frame after frame on absolute deadlines until `stop` is set."""
        start = time.monotonic()
        k = 0
        next_report = start + REPORT_EVERY_S
        while not stop.is_set():
            due = start + k * self._period_s
            wait = due - time.monotonic()
            if wait > 0 and stop.wait(wait):
                break
            began = time.monotonic()
            behind = int((began - due) / self._period_s)
            if behind > 0:  # skip whole missed periods rather than run a burst of frames
                self._late += 1
                k += behind
            self.step(began)
            took_us = (time.monotonic() - began) * 1e6
            self._work_us.append(took_us)
            self._work_max_us = max(self._work_max_us, took_us)
            k += 1
            if began >= next_report:
                on_report(self.stats())
                next_report = began + REPORT_EVERY_S

    def step(self, now: float) -> None:
        """One frame: drain everything waiting, ask what needs asking, log what is new."""
        self._collect_replies()
        self._drain_truths()
        states = self._drain_states()
        self._drain_status()
        self._drain_events()
        self._drain_plant_status(now)
        if now >= self._next_ask:
            self._ask(now)
        drawn = tuple((s.robot, s.seq) for s in states)
        if drawn == self._drawn:
            return  # nothing moved since the last frame (the plant paused or is gone)
        self._drawn = drawn
        frame = self._builder.build(states, self._truths.values(), self._status, self._route)
        if frame is None:
            return
        self._channels.log_frame(frame)
        self._frames += 1
        self._log_faults(frame.t_s, now)

    # -- inputs ---------------------------------------------------------------------------------

    def _decode_or_count(
        self, payload: bytes, cls: type[M], robots: Collection[str] | None = None
    ) -> M | None:
        try:
            return decode(payload, cls, robots=robots)
        except DecodeError as exc:
            self.counters.count(exc.reason)
            return None

    def _drain_states(self) -> tuple[RobotState, ...]:
        """Every state waiting; the newest valid one per robot, in formation order."""
        while (sample := self._states_sub.try_recv()) is not None:
            state = self._decode_or_count(
                sample.payload.to_bytes(), RobotState, robots=self._robots
            )
            if state is None:
                continue
            if self._keys.robot_of(str(sample.key_expr)) != state.robot:
                self.counters.count(RejectReason.OUT_OF_RANGE)  # a state on another's key
                continue
            if self._gate.admit(state.robot, state.session, state.seq, time.monotonic()):
                continue  # refused (counted by the gate) or held until confirmed
            self._newest_states[state.robot] = state
            self._accepted += 1
            self._t_s = state.t  # not max(): a restarted plant starts again at 0
        return tuple(self._newest_states[r] for r in self._robots if r in self._newest_states)

    def _drain_truths(self) -> None:
        while (sample := self._truths_sub.try_recv()) is not None:
            truth = self._decode_or_count(
                sample.payload.to_bytes(), RobotTruth, robots=self._robots
            )
            if truth is not None:
                self._truths[truth.robot] = truth

    def _drain_status(self) -> None:
        while (sample := self._status_sub.try_recv()) is not None:
            status = self._decode_or_count(sample.payload.to_bytes(), Status)
            if status is not None:
                self._status = StatusView.of(status)
                self._statuses += 1
                # Plant time as the log time: the newest the observer has seen (a Status has
                # only the controller's time, which is the plant's only in lockstep).
                t_s = self._t_s if self._t_s > 0.0 else status.t
                self._channels.log_status(self._documents.document(self._status), t_s)

    def _drain_events(self) -> None:
        while (sample := self._event_sub.try_recv()) is not None:
            event = self._decode_or_count(sample.payload.to_bytes(), Event)
            if event is not None:
                self._channels.log_event(event)
                self._events += 1

    def _drain_plant_status(self, now: float) -> None:
        sample = self._plant_sub.try_recv()
        if sample is None:
            return
        status = self._decode_or_count(sample.payload.to_bytes(), PlantStatus)
        if status is not None and status.active_faults != self._fault_count:
            self._fault_count = status.active_faults
            self._next_ask = now  # a fault came or went: ask at once, not at the next second

    def _ask(self, now: float) -> None:
        self._next_ask = now + ASK_EVERY_S
        if self._ask_route is None or self._ask_route.stale():
            self._ask_route = _Ask(
                self._session, self._keys.controller_goal, encode(GoalRequest(GoalOp.GET))
            )
        if self._ask_faults is None or self._ask_faults.stale():
            self._ask_faults = _Ask(
                self._session, self._keys.plant_fault, encode(FaultRequest(FaultOp.LIST))
            )

    def _collect_replies(self) -> None:
        if self._ask_route is not None and (payload := self._ask_route.poll()) is not None:
            reply = self._decode_or_count(payload, GoalReply)
            if reply is not None and reply.ok:
                self._route = reply.waypoints
        if self._ask_faults is not None and (payload := self._ask_faults.poll()) is not None:
            listing = self._decode_or_count(payload, FaultReply)
            if listing is not None and listing.ok:
                self._held = listing.faults

    def _log_faults(self, t_s: float, now: float) -> None:
        current = in_force(self._held, t_s)
        if current != self._shown_faults or now - self._faults_logged_at >= FAULTS_EVERY_S:
            self._channels.log_faults(faults_document(t_s, current), t_s)
            self._shown_faults, self._faults_logged_at = current, now

    # -- reporting ------------------------------------------------------------------------------

    def stats(self) -> ObserverStats:
        work = sorted(self._work_us) or [0.0]
        return ObserverStats(
            frames=self._frames,
            states=self._accepted,
            statuses=self._statuses,
            events=self._events,
            rejected=self.counters.total,
            frame_work_p50_us=work[len(work) // 2],
            frame_work_max_us=self._work_max_us,
            late_frames=self._late,
        )
