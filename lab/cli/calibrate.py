"""`ftc-controller calibrate`: measure this plant's settling time against gain at each fault level
and fit the coefficient table that `run --table` and `gains --table` load (docs/CALIBRATION.md).

In-process (plant physics and controller core in lockstep), no Zenoh, no wall clock.
"""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path
from typing import Annotated

import typer

from controller.core.config import CoreConfig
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
from lab.calibration.sweep import Calibration, FitRange, Grid, Metric, calibrate, tiered_table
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
    parse_gains,
    parse_levels,
    progress_bar,
)
from protocol.errors import ConfigError

app = typer.Typer()

DEFAULT_LEVELS = "0.2,0.4,0.6,0.8"
# Per tier, γ = 0 too: the healthy robot's time, what a fault's delay is counted from
# (controller.core.promise); nothing is compensated there, so that level is flat.
DEFAULT_TIER_LEVELS = "0,0.2,0.4,0.6,0.8"
DEFAULT_GAINS = "0.5:6:0.25"
DEFAULT_TIER_GAINS = "1:6:0.25"  # per-tier trials compensate at runtime: never below x_nom
DEFAULT_SEEDS = 2  # 4 levels × 23 gains × 2 seeds in about a minute on 2 cores
DEFAULT_HORIZON_S = 20.0
DEFAULT_GOAL_AHEAD_M = 1.0


@app.command("calibrate")
@guard
def calibrate_command(
    levels: Annotated[
        str | None,
        typer.Option(
            "--levels",
            help=f"Fault levels γ, comma-separated, each in [0, 1] (default {DEFAULT_LEVELS}; "
            f"{DEFAULT_TIER_LEVELS} with --per-tier).",
        ),
    ] = None,
    gains: Annotated[
        str | None,
        typer.Option(
            "--gains",
            help=f"Gains x: start:stop:step (stop included) or a,b,c (default {DEFAULT_GAINS}; "
            f"{DEFAULT_TIER_GAINS} with --per-tier).",
        ),
    ] = None,
    seeds: Seeds = DEFAULT_SEEDS,
    horizon: Horizon = DEFAULT_HORIZON_S,
    goal_ahead: GoalAhead = DEFAULT_GOAL_AHEAD_M,
    settle_floor: SettleFloor = None,
    metric: Annotated[
        Metric | None,
        typer.Option(
            "--metric",
            help="Settling time fitted: the formation's (default), the mean, or arrival (the "
            "time to come to rest in the final place; the only one of --per-tier).",
        ),
    ] = None,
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
    per_tier: Annotated[
        bool,
        typer.Option(
            "--per-tier",
            help="One curve family per formation tier: the fault on one robot of the tier "
            "alone, compensated at runtime with the gain held, its arrival fitted (what the "
            "controller's promise speaks of; docs/CALIBRATION.md).",
        ),
    ] = False,
) -> None:
    """Sweep gains × fault levels × seeds, fit y = a·e^(−b·x) + c per level, write the table."""
    levels = levels or (DEFAULT_TIER_LEVELS if per_tier else DEFAULT_LEVELS)
    level_values = parse_levels(levels)
    gains = gains or (DEFAULT_TIER_GAINS if per_tier else DEFAULT_GAINS)
    gain_values = parse_gains(gains)
    workers = check_counts(seeds, jobs)
    if per_tier and metric not in (None, Metric.ARRIVAL):
        raise ConfigError(f"--per-tier fits each robot's arrival, not --metric {metric.value}")
    chosen = metric or (Metric.ARRIVAL if per_tier else Metric.FORMATION)
    x_nom = CoreConfig().x_nom
    if per_tier and min(gain_values) < x_nom:
        raise ConfigError(
            f"--gains: {min(gain_values):g} is below x_nom {x_nom:g}, and --per-tier trials "
            "compensate at runtime, which never lowers a gain below x_nom"
        )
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
    setups: dict[int | None, Setup] = tier_setups(setup) if per_tier else {None: setup}
    cals: dict[int | None, Calibration] = {}
    for tier, each in setups.items():
        label = "calibrating" if tier is None else f"calibrating tier {tier} ({each.robot})"
        with progress_bar(label, json_out) as progress:
            cals[tier] = calibrate(
                each, grid, metric=chosen, fit_range=fit_range, jobs=workers, progress=progress
            )
    ok = all(cal.ok for cal in cals.values())
    first = next(iter(cals.values()))
    source = _source(first, setups, levels, gains, scene, formation)
    toml = None
    if ok:
        law_used = setup.base.law
        tiered = [(t, c) for t, c in cals.items() if t is not None]
        table = (
            tiered_table(tiered, source, law_used) if per_tier else first.table(source, law_used)
        )
        toml = dump_table(table)
    if toml is not None and out is not None:
        try:
            out.write_text(toml, encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"--out {out}: cannot write: {exc.strerror or exc}") from None
    written = str(out) if out and toml else None
    if json_out:
        if per_tier:
            echo_json(
                {
                    "per_tier": [
                        {"tier": t, "robot": setups[t].robot, **calibration_plain(c, setups[t])}
                        for t, c in cals.items()
                    ],
                    "ok": ok,
                    "table_toml": toml,
                    "out": written,
                }
            )
        else:
            echo_json(calibration_plain(first, setup, toml, written))
    else:
        for tier, cal in cals.items():
            _print(cal, setup.floor_m, tier, setups[tier].robot)
        _print_written(ok, out if toml else None)
    if plot is not None:
        try:
            paths = [
                p
                for tier, cal in cals.items()
                for p in plot_calibration(cal, plot if tier is None else plot / f"tier{tier}")
            ]
        except PlotError as exc:
            raise ConfigError(str(exc)) from None
        if not json_out:
            typer.echo(f"figures: {', '.join(str(p) for p in paths)}")
    for tier, cal in cals.items():
        if not cal.ok:
            bad = next(lv for lv in cal.levels if lv.fit is None)
            where = "" if tier is None else f"tier {tier}, "
            raise fail(str(FitError(f"{where}level γ = {bad.gamma:g}: {bad.error}")), EXIT_INTERNAL)


