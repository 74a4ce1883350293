"""`make bench`'s goals (bench/goals.py): read off the benches' own JSON, never a pass without a
figure. The keys are checked against real output of the three benches quick enough to run here
(codec, scale, plant_rtf, as `python -m bench` runs them); the others' outputs are written in
their shape."""

from __future__ import annotations

import math
from typing import Any

import pytest

from bench import goals
from bench.__main__ import run_one

pytestmark = pytest.mark.timeout(120)


def _run_real() -> dict[str, Any]:
    return {
        "codec": run_one(["-m", "bench.codec", "--rounds", "1", "--number", "10"]),
        "scale": run_one(["-m", "bench.scale", "--ticks", "110"]),
        "plant_rtf": run_one(["-m", "bench.plant_rtf", "--seconds", "0.2", "--repeat", "1"]),
    }


def _by_what(summary: dict[str, Any]) -> dict[str, goals.Verdict]:
    return {v.what: v for v in goals.verdicts(summary)}


def test_the_real_benches_give_every_figure_their_goals_read() -> None:
    real = _run_real()
    for name, entry in real.items():
        assert "result" in entry, f"{name}: {entry}"
    verdicts = goals.verdicts(real)
    read = [v for g, v in zip(goals.GOALS, verdicts, strict=True) if g.bench in real]
    assert len(read) == 6  # 3 of scale, 1 of codec, 2 of plant_rtf
    for v in read:
        assert v.measured is not None and v.measured > 0.0, v
        assert isinstance(v.met, bool)
    scale = real["scale"]["result"]["sizes"]
    rows = _by_what(real)
    assert rows["core step p99, 5 robots"].measured == scale["5"]["p99_us"]
    assert rows["core step p50, 500 robots"].measured == scale["500"]["median_us"]
    assert rows["core step p99, 500 robots"].met == (scale["500"]["p99_us"] <= 5000)
    ratio = real["codec"]["result"]["robot_state_decode_ratio"]
    assert rows["RobotState decode / unpackb"].met == (ratio <= 2.0)
    (run5,) = (r for r in real["plant_rtf"]["result"]["runs"] if r["robots"] == 5)
    assert rows["plant in lockstep, 5 robots"].measured == run5["real_time_factor"]
    assert rows["plant in lockstep, 5 robots"].met == (run5["real_time_factor"] >= 150)


def _wire_benches(ratio_p50: float, overruns_8: int, fleets: int = 8) -> dict[str, Any]:
    """latency, loop_jitter and fleets, in the shape their JSON has (bench/latency.py,
    bench/loop_jitter.py, bench/fleets.py)."""
    return {
        "latency": {"result": {"ratio_p50": ratio_p50, "ratio_p99": 1.9, "goal_ratio": 1.5}},
        "loop_jitter": {
            "result": {
                "results": {
                    "100_hz": {"period_err_p99_us": 80.0, "overrun_fraction": 0.0},
                    "1000_hz": {"period_err_p99_us": 29.5, "overrun_fraction": 0.0008},
                }
            }
        },
        "fleets": {"result": {"fleets": fleets, "rate_hz": 100.0, "overruns_total": overruns_8}},
    }


def test_bounds_read_in_their_direction() -> None:
    rows = _by_what(_wire_benches(ratio_p50=1.5, overruns_8=0))
    assert rows["round trip / raw ping-pong, p50"].met is True  # at the bound: held
    assert rows["round trip / raw ping-pong, p99"].met is False
    assert rows["1 kHz loop period error p99"].met is True
    assert rows["1 kHz loop overruns"].met is True
    assert rows["8 fleets at 100 Hz: overruns"].met is True
    assert rows["8 fleets at 100 Hz: overruns"].bound == "<= 0 ticks"
    rows = _by_what(_wire_benches(ratio_p50=1.51, overruns_8=1))
    assert rows["round trip / raw ping-pong, p50"].met is False
    assert rows["8 fleets at 100 Hz: overruns"].met is False
    plant = {
        "runs": [{"mode": "in_process", "robots": n, "real_time_factor": 30.0} for n in (5, 50)]
    }
    rows = _by_what({"plant_rtf": {"result": plant}})
    assert rows["plant in lockstep, 50 robots"].met is True  # at least 30
    assert rows["plant in lockstep, 5 robots"].met is False


def test_no_figure_is_no_verdict() -> None:
    summary: dict[str, Any] = {
        **_wire_benches(ratio_p50=1.2, overruns_8=0, fleets=2),  # a --quick fleets run
        "codec": {"error": 1, "stderr": "Traceback ...", "seconds": 0.3},
        "scale": {"result": {"sizes": {"5": {"p99_us": math.nan}}}},
    }
    rows = _by_what(summary)
    for what in (
        "8 fleets at 100 Hz: overruns",  # 2 fleets say nothing of 8
        "RobotState decode / unpackb",  # the bench failed
        "core step p99, 5 robots",  # NaN: nothing measured
        "core step p50, 500 robots",  # the key is missing
        "plant in lockstep, 5 robots",  # the bench did not run
    ):
        assert rows[what].measured is None and rows[what].met is None, what
    assert rows["round trip / raw ping-pong, p50"].met is True
    text = goals.table(goals.verdicts(summary))
    assert len(text.splitlines()) == len(goals.GOALS)
    assert "no figure" in text and "NOT met" in text and "  met" in text
    assert goals._figure(28400.4) == "28400" and goals._figure(0.00043333) == "0.0004333"


def test_the_fifo_fleets_row_reads_only_a_run_whose_every_controller_got_sched_fifo() -> None:
    """`fleets_rt` gives a verdict only when SCHED_FIFO was asked and every controller got it
    (else it ran on the normal scheduler: no figure); the default row never reads such a run."""

    def fleets_run(priority: int | None, granted: int, overruns: int) -> dict[str, Any]:
        return {
            "result": {
                "fleets": 8,
                "rate_hz": 100.0,
                "overruns_total": overruns,
                "controller_rt_priority": priority,
                "controllers_on_sched_fifo": granted,
            }
        }

    fifo, normal = "8 fleets, controllers SCHED_FIFO", "8 fleets at 100 Hz: overruns"
    rows = _by_what({"fleets": fleets_run(None, 0, 285), "fleets_rt": fleets_run(50, 8, 0)})
    assert (rows[normal].measured, rows[normal].met) == (285.0, False)
    assert (rows[fifo].measured, rows[fifo].met) == (0.0, True)
    rows = _by_what({"fleets": fleets_run(50, 8, 0), "fleets_rt": fleets_run(50, 7, 0)})
    assert rows[normal].met is None  # a run on SCHED_FIFO says nothing of the normal scheduler
    assert rows[fifo].met is None  # one controller ran without it
    rows = _by_what({"fleets_rt": fleets_run(None, 0, 0)})
    assert rows[fifo].met is None  # not asked
    rows = _by_what({"fleets_rt": fleets_run(50, 8, 3)})
    assert rows[fifo].met is False
