"""The bounded front door between a subscriber on `robot/*/...` and the loop that reads it.

A subscriber callback (on a Zenoh thread) hands every sample to `Intake.offer`, which does only
what costs nothing: it refuses a payload over the expected type's size limit from its length
(`oversize`, never copied), and queues the others per robot key, at most `per_key` of them
between two reads of the loop; beyond that the oldest waiting message of that key is dropped
unread (`overflow`). Keys of robots the receiver does not know share one queue of the same
bound, so a flood on made-up keys costs the same as a flood on one. The loop then takes the
queued payloads with `drain` (decoding them is its business) together with the counts of what
the door refused since the last drain: every message that arrives is either decoded or counted.
`mark` puts an event of another subscriber (a liveliness token going) into the same order, so
that the loop sees it between the messages that arrived before it and those after it.

Per tick, a loop therefore decodes at most `per_key` × (robots + 1) payloads of at most the
type's size limit, whatever arrives. This module knows nothing of Zenoh (a payload is anything
with `len` and `to_bytes`) and takes no decisions about message contents.
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Callable, Collection, Mapping
from types import MappingProxyType
from typing import Protocol

from protocol.codec import max_bytes
from protocol.errors import RejectReason
from protocol.keys import Keys
from protocol.messages import Message

PER_KEY = 32  # messages waiting per key: 320 ms of a 100 Hz stream
_NONE: Mapping[RejectReason, int] = MappingProxyType({})  # no refusals since the last drain


class Payload(Protocol):
    def __len__(self) -> int: ...

    def to_bytes(self) -> bytes: ...


class Intake:
    """Thread-safe: `offer` from a callback thread, `drain` from the loop."""

    def __init__(
        self,
        keys: Keys,
        robots: Collection[str],
        expect: type[Message],
        *,
        per_key: int = PER_KEY,
        on_arrival: Callable[[], None] | None = None,
    ) -> None:
        """`on_arrival` is called (on the callback thread, after the lock is released) for each
        message queued for a known robot: it must only note, e.g. set an Event."""
        self._robot_of = keys.robot_of
        self._known = frozenset(robots)
        self._limit = max_bytes(expect)
        self._per_key = per_key
        self._on_arrival = on_arrival
        self._lock = threading.Lock()
        # (arrival number, key, payload); the numbers order the queues and the marks together.
        self._queues: dict[str | None, deque[tuple[int, str, bytes]]] = {
            robot: deque() for robot in self._known
        }
        self._queues[None] = deque()
        self._marks: list[tuple[int, str]] = []
        self._refused: Counter[RejectReason] = Counter()
        self.arrived = 0  # every message offered since start
        self._n = 0

    def offer(self, key: str, payload: Payload) -> None:
        """Queue one sample's payload, or count why not. Never blocks for long, never raises."""
        size = len(payload)
        robot = self._robot_of(key)
        known = robot in self._known
        with self._lock:
            self.arrived += 1
            if size > self._limit:
                self._refused[RejectReason.OVERSIZE] += 1
                return
            queue = self._queues[robot if known else None]
            if len(queue) >= self._per_key:
                queue.popleft()
                self._refused[RejectReason.OVERFLOW] += 1
            self._n += 1
            queue.append((self._n, key, payload.to_bytes()))
        if known and self._on_arrival is not None:
            self._on_arrival()

    def mark(self, event: str) -> None:
        """Note an event (from another callback) in the order of the messages."""
        with self._lock:
            self._n += 1
            self._marks.append((self._n, event))

    def drain(self) -> tuple[list[tuple[str, bytes | None]], Mapping[RejectReason, int]]:
        """Everything queued and every mark, in arrival order, as (key, payload) and (event,
        None); and the refusals since the last drain."""
        with self._lock:
            entries: list[tuple[int, str, bytes | None]] = []
            for queue in self._queues.values():
                if queue:
                    entries += queue
                    queue.clear()
            if self._marks:
                entries += [(n, event, None) for n, event in self._marks]
                self._marks.clear()
            refused: Mapping[RejectReason, int] = self._refused
            if refused:
                self._refused = Counter()
            else:
                refused = _NONE  # a Counter costs a Python-level __init__: not on every tick
        entries.sort()  # by arrival number: unique, so the keys and payloads are never compared
        return [(key, payload) for _, key, payload in entries], refused
