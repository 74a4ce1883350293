"""`ftc-controller gains`: the offline calculator, in-process (CliRunner) and as a subprocess."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from controller.cli import app
from controller.core.table import CoefficientTable, Level, dump_table

BIN = Path(sys.executable).parent
runner = CliRunner()


def test_hand_computed_gain_for_table_4() -> None:
    result = runner.invoke(
        app, ["gains", "--gamma", "0.2", "--target", "2.0", "--table", "paper", "--json"]
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    expected = -math.log((2.0 - 1.5081) / 16.0635) / 1.1144
    assert out["x"] == pytest.approx(expected, rel=1e-12)
    assert out["feasible"] is True and out["saturated"] is False
    assert out["plateau_gain"] == pytest.approx(math.log(16.0635 / 0.1) / 1.1144)
    assert out["efficiency"] == pytest.approx(expected / 2.0)


def test_infeasible_target_is_reported_not_refused() -> None:
    result = runner.invoke(app, ["gains", "--gamma", "0.8", "--target", "2.0", "--json"])
    assert result.exit_code == 0
    out = json.loads(result.stdout)
    assert out["feasible"] is False and out["saturated"] is True
    assert out["x"] == 5.0 and out["x_raw"] is None  # JSON has no NaN


def test_human_output_names_the_verdict() -> None:
    result = runner.invoke(app, ["gains", "--gamma", "0.8", "--target", "2.0"])
    assert "INFEASIBLE" in result.stdout


def test_table_file_is_used(tmp_path: Path) -> None:
    table = CoefficientTable((Level(0.0, 10.0, 1.0, 1.0), Level(1.0, 20.0, 1.0, 1.0)), "test")
    path = tmp_path / "t.toml"
    path.write_text(dump_table(table))
    result = runner.invoke(
        app, ["gains", "--gamma", "0.5", "--target", "2.0", "--table", str(path), "--json"]
    )
    out = json.loads(result.stdout)
    assert out["a"] == pytest.approx(15.0)
    assert out["x"] == pytest.approx(math.log(15.0))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--gamma", "1.5"], "--gamma must be a number in [0, 1]"),
        (["--gamma", "0.2", "--target", "-1"], "--target must be a number in (0, 3600]"),
        (["--gamma", "0.2", "--table", "/no/such/table.toml"], "no/such/table.toml"),
    ],
)
def test_bad_arguments_exit_non_zero_with_a_reason(args: list[str], message: str) -> None:
    result = runner.invoke(app, ["gains", *args])
    assert result.exit_code != 0
    assert message in result.output


def test_as_a_subprocess() -> None:
    proc = subprocess.run(
        [str(BIN / "ftc-controller"), "gains", "--gamma", "0.4", "--target", "2.5"]
        + ["--table", "paper", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    out = json.loads(proc.stdout)
    assert out["x"] == pytest.approx(-math.log((2.5 - 1.6965) / 21.2821) / 1.1316)
