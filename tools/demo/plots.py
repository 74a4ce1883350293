"""The demo's figures, in the spirit of the paper's Figures 2, 3 and 5: γ̂ over time, residual
norms, trajectories, position errors (and the gain in force). Needs the `plot` extra.

Knows nothing of processes or Zenoh.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from controller.core.config import CoreConfig
from controller.core.formation import default_formation
from tools.demo.scenario import ROUTE

if TYPE_CHECKING:
    from tools.demo.scenario import DemoRun
    from tools.demo.series import Series

ROBOTS = default_formation().robots  # the default fleet's, in formation order
COLORS = {"L": "black", "F1": "tab:blue", "F2": "tab:orange", "F3": "tab:green", "F4": "tab:red"}


def write_plots(series: Series, run: DemoRun, out: Path) -> list[str]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("demo: matplotlib is not installed (pip install '.[plot]'): no plots")
        return []
    names = []
    t = series.t

    def save(fig: object, name: str) -> None:
        fig.tight_layout()  # type: ignore[attr-defined]
        fig.savefig(out / name, dpi=110)  # type: ignore[attr-defined]
        plt.close(fig)  # type: ignore[arg-type]
        names.append(name)

    fig, ax = plt.subplots(figsize=(8, 4))
    for r in ROBOTS:
        ax.plot(t, series.gamma[r], color=COLORS[r], label=f"{r} γ̂")
        fault = run.faults.get(r)
        if fault:
            start = fault.start_t - run.route_t0
            ax.hlines(fault.spec.gamma, start, t[-1], colors=COLORS[r], linestyles=":", linewidth=1)
            ax.axvline(start, color=COLORS[r], linestyle=":", linewidth=0.8)
    ax.set(
        xlabel="t (s, from the route)",
        ylabel="estimated loss γ̂",
        title="Fault estimates (dotted: injected γ and onset)",
        ylim=(-0.02, 1.0),
        xlim=(-1.0, float(t[-1])),
    )
    ax.legend(ncol=5, fontsize=8)
    save(fig, "gamma.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for r in ROBOTS:
        ax.plot(t, series.residual[r], color=COLORS[r], label=r, linewidth=1)
    ax.axhline(CoreConfig().detect_threshold, color="gray", linestyle="--", label="threshold")
    ax.set(
        xlabel="t (s, from the route)",
        ylabel="‖r_xy‖ / (|v|·Δt)",
        title="Normalised residuals",
        ylim=(0, 1.0),
    )
    ax.legend(ncol=6, fontsize=8)
    save(fig, "residuals.png")

    fig, ax = plt.subplots(figsize=(7, 5))
    for r in ROBOTS:
        ax.plot(series.x[r], series.y[r], color=COLORS[r], label=r)
        ax.plot(series.x[r][0], series.y[r][0], "o", color=COLORS[r])
        ax.plot(series.x[r][-1], series.y[r][-1], "s", color=COLORS[r])
    ax.plot([w[0] for w in ROUTE], [w[1] for w in ROUTE], "k*", markersize=10, label="waypoints")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="Trajectories (o start, ■ end)", aspect="equal")
    ax.legend(fontsize=8)
    save(fig, "trajectories.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for r in ROBOTS:
        ax.plot(t, series.error_m[r], color=COLORS[r], label=r)
    ax.set(
        xlabel="t (s, from the route)",
        ylabel="position error (m)",
        title="Distance to the desired position",
    )
    ax.legend(ncol=5, fontsize=8)
    save(fig, "errors.png")

    fig, ax = plt.subplots(figsize=(8, 3.5))
    for r in ROBOTS:
        ax.plot(t, series.gain[r], color=COLORS[r], label=r)
    ax.set(xlabel="t (s, from the route)", ylabel="gain x", title="Gain in force")
    ax.legend(ncol=5, fontsize=8)
    save(fig, "gains.png")
    return names
