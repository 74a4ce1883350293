"""PNG figures in the spirit of the paper's Figures 4 and 7–11: settling time against gain with the
fitted curve per level and all levels together, and charts of the two studies.

matplotlib is the optional extra `plot` (`pip install 'ftc-formation[plot]'`); it is imported
only when a figure is drawn, with the file-only Agg backend, and its absence is a PlotError with
that advice. This module writes PNG files into the directory it is given and nothing else; it
does not know how the results were computed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lab.calibration.studies import PAPER_ROBOTS, PAPER_TABLE_5, CompensationCell, LossRow
from lab.calibration.sweep import Calibration
from protocol.errors import FtcError

DPI = 120


class PlotError(FtcError):
    """A figure cannot be drawn or written (matplotlib missing, directory not writable)."""


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise PlotError(
            "--plot needs matplotlib, the optional extra 'plot': "
            "pip install 'ftc-formation[plot]' (or pip install matplotlib)"
        ) from None
    return plt


def _save(fig: Any, plt: Any, path: Path) -> Path:
    try:
        fig.savefig(path, dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    except OSError as exc:
        raise PlotError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return path


def _directory(out_dir: Path) -> Path:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlotError(f"cannot create {out_dir}: {exc.strerror or exc}") from None
    return out_dir


def plot_calibration(cal: Calibration, out_dir: Path) -> list[Path]:
    """One figure per level (points, never-settled runs, fitted curve) and one with all levels."""
    plt = _pyplot()
    out = _directory(out_dir)
    paths = []
    gains = np.asarray(cal.grid.gains, dtype=np.float64)
    curve_x = np.linspace(float(gains.min()), float(gains.max()), 200)
    combined, ax_all = plt.subplots(figsize=(7, 4.5))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(cal.levels), 1)))
    for lv, colour in zip(cal.levels, colours, strict=True):
        xs = np.asarray(lv.gains, dtype=np.float64)
        ys = np.asarray(lv.settling_s, dtype=np.float64)
        ok = np.isfinite(ys)
        used = ok & (xs <= lv.cut_gain)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.scatter(xs[used], ys[used], s=14, color=colour, label="settled (fitted)")
        if np.any(ok & ~used):
            ax.scatter(
                xs[ok & ~used],
                ys[ok & ~used],
                s=14,
                facecolors="none",
                edgecolors=colour,
                label="settled, above x* (not fitted)",
            )
        top = float(np.nanmax(ys)) if np.any(ok) else 1.0
        if np.any(~ok):
            never = np.full(int(np.sum(~ok)), top * 1.05)
            ax.scatter(xs[~ok], never, marker="x", color="red", s=16, label="never settled")
        label = f"γ = {lv.gamma:g}"
        if lv.fit is not None:
            f = lv.fit
            fy = f.a * np.exp(-f.b * curve_x) + f.c
            text = f"{f.a:.2f}·e^(−{f.b:.3f}x) + {f.c:.2f}"
            ax.plot(curve_x, fy, color="black", lw=1.2, label=f"fit {text}")
            ax_all.plot(curve_x, fy, color=colour, lw=1.5, label=f"{label}: {text}")
        ax_all.scatter(xs[used], ys[used], s=8, color=colour, alpha=0.6)
        ax.set(xlabel="gain x", ylabel="settling time, s", title=f"Calibration, {label}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        paths.append(_save(fig, plt, out / f"calibration_gamma_{lv.gamma:g}.png"))
    ax_all.set(
        xlabel="gain x", ylabel="settling time, s", title="Settling time vs gain, all levels"
    )
    ax_all.grid(alpha=0.3)
    ax_all.legend(fontsize=7)
    paths.append(_save(combined, plt, out / "calibration_all.png"))
    return paths


def _bars(
    ax: Any, groups: Sequence[str], series: Mapping[str, Sequence[float]], title: str
) -> None:
    """Grouped bars; a NaN (never settled) is drawn as an empty hatched bar at the axis top."""
    width = 0.8 / max(len(series), 1)
    finite = [v for vs in series.values() for v in vs if math.isfinite(v)]
    top = max(finite) * 1.1 if finite else 1.0
    for k, (name, values) in enumerate(series.items()):
        pos = np.arange(len(groups)) + (k - (len(series) - 1) / 2) * width
        heights = [v if math.isfinite(v) else top for v in values]
        bars = ax.bar(pos, heights, width, label=name)
        for bar, v in zip(bars, values, strict=True):
            if not math.isfinite(v):
                bar.set_edgecolor(bar.get_facecolor())
                bar.set_fill(False)
                bar.set_hatch("//")
    ax.set_xticks(np.arange(len(groups)), groups)
    ax.set(ylabel="settling time, s (hatched: never)", title=title)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7)


def plot_loss(rows: Sequence[LossRow], out_dir: Path) -> list[Path]:
    """Table 5 as bars: our robots per loss level, beside the paper's."""
    plt = _pyplot()
    out = _directory(out_dir)
    robots = list(rows[0].robots)
    ours = {f"loss {row.gamma:g}": row.median_s for row in rows}
    paper = robots == list(PAPER_ROBOTS)
    fig, axes = plt.subplots(1, 2 if paper else 1, figsize=(12 if paper else 6.5, 4), squeeze=False)
    _bars(axes[0][0], robots, ours, "our plant (median over seeds)")
    if paper:
        theirs = {
            f"loss {row.gamma:g}": PAPER_TABLE_5[row.gamma]
            for row in rows
            if row.gamma in PAPER_TABLE_5
        }
        _bars(axes[0][1], robots, theirs, "paper, Table 5")
    return [_save(fig, plt, out / "loss_study.png")]


def plot_compensation(cells: Sequence[CompensationCell], out_dir: Path) -> list[Path]:
    """Per level, each robot's settling time with each strategy."""
    plt = _pyplot()
    out = _directory(out_dir)
    levels = sorted({c.gamma for c in cells})
    robots = list(cells[0].results[0].leg.robots)
    fig, axes = plt.subplots(1, len(levels), figsize=(4.5 * len(levels), 4), squeeze=False)
    for ax, g in zip(axes[0], levels, strict=True):
        series = {f"{c.law.value} {c.arm}": c.median_s for c in cells if c.gamma == g}
        _bars(ax, robots, series, f"fault γ = {g:g}")
    return [_save(fig, plt, out / "compensation_study.png")]
