"""What the calibration commands share: option types, parsing of level and gain lists, building
the experiment's setup from files, the progress bar and JSON output.

Knows nothing of Zenoh. The experiments themselves live in lab.calibration.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

from controller.core.config import CoreConfig, Law
from controller.core.formation import default_formation
from controller.files import load_formation
from lab.calibration.experiment import Setup, Start
from lab.calibration.sweep import Progress as ProgressFn
from plant.scene import default_scene, load_scene
from protocol.errors import ConfigError

MAX_VALUES = 1000  # levels or gains in one list

Levels = Annotated[
    str, typer.Option("--levels", help="Fault levels γ, comma-separated, each in [0, 1].")
]
Seeds = Annotated[int, typer.Option("--seeds", help="Seeds 0 … N−1 per point (initial poses).")]
Horizon = Annotated[float, typer.Option("--horizon", help="Longest measured leg, s.")]
GoalAhead = Annotated[
    float, typer.Option("--goal-ahead", help="The leader's goal: this far straight ahead, m.")
]
SettleFloor = Annotated[
    float | None,
    typer.Option(
        "--settle-floor",
        help="Narrowest settling band, m (default: the law's precision ε; 0: the paper's 2 % "
        "rule exactly).",
    ),
]
SceneFile = Annotated[
    Path | None, typer.Option("--scene", help="Plant scene TOML (default: the built-in one).")
]
FormationFile = Annotated[
    Path | None, typer.Option("--formation", help="Formation TOML (default: the paper's).")
]
Jobs = Annotated[
    int | None, typer.Option("--jobs", help="Worker processes (default: one per CPU).")
]
JsonOut = Annotated[bool, typer.Option("--json", help="Print JSON (and no progress bar).")]
DEFAULT_LAW = CoreConfig().law
LawOption = Annotated[
    Law, typer.Option("--law", help="The control law of the trials (the controller's default).")
]
PlotDir = Annotated[Path | None, typer.Option("--plot", help="Write PNG figures into DIR.")]


def parse_levels(text: str, what: str = "--levels") -> tuple[float, ...]:
    """'0.2,0.4' -> (0.2, 0.4): distinct, each in [0, 1]. Raises ConfigError."""
    values = _numbers(text, what)
    for v in values:
        if not 0.0 <= v <= 1.0:
            raise ConfigError(f"{what}: {v:g} is not in [0, 1]")
    if len(set(values)) != len(values):
        raise ConfigError(f"{what}: a level is given twice in {text!r}")
    return values


def parse_gains(text: str) -> tuple[float, ...]:
    """'0.5:6:0.25' (start:stop:step, stop included) or '1,2,3' -> gains, each > 0, distinct.
    Raises ConfigError."""
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--gains: {text!r} is not start:stop:step")
        start, stop, step = (_number(p, "--gains") for p in parts)
        if not (step > 0.0 and stop >= start):
            raise ConfigError(f"--gains: need step > 0 and stop >= start in {text!r}")
        count = math.floor((stop - start) / step + 1e-9) + 1
        if count > MAX_VALUES:
            raise ConfigError(f"--gains: {count} gains, at most {MAX_VALUES}")
        values = tuple(round(start + i * step, 12) for i in range(count))
    else:
        values = _numbers(text, "--gains")
    for v in values:
        if not 1e-3 <= v <= 1e3:
            raise ConfigError(f"--gains: {v:g} is not in [0.001, 1000]")
    if len(set(values)) != len(values):
        raise ConfigError(f"--gains: a gain is given twice in {text!r}")
    return values


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(f"{what}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ConfigError(f"{what}: {text.strip()!r} is not finite")
    return value


def _numbers(text: str, what: str) -> tuple[float, ...]:
    items = [t for t in text.split(",") if t.strip()]
    if not items:
        raise ConfigError(f"{what}: empty list")
    if len(items) > MAX_VALUES:
        raise ConfigError(f"{what}: {len(items)} values, at most {MAX_VALUES}")
    return tuple(_number(t, what) for t in items)


def check_counts(seeds: int, jobs: int | None) -> int:
    """Validate --seeds and --jobs; the number of jobs to use. Raises ConfigError."""
    if not 1 <= seeds <= 1000:
        raise ConfigError(f"--seeds must be in [1, 1000], got {seeds}")
    if jobs is not None and not 1 <= jobs <= 256:
        raise ConfigError(f"--jobs must be in [1, 256], got {jobs}")
    return jobs if jobs is not None else max(1, os.cpu_count() or 1)


def make_setup(
    *,
    scene: Path | None,
    formation: Path | None,
    horizon_s: float,
    goal_ahead_m: float,
    settle_floor_m: float | None,
    base: CoreConfig | None = None,
    law: Law | None = None,
    start: Start = Start.SCATTERED,
) -> Setup:
    """The experiment setup from the command line's files and values. Raises ConfigError."""
    config = base or CoreConfig()
    if law is not None:
        config = dataclasses.replace(config, law=law)
    return Setup(
        scene=load_scene(scene) if scene else default_scene(),
        formation=load_formation(formation) if formation else default_formation(),
        base=config,
        horizon_s=horizon_s,
        goal_ahead_m=goal_ahead_m,
        settle_floor_m=settle_floor_m,
        start=start,
    )


@contextmanager
def progress_bar(description: str, quiet: bool) -> Iterator[ProgressFn]:
    """A rich progress bar on stderr, shown only on a terminal and when not `quiet`."""
    console = Console(stderr=True)
    columns = (
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, disable=quiet or not console.is_terminal) as bar:
        task = bar.add_task(description, total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


def console() -> Console:
    """stdout; 120 columns wide when it is not a terminal (a file, a pipe), so that the tables
    keep the paper's layout instead of wrapping at rich's default of 80."""
    out = Console()
    return out if out.is_terminal else Console(width=120)


def echo_json(data: Any) -> None:
    typer.echo(json.dumps(data, indent=2, allow_nan=False))