def tier_setups(setup: Setup) -> dict[int | None, Setup]:
    """Per formation tier (0: the root), the setup of its per-robot trials: the first robot of
    the tier in formation order stands for it (the tiers' robots differ only by the side their
    place is on)."""
    formation = setup.formation
    out: dict[int | None, Setup] = {}
    for robot in formation.robots:
        tier = len(formation.ancestors(robot))
        if tier not in out:
            out[tier] = dataclasses.replace(setup, robot=robot)
    return dict(sorted(out.items(), key=lambda item: item[0] or 0))


def _print(cal: Calibration, floor_m: float, tier: int | None, robot: str | None) -> None:
    out_console = console()
    whose = "" if tier is None else f"tier {tier}, {robot} faulty alone: "
    title = (
        f"Settling time vs gain on this plant ({whose}{cal.metric.value} settling time, "
        f"2 % rule, band ≥ {floor_m:g} m; {cal.grid.seeds} seed(s))"
    )
    out_console.print(table_2(cal, title))
    if cal.ok:
        out_console.print(versus_table_4(cal.table("")))
    for note in table_2_notes(cal):
        out_console.print(note)


def _print_written(ok: bool, out: Path | None) -> None:
    if out is not None:
        console().print(f"table written to {out}")
    elif ok:
        console().print("table not written (use --out FILE)")


def _source(
    cal: Calibration,
    setups: dict[int | None, Setup],
    levels: str,
    gains: str,
    scene: Path | None,
    formation: Path | None,
) -> str:
    """How the table was made, without a date, so the same inputs give the same bytes: the
    command line that makes it again (lab.cli.calibrate.source_argv reads it back), then what
    each trial is, in words."""
    setup = next(iter(setups.values()))
    per_tier = setup.robot is not None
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
        *(("--per-tier",) if per_tier else ()),
    ]  # fmt: skip
    fault = "with the goal of the measured leg" if setup.start is Start.SETTLED else "from t = 0"
    if per_tier:
        robots = ", ".join(f"tier {t}: {s.robot}" for t, s in setups.items())
        who = (
            f"loe on one robot of each tier alone ({robots}) {fault}, compensated at runtime "
            "with the gain held; its"
        )
    else:
        who = f"loe on every robot {fault}, gain held;"
    return (
        f"ftc-controller calibrate {shlex.join(argv)}; {len(cal.grid.gains)} gains; {who} "
        f"{cal.metric.value} settling time, 2 % rule, band >= {setup.floor_m:g} m; scene "
        f"{scene or 'built-in'}; formation {formation or 'built-in'}"
    )


SOURCE_PREFIX = "ftc-controller calibrate "


def source_argv(source: str) -> list[str]:
    """The arguments of `calibrate` that made a table, from its `source` (as `_source` writes
    it). Raises ConfigError when the source was not written by `calibrate`."""
    if not source.startswith(SOURCE_PREFIX):
        raise ConfigError(f"not a source written by ftc-controller calibrate: {source!r}")
    return shlex.split(source[len(SOURCE_PREFIX) :].split(";", 1)[0])


def setups_from_source(source: str) -> tuple[dict[int | None, Setup], Metric]:
    """The trials' setups (per tier for a `--per-tier` table, else one under None) and the
    settling time fitted, as the `calibrate` that wrote `source` had them: what a check that a
    table still describes its plant runs again."""
    argv = source_argv(source)
    per_tier = "--per-tier" in argv
    argv = [a for a in argv if a != "--per-tier"]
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
        setups: dict[int | None, Setup] = tier_setups(setup) if per_tier else {None: setup}
        return setups, Metric(opts["--metric"])
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"the source does not say how its trials ran: {exc}") from None
