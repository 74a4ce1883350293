"""Student's t critical values: how many standard errors a fit's slope must clear when its
standard error is itself estimated from few degrees of freedom.

A detector that asks for `z` standard errors means a one-sided tail of Φ(−z) (0.13 % for z = 3)
only when the standard error is known. Estimated from the fit's own residuals with d degrees of
freedom, the slope's t-ratio follows Student's t with d degrees of freedom, whose tails are far
heavier when d is small: at 1 degree of freedom 3 standard errors are exceeded by 10 % of
healthy fits, not 0.13 %. `critical(z, dof)` is the t value with the tail Φ(−z) has, so the
same promise holds at any d: for z = 3, 236 at 1, 19.2 at 2, 9.2 at 3, 3.96 at 10, → 3.

Pure arithmetic (the regularised incomplete beta function by its continued fraction, then
bisection), cached per (z, dof); deterministic. This module knows nothing of robots.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Final

_EPS: Final = 1e-15
_TINY: Final = 1e-300
# Beyond this many degrees of freedom the t quantile is within 0.2 % of the normal one at z = 3.
_NORMAL_DOF: Final = 2000


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > _TINY else _TINY)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + aa / c
        c = c if abs(c) > _TINY else _TINY
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > _TINY else _TINY)
        c = 1.0 + aa / c
        c = c if abs(c) > _TINY else _TINY
        step = d * c
        h *= step
        if abs(step - 1.0) < _EPS:
            break
    return h


def _betainc(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta function I_x(a, b), x in [0, 1]."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    )
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _beta_cf(a, b, x) / a
    return 1.0 - front * _beta_cf(b, a, 1.0 - x) / b


def upper_tail(t: float, dof: int) -> float:
    """P(T > t) for Student's t with `dof` degrees of freedom, t ≥ 0."""
    return 0.5 * _betainc(0.5 * dof, 0.5, dof / (dof + t * t))


@lru_cache(maxsize=256)
def critical(z: float, dof: int) -> float:
    """The t value whose upper tail at `dof` degrees of freedom equals the normal tail beyond
    `z` (z itself for many degrees of freedom; inf for none)."""
    if dof <= 0:
        return math.inf
    if dof >= _NORMAL_DOF or z <= 0.0:
        return z
    tail = 0.5 * math.erfc(z / math.sqrt(2.0))
    lo, hi = z, z
    while upper_tail(hi, dof) > tail:
        hi *= 2.0
    for _ in range(200):  # bisection to the last bit
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if upper_tail(mid, dof) > tail:
            lo = mid
        else:
            hi = mid
    return hi
