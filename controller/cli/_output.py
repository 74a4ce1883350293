"""How the controller's commands print replies and status: JSON or a human table.

Knows nothing of Zenoh; takes decoded messages.
"""

from __future__ import annotations

import json

from rich.console import Console, Group
from rich.table import Table

from protocol.codec import to_wire
from protocol.messages import FaultReport, GoalReply, Message, Status


def as_json(msg: Message) -> str:
    return json.dumps(to_wire(msg), sort_keys=False)


def describe_goal_reply(reply: GoalReply) -> str:
    if not reply.ok:
        return f"refused: {reply.reason}"
    route = " -> ".join(f"({w.x:g}, {w.y:g}, {w.theta:g})" for w in reply.waypoints) or "none"
    return (
        f"accepted at tick {reply.tick}: route {route}; "
        f"target settling time {reply.target_settling_s:g} s"
    )


def describe_fault(report: FaultReport | None) -> str:
    """A fault report in a few words: its class and what it identified ("-": none)."""
    if report is None:
        return "-"
    parts = [report.fault_class.value]
    for label, value in (
        ("γv", report.gamma_v),
        ("γω", report.gamma_w),
        ("γL", report.gamma_left),
        ("γR", report.gamma_right),
    ):
        if value is not None:
            parts.append(f"{label} {value:.2f}")
    if report.bias_x_m is not None or report.bias_y_m is not None:
        parts.append(f"bias ({report.bias_x_m or 0.0:+.3f}, {report.bias_y_m or 0.0:+.3f}) m")
    if report.bias_theta_rad:
        parts.append(f"{report.bias_theta_rad:+.3f} rad")
    if report.sigma_m is not None:
        parts.append(f"σ {report.sigma_m * 1e3:.1f} mm")
    if report.drop_rate is not None:
        parts.append(f"{report.drop_rate:.0%} lost")
    if report.recurrences:
        parts.append(f"recurring ×{report.recurrences}")
    return " ".join(parts)


def status_view(status: Status) -> Group:
    robots = Table(title=f"ftc-controller  tick {status.tick}  t={status.t:.2f} s", expand=False)
    for column in (
        "robot",
        "mode",
        "fault",
        "ref",
        "γ̂",
        "gain x",
        "residual",
        "error m",
        "settled",
        "v",
        "ω",
        "rx Hz",
        "lost",
        "age ms",
        "obeys",
    ):
        robots.add_column(
            column, justify="left" if column in ("robot", "mode", "fault", "ref") else "right"
        )
    for r in status.robots:
        link = r.link
        age = "-" if link is None or link.age_s is None else f"{link.age_s * 1e3:.0f}"
        robots.add_row(
            r.robot,
            r.mode.value,
            describe_fault(r.fault),
            r.ref or "goal",
            f"{r.gamma_est:.3f}",
            f"{r.gain:.3f}",
            f"{r.residual:.4f}",
            f"{r.error_m:.3f}",
            "yes" if r.settled else "no",
            f"{r.v:+.3f}",
            f"{r.w:+.3f}",
            "-" if link is None else f"{link.rate_hz:.0f}",
            "-" if link is None else str(link.lost),
            age,
            "-" if link is None else ("NO: cmd timeout" if link.cmd_timeout else "yes"),
        )
    loop = status.loop
    timing = Table(title="loop", show_header=True)
    for column in ("", "p50 µs", "p99 µs", "max µs"):
        timing.add_column(column, justify="right")
    timing.add_row(
        "period error",
        f"{loop.period_err_p50_us:.0f}",
        f"{loop.period_err_p99_us:.0f}",
        f"{loop.period_err_max_us:.0f}",
    )
    timing.add_row(
        "compute",
        f"{loop.compute_p50_us:.0f}",
        f"{loop.compute_p99_us:.0f}",
        f"{loop.compute_max_us:.0f}",
    )
    rejected = ", ".join(f"{r.reason.value}={r.count}" for r in status.rejected) or "none"
    summary = (
        f"rate {loop.rate_hz:g} Hz, {loop.ticks} ticks, {loop.overruns} overruns; "
        f"strategy {status.strategy.value}, target settling {status.target_settling_s:g} s; "
        f"rejected: {rejected}"
    )
    if status.other_plant_session is not None:
        summary += (
            f"\nanother plant on this fleet: session {status.other_plant_session:016x} "
            "(its states are refused)"
        )
    return Group(robots, timing, summary)


def print_status(status: Status, console: Console | None = None) -> None:
    (console or Console()).print(status_view(status))
