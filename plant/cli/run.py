"""`ftc-plant run`: simulate the robots and serve them over Zenoh."""

from __future__ import annotations

import typer

from protocol.cli_options import fail, zenoh_options
from protocol.session import ZenohSettings

app = typer.Typer()


@app.command()
@zenoh_options
def run(link: ZenohSettings) -> None:
    """Run the simulated robots until SIGINT/SIGTERM."""
    raise fail("ftc-plant run: not implemented yet")
