"""`ftc-plant fault set|clear|list`: talk to a running plant's fault queryable."""

from __future__ import annotations

import typer

from protocol.cli_options import fail, zenoh_options
from protocol.session import ZenohSettings

app = typer.Typer(no_args_is_help=True)


@app.command("set")
@zenoh_options
def set_(link: ZenohSettings) -> None:
    """Inject a fault into one robot."""
    raise fail("ftc-plant fault set: not implemented yet")


@app.command("clear")
@zenoh_options
def clear(link: ZenohSettings) -> None:
    """Clear the faults of one robot, or of all."""
    raise fail("ftc-plant fault clear: not implemented yet")


@app.command("list")
@zenoh_options
def list_(link: ZenohSettings) -> None:
    """List the faults the plant holds."""
    raise fail("ftc-plant fault list: not implemented yet")
