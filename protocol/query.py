"""Request/reply over a Zenoh queryable, for the command-line tools of both programs.

One request message out, one reply message back, within a timeout. The query is sent only once
Zenoh knows a matching queryable (a freshly opened session must not query an empty network and
give up at once), and is never repeated: a request that changes something must not be applied
twice. This module knows nothing of what the requests mean.
"""

from __future__ import annotations

import time
from typing import TypeVar

import zenoh

from protocol.codec import decode, encode
from protocol.errors import DecodeError, FtcError
from protocol.messages import (
    FaultReply,
    FaultRequest,
    GoalReply,
    GoalRequest,
    TakeoverReply,
    TakeoverRequest,
)

ReplyT = TypeVar("ReplyT", FaultReply, GoalReply, TakeoverReply)
ENCODING = zenoh.Encoding("application/msgpack")
_POLL_S = 0.01


class BadReply(FtcError):
    """Something answered on the key, but not with a valid reply message."""


def _matching(querier: zenoh.Querier) -> bool:
    # zenoh 1.10 returns a MatchingStatus object (always truthy) where its stub says bool.
    status: object = querier.matching_status
    return bool(getattr(status, "matching", status))


def ask(
    session: zenoh.Session,
    key: str,
    request: FaultRequest | GoalRequest | TakeoverRequest,
    reply_type: type[ReplyT],
    timeout_s: float = 2.0,
) -> ReplyT | None:
    """Send `request` to the queryable on `key`; its decoded reply, or None when nobody answers
    within `timeout_s`. Raises BadReply when the answer is an error or does not decode."""
    deadline = time.monotonic() + timeout_s
    querier = session.declare_querier(key, timeout=timeout_s)
    try:
        while not _matching(querier):
            if time.monotonic() >= deadline:
                return None
            time.sleep(_POLL_S)
        remaining = max(0.05, deadline - time.monotonic())
        for reply in session.get(
            key, payload=encode(request), encoding=ENCODING, timeout=remaining
        ):
            if reply.ok is None:
                raise BadReply(f"the answer on {key} is an error: {reply.err}")
            try:
                return decode(reply.ok.payload.to_bytes(), reply_type)
            except DecodeError as exc:
                raise BadReply(f"the answer on {key} does not decode: {exc}") from None
        return None
    finally:
        querier.undeclare()  # type: ignore[no-untyped-call]
