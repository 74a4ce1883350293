"""The exit codes of every ftc command, and the one place that turns an error into one.

    0  done (also after SIGINT, SIGTERM or SIGHUP: an orderly stop)
    1  internal error: a bug, or something unforeseen (one line; FTC_TRACEBACK=1 shows the
       traceback)
    2  bad arguments or a bad file; or a peer refused (another controller runs, a request was
       refused), with the reason
    3  no peer answered: not running, unreachable, or its access control refused us
    4  `ftc-controller replay` only: the core's output differs from the recording

Every failure prints one line on stderr, `error: ...`, and exits with its code: commands raise
`ConfigError` (bad arguments, bad files), `PeerRefused` or `NoPeer` (all in protocol.errors),
or call `fail`; `guard` maps them and everything else. This module knows nothing of what the
commands do.
"""

from __future__ import annotations

import functools
import logging
import os
import sys
from collections.abc import Callable
from typing import Any, NoReturn, TypeVar

import typer
from typer.exceptions import TyperException

from protocol.errors import ConfigError, FtcError, NoPeer, PeerRefused
from protocol.session import close_abandoned

__all__ = ["NoPeer", "PeerRefused", "describe", "end", "exit_code", "fail", "guard"]
R = TypeVar("R")

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2  # bad arguments or files
EXIT_REFUSED = 2  # a peer refused; the same code as bad arguments: the request cannot be done
EXIT_NO_PEER = 3
EXIT_DIFFERS = 4
TRACEBACK_ENV = "FTC_TRACEBACK"


def fail(message: str, code: int = EXIT_INTERNAL) -> typer.Exit:
    """Print `error: message` on stderr and return the Exit to raise: `raise fail("...", 2)`."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def exit_code(exc: BaseException) -> int:
    """The exit code documented for an error."""
    if isinstance(exc, ConfigError | PeerRefused):
        return EXIT_USAGE
    if isinstance(exc, NoPeer):
        return EXIT_NO_PEER
    return EXIT_INTERNAL


def describe(exc: BaseException) -> str:
    """The one line printed for an error."""
    if isinstance(exc, FtcError):
        return str(exc)
    if isinstance(exc, RecursionError):  # e.g. a structure nested too deep for the stack
        return "internal error: nesting too deep (RecursionError)"
    return f"internal error: {type(exc).__name__}: {exc} (set {TRACEBACK_ENV}=1 for the traceback)"


def guard(func: Callable[..., R]) -> Callable[..., R]:
    """Run a typer command so that every error ends as one line and its documented exit code.

    typer's own exits (`typer.Exit`, usage errors: code 2) pass through unchanged.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> R:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort, TyperException):
            raise  # typer's own exits and usage errors (exit 2)
        except Exception as exc:
            if os.environ.get(TRACEBACK_ENV) and not isinstance(exc, FtcError):
                raise
            raise fail(describe(exc), exit_code(exc)) from None

    return wrapper


def main(app: typer.Typer) -> None:
    """Run a program's typer app so that usage errors, too, are one line (typer draws a box):
    `error: <what is wrong> (<program> <command> --help)`, exit 2. Never returns."""
    try:
        code = app(standalone_mode=False)
        end(code if isinstance(code, int) else EXIT_OK)
    except TyperException as exc:  # a usage error: unknown option, value out of range, ...
        formatter = getattr(exc, "format_message", None)
        message = formatter() if callable(formatter) else str(exc)
        ctx = getattr(exc, "ctx", None)
        hint = f" (see {ctx.command_path} --help)" if ctx is not None else ""
        if message:  # empty: no arguments at all, and the help was shown instead
            typer.echo(f"error: {message}{hint}", err=True)
        end(getattr(exc, "exit_code", EXIT_USAGE))
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        end(EXIT_INTERNAL)
    except Exception as exc:  # escaped every guard: still one line
        if os.environ.get(TRACEBACK_ENV):
            raise
        typer.echo(f"error: {describe(exc)}", err=True)
        end(exit_code(exc))


def end(code: int) -> NoReturn:
    """Exit with `code`. When a Zenoh session's close was given up (protocol.session.closing:
    it still runs on its thread), without the interpreter's own shutdown, which could wait on
    Zenoh: the output flushed, then `os._exit`."""
    if close_abandoned():
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    raise SystemExit(code) from None
