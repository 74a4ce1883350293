"""The demo's analysis: from the controller's recording and the faults injected, the per-robot
table (fault, detection, estimate, gain, final mode, settling time) and report.md.

Knows nothing of Zenoh or processes: it reads files and the DemoRun.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.core.formation import default_formation
from controller.service.recorder import Recording
from protocol.messages import Mode, Trigger
from tools.demo.scenario import FIGURE_2, ROUTE, DemoRun
from tools.demo.series import Series

ROBOTS = default_formation().robots  # the default fleet's, in formation order


@dataclass(frozen=True)
class Row:
    robot: str
    gamma: float
    injected_s: float
    detected_s: float  # NaN: never detected
    latency_ms: float
    gamma_est: float
    gain: float
    final_mode: str
    settled_s: float  # from the route; NaN: not settled at the end
    promised_s: float  # predicted_settling_s of the gain in force at the end; NaN: none
    achieved_s: float  # the last `settled` notice's achieved_settling_s; NaN: none


@dataclass(frozen=True)
class DemoResult:
    rows: tuple[Row, ...]
    series: Series

    def table_markdown(self) -> str:
        head = (
            "| robot | fault γ | injected at (s) | detected at (s) | latency (ms) | γ̂ | gain x "
            "| final mode | settled at (s) | promised (s) | achieved (s) |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n"
        )
        body = "".join(
            f"| {r.robot} | {r.gamma:g} | {r.injected_s:.2f} | {_f(r.detected_s, 2)} | "
            f"{_f(r.latency_ms, 0)} | {r.gamma_est:.3f} | {r.gain:.3f} | {r.final_mode} | "
            f"{_f(r.settled_s, 2)} | {_f(r.promised_s, 2)} | {_f(r.achieved_s, 2)} |\n"
            for r in self.rows
        )
        return head + body


def _f(value: float, digits: int) -> str:
    return "—" if math.isnan(value) else f"{value:.{digits}f}"


def route_start(run: DemoRun) -> float:
    """The plant time of the tick that applied the route (the scenario's t = 0, measured)."""
    with Recording(run.recording) as recording:
        for record in recording.ticks():
            if any(r["op"] == "route" for r in record.inputs["requests"]):
                states = record.inputs["states"]
                return max(s["t"] for s in states) if states else run.route_t0
    return run.route_t0


def step_start(run: DemoRun) -> float | None:
    """The plant time of the tick that applied the goal step after the route (None: none)."""
    route_seen = False
    with Recording(run.recording) as recording:
        for record in recording.ticks():
            ops = [r["op"] for r in record.inputs["requests"]]
            if route_seen and "goal" in ops:
                states = record.inputs["states"]
                return max(s["t"] for s in states) if states else None
            route_seen = route_seen or "route" in ops
    return None


def _series(run: DemoRun) -> Series:
    times: list[float] = []
    cols: dict[str, dict[str, list[float]]] = {
        k: {r: [] for r in ROBOTS}
        for k in ("gamma", "gain", "residual", "error_m", "settled", "x", "y", "promised")
    }
    modes: dict[str, list[str]] = {r: [] for r in ROBOTS}
    last_pose: dict[str, tuple[float, float]] = {}
    with Recording(run.recording) as recording:
        for record in recording.ticks():
            states = {s["robot"]: s for s in record.inputs["states"]}
            if not states:
                continue
            times.append(max(s["t"] for s in states.values()) - run.route_t0)
            for row in record.outputs["robots"]:
                r = row["robot"]
                cols["gamma"][r].append(row["gamma_est"])
                cols["gain"][r].append(row["gain"])
                cols["residual"][r].append(row["residual"])
                cols["error_m"][r].append(row["error_m"])
                cols["settled"][r].append(1.0 if row["settled"] else 0.0)
                promised = row.get("predicted_settling_s")
                cols["promised"][r].append(math.nan if promised is None else promised)
                modes[r].append(row["mode"])
                if r in states:
                    last_pose[r] = (states[r]["pose"]["x"], states[r]["pose"]["y"])
                x, y = last_pose.get(r, (math.nan, math.nan))
                cols["x"][r].append(x)
                cols["y"][r].append(y)
    arr = {k: {r: np.array(v) for r, v in by.items()} for k, by in cols.items()}
    return Series(
        np.array(times),
        arr["gamma"],
        arr["gain"],
        arr["residual"],
        arr["error_m"],
        {r: v > 0.5 for r, v in arr["settled"].items()},
        arr["x"],
        arr["y"],
        modes,
        arr["promised"],
    )


def _settled_since(t: np.ndarray, settled: np.ndarray) -> float:
    """The time after which the robot stays settled to the end of the run (NaN if it is not)."""
    if len(settled) == 0 or not settled[-1]:
        return math.nan
    unsettled = np.flatnonzero(~settled)
    return float(t[0] if len(unsettled) == 0 else t[min(unsettled[-1] + 1, len(t) - 1)])


def analyse(run: DemoRun) -> DemoResult:
    """The table: `settled at` is when each robot came to rest on the route's end (before the
    goal step), `promised` and `achieved` are of the goal step (the leg the promise speaks
    of), or of the last change that disturbed the robot in a run without a step."""
    run.route_t0 = route_start(run)
    step_t = step_start(run)
    series = _series(run)
    cut = len(series.t) if step_t is None else int(np.searchsorted(series.t, step_t - run.route_t0))
    since = -math.inf if step_t is None else step_t
    rows = []
    for robot in ROBOTS:
        fault = run.faults.get(robot)
        injected = (fault.start_t - run.route_t0) if fault else math.nan
        detected = next(
            (
                e
                for e in run.events
                if e.robot == robot
                and e.to_mode is Mode.DETECTED
                and fault
                and e.t >= fault.start_t
            ),
            None,
        )
        detected_s = (detected.t - run.route_t0) if detected else math.nan
        rows.append(
            Row(
                robot=robot,
                gamma=fault.spec.gamma if fault else 0.0,
                injected_s=injected,
                detected_s=detected_s,
                latency_ms=(detected_s - injected) * 1e3 if detected else math.nan,
                gamma_est=float(series.gamma[robot][-1]),
                gain=float(series.gain[robot][-1]),
                final_mode=series.mode[robot][-1],
                settled_s=_settled_since(series.t[:cut], series.settled[robot][:cut]),
                promised_s=float(series.promised[robot][-1]),
                achieved_s=next(
                    (
                        float(e.achieved_settling_s)
                        for e in reversed(run.events)
                        if e.robot == robot
                        and e.trigger is Trigger.SETTLED
                        and e.achieved_settling_s is not None
                        and e.t >= since
                    ),
                    math.nan,
                ),
            )
        )
    return DemoResult(tuple(rows), series)


def write_report(
    run: DemoRun, result: DemoResult, plots: bool, without: DemoResult | None = None
) -> Path:
    """report.md for the run; `without`: the same scenario with `--strategy off` beside it."""
    out = run.options.out
    figures: list[str] = []
    if plots:
        from tools.demo.plots import write_plots

        figures = write_plots(result.series, run, out)
    events = "\n".join(
        f"| {e.t - run.route_t0:.2f} | {e.robot} | {e.from_mode.value} | {e.to_mode.value} | "
        f"{e.gamma_est:.3f} | {e.gain:.3f} | {e.reason} |"
        for e in run.events
    )
    pattern = ", ".join(f"{r} γ = {g:g} at {t:g} s" for r, g, t in FIGURE_2)
    route = " → ".join(f"({x:g}, {y:g})" for x, y, _ in ROUTE)
    text = (
        f"""# ftc demo run

Seed {run.options.seed}, {"lockstep" if run.options.lockstep else "real time"},
{run.options.duration_s:g} s from the route. Route of the leader: {route}. Faults (the paper's
Figure 2 pattern, loss of effectiveness on translation, injected with `ftc-plant fault set`):
{pattern}. Times are plant times counted from the route.

{result.table_markdown()}
*settled at*: the time after which the robot's position error stays within the controller's
settled band (2 % of its error at the last disturbance, never under 2.5 cm) to the end of the run.
*promised*: the settling time the gain in force promises (the coefficient table's y(x));
*achieved*: how long the compensated robot took to settle after the last change that disturbed
it (a `settled` notice).
"""
        + (
            ""
            if without is None
            else f"""
## The same scenario without compensation (`--strategy off`, lockstep)

{without.table_markdown()}"""
        )
        + f"""
## Events

| t (s) | robot | from | to | γ̂ | gain x | reason |
|---|---|---|---|---|---|---|
{events}

## Plots

"""
        + "".join(f"![{name}]({name})\n\n" for name in figures)
    )
    path = out / "report.md"
    path.write_text(text)
    return path
