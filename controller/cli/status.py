"""`ftc-controller status`: the controller's live status, as a table or JSON."""

from __future__ import annotations

import threading
import time
from typing import Annotated

import typer
import zenoh
from rich.console import Console
from rich.live import Live

from controller.cli._output import as_json, print_status, status_view
from ftccli.exits import NoPeer, guard
from ftccli.run import StopSignals
from ftccli.zenoh_flags import zenoh_options
from protocol.codec import decode
from protocol.errors import ConfigError, DecodeError
from protocol.messages import Status
from protocol.session import Role, ZenohSettings, closing, open_session

app = typer.Typer()
WAIT_S = 2.0


def _next_status(
    sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]],
    wait_s: float,
    stop: threading.Event | None = None,
) -> Status | None:
    """The next readable Status within `wait_s`; None if none came, or once `stop` is set."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not (stop is not None and stop.is_set()):
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.01)
            continue
        try:
            return decode(sample.payload.to_bytes(), Status)
        except DecodeError:
            continue  # not a status we can read; keep waiting for one
    return None


@app.command()
@guard
@zenoh_options
def status(
    json_out: Annotated[bool, typer.Option("--json", help="Print Status as JSON.")] = False,
    once: Annotated[bool, typer.Option("--once", help="Print one status and exit.")] = False,
    watch: Annotated[bool, typer.Option("--watch", help="Keep updating until Ctrl-C.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Show the controller's per-robot modes, estimates and gains, and its loop statistics."""
    if once and watch:
        raise ConfigError("--once and --watch exclude each other")
    key = link.keys.controller_status
    with closing(open_session(link, Role.CONNECTOR), "ftc-controller status") as session:
        sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(1))
        first = _next_status(sub, WAIT_S)
        if first is None:
            raise NoPeer(
                f"no controller status on {key} within {WAIT_S:g} s "
                "(not running, unreachable, or access denied)"
            )
        if watch:
            _watch(sub, first, json_out)
        elif json_out:
            typer.echo(as_json(first))
        else:
            print_status(first)


def _watch(
    sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], first: Status, json_out: bool
) -> None:
    """Until SIGINT, SIGTERM or SIGHUP (then exit 0, the session closed), as `run` stops: by
    its own handlers, not Python's KeyboardInterrupt, which a shell that starts the watch in
    the background without job control would have switched off (SIGINT ignored, inherited)."""
    with StopSignals() as signals:
        stop = signals.stop
        if json_out:
            current: Status | None = first
            while current is not None:
                typer.echo(as_json(current))
                current = _next_status(sub, WAIT_S, stop)
        else:
            with Live(status_view(first), console=Console(), refresh_per_second=10) as live:
                while (current := _next_status(sub, WAIT_S, stop)) is not None:
                    live.update(status_view(current))
        if not stop.is_set():
            raise NoPeer("the controller stopped publishing status")
