"""The `controller/goal` queryable: requests are collected each tick, handed to the core with the
tick's inputs (so replay sees them too), and answered after the core has applied them.

Queries wait in a ring buffer: a flood of queries drops the oldest (their clients time out), it
never blocks the session. Knows nothing of what the core does with a goal.
"""

from __future__ import annotations

import zenoh

from controller.service.inbox import RateLimitedLog
from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import GoalReply, GoalRequest
from protocol.query import ENCODING
from protocol.receive import RejectCounters


class GoalDesk:
    def __init__(self, session: zenoh.Session, keys: Keys, counters: RejectCounters) -> None:
        self._key = keys.controller_goal
        self._counters = counters
        self._queryable = session.declare_queryable(self._key, zenoh.handlers.RingChannel(32))
        self._pending: list[zenoh.Query] = []
        self._log = RateLimitedLog()

    def collect(self, tick: int, target_settling_s: float) -> tuple[GoalRequest, ...]:
        """Decode the queries that arrived; answer undecodable ones at once with the reason."""
        requests: list[GoalRequest] = []
        while (query := self._queryable.try_recv()) is not None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                requests.append(decode(payload, GoalRequest))
            except DecodeError as exc:
                self._counters.count(exc.reason)
                self._log.warn(f"goal request dropped: {exc}")
                refusal = GoalReply(
                    ok=False,
                    reason=f"request refused: {exc}"[:500],
                    tick=tick,
                    waypoints=(),
                    target_settling_s=target_settling_s,
                )
                query.reply(self._key, encode(refusal), encoding=ENCODING)
                continue
            self._pending.append(query)
        return tuple(requests)

    def answer(self, replies: tuple[GoalReply, ...]) -> None:
        """Reply to the queries collected this tick, in order; dropping a Query finalises it."""
        for query, reply in zip(self._pending, replies, strict=True):
            query.reply(self._key, encode(reply), encoding=ENCODING)
        self._pending.clear()
