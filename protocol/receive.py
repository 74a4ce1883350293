"""What every receiver does with messages from the wire besides decoding them: drop old or
repeated sequence numbers, and count every drop by reason.

Both programs use these; they know nothing of Zenoh or of the message types beyond their ids.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from protocol.errors import RejectReason
from protocol.messages import RejectCount


@dataclass(slots=True)
class RejectCounters:
    """Counts of dropped messages by reason, since start."""

    _counts: dict[RejectReason, int] = field(default_factory=dict)

    def count(self, reason: RejectReason, n: int = 1) -> None:
        self._counts[reason] = self._counts.get(reason, 0) + n

    def get(self, reason: RejectReason) -> int:
        return self._counts.get(reason, 0)

    @property
    def total(self) -> int:
        return sum(self._counts.values())

    def snapshot(self) -> tuple[RejectCount, ...]:
        """Non-zero counts in the order of `RejectReason`, as the wire carries them."""
        return tuple(
            RejectCount(reason, self._counts[reason])
            for reason in RejectReason
            if reason in self._counts
        )


@dataclass(slots=True)
class SeqTracker:
    """Accepts a message only when its seq is above the last accepted one of its (robot, session).

    A new sender session starts a new sequence: a restarted peer is not mistaken for a replay.
    Only the newest session per robot is remembered, so a stream of forged sessions cannot grow it.
    """

    _last: dict[str, tuple[int, int]] = field(default_factory=dict)  # robot -> (session, seq)

    def accept(self, robot: str, session: int, seq: int) -> bool:
        last = self._last.get(robot)
        if last is not None and last[0] == session and seq <= last[1]:
            return False
        self._last[robot] = (session, seq)
        return True

    def forget(self, robot: str) -> None:
        self._last.pop(robot, None)
