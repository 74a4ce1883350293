"""The studies: Table 5 on our plant, and the comparison the project exists for — with the fault
injected at runtime, `table` settles no robot slower than `off`."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from controller.cli import app
from controller.core.config import CoreConfig, Law
from controller.core.formation import default_formation
from controller.core.table import builtin_table
from lab.calibration import plots
from lab.calibration.experiment import Setup
from lab.calibration.studies import (
    Arm,
    CompensationCell,
    compensation_study,
    loss_study,
    median_settling,
)
from lab.calibration.sweep import run_all
from plant.scene import default_scene
from protocol.messages import Mode, Strategy

# The paper's method on the paper's law (docs/CALIBRATION.md has both laws).
PAPER = dataclasses.replace(CoreConfig(), law=Law.PAPER)
SETUP = Setup(default_scene(), default_formation(), base=PAPER)
runner = CliRunner()
TICK_S = 0.01


@pytest.fixture(scope="module")
def cells() -> tuple[CompensationCell, ...]:
    arms = [
        Arm("off", Strategy.OFF, builtin_table()),
        Arm("table", Strategy.TABLE, builtin_table()),
    ]
    return compensation_study(SETUP, (0.3, 0.6, 0.8), arms, seeds=1, jobs=2)


def test_table_settles_no_slower_than_off_where_both_settle(
    cells: tuple[CompensationCell, ...],
) -> None:
    by_level: dict[float, dict[str, CompensationCell]] = {}
    for c in cells:
        by_level.setdefault(c.gamma, {})[c.arm] = c
    assert sorted(by_level) == [0.3, 0.6, 0.8]
    compared = 0
    for gamma, arms in by_level.items():
        off, table = arms["off"], arms["table"]
        for robot, t_off, t_table in zip(
            off.results[0].leg.robots, off.median_s, table.median_s, strict=True
        ):
            assert math.isfinite(t_table), (gamma, robot)  # compensation always settles here
            if math.isfinite(t_off):
                compared += 1
                assert t_table <= t_off + TICK_S, (gamma, robot, t_table, t_off)
    assert compared >= 10


def test_the_fault_is_detected_and_the_gain_raised(cells: tuple[CompensationCell, ...]) -> None:
    for c in cells:
        (result,) = c.results
        assert result.approach.at_rest  # the formation had settled before the fault
        assert all(result.detected), (c.gamma, c.arm)
        assert not result.leg.failed and not result.leg.stale
        if c.arm == "off":
            assert c.max_gain == (1.0,) * 5
            assert all(Mode.COMPENSATED not in m for m in result.leg.modes)
            assert result.leg.predicted_s == (None,) * 5  # no compensation, no promise
        else:
            assert all(x > 1.0 for x in c.max_gain), c.max_gain
            assert all(m & {Mode.COMPENSATED, Mode.SATURATED} for m in result.leg.modes)
            assert all(p is not None and p > 0.0 for p in result.leg.predicted_s)


def test_loss_study_is_table_5_shaped() -> None:
    # 30 s: at 0.8 the leader, held to 0.5 m/s and left at x_nom, moves at 0.1 m/s.
    long = Setup(default_scene(), default_formation(), base=PAPER, horizon_s=30.0)
    rows = loss_study(long, (0.0, 0.4, 0.8), seeds=1, jobs=2)
    healthy, mid, heavy = (row.median_s for row in rows)
    assert all(math.isfinite(s) for s in healthy + mid)
    assert all(b > a for a, b in zip(healthy, mid, strict=True))  # more loss, slower
    assert healthy[0] == min(healthy)  # the leader first, as in the paper
    # At 0.8 the leader still settles and the followers, if at all, after it (the paper's
    # followers never settle within its horizon).
    assert math.isfinite(heavy[0]) and all(math.isnan(s) or s > heavy[0] for s in heavy[1:])


def test_study_commands_json(tmp_path: Path) -> None:
    result = runner.invoke(
        app,
        # y_target 5 s: at the default 7.5 s a 0.4 loss on F1 needs no more than x_nom
        ["study", "compensation", "--levels", "0.4", "--seeds", "1", "--robots", "F1",
         "--jobs", "1", "--json", "--plot", str(tmp_path), "--laws", "paper", "--target", "5"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["faulty"] == ["F1"]
    arms = ["off", "inverse", "table (shipped)", "table (Table 4)"]
    assert [(c["law"], c["strategy"]) for c in out["cells"]] == [("paper", a) for a in arms]
    f1 = {c["strategy"]: c["median_s"][1] for c in out["cells"]}
    assert all(f1[arm] <= f1["off"] for arm in arms[1:]), f1  # any compensation beats none
    assert (
        f1["table (shipped)"] <= f1["table (Table 4)"]
    )  # the table of our plant beats the paper's
    assert (tmp_path / "compensation_study.png").exists()
    result = runner.invoke(
        app, ["study", "loss", "--levels", "0,0.2", "--seeds", "1", "--jobs", "1", "--json"]
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    assert rows[0]["paper_s"] == [2.0, 3.4, 3.6, 4.5, 5.5]
    assert all(v is not None for v in rows[1]["median_s"])


def test_study_bad_arguments() -> None:
    result = runner.invoke(app, ["study", "compensation", "--robots", "F9"])
    assert result.exit_code == 2 and "unknown robot(s) F9" in result.stderr
    result = runner.invoke(app, ["study", "compensation", "--table", "/nonexistent.toml"])
    assert result.exit_code == 2 and "nonexistent" in result.stderr  # a bad file, like a bad scene


def test_median_counts_never_settled_as_infinite() -> None:
    assert median_settling([3.0, math.nan, 1.0]) == 3.0
    assert math.isnan(median_settling([3.0, math.nan, math.nan]))
    assert median_settling([2.0, 4.0]) == 3.0
    assert math.isnan(median_settling([]))


def _slow_identity(item: int) -> int:
    time.sleep(0.05 * (3 - item))  # the first items finish last
    return item * 10


def test_results_in_submission_order_not_completion_order() -> None:
    done: list[int] = []
    out = run_all(_slow_identity, [0, 1, 2, 3], jobs=2, progress=lambda n, total: done.append(n))
    assert out == [0, 10, 20, 30]
    assert done == [0, 1, 2, 3, 4]


def test_plot_without_matplotlib_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(plots.PlotError, match=r"pip install 'ftc-formation\[plot\]'"):
        plots._pyplot()


def _fails_on_two(item: int) -> int:
    if item == 2:
        raise ValueError("trial 2 broke")
    return item


def test_a_failing_trial_is_raised_in_the_caller() -> None:
    with pytest.raises(ValueError, match="trial 2 broke"):
        run_all(_fails_on_two, list(range(6)), jobs=2)
