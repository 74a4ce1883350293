"""The paper's studies on our plant: Table 5 (settling time of every robot against the actuation
loss, at the nominal gain) and the comparison this project exists for (settling time with the
`table` strategy against `off` when a fault appears at runtime).

Loss study: calibration trials (experiment.run_trial) at x = x_nom for each loss.

Compensation study: a healthy formation drives to a goal straight ahead and settles (first leg,
ended once every robot is in its band and at rest, at most one horizon); then, at the same tick,
the fault (loss of effectiveness γ on the chosen robots) appears and the leader gets a second
goal the same distance ahead. The second leg is measured: per robot, its arrival (the time until
it stays within its band of its final place, never before its parent: experiment.Leg.arrival_s,
the controller's own `settled` rule). `off` keeps x_nom; `table` detects, estimates γ and raises
the gain.

This module does not know processes, the command line or plotting.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.core.laws import Law
from controller.core.table import CoefficientTable
from lab.calibration.experiment import (
    Leg,
    Rig,
    Setup,
    Trial,
    TrialResult,
    loe_everywhere,
)
from lab.calibration.sweep import Progress, TrialJob, run_all
from protocol.errors import ConfigError
from protocol.messages import Mode, Strategy

LOSS_LEVELS = (0.0, 0.2, 0.4, 0.6, 0.8)  # Table 5's rows
# The paper's Table 5, s (NaN: never settles): robots L, F1, F2, F3, F4 per loss level.
PAPER_TABLE_5: dict[float, tuple[float, ...]] = {
    0.0: (2.00, 3.40, 3.60, 4.50, 5.50),
    0.2: (2.30, 4.10, 4.30, 5.30, 6.80),
    0.4: (2.70, 5.20, 5.50, 6.90, math.nan),
    0.6: (3.70, 7.40, 7.80, 9.90, math.nan),
    0.8: (6.50, math.nan, math.nan, math.nan, math.nan),
}
PAPER_ROBOTS = ("L", "F1", "F2", "F3", "F4")


def median_settling(values: Sequence[float]) -> float:
    """Median over seeds with 'never settled' (NaN) counted as +∞; NaN when the median is ∞,
    i.e. when at least half the seeds never settled."""
    ordered = sorted(v if math.isfinite(v) else math.inf for v in values)
    if not ordered:
        return math.nan
    n = len(ordered)
    mid = ordered[n // 2] if n % 2 else (ordered[n // 2 - 1] + ordered[n // 2]) / 2.0
    return mid if math.isfinite(mid) else math.nan


# ---- Table 5 ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LossRow:
    gamma: float
    robots: tuple[str, ...]
    per_seed: tuple[tuple[float, ...], ...]  # [seed][robot] settling time, NaN: never
    failed_runs: int
    stale_runs: int

    @property
    def median_s(self) -> tuple[float, ...]:
        return tuple(
            median_settling([seed[i] for seed in self.per_seed]) for i in range(len(self.robots))
        )


def loss_study(
    setup: Setup,
    levels: Sequence[float] = LOSS_LEVELS,
    seeds: int = 3,
    *,
    gain: float | None = None,
    jobs: int = 1,
    progress: Progress | None = None,
) -> tuple[LossRow, ...]:
    """Every robot's settling time at each loss, at the nominal gain (default: setup.base.x_nom)."""
    x = setup.base.x_nom if gain is None else gain
    trials = [Trial(g, x, s) for g in levels for s in range(seeds)]
    results: list[TrialResult] = run_all(TrialJob(setup), trials, jobs, progress)
    rows = []
    for i, g in enumerate(levels):
        chunk = results[i * seeds : (i + 1) * seeds]
        rows.append(
            LossRow(
                g,
                setup.formation.robots,
                tuple(r.leg.settling_s for r in chunk),
                sum(1 for r in chunk if r.leg.failed),
                sum(1 for r in chunk if r.leg.stale),
            )
        )
    return tuple(rows)


