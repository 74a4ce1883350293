"""`ftc-controller study loss | compensation`: the paper's Table 5 on this plant, and settling time
with the `table` strategy against `off` when a fault appears at runtime (docs/CALIBRATION.md).

In-process (plant physics and controller core in lockstep), no Zenoh, no wall clock.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from controller.core.config import CoreConfig, Law
from controller.core.table import builtin_table
from controller.files import choose_table, load_table
from ftccli.exits import guard
from ftccli.numbers import bounded
from lab.calibration.plots import PlotError, plot_compensation, plot_loss
from lab.calibration.report import (
    compensation_plain,
    compensation_table,
    loss_plain,
    table_5,
)
from lab.calibration.studies import LOSS_LEVELS, Arm, compensation_study, loss_study
from lab.cli._calibration import (
    DEFAULT_LAW,
    FormationFile,
    GoalAhead,
    Horizon,
    Jobs,
    JsonOut,
    LawOption,
    PlotDir,
    SceneFile,
    Seeds,
    SettleFloor,
    check_counts,
    console,
    echo_json,
    make_setup,
    parse_levels,
    progress_bar,
)
from protocol.errors import ConfigError
from protocol.messages import Strategy
from protocol.messages.goal import MAX_TARGET_SETTLING_S

app = typer.Typer(
    name="study",
    help="The paper's studies on this plant (in-process, no Zenoh).",
    no_args_is_help=True,
    add_completion=False,
)
_DEFAULTS = CoreConfig()


@app.command()
@guard
def loss(
    levels: Annotated[
        str, typer.Option("--levels", help="Actuation losses, comma-separated.")
    ] = ",".join(f"{g:g}" for g in LOSS_LEVELS),
    gain: Annotated[
        float, typer.Option("--gain", help="The gain x held for every run.")
    ] = _DEFAULTS.x_nom,
    seeds: Seeds = 3,
    horizon: Horizon = 30.0,  # at 0.8 the leader (0.5 m/s cap, gain 1) needs about 21 s
    goal_ahead: GoalAhead = 1.0,
    settle_floor: SettleFloor = None,
    scene: SceneFile = None,
    formation: FormationFile = None,
    jobs: Jobs = None,
    plot: PlotDir = None,
    json_out: JsonOut = False,
    law: LawOption = DEFAULT_LAW,
) -> None:
    """Table 5: every robot's settling time against actuation loss, at the nominal gain."""
    values = parse_levels(levels)
    workers = check_counts(seeds, jobs)
    setup = make_setup(
        scene=scene,
        formation=formation,
        horizon_s=horizon,
        goal_ahead_m=goal_ahead,
        settle_floor_m=settle_floor,
        law=law,
    )
    bounded("--gain", gain, 1e-3, 1e3)
    with progress_bar("loss study", json_out) as progress:
        rows = loss_study(setup, values, seeds, gain=gain, jobs=workers, progress=progress)
    if json_out:
        echo_json(loss_plain(rows, setup, gain))
    else:
        title = (
            f"Settling time (s) against actuation loss at gain {gain:g}, median of {seeds} "
            f"seed(s), NaN: never within {horizon:g} s; beside the paper's Table 5"
        )
        console().print(table_5(rows, title))
        for row in rows:
            if row.failed_runs or row.stale_runs:
                typer.echo(
                    f"warning: loss {row.gamma:g}: {row.failed_runs} run(s) with a robot "
                    f"FAILED, {row.stale_runs} STALE"
                )
    _plot(lambda d: plot_loss(rows, d), plot, json_out)


