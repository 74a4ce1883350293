"""Whether the optional `viz` extra is installed, asked without importing the rest of the view.

The commands call `require` before importing `controller.viz.channels`, so a missing extra is
one clear line rather than an ImportError traceback. Knows nothing of what the view shows.
"""

from __future__ import annotations

import importlib

from protocol.errors import FtcError

INSTALL_HINT = "pip install 'ftc-formation[viz]'"


class ExtraMissing(FtcError):
    """A module of an optional extra is not installed."""


def require(command: str, *modules: str) -> None:
    """Import each of `modules` (default: foxglove); raise ExtraMissing naming the first that
    is missing and how to install it."""
    for name in modules or ("foxglove",):
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise ExtraMissing(
                f"`ftc-controller {command}` needs the optional viz extra ({exc.name or name} "
                f"is not installed): {INSTALL_HINT}"
            ) from None
