"""Request/reply over a Zenoh queryable, for the command-line tools of both programs.

One request message out, one reply message back, within a timeout. This module knows nothing of
what the requests mean.
"""

from __future__ import annotations

from typing import TypeVar

import zenoh

from protocol.codec import decode, encode
from protocol.errors import DecodeError
from protocol.messages import FaultReply, FaultRequest, GoalReply, GoalRequest

ReplyT = TypeVar("ReplyT", FaultReply, GoalReply)
ENCODING = zenoh.Encoding("application/msgpack")


class NoAnswer(Exception):
    """Nobody answered on the key within the timeout (the program is not running or unreachable)."""


def ask(
    session: zenoh.Session,
    key: str,
    request: FaultRequest | GoalRequest,
    reply_type: type[ReplyT],
    timeout_s: float = 2.0,
) -> ReplyT:
    """Send `request` to the queryable on `key` and return its decoded reply.

    Raises NoAnswer when no valid reply arrives within `timeout_s`, and DecodeError when the
    replier answers with something that is not a `reply_type`.
    """
    replies = session.get(key, payload=encode(request), encoding=ENCODING, timeout=timeout_s)
    problem: DecodeError | None = None
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            return decode(reply.ok.payload.to_bytes(), reply_type)
        except DecodeError as exc:
            problem = exc
    if problem is not None:
        raise problem
    raise NoAnswer(f"no answer on {key} within {timeout_s:g} s")
