"""The controller's one door for robot states from the wire: admit, decode, validate, follow one
plant, de-duplicate, and measure each robot's link.

All states arrive on one subscriber to `robot/*/state` whose callback only hands each sample to
an `Intake` (protocol.intake: oversize payloads counted from their length, at most 32 waiting per
robot key, the oldest beyond counted `overflow`), drained once per tick without blocking. Then
each payload is decoded and goes through `StreamGate` (protocol.receive): one plant session is
followed for every robot at once; another plant's states are refused (`session_conflict`),
counted, logged and shown in Status, and followed only once the followed plant's liveliness has
gone or it has been silent for `RESYNC_S`; implausible seq jumps wait for confirmation. The core
gets every state accepted since the last tick, oldest first (a state it skipped would break the
chain of residual samples), or the newest one held when none arrived. Every drop is counted by
reason. This module knows nothing of the control law.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable

import zenoh

from protocol.codec import decoder
from protocol.errors import DecodeError, RejectReason
from protocol.intake import Intake
from protocol.keys import Keys
from protocol.messages import CMD_TIMEOUT_BIT, LinkQuality, RobotState
from protocol.receive import RejectCounters, StreamGate

log = logging.getLogger(__name__)
_LOG_EVERY_S = 5.0
LINK_WINDOW_S = 1.0  # the window of the link-quality figures
_decode_state = decoder(RobotState)  # the codec's whole decode, in one call per state


class RateLimitedLog:
    """At most one log line per interval, with the number of drops it stands for."""

    def __init__(self, interval_s: float = _LOG_EVERY_S) -> None:
        self._interval_s = interval_s
        self._next = 0.0
        self._suppressed = 0

    def warn(self, message: str) -> None:
        now = time.monotonic()
        if now < self._next:
            self._suppressed += 1
            return
        extra = f" (+{self._suppressed} more since the last report)" if self._suppressed else ""
        log.warning("%s%s", message, extra)
        self._suppressed = 0
        self._next = now + self._interval_s


class _Link:
    """Arrivals of one robot's accepted states over the last LINK_WINDOW_S."""

    __slots__ = ("arrivals", "last_seq", "newest_at", "cmd_timeout")

    def __init__(self) -> None:
        self.arrivals: deque[tuple[float, int]] = deque()  # (arrival time, states lost before)
        self.last_seq: int | None = None
        self.newest_at: float | None = None
        self.cmd_timeout = False

    def note(self, state: RobotState, now: float) -> None:
        lost = 0 if self.last_seq is None else max(0, state.seq - self.last_seq - 1)
        self.last_seq = state.seq
        self.newest_at = now
        self.cmd_timeout = bool(state.flags & CMD_TIMEOUT_BIT)  # an int test: once per state
        self.arrivals.append((now, lost))
        self._trim(now)

    def _trim(self, now: float) -> None:
        while self.arrivals and self.arrivals[0][0] <= now - LINK_WINDOW_S:
            self.arrivals.popleft()

    def quality(self, now: float) -> LinkQuality:
        self._trim(now)
        return LinkQuality(
            rate_hz=len(self.arrivals) / LINK_WINDOW_S,
            lost=sum(lost for _, lost in self.arrivals),
            age_s=None if self.newest_at is None else max(0.0, now - self.newest_at),
            cmd_timeout=self.cmd_timeout,
        )


