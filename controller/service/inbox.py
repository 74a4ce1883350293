"""The controller's one door for robot states from the wire: decode, validate, de-duplicate.

All states arrive on one subscriber to `robot/*/state` with a ring buffer, drained once per tick
without blocking: newest wins, a stalled loop loses old states rather than blocking Zenoh, and a
message on the key of a robot the formation does not have is still seen, so it can be counted.
Every drop is counted by reason. This module knows nothing of the control law.
"""

from __future__ import annotations

import logging
import time

import zenoh

from protocol.codec import decode
from protocol.errors import DecodeError, RejectReason
from protocol.keys import Keys
from protocol.messages import RobotState
from protocol.receive import RejectCounters, SeqTracker

log = logging.getLogger(__name__)
_LOG_EVERY_S = 5.0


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


class StateInbox:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        robots: tuple[str, ...],
        counters: RejectCounters,
        capacity: int | None = None,
    ) -> None:
        self._keys = keys
        self._robots = frozenset(robots)
        self._counters = counters
        self._seq = SeqTracker()
        self._newest: dict[str, RobotState] = {}
        self._log = RateLimitedLog()
        ring: zenoh.handlers.RingChannel[zenoh.Sample] = zenoh.handlers.RingChannel(
            capacity or max(64, 8 * len(robots))
        )
        self._sub = session.declare_subscriber(keys.all_states, ring)
        self.plant_session: int | None = None

    def drain(self) -> tuple[RobotState, ...]:
        """Take every sample waiting, keep the newest valid state per robot, return them all."""
        while (sample := self._sub.try_recv()) is not None:
            self.accept(str(sample.key_expr), sample.payload.to_bytes())
        return tuple(self._newest.values())

    def accept(self, key: str, payload: bytes) -> RobotState | None:
        """Validate one payload received on `key`; count and drop it when it is bad."""
        try:
            state = decode(payload, RobotState, robots=self._robots)
        except DecodeError as exc:
            self._reject(exc.reason, f"state on {key} dropped: {exc}")
            return None
        if self._keys.robot_of(key) != state.robot:
            self._reject(RejectReason.OUT_OF_RANGE, f"state for {state.robot!r} arrived on {key}")
            return None
        if not self._seq.accept(state.robot, state.session, state.seq):
            self._reject(RejectReason.OLD_SEQ, f"state of {state.robot} seq {state.seq} is not new")
            return None
        self._newest[state.robot] = state
        self.plant_session = state.session
        return state

    def newest(self) -> tuple[RobotState, ...]:
        return tuple(self._newest.values())

    def _reject(self, reason: RejectReason, message: str) -> None:
        self._counters.count(reason)
        self._log.warn(message)
