"""The shared Zenoh flags of every ftc command, as one typer decorator.

`@zenoh_options` appends `--mode`, `--connect/-e`, `--listen/-l`, `--zenoh-config`, `--cfg` and
`--fleet` to a command and hands the command a parsed `ZenohSettings` as its `link` argument, so
every command of both programs takes exactly the same flags. This module knows nothing of what the
commands do.
"""

from __future__ import annotations

import functools
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from protocol.errors import ConfigError
from protocol.ids import DEFAULT_FLEET
from protocol.messages import FaultRequest, GoalRequest
from protocol.query import BadReply, ReplyT, ask
from protocol.session import Role, ZenohSettings, open_session

R = TypeVar("R")
ZENOH_PANEL = "Zenoh"

_FLAGS: list[tuple[str, object, object]] = [
    (
        "mode",
        Annotated[
            str | None,
            typer.Option(
                "--mode",
                "-m",
                help="Zenoh session mode: peer (default), client or router.",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        None,
    ),
    (
        "connect",
        Annotated[
            list[str] | None,
            typer.Option(
                "--connect",
                "-e",
                metavar="ENDPOINT",
                help="Endpoint to connect to (repeatable).",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        None,
    ),
    (
        "listen",
        Annotated[
            list[str] | None,
            typer.Option(
                "--listen",
                "-l",
                metavar="ENDPOINT",
                help="Endpoint to listen on (repeatable).",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        None,
    ),
    (
        "zenoh_config",
        Annotated[
            Path | None,
            typer.Option(
                "--zenoh-config",
                metavar="FILE",
                help="A Zenoh JSON5 configuration file (TLS, auth, ACL, ...).",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        None,
    ),
    (
        "cfg",
        Annotated[
            list[str] | None,
            typer.Option(
                "--cfg",
                metavar="KEY:JSON5",
                help="Set one Zenoh config key, e.g. 'transport/link/tx/lease:1000' (repeatable).",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        None,
    ),
    (
        "fleet",
        Annotated[
            str,
            typer.Option(
                "--fleet",
                help="Fleet name: the second chunk of every key.",
                rich_help_panel=ZENOH_PANEL,
            ),
        ],
        DEFAULT_FLEET,
    ),
]
_FLAG_NAMES = [name for name, _, _ in _FLAGS]


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print `message` on stderr and return the Exit to raise: `raise fail("...")`."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def zenoh_options(func: Callable[..., R]) -> Callable[..., R]:
    """Give a typer command the shared Zenoh flags; it receives them as `link: ZenohSettings`."""
    signature = inspect.signature(func)
    # Resolve string annotations (`from __future__ import annotations`) here, with their
    # Annotated metadata: typer reads the help and option names from the signature we build.
    hints = typing.get_type_hints(func, include_extras=True)
    own = [
        p.replace(annotation=hints.get(p.name, p.annotation))
        for p in signature.parameters.values()
        if p.name != "link"
    ]
    added = [
        inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=hint, default=default)
        for name, hint, default in _FLAGS
    ]

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> R:
        flags = {name: kwargs.pop(name) for name in _FLAG_NAMES}
        try:
            link = ZenohSettings(
                mode=flags["mode"],
                connect=tuple(flags["connect"] or ()),
                listen=tuple(flags["listen"] or ()),
                config_file=flags["zenoh_config"],
                cfg=tuple(flags["cfg"] or ()),
                fleet=flags["fleet"],
            )
        except ConfigError as exc:
            raise fail(str(exc), 2) from None
        return func(*args, link=link, **kwargs)

    wrapper.__signature__ = signature.replace(parameters=own + added)  # type: ignore[attr-defined]
    return wrapper


# Exit codes shared by every command that talks to a running program.
EXIT_FAILED = 1  # a local failure (bad file, cannot open the session)
EXIT_REFUSED = 2  # bad arguments, or the peer refused the request (its reason is printed)
EXIT_NO_ANSWER = 3  # nobody answered: not running, not reachable, or its ACL refused us


def ask_or_exit(
    link: ZenohSettings,
    key: str,
    request: FaultRequest | GoalRequest,
    reply_type: type[ReplyT],
    what: str,
    timeout_s: float = 2.0,
) -> ReplyT:
    """Send one request to a running program and return its reply; a refusal (`ok = false`) is
    the caller's business. Exits 3 when nobody answers, 1 for a bad configuration or reply."""
    try:
        with open_session(link, Role.CONNECTOR) as session:
            reply = ask(session, key, request, reply_type, timeout_s)
    except (ConfigError, BadReply) as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    if reply is None:
        raise fail(
            f"no {what} answered on {key} within {timeout_s:g} s "
            "(not running, unreachable, or access denied)",
            EXIT_NO_ANSWER,
        )
    return reply
