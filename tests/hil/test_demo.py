"""`make demo` end to end (shortened): both programs, the Figure 2 faults, report and plots."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
ROOT = Path(__file__).resolve().parents[2]


def test_demo_writes_the_table_the_report_and_the_plots(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "tools.demo", "--duration", "7", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=100,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    with_, without = proc.stdout.split("without compensation (strategy off):")
    table = [line for line in with_.splitlines() if line.startswith("| ")]
    rows = {line.split("|")[1].strip(): line for line in table[1:]}
    assert set(rows) == {"L", "F1", "F2", "F3", "F4"}
    injected = {"L": 0.5, "F1": 0.1, "F2": 0.2, "F3": 0.1, "F4": 0.5}
    for robot, line in rows.items():
        cells = [c.strip() for c in line.split("|")[1:-1]]
        assert float(cells[1]) == injected[robot]
        # Detected (a robot that is not yet moving when its fault starts is detected once it
        # moves: the scenario's timing on a busy machine decides that, HIL scenario 2 the bound).
        assert cells[3] != "—", (robot, line)
        assert abs(float(cells[5]) - injected[robot]) <= 0.05, (robot, line)
        assert cells[7] == "compensated", (robot, line)
        promised = cells[9]
        assert promised != "—", (robot, line)  # the gain in force promises a settling time
    # The same scenario without compensation, in lockstep: detected, and left at that.
    off = [line for line in without.splitlines() if line.startswith("| ")][1:]
    assert {ln.split("|")[1].strip() for ln in off} == set(injected)
    assert all(ln.split("|")[8].strip() == "detected" for ln in off), off
    report = (out / "report.md").read_text()
    assert "| robot | fault γ |" in report and "## Events" in report
    assert "without compensation" in report
    for name in ("gamma.png", "residuals.png", "trajectories.png", "errors.png", "gains.png"):
        assert (out / name).stat().st_size > 10_000
        assert f"]({name})" in report
    assert (out / "controller.ftcrec").stat().st_size > 0
    # The recording as MCAP for Foxglove, with the faults the demo injected.
    assert (out / "run.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert '"type": "fault_reply"' in (out / "faults.json").read_text()
