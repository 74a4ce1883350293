"""What every receiver does with messages from the wire besides decoding them: follow one sender
session, accept only plausible sequence numbers, and count every drop by reason.

`StreamGate` holds the rules of docs/PROTOCOL.md, "Sequence numbers and sessions", for one
receiver of per-robot streams (the controller for states, the plant for commands):

- One sender session at a time is followed, for every robot at once (never a mix of two). A
  message of another session is refused (`session_conflict`) while the followed sender is in
  charge: its liveliness has not gone and it sent within `RESYNC_S`. Otherwise the other session
  is held, and followed from its next message (a single forged message cannot take over).
- Within the followed session, per robot: a seq at or below the last accepted is `old_seq`; a
  seq above it by at most `SEQ_WINDOW` is accepted; a larger jump (a partition, many lost
  messages, or a forged seq) is held and accepted only when a later message continues from it.
  A message within the window refutes a held jump (counted `seq_jump`). So one forged or
  corrupt message can never make the real stream look old.

Both programs use these; they know nothing of Zenoh or of the message types beyond their ids.
"""

from __future__ import annotations

import enum
from collections import OrderedDict
from dataclasses import dataclass, field

from protocol.errors import RejectReason
from protocol.messages import RejectCount

SEQ_WINDOW = 8  # larger jumps wait for a message that continues from them
RESYNC_S = 1.0  # a followed sender silent this long may be replaced by another session
SESSIONS_REMEMBERED = 8  # superseded sessions whose last seq is kept (bounded: forgeries)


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


class Held(enum.Enum):
    """A message neither accepted nor refused yet: it waits for the next one to confirm it."""

    HELD = "held"


Verdict = RejectReason | Held | None  # None: accepted


@dataclass(slots=True)
class _Robot:
    seq: int  # last accepted seq
    held: int | None = None  # a jump beyond the window, waiting for confirmation


class StreamGate:
    """Session and sequence rules for the per-robot streams one receiver gets from one kind of
    sender. Not thread-safe: call from the loop that owns it. Refused messages are counted into
    `counters` (also a held message that is refuted later)."""

    def __init__(
        self,
        counters: RejectCounters,
        *,
        window: int = SEQ_WINDOW,
        resync_s: float = RESYNC_S,
    ) -> None:
        self._counters = counters
        self._window = window
        self._resync_s = resync_s
        self.followed: int | None = None  # the sender session followed now
        self.other: int | None = None  # the newest other session seen (refused or held)
        self._last_t = 0.0  # receiver time of the last message accepted from `followed`
        self._gone = False  # the shared token went since the followed sender's last message
        self._departed = False  # the followed session's own token went (until it comes back)
        self._departed = False  # the followed session's own token went (until it comes back)
        self._robots: dict[str, _Robot] = {}
        self._candidate: int | None = None  # a session waiting for a second message
        self._superseded: OrderedDict[int, int] = OrderedDict()  # session -> its last seq
        self._max_seq = -1  # the largest seq accepted in the followed session

    def sender_lost(self, session: int | None = None) -> None:
        """A liveliness token went: the shared one (`session` None: until the followed sender's
        next message), or the followed session's own (until it comes back: a sender may flush
        its last messages after its token, on another priority lane). Meanwhile another session
        may take over at once."""
        if session is None:
            self._gone = True
        elif session == self.followed:
            self._departed = True

    def sender_back(self, session: int) -> None:
        """A session's own liveliness token appeared (again)."""
        if session == self.followed:
            self._departed = False

    def in_charge(self, now_s: float) -> bool:
        """Whether the followed sender still rules out another session."""
        return (
            self.followed is not None
            and not self._gone
            and not self._departed
            and now_s - self._last_t < self._resync_s
        )

    def admit(self, robot: str, session: int, seq: int, now_s: float) -> Verdict:
        """Decide on one message: None (accept), HELD, or the reason it is refused (counted)."""
        if session == self.followed:
            # The common case, every message of a healthy stream: the next seq within the window
            # and nothing held. The same outcome as the general path below, without its calls.
            track = self._robots.get(robot)
            if track is not None and track.held is None and 0 < seq - track.seq <= self._window:
                track.seq = seq
                self._last_t = now_s
                self._gone = False
                if seq > self._max_seq:
                    self._max_seq = seq
                return None
        if self.followed is None:
            self._follow(session, now_s)
        elif session != self.followed:
            verdict = self._other_session(session, seq, now_s)
            if verdict is not None:
                if isinstance(verdict, RejectReason):
                    self._counters.count(verdict)
                return verdict
        verdict = self._in_session(robot, seq)
        if isinstance(verdict, RejectReason):
            self._counters.count(verdict)
        elif verdict is None:
            self._last_t = now_s
            self._gone = False
            self._max_seq = max(self._max_seq, seq)
        return verdict

    def _other_session(self, session: int, seq: int, now_s: float) -> Verdict:
        last = self._superseded.get(session)
        if last is not None and seq <= last:
            return RejectReason.OLD_SEQ
        self.other = session
        if self.in_charge(now_s):
            self._candidate = None
            return RejectReason.SESSION_CONFLICT
        if self._candidate != session:
            self._candidate = session  # followed from its next message
            return Held.HELD
        self._follow(session, now_s)
        return None

    def _follow(self, session: int, now_s: float) -> None:
        if self.followed is not None:
            self._superseded[self.followed] = self._max_seq
            self._superseded.move_to_end(self.followed)
            while len(self._superseded) > SESSIONS_REMEMBERED:
                self._superseded.popitem(last=False)
        self._superseded.pop(session, None)
        self.followed = session
        self._candidate = None
        self._robots.clear()
        self._max_seq = -1
        self._last_t = now_s
        self._gone = False
        self._departed = False
        if self.other == session:
            self.other = None

    def _in_session(self, robot: str, seq: int) -> Verdict:
        track = self._robots.get(robot)
        if track is None:
            self._robots[robot] = _Robot(seq)
            return None
        if seq <= track.seq:
            return RejectReason.OLD_SEQ
        if seq - track.seq <= self._window:
            if track.held is not None and track.held > seq:
                # The stream goes on from where it was: the held jump was not part of it.
                self._counters.count(RejectReason.SEQ_JUMP)
            track.held = None
            track.seq = seq
            return None
        if track.held is not None and track.held < seq:
            track.held = None  # the stream goes on from the jump: it was real
            track.seq = seq
            return None
        if track.held is not None and track.held != seq:
            self._counters.count(RejectReason.SEQ_JUMP)  # replaced by a lower candidate
        elif track.held == seq:
            return RejectReason.OLD_SEQ  # the held message again
        track.held = seq
        return Held.HELD
