"""The benchmark script runs and prints what it promises (a smoke test, not a timing test)."""

from __future__ import annotations

import json

import pytest

from bench import plant_rtf

pytestmark = pytest.mark.timeout(60)


def test_bench_prints_json_for_each_fleet_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert plant_rtf.main(["--robots", "5", "7", "--seconds", "0.05", "--repeat", "1"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["mode"], r["robots"]) for r in runs] == [("in_process", 5), ("in_process", 7)]
    for r in runs:
        assert r["real_time_factor"] > 0 and r["physics_steps_per_s"] > 0
        assert r["plant_real_time_factor"] >= r["real_time_factor"]
        assert r["pymunk_only_real_time_factor"] > 0 and r["vs_pymunk"] > 0
