"""The one shape of `ftc-plant run` and `ftc-controller run`: check everything, open the
session, serve until a signal, stop in order, close the session, exit 0.

- Signals: SIGINT, SIGTERM and SIGHUP only set a stop event (`StopSignals`); the loop sees it
  within its slice (50 ms at most) and returns, so the program stops in order: the controller
  commands every robot to zero, the recording is flushed and closed, the node's declarations go
  (the liveliness token first), then the session closes, and the program exits 0.
- Logging: one format on stderr for both programs, `TIME NAME: message` (`configure_logging`).
- Errors: everything checked before the session opens raises ConfigError (exit 2, see
  `ftccli.exits`); the session's close never turns Zenoh's close timeout into a failure, nor
  holds the program up for more than 3 s (`protocol.session.closing`, `ftccli.exits.end`).

This module knows nothing of what the programs do: `serve` runs the body it is given.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType, TracebackType

import zenoh

from protocol.session import Role, ZenohSettings, closing, open_session

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
LOG_FORMAT = "%(asctime)s %(name)s: %(message)s"


def configure_logging() -> None:
    """INFO and above on stderr, one format for both programs. Idempotent."""
    logging.basicConfig(level=logging.INFO, format=LOG_FORMAT, stream=sys.stderr)


class StopSignals:
    """While entered, SIGINT, SIGTERM and SIGHUP set `stop` instead of ending the process.

    The handler only sets an event (it runs between two bytecodes of the main thread, so it must
    not do anything else); the previous handlers come back on exit.
    """

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.received: list[int] = []
        self._previous: dict[int, object] = {}

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.received.append(signum)
        self.stop.set()

    def __enter__(self) -> StopSignals:
        for signum in STOP_SIGNALS:
            self._previous[signum] = signal.signal(signum, self._on_signal)
        return self

    def __exit__(
        self,
        _type: type[BaseException] | None,
        _exc: BaseException | None,
        _tb: TracebackType | None,
    ) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]

    @property
    def reason(self) -> str:
        """What stopped the run, for the last log line."""
        if not self.received:
            return "the end of the run"
        return signal.Signals(self.received[0]).name


Body = Callable[[zenoh.Session, threading.Event], None]


def serve(program: str, link: ZenohSettings, role: Role, body: Body) -> str:
    """Open the session, run `body(session, stop)`, close the session; returns what stopped it.

    `body` returns when `stop` is set (a signal) or when its own end comes (e.g. `--duration`),
    after it has stopped in order whatever it started. Raises ConfigError when the session
    cannot open (exit 2).
    """
    with StopSignals() as signals:
        session = open_session(link, role)
        with closing(session, program):
            body(session, signals.stop)
        return signals.reason