# ---- compensation ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Arm:
    """One way of running the controller in the comparison: a law, a strategy, a table."""

    name: str  # "off", "inverse", "table (shipped)", "table (Table 4)", ...
    strategy: Strategy
    table: CoefficientTable
    law: Law | None = None  # None: the setup's

    def law_of(self, setup: Setup) -> Law:
        return setup.base.law if self.law is None else self.law


@dataclass(frozen=True, slots=True)
class CompensationTrial:
    gamma: float
    seed: int
    arm: Arm
    faulty: tuple[str, ...]  # robots that get the fault


@dataclass(frozen=True, slots=True)
class CompensationResult:
    trial: CompensationTrial
    approach: Leg  # the healthy first leg
    leg: Leg  # the measured leg, from the fault and the second goal

    @property
    def detected(self) -> tuple[bool, ...]:
        """Per robot: did the controller notice the fault (any fault mode during the leg)?"""
        fault_modes = {Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.FAILED}
        return tuple(bool(m & fault_modes) for m in self.leg.modes)


def run_compensation(setup: Setup, trial: CompensationTrial) -> CompensationResult:
    """One comparison run (module docstring). Deterministic: a function of its arguments."""
    unknown = sorted(set(trial.faulty) - set(setup.formation.robots))
    if unknown:
        raise ConfigError(f"unknown robot(s) to fault: {', '.join(unknown)}")
    config = dataclasses.replace(
        setup.base, strategy=trial.arm.strategy, law=trial.arm.law_of(setup)
    )
    rig = Rig(setup, config, trial.arm.table, trial.seed)
    approach = rig.leg(rig.goal_ahead())
    leg = rig.leg(rig.goal_ahead(), loe_everywhere(trial.faulty, trial.gamma))
    return CompensationResult(trial, approach, leg)


@dataclass(frozen=True, slots=True)
class CompensationCell:
    """One level and one arm: the per-seed results."""

    gamma: float
    arm: str
    results: tuple[CompensationResult, ...]  # one per seed
    law: Law

    @property
    def median_s(self) -> tuple[float, ...]:
        """Per robot, the median over seeds of its arrival (experiment.Leg.arrival_s)."""
        n = len(self.results[0].leg.robots)
        return tuple(median_settling([r.leg.arrival_s[i] for r in self.results]) for i in range(n))

    @property
    def formation_s(self) -> float:
        """Median over seeds of the last robot's arrival (NaN as in median_s)."""
        return median_settling([_last_arrival(r.leg) for r in self.results])

    @property
    def max_gain(self) -> tuple[float, ...]:
        n = len(self.results[0].leg.robots)
        return tuple(max(r.leg.max_gain[i] for r in self.results) for i in range(n))


def _last_arrival(leg: Leg) -> float:
    arrivals = leg.arrival_s
    return max(arrivals) if all(math.isfinite(a) for a in arrivals) else math.nan


def compensation_study(
    setup: Setup,
    levels: Sequence[float],
    arms: Sequence[Arm],
    seeds: int = 2,
    *,
    faulty: Sequence[str] | None = None,
    jobs: int = 1,
    progress: Progress | None = None,
) -> tuple[CompensationCell, ...]:
    """Every level × arm × seed; cells in (level, arm) order. `faulty` default: every robot."""
    robots = tuple(setup.formation.robots if faulty is None else faulty)
    trials = [
        CompensationTrial(g, s, arm, robots) for g in levels for arm in arms for s in range(seeds)
    ]
    results: list[CompensationResult] = run_all(_CompensationJob(setup), trials, jobs, progress)
    cells = []
    for i in range(0, len(results), seeds):
        chunk = tuple(results[i : i + seeds])
        arm = chunk[0].trial.arm
        cells.append(CompensationCell(chunk[0].trial.gamma, arm.name, chunk, arm.law_of(setup)))
    return tuple(cells)


@dataclass(frozen=True, slots=True)
class _CompensationJob:
    setup: Setup

    def __call__(self, trial: CompensationTrial) -> CompensationResult:
        return run_compensation(self.setup, trial)
