"""How calibration and study results read: rich tables in the paper's layouts, and plain data for
JSON (NaN, which JSON lacks, becomes null).

This module does no I/O and knows nothing of the command line or of how results were computed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rich.table import Table

from controller.core.table import CoefficientTable, builtin_table
from lab.calibration.experiment import Leg, Setup
from lab.calibration.studies import (
    PAPER_ROBOTS,
    PAPER_TABLE_5,
    CompensationCell,
    LossRow,
)
from lab.calibration.sweep import Calibration, LevelFit


def num(value: float | None) -> float | None:
    """A float for JSON: None for NaN (never settled) and infinities."""
    return None if value is None or not math.isfinite(value) else value


def cell(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "—"
    if math.isnan(value):
        return "NaN"
    return "∞" if math.isinf(value) else f"{value:.{digits}f}"


def describe_setup(setup: Setup) -> dict[str, Any]:
    return {
        "horizon_s": setup.horizon_s,
        "goal_ahead_m": setup.goal_ahead_m,
        "settle_fraction": setup.settle_fraction,
        "settle_floor_m": setup.floor_m,
        "period_s": setup.base.period_s,
        "physics_dt_s": setup.physics_dt_s,
        "x_nom": setup.base.x_nom,
        "x_max": setup.base.x_max,
        "target_settling_s": setup.base.target_settling_s,
        "robots": list(setup.formation.robots),
        "start": setup.start.value,
        "faulty_robot": setup.robot,  # per-robot trials: the one faulted and measured
    }


def _leg(leg: Leg) -> dict[str, Any]:
    return {
        "settling_s": [num(s) for s in leg.settling_s],
        "arrival_s": [num(s) for s in leg.arrival_s],
        "initial_error_m": list(leg.initial_error_m),
        "final_error_m": list(leg.final_error_m),
        "max_gain": list(leg.max_gain),
        "modes": [sorted(m.value for m in modes) for modes in leg.modes],
        "duration_s": leg.duration_s,
        "at_rest": leg.at_rest,
    }


# ---- calibration ----------------------------------------------------------------------------


def table_2(cal: Calibration, title: str) -> Table:
    """The layout of the paper's Table 2, with what our plant adds: the points left out, and the
    gain x* with the lowest settling time (beyond it more gain did not help)."""
    t = Table(title=title)
    for name in ("γ", "a", "b", "c", "SSE", "RMSE", "points", "never", "above x*", "x*"):
        t.add_column(name, justify="right")
    for lv in cal.levels:
        f = lv.fit
        coefficients = (
            (cell(f.a, 4), cell(f.b, 4), cell(f.c, 4), cell(f.sse, 4), cell(f.rmse, 4))
            if f
            else ("—",) * 5
        )
        t.add_row(
            f"{lv.gamma:g}",
            *coefficients,
            str(lv.used),
            str(lv.never_settled),
            str(lv.past_cut),
            cell(lv.best_gain),
        )
    return t


def table_2_notes(cal: Calibration) -> list[str]:
    """What the table cannot show: levels that did not fit, degenerate fits, FAILED runs."""
    notes = []
    for lv in cal.levels:
        g = f"γ = {lv.gamma:g}"
        if lv.fit is None:
            notes.append(f"{g}: no fit: {lv.error}")
        elif lv.fit.flat:
            notes.append(f"{g}: flat: the gain changes nothing here (c is the mean)")
        elif lv.fit.b_at_bound:
            notes.append(f"{g}: b is at the edge of the searched range: a degenerate fit")
        if lv.failed_runs or lv.stale_runs:
            notes.append(
                f"warning: {g}: {lv.failed_runs} run(s) with a robot FAILED, {lv.stale_runs} "
                "with a robot STALE (a FAILED robot is stopped: that run's time is NaN or late)"
            )
    return notes


def versus_table_4(table: CoefficientTable) -> Table:
    """Our coefficients beside the paper's Table 4 at the same levels."""
    paper = {lv.gamma: lv for lv in builtin_table().levels}
    t = Table(title="beside the paper's Table 4 (MATLAB kinematic plant)")
    for name in ("γ", "a", "b", "c", "RMSE", "paper a", "paper b", "paper c", "paper RMSE"):
        t.add_column(name, justify="right")
    for lv in table.levels:
        p = paper.get(lv.gamma)
        t.add_row(
            f"{lv.gamma:g}",
            cell(lv.a, 3),
            cell(lv.b, 3),
            cell(lv.c, 3),
            cell(lv.rmse, 3),
            *((cell(p.a, 3), cell(p.b, 3), cell(p.c, 3), cell(p.rmse, 3)) if p else ("—",) * 4),
        )
    return t


