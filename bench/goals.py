"""The performance goals (issue #18's table), read off one `make bench` summary.

`python -m bench` adds `goals` to its summary: for each goal, the figure its bench measured, the
bound, and whether it held. Every figure is one the bench itself prints (its JSON, unchanged);
a goal whose bench was not run, failed, or printed no such figure reads `met: null`, never a
pass. The bounds are the benches' own where they declare one (codec, latency, loop_jitter,
fleets: the same constants they print); the goals of scale and plant_rtf live here. This module
only reads that JSON: it runs nothing and knows no bench's internals beyond its output's keys.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bench import codec, fleets, latency, loop_jitter

Summary = Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class Goal:
    what: str
    bench: str  # the summary's key, bench/__main__.BENCHES
    figure: Callable[[Any], float]  # from that bench's JSON (`result`)
    at_most: bool  # True: the figure must be <= bound; False: >= bound
    bound: float
    unit: str


@dataclass(frozen=True, slots=True)
class Verdict:
    what: str
    measured: float | None
    bound: str
    met: bool | None


def _plant(robots: int) -> Callable[[Any], float]:
    # The whole loop's factor, the stand-in controller's law included (what a lockstep user of
    # the Simulator sees): the stricter of the two the bench prints, beside the plant alone's.
    def figure(result: Any) -> float:
        (run,) = (r for r in result["runs"] if r["mode"] == "in_process" and r["robots"] == robots)
        return float(run["real_time_factor"])

    return figure


def _fleets(fifo: bool) -> Callable[[Any], float]:
    # Of the goal's fleets and rate (not a --quick run), and with every controller on the
    # scheduler the row names: SCHED_FIFO asked and granted to all, or not asked.
    def figure(result: Any) -> float:
        if (result["fleets"], result["rate_hz"]) != (fleets.GOAL["fleets"], fleets.GOAL["rate_hz"]):
            raise ValueError("not the goal's fleets and rate")
        granted = result.get("controllers_on_sched_fifo", 0)
        if fifo != (result.get("controller_rt_priority") is not None) or (
            fifo and granted != result["fleets"]
        ):
            raise ValueError("not the scheduler this row is about")
        return float(result["overruns_total"])

    return figure


_KHZ = loop_jitter.GOALS["1000_hz"]


GOALS: tuple[Goal, ...] = (
    Goal("core step p99, 5 robots", "scale", lambda r: r["sizes"]["5"]["p99_us"], True, 100, "µs"),
    Goal("core step p50, 500 robots", "scale", lambda r: r["sizes"]["500"]["median_us"], True,
         3000, "µs"),
    Goal("core step p99, 500 robots", "scale", lambda r: r["sizes"]["500"]["p99_us"], True,
         5000, "µs"),
    Goal("RobotState decode / unpackb", "codec", lambda r: r["robot_state_decode_ratio"], True,
         codec.GOAL_RATIO, "×"),
    Goal("round trip / raw ping-pong, p50", "latency", lambda r: r["ratio_p50"], True,
         latency.GOAL_RATIO, "×"),
    Goal("round trip / raw ping-pong, p99", "latency", lambda r: r["ratio_p99"], True,
         latency.GOAL_RATIO, "×"),
    Goal("1 kHz loop period error p99", "loop_jitter",
         lambda r: r["results"]["1000_hz"]["period_err_p99_us"], True,
         _KHZ["period_err_p99_us"], "µs"),
    Goal("1 kHz loop overruns", "loop_jitter",
         lambda r: r["results"]["1000_hz"]["overrun_fraction"], True,
         _KHZ["overrun_fraction"], "of ticks"),
    Goal("plant in lockstep, 5 robots", "plant_rtf", _plant(5), False, 150, "× real time"),
    Goal("plant in lockstep, 50 robots", "plant_rtf", _plant(50), False, 30, "× real time"),
    Goal("8 fleets at 100 Hz: overruns", "fleets", _fleets(fifo=False), True,
         fleets.GOAL["overruns_total"], "ticks"),
    Goal("8 fleets, controllers SCHED_FIFO", "fleets_rt", _fleets(fifo=True), True,
         fleets.GOAL["overruns_total"], "ticks"),
)  # fmt: skip


def verdict(goal: Goal, summary: Summary) -> Verdict:
    """How `goal` fared in `summary` (bench/__main__'s: name -> {"result": JSON} or an error)."""
    bound = f"{'<=' if goal.at_most else '>='} {goal.bound:g} {goal.unit}"
    try:
        measured = float(goal.figure(summary[goal.bench]["result"]))
    except (KeyError, IndexError, TypeError, ValueError):
        return Verdict(goal.what, None, bound, None)
    if math.isnan(measured):  # the bench had nothing to measure
        return Verdict(goal.what, None, bound, None)
    holds = (operator.le if goal.at_most else operator.ge)(measured, goal.bound)
    return Verdict(goal.what, measured, bound, holds)


def verdicts(summary: Summary) -> list[Verdict]:
    return [verdict(goal, summary) for goal in GOALS]


def table(rows: list[Verdict]) -> str:
    """The verdicts as aligned text lines (for stderr)."""
    width = max(len(r.what) for r in rows)
    marks = {True: "met", False: "NOT met", None: "no figure"}
    return "\n".join(
        f"{r.what:<{width}}  {_figure(r.measured):>9}  {r.bound:<18}  {marks[r.met]}" for r in rows
    )


def _figure(x: float | None) -> str:
    """Four significant digits, without an exponent for the figures these goals have."""
    if x is None:
        return "—"
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.4g}"
