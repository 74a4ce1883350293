"""bench/calibrate_time.py runs and prints what it promises (a smoke test, not a timing test)."""

from __future__ import annotations

import json

import pytest

from bench import calibrate_time


def test_bench_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["--levels", "0.4", "--gains", "2,3,4,5", "--seeds", "1", "--horizon", "10"]
    args += ["--law", "paper"]  # whose settling time falls with the gain on this short grid
    assert calibrate_time.main([*args, "--jobs", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["trials"] == 4 and report["fitted"] is True
    assert report["wall_s"] > 0 and report["simulated_s"] > 0
    assert isinstance(report["within_budget"], bool)