class StateInbox:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        robots: tuple[str, ...],
        counters: RejectCounters,
        on_arrival: Callable[[], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """`on_arrival` is called on a Zenoh thread for each state queued (lockstep's wake-up):
        it must only note."""
        self._keys = keys
        self._robots = frozenset(robots)
        self._state_keys = {robot: keys.state(robot) for robot in self._robots}
        self._counters = counters
        self._clock = clock
        self._gate = StreamGate(counters)
        self._newest: dict[str, RobotState] = {}
        self._arrived: dict[str, list[RobotState]] = {}  # accepted since the last `take`
        self._links = {robot: _Link() for robot in robots}
        self._log = RateLimitedLog()
        self._conflict_log = RateLimitedLog()
        self._intake = Intake(keys, robots, RobotState, on_arrival=on_arrival)
        self._sub = session.declare_subscriber(keys.all_states, self._on_sample)
        # Each plant's own token: its loss is marked in the order of the states, so that the
        # departed plant's last states are taken first and another plant is followed at once.
        self._plants = session.liveliness().declare_subscriber(
            keys.all_alive_plant_sessions, self._on_plant_token, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:  # a Zenoh thread: only hand it on
        self._intake.offer(str(sample.key_expr), sample.payload)

    def _on_plant_token(self, sample: zenoh.Sample) -> None:  # a Zenoh thread: only note
        session = self._keys.session_of(str(sample.key_expr))
        if session is not None:
            gone = sample.kind == zenoh.SampleKind.DELETE
            self._intake.mark(f"{'gone' if gone else 'back'} {session}")

    @property
    def plant_session(self) -> int | None:
        """The plant session followed (None before any state)."""
        return self._gate.followed

    @property
    def other_plant_session(self) -> int | None:
        """The newest other plant session seen on the fleet (None if none)."""
        return self._gate.other

    def plant_lost(self) -> None:
        """The plant's liveliness token went: another plant session may be followed at once."""
        self._gate.sender_lost()

    def drain(self) -> tuple[RobotState, ...]:
        """`collect`, then `take`."""
        self.collect()
        return self.take()

    def take(self) -> tuple[RobotState, ...]:
        """The states collected since the last call, per robot oldest first; for a robot with
        none, the newest one held."""
        out: list[RobotState] = []
        for robot, newest in self._newest.items():
            out.extend(self._arrived.get(robot) or (newest,))
        self._arrived.clear()
        return tuple(out)

    def whole_tick(self) -> tuple[int, float] | None:
        """`collect`; then the tick and plant time that every robot's newest state is of, when
        every robot has one and they are all of one tick (None otherwise)."""
        self.collect()
        if len(self._newest) < len(self._robots):
            return None
        ticks = {(state.tick, state.t) for state in self._newest.values()}
        return ticks.pop() if len(ticks) == 1 else None

    def collect(self) -> dict[str, int]:
        """Decode and admit everything waiting; the newest tick held per robot."""
        items, refused = self._intake.drain()
        for reason, n in refused.items():
            self._counters.count(reason, n)
            self._log.warn(f"{n} state message(s) dropped unread: {reason.value}")
        now = self._clock()
        for key, payload in items:
            if payload is None:  # a mark: a plant's own token went or came
                what, _, session = key.partition(" ")
                if what == "gone":
                    self._gate.sender_lost(int(session))
                else:
                    self._gate.sender_back(int(session))
            else:
                self.accept(key, payload, now)
        return {robot: state.tick for robot, state in self._newest.items()}

    def accept(self, key: str, payload: bytes, now: float | None = None) -> RobotState | None:
        """Validate one payload received on `key`; count and drop it when it is bad."""
        now = self._clock() if now is None else now
        try:
            state = _decode_state(payload, self._robots)
        except DecodeError as exc:
            self._reject(exc.reason, f"state on {key} dropped: {exc}")
            return None
        if key != self._state_keys[state.robot]:  # the decoder took only our robots
            self._reject(RejectReason.OUT_OF_RANGE, f"state for {state.robot!r} arrived on {key}")
            return None
        followed = self._gate.followed
        verdict = self._gate.admit(state.robot, state.session, state.seq, now)
        if verdict is RejectReason.SESSION_CONFLICT:
            self._conflict_log.warn(
                f"states of plant session {state.session:016x} refused: following plant "
                f"{followed:016x}, which is alive (two plants on fleet {self._keys.fleet!r}?)"
                if followed is not None
                else f"states of plant session {state.session:016x} refused"
            )
            return None
        if verdict is not None:
            if isinstance(verdict, RejectReason):
                self._log.warn(f"state of {state.robot} seq {state.seq} dropped: {verdict.value}")
            return None
        if followed is not None and self._gate.followed != followed:
            log.warning(
                "following plant session %016x now (plant %016x is gone or silent)",
                state.session,
                followed,
            )
            self._newest.clear()  # never hand the core a mix of two plants' states
            self._arrived.clear()
        self._newest[state.robot] = state
        self._arrived.setdefault(state.robot, []).append(state)
        self._links[state.robot].note(state, now)
        return state

    def link(self, robot: str) -> LinkQuality:
        return self._links[robot].quality(self._clock())

    def _reject(self, reason: RejectReason, message: str) -> None:
        self._counters.count(reason)
        self._log.warn(message)
