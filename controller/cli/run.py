"""`ftc-controller run`: the fixed-rate controller process."""

from __future__ import annotations

import typer

from protocol.cli_options import fail, zenoh_options
from protocol.session import ZenohSettings

app = typer.Typer()


@app.command()
@zenoh_options
def run(link: ZenohSettings) -> None:
    """Run the formation controller until SIGINT/SIGTERM."""
    raise fail("ftc-controller run: not implemented yet")
