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
nine centred sums of products it needs, per segment (controller.core.centred), and each
hypothesis from them in closed form (the matrices above reduce to sums and differences of A_v
and A_w). The window keeps each segment's sums up to date as a point joins or leaves, and makes
them afresh every `window` samples, so that a sample costs O(1) and rounding cannot pile up. A
sample and its fit cost ~25 µs against ~110 µs summed afresh each time (100 samples, two
segments), which was itself 3.5x faster than numpy's 4 × 4 scatter and its small matrix
products. It is plain IEEE arithmetic in a fixed order: the same bits on every machine and
every run, where BLAS may sum in another order.

This module knows nothing of robots, modes, messages or time beyond plant ticks.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Final

from controller.core.centred import Moments, SegmentSums
from controller.core.fifo import Fifo


class Hypothesis(enum.Enum):
    LOE = "loe"
    LOE_ROTATION = "loe_rotation"
    BOTH = "both"
    WHEEL_LEFT = "wheel_left"
    WHEEL_RIGHT = "wheel_right"

    # By identity, in C: Enum's own __hash__ is Python, and the fits are a dict of these, looked
    # up on every sample of a faulty robot. Members are singletons, compared by identity.
    __hash__ = object.__hash__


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


class _Sample:
    """One sample of the window (a record, not a tuple: compiled, its numbers stay unboxed)."""

    __slots__ = ("tick", "seg", "a_v", "y_v", "a_w", "y_w")

    def __init__(self, tick: int, seg: int, a_v: float, y_v: float, a_w: float, y_w: float) -> None:
        self.tick = tick
        self.seg = seg
        self.a_v = a_v
        self.y_v = y_v
        self.a_w = a_w
        self.y_w = y_w


class IsolationWindow:
    """The last `window` excited samples of one robot, both channels, with their plant ticks.
    `add` a sample, `gap` at a skipped tick (a new segment starts), `fit(since_tick)`.

    The fits run on every sample of a robot in a fault mode, so the window keeps them up to
    date instead of summing again: each segment's centred sums are updated as a point joins
    (a sample added) or leaves (a sample older than the window or than the onset), O(1) a
    sample, and recomputed from the samples, in two passes, every `window` samples so that
    rounding cannot accumulate (as the estimator does). Only while fits are asked for: a
    window with no fit for `window` samples (a robot back to NOMINAL) stops updating, and the
    next fit sums afresh. Plant ticks only grow within a plant session; should they ever step
    back, every fit is summed afresh while the window holds such samples."""

    __slots__ = (
        *("_window", "_samples", "_segs", "_since", "_held", "_live", "_idle", "_updates"),
        *("_seg", "_open"),
    )

    def __init__(self, window: int) -> None:
        self._window = window
        self._samples: Fifo[_Sample] = Fifo()  # oldest first
        self._segs: Fifo[SegmentSums] = Fifo()  # the segments of the samples held, oldest first
        self._since = 0  # the samples held: those from this plant tick on...
        self._held = 0  # ...`_held` of them (while `_live`, the last `_held` of the window)
        self._live = False  # the segments' sums are kept up to date (fits are asked for)
        self._idle = 0  # samples added since the last fit
        self._updates = 0  # samples joined since the sums were last recomputed
        self._seg = 0
        self._open = False

    def __len__(self) -> int:
        return len(self._samples)

    def reset(self) -> None:
        self._samples.clear()
        self._segs.clear()
        self._since = self._held = self._idle = self._updates = 0
        self._live = self._open = False

    def gap(self) -> None:
        self._open = False

    def add(self, tick: int, a_v: float, y_v: float, a_w: float, y_w: float) -> None:
        if not self._open:
            self._seg += 1
            self._open = True
        samples = self._samples
        live = self._live
        if live:
            self._idle += 1
            # No fit asked for a whole window (a robot back to NOMINAL), or a tick that steps
            # back (the held samples would no longer be the newest): stop keeping the sums.
            if self._idle > self._window or (samples and tick < samples.last().tick):
                live = self._live = False
                self._segs.clear()
        if len(samples) == self._window:
            oldest = samples.popleft()
            if live and self._held > len(samples):
                self._leave(oldest)
        samples.append(_Sample(tick, self._seg, a_v, y_v, a_w, y_w))
        if live and tick >= self._since:
            segs = self._segs
            if not segs or segs.last().seg != self._seg:
                segs.append(SegmentSums(self._seg))
            segs.last().join(a_v, a_w, y_v, y_w)
            self._held += 1
            self._updates += 1

    def fit(self, since_tick: int) -> Fits | None:
        """Every hypothesis on the samples from plant tick `since_tick` on; None when fewer
        than 3 samples remain."""
        self._idle = 0
        if not self._live or since_tick < self._since or self._updates >= self._window:
            self._recompute(since_tick)
        else:
            first = len(self._samples) - self._held
            while self._held and self._samples.at(first).tick < since_tick:
                self._leave(self._samples.at(first))
                first += 1
            self._since = since_tick
        n = self._held
        if n < 3:
            return None
        m = Moments()
        for seg in self._segs.items():
            m.add(seg)
        segments = len(self._segs)
        rows = n + segments
        dof = max(2 * rows - 2 * segments - 1, 1)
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
        return Fits(by, gv, gw, gw_se, gl, gr, total, rows, segments, n)

    def _leave(self, sample: _Sample) -> None:
        """The oldest sample held leaves the fit: its segment's first point goes."""
        seg = self._segs.first()
        seg.leave(sample.a_v, sample.a_w, sample.y_v, sample.y_w)
        if seg.k == 1:  # its last point alone: no sample of it is left
            self._segs.popleft()
        self._held -= 1

    def _recompute(self, since_tick: int) -> None:
        """Hold the samples from `since_tick` on, every segment's sums made afresh from them;
        kept up to date from now on if the window's ticks never step back."""
        self._segs.clear()
        held = 0
        # The current segment's samples, a column each (`SegmentSums.of` reads columns).
        a_v: list[float] = []
        a_w: list[float] = []
        y_v: list[float] = []
        y_w: list[float] = []
        seg_now = -1  # segments are numbered from 1
        last_tick = None
        growing = True
        for sample in self._samples.items():
            tick, seg = sample.tick, sample.seg
            growing = growing and (last_tick is None or tick >= last_tick)
            last_tick = tick
            if tick < since_tick:
                continue
            if seg != seg_now:
                if a_v:
                    self._segs.append(SegmentSums.of(seg_now, a_v, a_w, y_v, y_w))
                seg_now, a_v, a_w, y_v, y_w = seg, [], [], [], []
            a_v.append(sample.a_v)
            a_w.append(sample.a_w)
            y_v.append(sample.y_v)
            y_w.append(sample.y_w)
            held += 1
        if a_v:
            self._segs.append(SegmentSums.of(seg_now, a_v, a_w, y_v, y_w))
        self._since = since_tick
        self._updates = 0
        self._held = held
        self._live = growing  # else the samples held are not the last ones: afresh every fit


# Below this a regressor's energy (m²) is no energy: the samples cannot see the hypothesis.
_NO_ENERGY_M2: Final = 1e-300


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
