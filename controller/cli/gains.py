"""`ftc-controller gains`: the offline gain calculator (paper §9.4 and §13). No Zenoh."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from controller.core.config import CoreConfig
from controller.core.gains import resolve_gain
from controller.core.table import OutOfRangePolicy, builtin_table
from controller.files import load_table
from protocol.cli_options import EXIT_FAILED, EXIT_REFUSED, fail
from protocol.codec import plain
from protocol.errors import ConfigError

app = typer.Typer()
_DEFAULTS = CoreConfig()


@app.command()
def gains(
    gamma: Annotated[float, typer.Option("--gamma", help="Estimated loss γ̂ in [0, 1].")],
    target: Annotated[
        float, typer.Option("--target", help="Target settling time y_target, s.")
    ] = _DEFAULTS.target_settling_s,
    table: Annotated[
        Path | None, typer.Option("--table", help="Coefficient table TOML (default: Table 4).")
    ] = None,
    policy: Annotated[
        OutOfRangePolicy, typer.Option("--policy", help="Outside the table's levels.")
    ] = _DEFAULTS.out_of_range,
    x_nom: Annotated[float, typer.Option("--x-nom", help="Nominal gain.")] = _DEFAULTS.x_nom,
    x_max: Annotated[float, typer.Option("--x-max", help="Largest gain.")] = _DEFAULTS.x_max,
    json_out: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Interpolate (a, b, c) for γ̂ and solve for the gain that meets the target settling time."""
    if not 0.0 <= gamma <= 1.0:
        raise fail(f"--gamma must be in [0, 1], got {gamma:g}", EXIT_REFUSED)
    if not target > 0.0:
        raise fail(f"--target must be > 0 s, got {target:g}", EXIT_REFUSED)
    if not 0.0 < x_nom <= x_max:
        raise fail(f"need 0 < --x-nom <= --x-max, got {x_nom:g} and {x_max:g}", EXIT_REFUSED)
    try:
        coefficients = load_table(table) if table else builtin_table()
    except ConfigError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    result = resolve_gain(
        coefficients,
        gamma,
        target,
        x_nom,
        x_max,
        policy,
        plateau_eps_s=_DEFAULTS.plateau_eps_s,
    )
    if json_out:
        fields = plain(result)
        assert isinstance(fields, dict)
        # JSON has no NaN: an infeasible target's raw gain is reported as null.
        finite = {k: None if isinstance(v, float) and v != v else v for k, v in fields.items()}
        typer.echo(json.dumps(finite))
    else:
        typer.echo(result.describe())
