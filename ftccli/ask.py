"""One request to a running program, for the client commands of both programs.

Knows nothing of what the requests mean: it opens a session, asks once, and turns "nobody
answered" into `NoPeer` (exit 3). A bad configuration is a ConfigError (exit 2), a garbled reply
a BadReply (exit 1); a refusal (`ok = false`) is the caller's business.
"""

from __future__ import annotations

from protocol.errors import NoPeer
from protocol.messages import FaultRequest, GoalRequest, TakeoverRequest
from protocol.query import ReplyT, ask
from protocol.session import Role, ZenohSettings, closing, open_session


def ask_peer(
    link: ZenohSettings,
    key: str,
    request: FaultRequest | GoalRequest | TakeoverRequest,
    reply_type: type[ReplyT],
    what: str,
    timeout_s: float = 2.0,
) -> ReplyT:
    """Send one request to the program serving `key` and return its reply.

    Raises NoPeer when nobody answers within `timeout_s`, ConfigError for a bad configuration,
    protocol.query.BadReply for an answer that is not a valid reply.
    """
    with closing(open_session(link, Role.CONNECTOR)) as session:
        reply = ask(session, key, request, reply_type, timeout_s)
    if reply is None:
        raise NoPeer(
            f"no {what} answered on {key} within {timeout_s:g} s "
            "(not running, unreachable, or access denied)"
        )
    return reply