@app.command()
@guard
def compensation(
    levels: Annotated[
        str, typer.Option("--levels", help="Fault levels γ, comma-separated.")
    ] = "0.2,0.4,0.6,0.8",
    table: Annotated[
        Path | None,
        typer.Option("--table", help="A calibrated table TOML, compared as well (its law)."),
    ] = None,
    laws: Annotated[
        str, typer.Option("--laws", help="Control laws compared, comma-separated.")
    ] = "tracking,paper",
    robots: Annotated[
        str, typer.Option("--robots", help="Robots given the fault: 'all' or a,b,c.")
    ] = "all",
    target: Annotated[
        float, typer.Option("--target", help="Target settling time y_target, s.")
    ] = _DEFAULTS.target_settling_s,
    x_max: Annotated[
        float, typer.Option("--x-max", help="Largest gain compensation may use.")
    ] = _DEFAULTS.x_max,
    seeds: Seeds = 2,
    horizon: Horizon = 20.0,
    goal_ahead: GoalAhead = 1.0,
    settle_floor: SettleFloor = None,
    scene: SceneFile = None,
    formation: FormationFile = None,
    jobs: Jobs = None,
    plot: PlotDir = None,
    json_out: JsonOut = False,
) -> None:
    """Fault at runtime on a settled formation: settling time with each strategy and law."""
    values = parse_levels(levels)
    law_list = _laws(laws)
    workers = check_counts(seeds, jobs)
    bounded("--target", target, 0.0, MAX_TARGET_SETTLING_S, open_lo=True)
    bounded("--x-max", x_max, _DEFAULTS.x_nom, 1.0e6)
    base = dataclasses.replace(_DEFAULTS, target_settling_s=target, x_max=x_max)
    setup = make_setup(
        scene=scene,
        formation=formation,
        horizon_s=horizon,
        goal_ahead_m=goal_ahead,
        settle_floor_m=settle_floor,
        base=base,
    )
    faulty = _robots(robots, setup.formation.robots)
    extra = load_table(table) if table is not None else None
    if extra is not None and not any(extra.fits(law) for law in law_list):
        assert extra.law is not None
        raise ConfigError(
            f"--table {table}: calibrated with the {extra.law.value} law, which --laws "
            f"({laws}) does not compare"
        )
    arms = []
    for law in law_list:
        shipped = choose_table(None, law)
        arms += [
            Arm("off", Strategy.OFF, shipped, law),
            Arm("inverse", Strategy.INVERSE, shipped, law),
            Arm("table (shipped)", Strategy.TABLE, shipped, law),
            Arm("table (Table 4)", Strategy.TABLE, builtin_table(), law),
        ]
        if extra is not None and extra.fits(law):
            arms.append(Arm(f"table ({table})", Strategy.TABLE, extra, law))
    for arm in arms:
        if arm.strategy is Strategy.TABLE:
            refusal = arm.table.refusal(arm.law_of(setup), target)
            if refusal is not None:
                raise ConfigError(f"{arm.name}: {refusal}")
    with progress_bar("compensation study", json_out) as progress:
        cells = compensation_study(
            setup, values, arms, seeds, faulty=faulty, jobs=workers, progress=progress
        )
    if json_out:
        echo_json(compensation_plain(cells, setup, faulty))
    else:
        title = (
            f"Settling time (s) after a loe fault on {', '.join(faulty)} and a new goal, "
            f"median of {seeds} seed(s); y_target {target:g} s, x_max {x_max:g}"
        )
        console().print(compensation_table(cells, title))
    _plot(lambda d: plot_compensation(cells, d), plot, json_out)


def _laws(text: str) -> tuple[Law, ...]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    known = ", ".join(x.value for x in Law)
    try:
        chosen = tuple(Law(n) for n in names)
    except ValueError:
        raise ConfigError(f"--laws: each of {known}, got {text!r}") from None
    if not chosen or len(set(chosen)) != len(chosen):
        raise ConfigError(f"--laws: one or more of {known}, each once, got {text!r}")
    return chosen


def _robots(text: str, known: tuple[str, ...]) -> tuple[str, ...]:
    if text.strip() == "all":
        return known
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        raise ConfigError(
            f"--robots: unknown robot(s) {', '.join(unknown) or '(none given)'} "
            f"(known: {', '.join(known)})"
        )
    return tuple(r for r in known if r in names)


def _plot(draw: Callable[[Path], list[Path]], plot: Path | None, json_out: bool) -> None:
    if plot is None:
        return
    try:
        paths = draw(plot)
    except PlotError as exc:
        raise ConfigError(str(exc)) from None
    if not json_out:
        typer.echo(f"figures: {', '.join(str(p) for p in paths)}")
