"""`ftc-controller calibrate` and `ftc-controller study`: the lab's commands (lab.cli), which run
the simulator in-process. They are loaded only when one of them runs, so that every other
command of ftc-controller starts without the plant or pymunk, and the controller ships without
the simulator. Arguments, `--help` included, pass through to the lab's command unchanged.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer()
_PASS_THROUGH = {"allow_extra_args": True, "ignore_unknown_options": True}


def _delegate(module: str, name: str, ctx: typer.Context) -> None:
    # The one import from the layer above the controller: lazily, and only here (the layering
    # contract in pyproject.toml names this module as its only exception).
    sub = importlib.import_module(module).app
    command = typer.main.get_command(sub)
    command.main(args=list(ctx.args), prog_name=f"ftc-controller {name}", standalone_mode=True)


@app.command("calibrate", context_settings=_PASS_THROUGH, add_help_option=False)
def calibrate(ctx: typer.Context) -> None:
    """Measure this plant's settling time against gain and fit the coefficient table."""
    _delegate("lab.cli.calibrate", "calibrate", ctx)


@app.command("study", context_settings=_PASS_THROUGH, add_help_option=False)
def study(ctx: typer.Context) -> None:
    """The paper's studies on this plant: `loss` (Table 5) and `compensation` (table vs off)."""
    _delegate("lab.cli.study", "study", ctx)
