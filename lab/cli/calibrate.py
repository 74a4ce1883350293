"""`ftc-controller calibrate`: measure this plant's settling time against gain at each fault level
and fit the coefficient table that `run --table` and `gains --table` load (docs/CALIBRATION.md).

In-process (plant physics and controller core in lockstep), no Zenoh, no wall clock.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from controller.core.laws import Law
from controller.core.table import dump_table
from ftccli.exits import EXIT_INTERNAL, fail, guard
from lab.calibration.experiment import Setup, Start
from lab.calibration.fit import FitError
from lab.calibration.plots import PlotError, plot_calibration
from lab.calibration.report import (
    calibration_plain,
    table_2,
    table_2_notes,
    versus_table_4,
)
from lab.calibration.sweep import Calibration, FitRange, Grid, Metric, calibrate
from lab.cli._calibration import (
    DEFAULT_LAW,
    FormationFile,
    GoalAhead,
    Horizon,
    Jobs,
    JsonOut,
    LawOption,
    Levels,
    PlotDir,
    SceneFile,
    Seeds,
    SettleFloor,
    check_counts,
    console,
    echo_json,
    make_setup,
    parse_gains,
    parse_levels,
    progress_bar,
)
from protocol.errors import ConfigError

app = typer.Typer()

DEFAULT_LEVELS = "0.2,0.4,0.6,0.8"
DEFAULT_GAINS = "0.5:6:0.25"
DEFAULT_SEEDS = 2  # 4 levels × 23 gains × 2 seeds in about a minute on 2 cores
DEFAULT_HORIZON_S = 20.0
DEFAULT_GOAL_AHEAD_M = 1.0


@app.command("calibrate")
@guard
def calibrate_command(
    levels: Levels = DEFAULT_LEVELS,
    gains: Annotated[
        str,
        typer.Option("--gains", help="Gains x: start:stop:step (stop included) or a,b,c."),
    ] = DEFAULT_GAINS,
    seeds: Seeds = DEFAULT_SEEDS,
    horizon: Horizon = DEFAULT_HORIZON_S,
    goal_ahead: GoalAhead = DEFAULT_GOAL_AHEAD_M,
    settle_floor: SettleFloor = None,
    metric: Annotated[
        Metric, typer.Option("--metric", help="Settling time fitted: the formation's or mean.")
    ] = Metric.FORMATION,
    fit_range: Annotated[
        FitRange,
        typer.Option("--fit-range", help="falling: only gains up to the best one; all: every."),
    ] = FitRange.FALLING,
    scene: SceneFile = None,
    formation: FormationFile = None,
    jobs: Jobs = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Write the coefficient table TOML here.")
    ] = None,
    plot: PlotDir = None,
    json_out: JsonOut = False,
    law: LawOption = DEFAULT_LAW,
    start: Annotated[
        Start,
        typer.Option(
            "--start",
            help="Where each measured leg starts: settled (a formation at rest, the fault with "
            "the goal: what a runtime fault disturbs) or scattered (the scene's poses, the "
            "paper's).",
        ),
    ] = Start.SETTLED,
) -> None:
    """Sweep gains × fault levels × seeds, fit y = a·e^(−b·x) + c per level, write the table."""
    level_values = parse_levels(levels)
    gain_values = parse_gains(gains)
    workers = check_counts(seeds, jobs)
    setup = make_setup(
        scene=scene,
        formation=formation,
        horizon_s=horizon,
        goal_ahead_m=goal_ahead,
        settle_floor_m=settle_floor,
        law=law,
        start=start,
    )
    grid = Grid(level_values, gain_values, seeds)
    with progress_bar("calibrating", json_out) as progress:
        cal = calibrate(
            setup, grid, metric=metric, fit_range=fit_range, jobs=workers, progress=progress
        )
    source = _source(cal, setup, levels, gains, scene, formation)
    toml = dump_table(cal.table(source, setup.base.law)) if cal.ok else None
    if toml is not None and out is not None:
        try:
            out.write_text(toml, encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    if json_out:
        echo_json(calibration_plain(cal, setup, toml, str(out) if out and toml else None))
    else:
        _print(cal, setup.floor_m, out if toml else None)
    if plot is not None:
        try:
            paths = plot_calibration(cal, plot)
        except PlotError as exc:
            raise ConfigError(str(exc)) from None
        if not json_out:
            typer.echo(f"figures: {', '.join(str(p) for p in paths)}")
    if not cal.ok:
        bad = next(lv for lv in cal.levels if lv.fit is None)
        raise fail(str(FitError(f"level γ = {bad.gamma:g}: {bad.error}")), EXIT_INTERNAL)


def _print(cal: Calibration, floor_m: float, out: Path | None) -> None:
    out_console = console()
    title = (
        f"Settling time vs gain on this plant ({cal.metric.value} settling time, "
        f"2 % rule, band ≥ {floor_m:g} m; {cal.grid.seeds} seed(s))"
    )
    out_console.print(table_2(cal, title))
    if cal.ok:
        out_console.print(versus_table_4(cal.table("")))
    for note in table_2_notes(cal):
        out_console.print(note)
    if out is not None:
        out_console.print(f"table written to {out}")
    elif cal.ok:
        out_console.print("table not written (use --out FILE)")


def _source(
    cal: Calibration,
    setup: Setup,
    levels: str,
    gains: str,
    scene: Path | None,
    formation: Path | None,
) -> str:
    """How the table was made, without a date, so the same inputs give the same bytes: the
    command line that makes it again (lab.cli.calibrate.source_argv reads it back), then what
    each trial is, in words."""
    argv = [
        "--law", setup.base.law.value,
        "--start", setup.start.value,
        "--levels", levels,
        "--gains", gains,
        "--seeds", str(cal.grid.seeds),
        "--horizon", f"{setup.horizon_s:g}",
        "--goal-ahead", f"{setup.goal_ahead_m:g}",
        "--settle-floor", f"{setup.floor_m:g}",
        "--metric", cal.metric.value,
        "--fit-range", cal.fit_range.value,
        *(("--scene", str(scene)) if scene else ()),
        *(("--formation", str(formation)) if formation else ()),
    ]  # fmt: skip
    fault = "with the goal of the measured leg" if setup.start is Start.SETTLED else "from t = 0"
    return (
        f"ftc-controller calibrate {shlex.join(argv)}; {len(cal.grid.gains)} gains; loe on "
        f"every robot {fault}, gain held; {cal.metric.value} settling time, 2 % rule, band "
        f">= {setup.floor_m:g} m; scene {scene or 'built-in'}; formation "
        f"{formation or 'built-in'}"
    )


SOURCE_PREFIX = "ftc-controller calibrate "


def source_argv(source: str) -> list[str]:
    """The arguments of `calibrate` that made a table, from its `source` (as `_source` writes
    it). Raises ConfigError when the source was not written by `calibrate`."""
    if not source.startswith(SOURCE_PREFIX):
        raise ConfigError(f"not a source written by ftc-controller calibrate: {source!r}")
    return shlex.split(source[len(SOURCE_PREFIX) :].split(";", 1)[0])


def setup_from_source(source: str) -> tuple[Setup, Metric]:
    """The trials' setup and the settling time fitted, as the `calibrate` that wrote `source`
    had them: what a check that a table still describes its plant runs again."""
    argv = source_argv(source)
    if len(argv) % 2:
        raise ConfigError(f"a source's options come in pairs: {argv!r}")
    opts = dict(zip(argv[::2], argv[1::2], strict=True))
    try:
        setup = make_setup(
            scene=Path(opts["--scene"]) if "--scene" in opts else None,
            formation=Path(opts["--formation"]) if "--formation" in opts else None,
            horizon_s=float(opts["--horizon"]),
            goal_ahead_m=float(opts["--goal-ahead"]),
            settle_floor_m=float(opts["--settle-floor"]),
            law=Law(opts["--law"]),
            start=Start(opts["--start"]),
        )
        return setup, Metric(opts["--metric"])
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"the source does not say how its trials ran: {exc}") from None