def _level_plain(lv: LevelFit, cal: Calibration) -> dict[str, Any]:
    f = lv.fit
    per_level = len(cal.grid.gains) * cal.grid.seeds
    i = cal.grid.levels.index(lv.gamma)
    runs = cal.results[i * per_level : (i + 1) * per_level]
    return {
        "gamma": lv.gamma,
        "a": f.a if f else None,
        "b": f.b if f else None,
        "c": f.c if f else None,
        "sse": f.sse if f else None,
        "rmse": f.rmse if f else None,
        "points": lv.used,
        "never_settled": lv.never_settled,
        "above_cut": lv.past_cut,
        "best_gain": num(lv.best_gain),
        "cut_gain": num(lv.cut_gain),
        "b_at_bound": f.b_at_bound if f else None,
        "flat": f.flat if f else None,
        "failed_runs": lv.failed_runs,
        "stale_runs": lv.stale_runs,
        "error": lv.error or None,
        "runs": [
            {"gain": r.trial.gain, "seed": r.trial.seed, "fitted_s": num(y), **_leg(r.leg)}
            for r, y in zip(runs, lv.settling_s, strict=True)
        ],
    }


def calibration_plain(
    cal: Calibration, setup: Setup, table_toml: str | None = None, out: str | None = None
) -> dict[str, Any]:
    return {
        "setup": describe_setup(setup),
        "metric": cal.metric.value,
        "fit_range": cal.fit_range.value,
        "levels_swept": list(cal.grid.levels),
        "gains": list(cal.grid.gains),
        "seeds": cal.grid.seeds,
        "ok": cal.ok,
        "levels": [_level_plain(lv, cal) for lv in cal.levels],
        "table_toml": table_toml,
        "out": out,
    }


# ---- Table 5 ----------------------------------------------------------------------------------


def table_5(rows: Sequence[LossRow], title: str) -> Table:
    """Our median settling times per robot beside the paper's Table 5."""
    robots = rows[0].robots
    paper_cols = robots == PAPER_ROBOTS
    t = Table(title=title)
    t.add_column("loss", justify="right")
    for r in robots:
        t.add_column(r, justify="right")
    if paper_cols:
        for r in robots:
            t.add_column(f"paper {r}", justify="right", style="dim")
    for row in rows:
        ours = [cell(v) for v in row.median_s]
        paper = PAPER_TABLE_5.get(row.gamma)
        theirs = [cell(v) for v in paper] if paper and paper_cols else ["—"] * len(robots)
        t.add_row(f"{row.gamma:g}", *ours, *(theirs if paper_cols else ()))
    return t


def loss_plain(rows: Sequence[LossRow], setup: Setup, gain: float) -> dict[str, Any]:
    return {
        "setup": describe_setup(setup),
        "gain": gain,
        "robots": list(rows[0].robots) if rows else [],
        "rows": [
            {
                "loss": row.gamma,
                "median_s": [num(v) for v in row.median_s],
                "per_seed_s": [[num(v) for v in seed] for seed in row.per_seed],
                "paper_s": (
                    [num(v) for v in PAPER_TABLE_5[row.gamma]]
                    if row.gamma in PAPER_TABLE_5 and row.robots == PAPER_ROBOTS
                    else None
                ),
                "failed_runs": row.failed_runs,
                "stale_runs": row.stale_runs,
            }
            for row in rows
        ],
    }


# ---- compensation -----------------------------------------------------------------------------


def compensation_table(cells: Sequence[CompensationCell], title: str) -> Table:
    robots = cells[0].results[0].leg.robots
    t = Table(title=title)
    t.add_column("γ", justify="right")
    t.add_column("law")
    t.add_column("strategy")
    for r in robots:
        t.add_column(f"{r} s", justify="right")
    t.add_column("formation s", justify="right")
    t.add_column("max gain", justify="right")
    t.add_column("detected", justify="right")
    for c in cells:
        detected = sum(sum(r.detected) for r in c.results)
        total = sum(len(r.detected) for r in c.results)
        t.add_row(
            f"{c.gamma:g}",
            c.law.value,
            c.arm,
            *(cell(v) for v in c.median_s),
            cell(c.formation_s),
            cell(max(c.max_gain)),
            f"{detected}/{total}",
        )
    return t


def compensation_plain(
    cells: Sequence[CompensationCell], setup: Setup, faulty: Sequence[str]
) -> dict[str, Any]:
    return {
        "setup": describe_setup(setup),
        "faulty": list(faulty),
        "robots": list(cells[0].results[0].leg.robots) if cells else [],
        "cells": [
            {
                "gamma": c.gamma,
                "law": c.law.value,
                "strategy": c.arm,
                "median_s": [num(v) for v in c.median_s],
                "formation_s": num(c.formation_s),
                "max_gain": list(c.max_gain),
                "runs": [
                    {
                        "seed": r.trial.seed,
                        "approach_s": r.approach.duration_s,
                        "approach_at_rest": r.approach.at_rest,
                        "detected": list(r.detected),
                        **_leg(r.leg),
                    }
                    for r in c.results
                ],
            }
            for c in cells
        ],
    }
