"""Nonlinear least squares for the paper's settling-time model y(x) = a·e^(−b·x) + c (§9.2).

numpy only. Variable projection: for a fixed rate b the model is linear in (a, c), so the best
(a, c) for that b is a linear least-squares solution (with c ≥ 0, the constraint of a coefficient
table) and the sum of squared errors becomes a function of b alone, SSE(b). That one-dimensional
profile is scanned on a logarithmic grid of b and its best bracket refined by golden-section
search, which needs no derivatives and cannot diverge. The basis is centred on the smallest x,
e^(−b·(x − x₀)), so that no column underflows for large b; a = a₀·e^(b·x₀) at the end.

A *flat* level is one whose settling time does not depend on the gain at all (within
FLAT_SPREAD_S): a compensated follower that arrives when the robot it follows does, whatever its
own gain (docs/CALIBRATION.md). `fit_flat` describes it as the model's degenerate case, the floor
c = the mean with a vanishing a, rather than forcing a decay through noise.

Fit quality is reported as MATLAB's Curve Fitting Toolbox does, the convention of the paper's
Table 2: SSE = Σ(y − ŷ)², RMSE = √(SSE / (n − 3)) (three coefficients; Table 2's SSE/RMSE² = 17
for every level, i.e. n = 20 points).

This module knows nothing of robots, simulation or tables: it fits numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from protocol.errors import FtcError

MIN_POINTS = 4  # three coefficients and at least one degree of freedom for the RMSE
MIN_DISTINCT_X = 3
# Settling times this close over every gain are flat: 5 ticks at 100 Hz, or 3 % of their mean
# (the order of the 2 % rule's own resolution: the band is 2 % of the step).
FLAT_SPREAD_S = 0.05
FLAT_FRACTION = 0.03
FLAT_A_S = 1.0e-6  # a of a flat level: the coefficient table's smallest a
_GRID = 241  # points of the log-spaced scan of b
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0

Array = npt.NDArray[np.float64]


class FitError(FtcError):
    """The points cannot be fitted; the message says why (too few points, no decay, ...)."""


@dataclass(frozen=True, slots=True)
class ExpFit:
    """y(x) = a·e^(−b·x) + c fitted to `points` (x, y) pairs."""

    a: float  # s (when y is a settling time)
    b: float  # 1/x
    c: float  # s, ≥ 0: the floor no gain can beat
    sse: float  # Σ(y − ŷ)²
    rmse: float  # √(SSE / (n − 3))
    points: int
    b_at_bound: bool  # the best b lies on the edge of the searched range: a degenerate fit
    flat: bool = False  # the gain changes nothing here: c is the mean, a vanishes (fit_flat)

    def predict(self, x: float) -> float:
        return self.a * math.exp(-self.b * x) + self.c


def fit_exp_decay(
    xs: Sequence[float],
    ys: Sequence[float],
    *,
    b_range: tuple[float, float] | None = None,
) -> ExpFit:
    """Least-squares (a, b, c) with a > 0, b > 0, c ≥ 0 for finite points (x, y).

    `b_range` bounds the search (default: 10⁻³ to 50 divided by the spread of x, i.e. from
    "almost a straight line" to "a step after the first point").
    Raises FitError with fewer than MIN_POINTS points or MIN_DISTINCT_X distinct gains,
    non-finite values, or points that do not fall with x (the best a is not positive).
    """
    x = np.asarray(xs, dtype=np.float64)
    y = np.asarray(ys, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise FitError(f"need two equal-length lists, got {x.shape} and {y.shape}")
    n = int(x.size)
    if n < MIN_POINTS:
        raise FitError(
            f"{n} point{'s' if n != 1 else ''}, need at least {MIN_POINTS} to fit a, b, c "
            "and report an RMSE"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise FitError("points must be finite (leave out the runs that never settled)")
    distinct = int(np.unique(x).size)
    if distinct < MIN_DISTINCT_X:
        raise FitError(f"{distinct} distinct gains, need at least {MIN_DISTINCT_X}")
    x0 = float(x.min())
    u = x - x0
    spread = float(u.max())
    lo, hi = b_range if b_range is not None else (1e-3 / spread, 50.0 / spread)
    if not 0.0 < lo < hi:
        raise FitError(f"bad b range ({lo:g}, {hi:g})")
    grid = np.geomspace(lo, hi, _GRID)
    sses = np.array([_profile(float(b), u, y)[2] for b in grid])
    best = int(np.argmin(sses))
    left = float(grid[max(best - 1, 0)])
    right = float(grid[min(best + 1, _GRID - 1)])
    b = _golden(lambda b: _profile(b, u, y)[2], math.log(left), math.log(right))
    a0, c, sse = _profile(b, u, y)
    if best in (0, _GRID - 1):  # the grid's edge may beat the refined interior point
        edge = float(grid[best])
        ea0, ec, esse = _profile(edge, u, y)
        if esse <= sse:
            b, a0, c, sse = edge, ea0, ec, esse
    if not a0 > 0.0:
        raise FitError(
            "the settling time does not fall as the gain grows (best a ≤ 0): "
            "the model y = a·e^(−b·x) + c does not describe these points"
        )
    a = a0 * math.exp(b * x0)
    if not math.isfinite(a):
        raise FitError(f"a overflows (b = {b:g} with gains from {x0:g}): rescale the gains")
    at_bound = math.isclose(b, lo, rel_tol=1e-6) or math.isclose(b, hi, rel_tol=1e-6)
    residual = y - (a * np.exp(-b * x) + c)
    sse = float(np.dot(residual, residual))
    return ExpFit(a, b, c, sse, math.sqrt(sse / (n - 3)), n, at_bound)


def is_flat(ys: Sequence[float]) -> bool:
    """Every point finite, at least MIN_POINTS, within max(FLAT_SPREAD_S, FLAT_FRACTION × mean)
    of each other."""
    if len(ys) < MIN_POINTS or not all(math.isfinite(y) for y in ys):
        return False
    mean = math.fsum(ys) / len(ys)
    return max(ys) - min(ys) <= max(FLAT_SPREAD_S, FLAT_FRACTION * mean)


def fit_flat(ys: Sequence[float]) -> ExpFit:
    """The flat level (module docstring): c the mean of the finite points, a = FLAT_A_S, b = 1;
    RMSE over n − 1 degrees of freedom (one coefficient). Raises FitError if not is_flat."""
    if not is_flat(ys):
        raise FitError(f"not flat: need {MIN_POINTS} finite points, all close (is_flat)")
    finite = [y for y in ys if math.isfinite(y)]
    c = math.fsum(finite) / len(finite)
    sse = math.fsum((y - c) ** 2 for y in finite)
    return ExpFit(
        FLAT_A_S, 1.0, c, sse, math.sqrt(sse / (len(finite) - 1)), len(finite), False, True
    )


def _profile(b: float, u: Array, y: Array) -> tuple[float, float, float]:
    """Best (a₀, c) for this b with c ≥ 0, and the SSE: the linear part of the problem."""
    phi = np.exp(-b * u)
    design = np.column_stack((phi, np.ones_like(phi)))
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    a0, c = float(coef[0]), float(coef[1])
    if c < 0.0:  # the constraint binds: c = 0, a₀ alone
        c = 0.0
        a0 = float(np.dot(phi, y) / np.dot(phi, phi))
    r = y - (a0 * phi + c)
    return a0, c, float(np.dot(r, r))


def _golden(
    f: Callable[[float], float],
    lo_log: float,
    hi_log: float,
    tol: float = 1e-10,
) -> float:
    """Minimum of f(e^s) for s in [lo_log, hi_log] by golden-section search; returns b."""
    a, b = lo_log, hi_log
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    fc, fd = f(math.exp(c)), f(math.exp(d))
    while b - a > tol:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - _GOLDEN * (b - a)
            fc = f(math.exp(c))
        else:
            a, c, fc = c, d, fd
            d = a + _GOLDEN * (b - a)
            fd = f(math.exp(d))
    return math.exp((a + b) / 2.0)
