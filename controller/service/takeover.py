"""One controller per fleet: the start-up check, `--takeover`, and the running controller's side
of a takeover.

At start, before it declares anything, a controller asks the network for the liveliness token
`alive/controller`. If a controller holds it, this one refuses to start (PeerRefused: exit 2),
unless it was started with `--takeover`: then it sends one `TakeoverRequest` to the running
controller's `controller/takeover` queryable, and that controller answers, commands every robot
to zero, withdraws its token, closes its session and exits 0 ("stands down"). The new one waits
until the token is gone (so that the two never command at once) and only then starts.

A controller that holds the token but does not answer (hung, or too old to know the queryable)
is not overridden: NoPeer (exit 3), with the advice to stop it. Zenoh merges the tokens of one
key: the token stays up while any controller holds it.

This module knows nothing of the control law.
"""

from __future__ import annotations

import logging
import time

import zenoh

from controller.service.inbox import RateLimitedLog
from protocol.codec import decode, encode
from protocol.errors import DecodeError, NoPeer, PeerRefused
from protocol.keys import Keys
from protocol.messages import TakeoverReply, TakeoverRequest
from protocol.query import ENCODING, ask
from protocol.receive import RejectCounters

log = logging.getLogger(__name__)
ASK_TIMEOUT_S = 2.0  # for the running controller's answer
GONE_TIMEOUT_S = 5.0  # for its token to go after it agreed (it stops within ~0.1 s)
# A session learns the tokens of the mesh a few ms after it opens, sometimes ~0.5 s (measured);
# the other tokens come within ~2 ms of the plant's. So: wait for the plant's token (at most
# DISCOVERY_S: without a plant there is no fleet to claim yet), then GRACE_S for the others.
DISCOVERY_S = 2.0
GRACE_S = 0.25
_POLL_S = 0.01


class _Tokens:
    """The liveliness tokens of the fleet this session sees, kept up to date by a callback that
    only records (it never blocks, never calls Zenoh)."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._keys = keys
        self._alive: set[str] = set()
        self._sub = session.liveliness().declare_subscriber(
            f"{keys.prefix}/alive/*", self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if sample.kind == zenoh.SampleKind.PUT:
            self._alive.add(key)
        else:
            self._alive.discard(key)

    def has(self, key: str) -> bool:
        return key in set(self._alive)  # a copy: the callback may change the set meanwhile

    def discover(self) -> None:
        """Wait until the mesh is known: the plant's token and a grace, or DISCOVERY_S."""
        deadline = time.monotonic() + DISCOVERY_S
        while not self.has(self._keys.alive_plant) and time.monotonic() < deadline:
            time.sleep(_POLL_S)
        grace_end = min(deadline, time.monotonic() + GRACE_S)
        while not self.has(self._keys.alive_controller) and time.monotonic() < grace_end:
            time.sleep(_POLL_S)

    def close(self) -> None:
        self._sub.undeclare()  # type: ignore[no-untyped-call]


def claim_fleet(session: zenoh.Session, keys: Keys, session_id: int, takeover: bool) -> int | None:
    """Make sure no other controller commands the fleet before this one starts.

    Returns None when none was running, or the session of the controller that stood down.
    Raises PeerRefused when one runs and `takeover` is false, or when it refuses; NoPeer when it
    does not answer, or does not go.
    """
    tokens = _Tokens(session, keys)
    try:
        tokens.discover()
        if not tokens.has(keys.alive_controller):
            return None
        return _take_over(session, keys, session_id, takeover, tokens)
    finally:
        tokens.close()


def _take_over(
    session: zenoh.Session, keys: Keys, session_id: int, takeover: bool, tokens: _Tokens
) -> int:
    if not takeover:
        raise PeerRefused(
            f"another controller is running on fleet {keys.fleet!r} (its token "
            f"{keys.alive_controller} is up): stop it first, or start this one with --takeover"
        )
    reply = ask(
        session, keys.controller_takeover, TakeoverRequest(session_id), TakeoverReply, ASK_TIMEOUT_S
    )
    if reply is None:
        raise NoPeer(
            f"a controller holds {keys.alive_controller} but none answered on "
            f"{keys.controller_takeover} within {ASK_TIMEOUT_S:g} s (hung, or an older "
            "version): stop it by hand"
        )
    if not reply.ok:
        raise PeerRefused(f"controller {reply.session:016x} refused the takeover: {reply.reason}")
    log.info("controller %016x stands down for this one; waiting for it to go", reply.session)
    deadline = time.monotonic() + GONE_TIMEOUT_S
    while tokens.has(keys.alive_controller):
        if time.monotonic() > deadline:
            raise NoPeer(
                f"controller {reply.session:016x} agreed to stand down, but "
                f"{keys.alive_controller} is still up after {GONE_TIMEOUT_S:g} s "
                "(a third controller?)"
            )
        time.sleep(_POLL_S)
    return reply.session


class TakeoverDesk:
    """The running controller's `controller/takeover` queryable, polled every tick."""

    def __init__(
        self, session: zenoh.Session, keys: Keys, session_id: int, counters: RejectCounters
    ) -> None:
        self._key = keys.controller_takeover
        self._session_id = session_id
        self._counters = counters
        self._queryable = session.declare_queryable(self._key, zenoh.handlers.RingChannel(4))
        self._log = RateLimitedLog()
        self.successor: int | None = None  # the session this controller stood down for

    def poll(self) -> bool:
        """Answer what arrived; True once a valid request has made this controller stand down."""
        while (query := self._queryable.try_recv()) is not None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                request = decode(payload, TakeoverRequest)
            except DecodeError as exc:
                self._counters.count(exc.reason)
                self._log.warn(f"takeover request dropped: {exc}")
                refusal = TakeoverReply(False, f"request refused: {exc}"[:500], self._session_id)
                query.reply(self._key, encode(refusal), encoding=ENCODING)
                continue
            if self.successor is None:
                self.successor = request.session
                log.warning(
                    "standing down: controller %016x takes over this fleet; commanding every "
                    "robot to zero and stopping",
                    request.session,
                )
            reply = TakeoverReply(True, "", self._session_id)
            query.reply(self._key, encode(reply), encoding=ENCODING)
        return self.successor is not None
