"""Bad input to `export` and `view`: one clear line on stderr, a non-zero exit, no output file,
no traceback. A recording torn at its end (a run killed mid-write) is exported up to the tear,
with a warning."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from controller.cli import app
from tests.viz.conftest import Runs

pytestmark = [pytest.mark.timeout(120)]


def _run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, list(args))
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.stderr


def _one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in stderr
    return lines[0]


def test_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    bogus = tmp_path / "notes.ftcrec"
    bogus.write_text("these are my notes, not a recording\n")
    out = tmp_path / "notes.mcap"
    code, err = _run("export", str(bogus), "--out", str(out))
    assert code == 2  # bad files: 2 (README, exit codes)
    assert "not an ftc recording" in _one_error_line(err)
    assert not out.exists()


def test_a_missing_recording(tmp_path: Path) -> None:
    code, err = _run("export", str(tmp_path / "nope.ftcrec"))
    assert code == 2  # bad files: 2 (README, exit codes)
    assert "No such file" in _one_error_line(err)


@pytest.mark.hil
def test_a_recording_damaged_in_the_middle(runs: Runs, tmp_path: Path) -> None:
    data = bytearray(runs.a.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 16] = b"\xc1" * 16  # 0xc1 is never valid msgpack
    damaged = tmp_path / "damaged.ftcrec"
    damaged.write_bytes(bytes(data))
    out = tmp_path / "damaged.mcap"
    code, err = _run("export", str(damaged), "--out", str(out))
    assert code == 2  # bad files: 2 (README, exit codes)
    line = _one_error_line(err)
    assert "damaged" in line and "undecodable bytes after tick record" in line
    assert not out.exists()
    assert not list(tmp_path.glob(".*partial"))


@pytest.mark.hil
def test_a_tick_whose_fields_do_not_decode(runs: Runs, tmp_path: Path) -> None:
    import msgpack

    with runs.a.open("rb") as f:
        records = list(msgpack.Unpacker(f, raw=False, strict_map_key=False))
    records[40]["in"]["states"][0]["pose"]["x"] = "far away"
    bad = tmp_path / "bad.ftcrec"
    bad.write_bytes(b"".join(msgpack.packb(r, use_bin_type=True) for r in records))
    code, err = _run("export", str(bad), "--out", str(tmp_path / "bad.mcap"))
    assert code == 2  # bad files: 2 (README, exit codes)
    assert "tick record 39 does not decode" in _one_error_line(err)


@pytest.mark.hil
def test_a_recording_torn_at_its_end_is_exported_up_to_the_tear(runs: Runs, tmp_path: Path) -> None:
    torn = tmp_path / "torn.ftcrec"
    torn.write_bytes(runs.a.read_bytes()[:-100])
    out = tmp_path / "torn.mcap"
    result = CliRunner().invoke(app, ["export", str(torn), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "warning:" in result.stderr and "torn record" in result.stderr
    assert out.stat().st_size > 10_000


def test_a_faults_file_that_is_not_a_listing(tmp_path: Path) -> None:
    faults = tmp_path / "faults.json"
    faults.write_text('{"robot": "F1"}')
    code, err = _run("export", str(tmp_path / "x.ftcrec"), "--faults", str(faults))
    assert code == 2  # bad files: 2 (README, exit codes)
    assert "not a fault listing" in _one_error_line(err)


@pytest.mark.parametrize("command", [["view", "--port", "0"], ["export", "run.ftcrec"]])
def test_a_missing_viz_extra(command: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove now raises
    code, err = _run(*command)
    assert code == 2  # a missing extra: cannot do it as installed (README, exit codes)
    line = _one_error_line(err)
    assert "needs the optional viz extra" in line
    assert "pip install 'ftc-formation[viz]'" in line


def test_a_missing_ros2_writer(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "mcap_ros2", None)
    code, err = _run("export", "run.ftcrec", "--profile", "ros2")
    assert code == 2  # a missing extra (README, exit codes)
    assert "mcap_ros2 is not installed" in _one_error_line(err)


def test_view_refuses_a_bad_rate() -> None:
    code, err = _run("view", "--rate", "0")
    assert code == 2
    assert "--rate" in _one_error_line(err)
