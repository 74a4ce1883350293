"""Which actuator fault explains a robot's residuals: five one-parameter hypotheses fitted to the
same samples, and the two two-parameter models they belong to.

Each excited sample gives two channels, both in metres of motion missing:

    translation  a_v = chord (v·Δt),       y_v = −along         (motion missing along the path)
    rotation     a_w = ω·Δt·L/2,           y_w = −θ_res·L/2     (rotation missing, as wheel arc)

A fault of the drive maps the commanded (v, ω) to the delivered one linearly. To first order in
Δt each hypothesis predicts y = γ·g with g a fixed combination of (a_v, a_w):

    loe            g = (a_v, 0)                 v' = (1 − γ)·v
    loe_rotation   g = (0, a_w)                 ω' = (1 − γ)·ω
    both           g = (a_v, a_w)               both wheels lose γ (v and ω alike)
    wheel_left     g = ½(a_v − a_w)·(1, −1)     v_L' = (1 − γ)·v_L, v_L = v − ω·L/2
    wheel_right    g = ½(a_v + a_w)·(1, 1)      v_R' = (1 − γ)·v_R, v_R = v + ω·L/2

(a weak left wheel, driving straight, loses γ/2 of the translation and turns the robot left:
y_w < 0). As in controller.core.estimator the fit is on the *running sums* of each segment of
consecutive samples (one intercept per segment and channel), whose noise is one pose's noise
rather than a sum of many. Every sum the fits need is one 4 × 4 scatter matrix of the running
sums (A_v, A_w, P_v, P_w); each hypothesis is then a quadratic form of it, O(1).

This module knows nothing of robots, modes, messages or time beyond plant ticks.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np


class Hypothesis(enum.Enum):
    LOE = "loe"
    LOE_ROTATION = "loe_rotation"
    BOTH = "both"
    WHEEL_LEFT = "wheel_left"
    WHEEL_RIGHT = "wheel_right"


# g = M·(a_v, a_w): the rows of M are the translation and rotation channels.
_G: dict[Hypothesis, np.ndarray] = {
    Hypothesis.LOE: np.array([[1.0, 0.0], [0.0, 0.0]]),
    Hypothesis.LOE_ROTATION: np.array([[0.0, 0.0], [0.0, 1.0]]),
    Hypothesis.BOTH: np.array([[1.0, 0.0], [0.0, 1.0]]),
    Hypothesis.WHEEL_LEFT: np.array([[0.5, -0.5], [-0.5, 0.5]]),
    Hypothesis.WHEEL_RIGHT: np.array([[0.5, 0.5], [0.5, 0.5]]),
}


@dataclass(frozen=True, slots=True)
class Fit:
    """One hypothesis fitted: its loss, standard error, residual sum of squares (m²), and how
    much its regressor varied (m²: zero means the samples cannot see this hypothesis)."""

    gamma: float
    se: float
    rss_m2: float
    energy_m2: float


@dataclass(frozen=True, slots=True)
class Fits:
    """Every hypothesis fitted on the same samples, with the pair models and the totals."""

    by: dict[Hypothesis, Fit]
    gamma_v: float  # the axis model y = γ_v·(a_v, 0) + γ_ω·(0, a_w), fitted jointly
    gamma_w: float
    gamma_w_se: float
    gamma_left: float  # the wheel model, fitted jointly
    gamma_right: float
    total_m2: float  # Σ|P − P̄|²: what the fault has to explain
    points: int
    segments: int
    samples: int


class IsolationWindow:
    """The last `window` excited samples of one robot, both channels, with their plant ticks.
    `add` a sample, `gap` at a skipped tick (a new segment starts), `fit(since_tick)`."""

    __slots__ = ("_samples", "_seg", "_open")

    def __init__(self, window: int) -> None:
        # (plant tick, segment, a_v, y_v, a_w, y_w)
        self._samples: deque[tuple[int, int, float, float, float, float]] = deque(maxlen=window)
        self._seg = 0
        self._open = False

    def __len__(self) -> int:
        return len(self._samples)

    def reset(self) -> None:
        self._samples.clear()
        self._open = False

    def gap(self) -> None:
        self._open = False

    def add(self, tick: int, a_v: float, y_v: float, a_w: float, y_w: float) -> None:
        if not self._open:
            self._seg += 1
            self._open = True
        self._samples.append((tick, self._seg, a_v, y_v, a_w, y_w))

    def turned_m(self, since_tick: int) -> float:
        """Σ|a_w| since `since_tick`: how much rotation the samples commanded (wheel arc, m)."""
        return sum(abs(s[4]) for s in self._samples if s[0] >= since_tick)

    def fit(self, since_tick: int) -> Fits | None:
        """Every hypothesis on the samples from plant tick `since_tick` on; None when fewer
        than 3 samples remain."""
        rows: list[tuple[float, float, float, float]] = []
        seg_of: list[int] = []
        sums: dict[int, list[float]] = {}
        n = 0
        for tick, seg, a_v, y_v, a_w, y_w in self._samples:
            if tick < since_tick:
                continue
            run = sums.get(seg)
            if run is None:
                run = sums[seg] = [0.0, 0.0, 0.0, 0.0]
                rows.append((0.0, 0.0, 0.0, 0.0))  # the point before the segment's first sample
                seg_of.append(seg)
            run[0] += a_v
            run[1] += a_w
            run[2] += y_v
            run[3] += y_w
            rows.append((run[0], run[1], run[2], run[3]))
            seg_of.append(seg)
            n += 1
        if n < 3:
            return None
        x = np.asarray(rows, dtype=np.float64)
        segs = np.asarray(seg_of)
        for seg in sums:  # centre each segment's points: one intercept per segment and channel
            mask = segs == seg
            x[mask] -= x[mask].mean(axis=0)
        c = x.T @ x  # scatter of (A_v, A_w, P_v, P_w)
        caa, cap, cpp = c[:2, :2], c[:2, 2:], c[2:, 2:]
        total = float(np.trace(cpp))
        dof = max(2 * len(rows) - 2 * len(sums) - 1, 1)
        by = {h: _fit_one(m, caa, cap, total, dof) for h, m in _G.items()}
        gv, gw, gw_se = _pair(caa, cap, cpp, _G[Hypothesis.LOE], _G[Hypothesis.LOE_ROTATION], dof)
        gl, gr, _ = _pair(caa, cap, cpp, _G[Hypothesis.WHEEL_LEFT], _G[Hypothesis.WHEEL_RIGHT], dof)
        return Fits(by, gv, gw, gw_se, gl, gr, total, len(rows), len(sums), n)


def _fit_one(m: np.ndarray, caa: np.ndarray, cap: np.ndarray, total: float, dof: int) -> Fit:
    # G = M·A per point: Σ|G|² = tr(M·Caa·Mᵀ), Σ<G, P> = tr(M·Cap).
    energy = float(np.trace(m @ caa @ m.T))
    cross = float(np.trace(m @ cap))
    if energy <= 1e-300:
        return Fit(0.0, math.inf, total, 0.0)
    gamma = cross / energy
    rss = max(total - gamma * cross, 0.0)
    return Fit(gamma, math.sqrt(rss / dof / energy), rss, energy)


def _pair(
    caa: np.ndarray, cap: np.ndarray, cpp: np.ndarray, m1: np.ndarray, m2: np.ndarray, dof: int
) -> tuple[float, float, float]:
    """Two hypotheses fitted jointly (y = γ1·g1 + γ2·g2): (γ1, γ2, se of γ2)."""
    e11 = float(np.trace(m1 @ caa @ m1.T))
    e22 = float(np.trace(m2 @ caa @ m2.T))
    e12 = float(np.trace(m1 @ caa @ m2.T))
    b1 = float(np.trace(m1 @ cap))
    b2 = float(np.trace(m2 @ cap))
    det = e11 * e22 - e12 * e12
    if det <= 1e-12 * max(e11 * e22, 1e-300):
        g1 = b1 / e11 if e11 > 1e-300 else 0.0
        return g1, 0.0, math.inf
    g1 = (e22 * b1 - e12 * b2) / det
    g2 = (e11 * b2 - e12 * b1) / det
    rss = max(float(np.trace(cpp)) - g1 * b1 - g2 * b2, 0.0)
    se2 = math.sqrt(rss / dof * e11 / det)
    return g1, g2, se2
