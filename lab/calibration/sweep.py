"""The calibration sweep: fault levels × gains × seeds of trials spread over processes, the settling
times grouped per level, and one fit per level — the coefficient table of this plant.

Trials run in worker processes started with the `spawn` method (a fresh interpreter: nothing of
the parent, a Zenoh session least of all, is inherited); each trial is a pure function of its
inputs, and results are put back in the order of the trials, whatever order they finish in, so
the same levels, gains and seeds give the same table byte for byte, with any number of jobs.

This module does not know the command line, the terminal or plotting; progress is a callback.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import TypeVar

from controller.core.laws import Law
from controller.core.table import CoefficientTable, Level
from lab.calibration.experiment import Setup, Trial, TrialResult, run_trial
from lab.calibration.fit import (
    FLAT_SPREAD_S,
    ExpFit,
    FitError,
    fit_exp_decay,
    fit_flat,
    is_flat,
)

T = TypeVar("T")
R = TypeVar("R")
Progress = Callable[[int, int], None]  # (done, total)


class Metric(enum.StrEnum):
    """Which settling time of a trial the table is fitted on."""

    FORMATION = "formation"  # the slowest robot's (NaN if any robot never settles): default
    MEAN = "mean"  # the mean over robots (NaN if any robot never settles)
    # The measured robot's arrival in its final place (per-robot trials; the formation's
    # without one): experiment.TrialResult.arrival_s
    ARRIVAL = "arrival"

    def of(self, result: TrialResult) -> float:
        if self is Metric.ARRIVAL:
            return result.arrival_s
        return result.leg.formation_s if self is Metric.FORMATION else result.leg.mean_s


class FitRange(enum.StrEnum):
    """Which settled points of a level are fitted."""

    # Gains up to the best one (lowest mean settling time over the seeds): the model is
    # monotone, and on a plant where too much gain overshoots (docs/CALIBRATION.md) the points
    # beyond the minimum belong to another regime. Default.
    FALLING = "falling"
    ALL = "all"  # every settled point, as the paper does


@dataclass(frozen=True, slots=True)
class Grid:
    """What to sweep. Seeds are 0 … seeds − 1."""

    levels: tuple[float, ...]
    gains: tuple[float, ...]
    seeds: int

    def trials(self) -> tuple[Trial, ...]:
        """Every (level, gain, seed), in that nesting order: the order of every result."""
        return tuple(
            Trial(g, x, s) for g in self.levels for x in self.gains for s in range(self.seeds)
        )


@dataclass(frozen=True, slots=True)
class LevelFit:
    """One fault level: its points, and the fit or why there is none."""

    gamma: float
    gains: tuple[float, ...]  # x of every trial of the level (gain-major, then seed)
    settling_s: tuple[float, ...]  # the metric of every trial, NaN: never settled
    best_gain: float  # lowest mean settling time over the seeds (NaN: no gain settled always)
    cut_gain: float  # points above this gain were not fitted (inf: none left out)
    fit: ExpFit | None
    error: str  # why there is no fit ("" when there is one)
    failed_runs: int  # trials in which a robot went FAILED
    stale_runs: int  # trials in which a robot went STALE

    @property
    def used(self) -> int:
        """Settled points fitted."""
        return sum(
            1
            for x, y in zip(self.gains, self.settling_s, strict=True)
            if math.isfinite(y) and x <= self.cut_gain
        )

    @property
    def never_settled(self) -> int:
        return sum(1 for y in self.settling_s if not math.isfinite(y))

    @property
    def past_cut(self) -> int:
        """Settled points left out because their gain is above the cut."""
        return len(self.settling_s) - self.used - self.never_settled

    def level(self) -> Level:
        """The table row. Raises FitError when the level could not be fitted."""
        if self.fit is None:
            raise FitError(f"level γ = {self.gamma:g}: {self.error}")
        f = self.fit
        return Level(self.gamma, f.a, f.b, f.c, sse=f.sse, rmse=f.rmse, points=f.points)


def best_gain(gains: Sequence[float], settling_s: Sequence[float]) -> float:
    """The gain with the lowest mean settling time among the gains where every seed settled;
    the smallest such gain on a tie; NaN if there is none."""
    by_gain: dict[float, list[float]] = {}
    for x, y in zip(gains, settling_s, strict=True):
        by_gain.setdefault(x, []).append(y)
    means = {x: math.fsum(ys) / len(ys) for x, ys in by_gain.items()}
    finite = {x: m for x, m in means.items() if math.isfinite(m)}
    return min(finite, key=lambda x: (finite[x], x)) if finite else math.nan


def plateau_end(gains: Sequence[float], settling_s: Sequence[float], best: float) -> float:
    """The largest gain from `best` on whose mean settling time (every seed settled) is within
    FLAT_SPREAD_S of the best one's: a curve that has reached its floor stays in the fit, one
    that rises again does not."""
    by_gain: dict[float, list[float]] = {}
    for x, y in zip(gains, settling_s, strict=True):
        by_gain.setdefault(x, []).append(y)
    means = {x: math.fsum(ys) / len(ys) for x, ys in by_gain.items()}
    floor = means[best]
    end = best
    for x in sorted(g for g in means if g > best):
        if not means[x] <= floor + FLAT_SPREAD_S:  # NaN (a seed never settled) ends it too
            break
        end = x
    return end


@dataclass(frozen=True, slots=True)
class Calibration:
    grid: Grid
    metric: Metric
    fit_range: FitRange
    results: tuple[TrialResult, ...]  # in grid.trials() order
    levels: tuple[LevelFit, ...]

    @property
    def ok(self) -> bool:
        return all(lv.fit is not None for lv in self.levels)

    def table(self, source: str, law: Law | None = None) -> CoefficientTable:
        """The coefficient table. Raises FitError naming the first level that did not fit."""
        return CoefficientTable(tuple(lv.level() for lv in self.levels), source, law)


def tiered_table(
    calibrations: Sequence[tuple[int, Calibration]], source: str, law: Law | None = None
) -> CoefficientTable:
    """One table of the curves of every (tier, calibration). Raises FitError as table()."""
    levels = tuple(
        dataclasses.replace(lv.level(), tier=tier)
        for tier, cal in calibrations
        for lv in cal.levels
    )
    return CoefficientTable(levels, source, law)


def run_all(
    fn: Callable[[T], R], items: Sequence[T], jobs: int, progress: Progress | None = None
) -> list[R]:
    """[fn(item) for item in items], over `jobs` spawned processes (in-process when jobs is 1).

    `fn` and the items must be picklable (a module-level function, frozen dataclasses). The
    result list is in the order of `items`. An exception in a trial is re-raised here.
    """
    total = len(items)
    if progress is not None:
        progress(0, total)
    if jobs <= 1 or total <= 1:
        out = []
        for n, item in enumerate(items, start=1):
            out.append(fn(item))
            if progress is not None:
                progress(n, total)
        return out
    context = multiprocessing.get_context("spawn")
    results: dict[int, R] = {}
    pool = ProcessPoolExecutor(max_workers=min(jobs, total), mp_context=context)
    try:
        futures: dict[Future[R], int] = {pool.submit(fn, item): i for i, item in enumerate(items)}
        for done, future in enumerate(as_completed(futures), start=1):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(done, total)
    except BaseException:  # a failed trial or Ctrl-C: do not wait for the queued ones
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return [results[i] for i in range(total)]


def fit_level(
    gamma: float,
    results: Sequence[TrialResult],
    metric: Metric = Metric.FORMATION,
    fit_range: FitRange = FitRange.FALLING,
) -> LevelFit:
    """The level's points and their fit; a level that cannot be fitted keeps the reason."""
    gains = tuple(r.trial.gain for r in results)
    ys = tuple(metric.of(r) for r in results)
    best = best_gain(gains, ys)
    cut = (
        plateau_end(gains, ys, best)
        if fit_range is FitRange.FALLING and math.isfinite(best)
        else math.inf
    )
    pts = [(x, y) for x, y in zip(gains, ys, strict=True) if math.isfinite(y) and x <= cut]
    fit: ExpFit | None = None
    error = ""
    try:
        if is_flat(ys):  # every gain alike: the falling range would be one point
            fit, cut = fit_flat(ys), math.inf
        else:
            fit = fit_exp_decay([p[0] for p in pts], [p[1] for p in pts])
    except FitError as exc:
        settled = sum(1 for y in ys if math.isfinite(y))
        error = f"{exc} ({settled} of {len(ys)} runs settled)"
    return LevelFit(
        gamma,
        gains,
        ys,
        best,
        cut,
        fit,
        error,
        failed_runs=sum(1 for r in results if r.leg.failed),
        stale_runs=sum(1 for r in results if r.leg.stale),
    )


def calibrate(
    setup: Setup,
    grid: Grid,
    *,
    metric: Metric = Metric.FORMATION,
    fit_range: FitRange = FitRange.FALLING,
    jobs: int = 1,
    progress: Progress | None = None,
) -> Calibration:
    """Run every trial of the grid and fit each level. Never raises for a level that does not
    fit (see LevelFit.error and Calibration.ok); ConfigError for a bad setup."""
    trials = grid.trials()
    results = tuple(run_all(TrialJob(setup), trials, jobs, progress))
    per_level = len(grid.gains) * grid.seeds
    levels = tuple(
        fit_level(g, results[i * per_level : (i + 1) * per_level], metric, fit_range)
        for i, g in enumerate(grid.levels)
    )
    return Calibration(grid, metric, fit_range, results, levels)


@dataclass(frozen=True, slots=True)
class TrialJob:
    """run_trial with its setup bound, picklable for the worker processes."""

    setup: Setup

    def __call__(self, trial: Trial) -> TrialResult:
        return run_trial(self.setup, trial)
