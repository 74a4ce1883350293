"""The `ftc-plant` command line: one module per command, composed here."""

from __future__ import annotations

import typer

from ftccli.exits import main as run_app
from plant.cli import fault, run

app = typer.Typer(
    name="ftc-plant",
    help="Simulated differential-drive robots for ftc, with runtime fault injection.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(run.app)
app.add_typer(fault.app, name="fault", help="Inject, list and clear faults in a running plant.")


def main() -> None:
    run_app(app)
