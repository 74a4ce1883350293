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

The fit runs on every sample of a robot in a fault mode, so it is written out in floats: the
centred products it needs (nine sums, `_Moments`) in one pass over each segment after its mean,
and each hypothesis from them in closed form (the matrices above reduce to sums and
differences of A_v and A_w). On 100 samples that is 3.5x faster than numpy's 4 × 4 scatter and
its small matrix products, whose per-call cost dominated, and it is plain IEEE arithmetic in a
fixed order: the same bits on every machine, where BLAS may sum in another order.

This module knows nothing of robots, modes, messages or time beyond plant ticks.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass


class Hypothesis(enum.Enum):
    LOE = "loe"
    LOE_ROTATION = "loe_rotation"
    BOTH = "both"
    WHEEL_LEFT = "wheel_left"
    WHEEL_RIGHT = "wheel_right"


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
        # Each segment's points: the running sums from the point before its first sample
        # (zero) on, in samples' order (a segment's samples are consecutive); and their sums.
        segments: list[tuple[list[tuple[float, float, float, float]], list[float]]] = []
        points: list[tuple[float, float, float, float]] = []
        seg_now = None
        s_av = s_aw = s_yv = s_yw = 0.0
        t_av = t_aw = t_yv = t_yw = 0.0  # Σ of the open segment's points
        n = 0
        for tick, seg, a_v, y_v, a_w, y_w in self._samples:
            if tick < since_tick:
                continue
            if seg != seg_now:
                if seg_now is not None:
                    segments.append((points, [t_av, t_aw, t_yv, t_yw]))
                seg_now = seg
                s_av = s_aw = s_yv = s_yw = t_av = t_aw = t_yv = t_yw = 0.0
                points = [(0.0, 0.0, 0.0, 0.0)]
            s_av += a_v
            s_aw += a_w
            s_yv += y_v
            s_yw += y_w
            t_av += s_av
            t_aw += s_aw
            t_yv += s_yv
            t_yw += s_yw
            points.append((s_av, s_aw, s_yv, s_yw))
            n += 1
        if n < 3:
            return None
        segments.append((points, [t_av, t_aw, t_yv, t_yw]))
        m = _Moments()
        for seg_points, seg_sums in segments:
            m.add_centred(seg_points, seg_sums)
        rows = n + len(segments)
        dof = max(2 * rows - 2 * len(segments) - 1, 1)
        total = m.total
        by = {
            Hypothesis.LOE: _fit_one(m.aa, m.av_pv, total, dof),
            Hypothesis.LOE_ROTATION: _fit_one(m.ww, m.aw_pw, total, dof),
            Hypothesis.BOTH: _fit_one(m.aa + m.ww, m.av_pv + m.aw_pw, total, dof),
            Hypothesis.WHEEL_LEFT: _fit_one(0.5 * m.minus, 0.5 * m.minus_p, total, dof),
            Hypothesis.WHEEL_RIGHT: _fit_one(0.5 * m.plus, 0.5 * m.plus_p, total, dof),
        }
        gv, gw, gw_se = _pair(m.aa, m.av_pv, m.ww, m.aw_pw, total, dof)
        gl, gr, _ = _pair(0.5 * m.minus, 0.5 * m.minus_p, 0.5 * m.plus, 0.5 * m.plus_p, total, dof)
        return Fits(by, gv, gw, gw_se, gl, gr, total, rows, len(segments), n)


class _Moments:
    """The sums of the centred points' products that the fits need, over every segment: of
    the regressors (A_v, A_w and, for the wheels, A_v ∓ A_w) with themselves and with the
    residuals they explain, and Σ|P − P̄|²."""

    __slots__ = ("aa", "ww", "minus", "plus", "av_pv", "aw_pw", "minus_p", "plus_p", "total")

    def __init__(self) -> None:
        self.aa = self.ww = self.minus = self.plus = 0.0
        self.av_pv = self.aw_pw = self.minus_p = self.plus_p = self.total = 0.0

    def add_centred(
        self, points: list[tuple[float, float, float, float]], sums: list[float]
    ) -> None:
        """One segment's points, each centred on the segment's mean (`sums` / their count: one
        intercept per segment and channel) before the products are taken, so that no large sum
        is subtracted from another."""
        k = len(points)
        m_av, m_aw, m_pv, m_pw = sums[0] / k, sums[1] / k, sums[2] / k, sums[3] / k
        aa = ww = minus = plus = av_pv = aw_pw = minus_p = plus_p = total = 0.0
        for av, aw, pv, pw in points:
            av -= m_av
            aw -= m_aw
            pv -= m_pv
            pw -= m_pw
            dm, dp = av - aw, av + aw
            aa += av * av
            ww += aw * aw
            minus += dm * dm
            plus += dp * dp
            av_pv += av * pv
            aw_pw += aw * pw
            minus_p += dm * (pv - pw)
            plus_p += dp * (pv + pw)
            total += pv * pv + pw * pw
        self.aa += aa
        self.ww += ww
        self.minus += minus
        self.plus += plus
        self.av_pv += av_pv
        self.aw_pw += aw_pw
        self.minus_p += minus_p
        self.plus_p += plus_p
        self.total += total


# Below this a regressor's energy (m²) is no energy: the samples cannot see the hypothesis.
_NO_ENERGY_M2 = 1e-300


def _fit_one(energy: float, cross: float, total: float, dof: int) -> Fit:
    """y = γ·g by least squares: γ = Σ<G, P> / Σ|G|² (`cross` / `energy`)."""
    if energy <= _NO_ENERGY_M2:
        return Fit(0.0, math.inf, total, 0.0)
    gamma = cross / energy
    rss = max(total - gamma * cross, 0.0)
    return Fit(gamma, math.sqrt(rss / dof / energy), rss, energy)


def _pair(
    e1: float, b1: float, e2: float, b2: float, total: float, dof: int
) -> tuple[float, float, float]:
    """Two hypotheses fitted jointly (y = γ1·g1 + γ2·g2), from each one's energy and cross
    sum: (γ1, γ2, se of γ2). Both pairs fitted here are orthogonal at every point (g1·g2 = 0:
    (a_v, 0)·(0, a_w), and ½(a_v − a_w)·(1, −1)·½(a_v + a_w)·(1, 1)), so the joint fit is the
    two fits side by side, sharing one residual."""
    if not (e1 > _NO_ENERGY_M2 and e2 > _NO_ENERGY_M2):
        return (b1 / e1 if e1 > _NO_ENERGY_M2 else 0.0), 0.0, math.inf
    g1, g2 = b1 / e1, b2 / e2
    rss = max(total - g1 * b1 - g2 * b2, 0.0)
    return g1, g2, math.sqrt(rss / dof / e2)
