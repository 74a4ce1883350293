"""`ftc-controller calibrate` end to end: a small sweep over two processes writes a table that the
controller loads, byte for byte the same when run again; bad input is a clear error."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from controller.cli import app
from controller.core.config import Law
from controller.files import load_table
from controller.service.setup import make_setup
from lab.cli._calibration import parse_gains, parse_levels
from lab.cli.calibrate import setups_from_source, source_argv
from protocol.errors import ConfigError

BIN = Path(sys.executable).parent
runner = CliRunner()
# The paper's law, whose settling time falls steeply with the gain: the small grid fits.
SMALL = [
    *("--levels", "0.2,0.4", "--gains", "1,1.5,2,2.5,3", "--seeds", "1", "--horizon", "15"),
    *("--law", "paper"),
]


@pytest.fixture(scope="module")
def small_table(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("calib") / "table.toml"
    result = runner.invoke(app, ["calibrate", *SMALL, "--jobs", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "table written to" in result.stdout
    return out


def test_small_calibration_writes_a_table_the_controller_loads(small_table: Path) -> None:
    table = load_table(small_table)
    assert table.gammas == (0.2, 0.4)
    for lv in table.levels:
        assert lv.points is not None and lv.points >= 4
        assert lv.sse is not None and lv.rmse is not None
        assert lv.settling_s(1.0) > lv.settling_s(3.0) > lv.c  # falls with gain toward c
    assert table.law is Law.PAPER
    # the source is the command line that makes the table again
    argv = source_argv(table.source)
    assert argv[: argv.index("--levels")] == ["--law", "paper", "--start", "settled"]
    assert argv[argv.index("--levels") + 1] == "0.2,0.4" and "--seeds" in argv
    # what `ftc-controller run --table` builds its core from: with the law it was made with
    setup = make_setup(session=1, rate_hz=100.0, table_file=small_table, law=Law.PAPER)
    assert setup.table == table
    setup.build()
    other = make_setup(session=1, rate_hz=100.0, table_file=small_table, law=Law.TRACKING)
    with pytest.raises(ConfigError, match="calibrated with the paper law, not tracking"):
        other.build()


def test_gains_command_accepts_the_table(small_table: Path) -> None:
    result = runner.invoke(
        app, ["gains", "--gamma", "0.3", "--target", "8", "--table", str(small_table), "--json"]
    )
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["x"] >= 1.0


def test_same_seeds_same_file_with_any_number_of_jobs(small_table: Path, tmp_path: Path) -> None:
    again = tmp_path / "again.toml"
    result = runner.invoke(app, ["calibrate", *SMALL, "--jobs", "1", "--out", str(again)])
    assert result.exit_code == 0, result.output
    assert again.read_bytes() == small_table.read_bytes()


def test_json_and_plots(tmp_path: Path) -> None:
    args = ["--levels", "0.4", "--gains", "2,3,4,5", "--seeds", "1", "--horizon", "12"]
    args += ["--law", "paper"]
    result = runner.invoke(
        app, ["calibrate", *args, "--jobs", "1", "--json", "--plot", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["ok"] is True and out["out"] is None
    (level,) = out["levels"]
    assert level["gamma"] == 0.4 and level["points"] == 4 and level["never_settled"] == 0
    assert len(level["runs"]) == 4 and len(level["runs"][0]["settling_s"]) == 5
    assert out["table_toml"].startswith("source = ")
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "calibration_all.png",
        "calibration_gamma_0.4.png",
    ]


def test_per_tier_fits_one_curve_family_per_tier_and_the_controller_reads_its_own(
    tmp_path: Path,
) -> None:
    """The fault on one robot of each tier alone, compensated at runtime with the gain held:
    the leader's arrival falls with its gain; a follower under the tracking law, its place's
    speed given back, arrives when the leader does whatever its gain (a flat level); and a
    robot of each tier gets its gain and promise from its own tier's curve."""
    out = tmp_path / "tiered.toml"
    args = ["--per-tier", "--levels", "0.4", "--gains", "1,2,3.5,5", "--seeds", "1"]
    args += ["--horizon", "12", "--jobs", "2", "--json", "--out", str(out)]
    result = runner.invoke(app, ["calibrate", *args])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["ok"] and [t["robot"] for t in report["per_tier"]] == ["L", "F1", "F3"]
    assert all(t["metric"] == "arrival" for t in report["per_tier"])
    assert [t["levels"][0]["flat"] for t in report["per_tier"]] == [False, True, True]
    table = load_table(out)
    assert table.tiers == (0, 1, 2) and table.law is Law.TRACKING
    (leader,) = table.of_tier(0)
    assert leader.settling_s(1.0) > leader.settling_s(5.0) > leader.c
    (f1,), (f3,) = table.of_tier(1), table.of_tier(2)
    assert f1.c == pytest.approx(f3.c, abs=0.1)  # both arrive with the leader
    assert f1.settling_s(1.0) == pytest.approx(f1.c)
    argv = source_argv(table.source)
    assert "--per-tier" in argv and argv[argv.index("--metric") + 1] == "arrival"
    setups, metric = setups_from_source(table.source)
    assert {t: s.robot for t, s in setups.items()} == {0: "L", 1: "F1", 2: "F3"}
    answers = []
    for tier in table.tiers:
        gains = ["gains", "--gamma", "0.4", "--target", "8", "--table", str(out), "--json"]
        result = runner.invoke(app, [*gains, "--tier", str(tier)])
        assert result.exit_code == 0, result.output
        answers.append(json.loads(result.stdout))
    assert [a["tier"] for a in answers] == [0, 1, 2]
    assert [a["c"] for a in answers] == [leader.c, f1.c, f3.c]


