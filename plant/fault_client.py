"""Asking a running plant about faults: one `FaultRequest`, its `FaultReply` or nothing.

Used by `ftc-plant fault ...`, and by tools and tests that drive a plant over Zenoh. The query
is sent only once Zenoh knows a matching queryable (so that a freshly opened session does not
query an empty network and give up at once), and is never repeated: a `set` must not be applied
twice. This module does not know the command line or how a plant handles the request.
"""

from __future__ import annotations

import time

import zenoh

from protocol import DecodeError, FtcError, decode, encode
from protocol.messages import FaultReply, FaultRequest
from protocol.session import Role, ZenohSettings, open_session

MSGPACK = zenoh.Encoding("application/msgpack")
DEFAULT_TIMEOUT_S = 2.0
_POLL_S = 0.01


class BadReply(FtcError):
    """Something answered on the fault key, but not with a valid `FaultReply`."""


def _matching(querier: zenoh.Querier) -> bool:
    # zenoh 1.10 returns a MatchingStatus object (always truthy) where its stub says bool.
    status: object = querier.matching_status
    return bool(getattr(status, "matching", status))


def ask_session(
    session: zenoh.Session, key: str, request: FaultRequest, timeout_s: float
) -> FaultReply | None:
    """Send `request` on an open session; None when no plant answers within `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    querier = session.declare_querier(key, timeout=timeout_s)
    try:
        while not _matching(querier):
            if time.monotonic() >= deadline:
                return None
            time.sleep(_POLL_S)
        remaining = max(0.05, deadline - time.monotonic())
        for reply in session.get(key, payload=encode(request), encoding=MSGPACK, timeout=remaining):
            if reply.ok is None:
                raise BadReply(f"the plant answered with an error: {reply.err}")
            try:
                return decode(reply.ok.payload.to_bytes(), FaultReply)
            except DecodeError as exc:
                raise BadReply(f"the plant's reply does not decode: {exc}") from None
        return None
    finally:
        querier.undeclare()  # type: ignore[no-untyped-call]


def ask(
    settings: ZenohSettings, request: FaultRequest, timeout_s: float = DEFAULT_TIMEOUT_S
) -> FaultReply | None:
    """Open a session, send `request`, close. None when no plant answers within `timeout_s`.

    Raises ConfigError for a bad Zenoh configuration and BadReply for a garbled answer.
    """
    with open_session(settings, Role.CONNECTOR) as session:
        return ask_session(session, settings.keys.plant_fault, request, timeout_s)
