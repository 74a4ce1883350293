"""The `ftc-controller` command line: one module per command, composed here."""

from __future__ import annotations

import typer

from controller.cli import export, gains, goal, lab, replay, reset, run, status, view
from ftccli.exits import main as run_app

app = typer.Typer(
    name="ftc-controller",
    help="Fault-tolerant leader-follower formation controller for differential-drive robots.",
    no_args_is_help=True,
    add_completion=False,
)
for module in (run, goal, reset, status, gains, replay, export, view, lab):
    app.add_typer(module.app)


def main() -> None:
    run_app(app)
