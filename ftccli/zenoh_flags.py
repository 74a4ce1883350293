"""The shared Zenoh flags of every ftc command, as one typer decorator.

`@zenoh_options` appends `--mode`, `--connect/-e`, `--listen/-l`, `--zenoh-config`, `--cfg` and
`--fleet` to a command and hands the command a parsed `ZenohSettings` as its `link` argument, so
every command of both programs takes exactly the same flags; a bad flag exits 2 with the reason.
This module knows nothing of what the commands do.
"""

from __future__ import annotations

import functools
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from ftccli.exits import EXIT_USAGE, fail
from protocol.errors import ConfigError
from protocol.ids import DEFAULT_FLEET
from protocol.session import ZenohSettings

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
            raise fail(str(exc), EXIT_USAGE) from None
        return func(*args, link=link, **kwargs)

    wrapper.__signature__ = signature.replace(parameters=own + added)  # type: ignore[attr-defined]
    return wrapper