def test_too_few_settled_points_is_a_clear_error_not_a_traceback() -> None:
    # nothing settles at γ = 0.8 in 4 s: no table, exit 1, the reason on stderr
    proc = subprocess.run(
        [str(BIN / "ftc-controller"), "calibrate", "--levels", "0.8", "--gains", "0.5,1,1.5",
         "--seeds", "1", "--horizon", "4", "--jobs", "1", "--out", "never.toml"],
        capture_output=True, text=True, timeout=60, cwd=Path(__file__).parent,
    )  # fmt: skip
    assert proc.returncode == 1
    assert "error: level γ = 0.8: 0 points, need at least 4" in proc.stderr
    assert "0 of 3 runs settled" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not (Path(__file__).parent / "never.toml").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--levels", "0.2,1.5"], "--levels: 1.5 is not in [0, 1]"),
        (["--levels", "a"], "'a' is not a number"),
        (["--gains", "3:1:0.5"], "stop >= start"),
        (["--gains", "1:2"], "not start:stop:step"),
        (["--seeds", "0"], "--seeds must be in"),
        (["--jobs", "0"], "--jobs must be in"),
        (["--horizon", "-1"], "horizon must be in"),
        (["--scene", "/nonexistent.toml"], "nonexistent"),
        (["--per-tier", "--gains", "0.5,1,2"], "0.5 is below x_nom 1"),
        (["--per-tier", "--metric", "mean"], "--per-tier fits each robot's arrival"),
    ],
)
def test_bad_arguments(args: list[str], message: str) -> None:
    result = runner.invoke(app, ["calibrate", *args])
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_parsers() -> None:
    gains = parse_gains("0.5:6:0.25")
    assert len(gains) == 23 and gains[0] == 0.5 and gains[-1] == 6.0 and gains[1] == 0.75
    assert parse_gains("1, 2,3") == (1.0, 2.0, 3.0)
    assert parse_levels("0.2,0.4,0.6,0.8") == (0.2, 0.4, 0.6, 0.8)
    with pytest.raises(ConfigError, match="twice"):
        parse_levels("0.2,0.2")
    with pytest.raises(ConfigError, match="empty"):
        parse_gains(",")
