"""`ftc-controller gains`: the offline gain calculator (paper §9.4 and §13). No Zenoh."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from controller.cli._options import LawOption, TableOption
from controller.core.config import CoreConfig
from controller.core.gains import resolve_gain
from controller.core.table import OutOfRangePolicy
from controller.files import choose_table
from ftccli.exits import guard
from ftccli.numbers import bounded
from protocol.codec import plain
from protocol.messages.goal import MAX_TARGET_SETTLING_S

app = typer.Typer()
_DEFAULTS = CoreConfig()
MAX_GAIN = 1.0e6  # as CoreConfig allows


@app.command()
@guard
def gains(
    gamma: Annotated[float, typer.Option("--gamma", help="Estimated loss γ̂ in [0, 1].")],
    target: Annotated[
        float, typer.Option("--target", help="Target settling time y_target, s.")
    ] = _DEFAULTS.target_settling_s,
    table: TableOption = None,
    law: LawOption = _DEFAULTS.law,
    policy: Annotated[
        OutOfRangePolicy, typer.Option("--policy", help="Outside the table's levels.")
    ] = _DEFAULTS.out_of_range,
    x_nom: Annotated[float, typer.Option("--x-nom", help="Nominal gain.")] = _DEFAULTS.x_nom,
    x_max: Annotated[float, typer.Option("--x-max", help="Largest gain.")] = _DEFAULTS.x_max,
    tier: Annotated[
        int,
        typer.Option(
            "--tier",
            min=0,
            help="The robot's formation tier (0: the leader; 1: its followers; ...): a table "
            "with per-tier curves answers for that tier.",
        ),
    ] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Interpolate (a, b, c) for γ̂ and solve for the gain that meets the target settling time."""
    bounded("--gamma", gamma, 0.0, 1.0)
    bounded("--target", target, 0.0, MAX_TARGET_SETTLING_S, open_lo=True)
    bounded("--x-nom", x_nom, 0.0, MAX_GAIN, open_lo=True)
    bounded("--x-max", x_max, x_nom, MAX_GAIN)
    coefficients = choose_table(table, law)
    result = resolve_gain(
        coefficients,
        gamma,
        target,
        x_nom,
        x_max,
        policy,
        plateau_eps_s=_DEFAULTS.plateau_eps_s,
        tier=tier,
    )
    if json_out:
        fields = plain(result)
        assert isinstance(fields, dict)
        # JSON has no NaN: an infeasible target's raw gain is reported as null.
        finite = {k: None if isinstance(v, float) and v != v else v for k, v in fields.items()}
        typer.echo(json.dumps(finite))
    else:
        typer.echo(result.describe())
