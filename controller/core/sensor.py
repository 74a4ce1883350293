"""What the measurements say about the sensor and the link rather than the drive: a step in the
measured pose that no command explains (a bias), a spread of the residual above the usual
(noise), and states missing from the stream (the link).

* **Bias**: a drive cannot move a robot centimetres beyond its command within one control
  period (3 cm in 10 ms is 3 m/s of error, three times the robots' top speed), but a sensor
  that acquires an offset does exactly that, once, and then moves as commanded again. A
  residual larger than `jump_min_m` (and than `jump_sigma` times the residual's own running
  RMS), or a heading residual larger than `jump_min_rad`, is a candidate; the shift of the
  integrated residual over the next samples confirms it (below). A confirmed step is added to
  the bias held, which the caller subtracts from every measured pose from then on. A later
  step that cancels the bias held (within a quarter of it) means the offset has gone.
* **Noise**: the pose noise σ the residuals show (their running RMS over every consecutive
  sample, clipped at the step limit so that a step does not count, / 2) at or above
  `noise_flag_m`. It follows a change of the noise within tens of samples; the estimator's
  noise floor, which sets the detector's thresholds, follows it too but only from the samples
  that are evidence.
* **Heading noise**: what the heading residual alone shows of noise, for the rotation
  channel's floor (the lateral residual, the translation channel's floor, knows nothing of a
  noisy heading).
* **Link**: the fraction of states missing (gaps in seq) over the last `link_window` states.

This module knows nothing of modes, gains, messages beyond `FaultReport`, or time.
"""

from __future__ import annotations

import math
from typing import Final

from controller.core.fifo import Fifo
from controller.core.statics import hypot, remainder
from protocol.messages import FaultClass, FaultReport

_GONE_FRACTION: Final = 0.25  # a step within this fraction of the bias held cancels it


class BiasTracker:
    """The bias held on one robot's measured pose (world frame), and the steps that set it.

    A step is a candidate when one residual exceeds the limits; it is confirmed `confirm`
    samples later by the shift of the *integrated* residual, the mean of the `confirm` points
    from the step on against the mean of the `confirm` points before it. Noise cancels in a
    telescoped sum, a bias does not: one noisy pose reads as a step and back (shift ≈ 0), an
    offset stays (shift ≈ the offset; its noise is σ·√(2/confirm) per axis). The candidate and
    the samples that confirm it are no evidence about the drive either way."""

    __slots__ = (
        "_min_m", "_min_rad", "_sigma", "_confirm", "_chain", "_pending", "_scale_sq", "_seen",
        "bias",
    )  # fmt: skip

    def __init__(
        self, *, jump_min_m: float, jump_min_rad: float, jump_sigma: float, confirm: int
    ) -> None:
        self._min_m = jump_min_m
        self._min_rad = jump_min_rad
        self._sigma = jump_sigma
        self._confirm = confirm
        # integrated residual (x, y, θ) of the current run of consecutive samples, newest last
        self._chain: Fifo[tuple[float, float, float]] = Fifo(maxlen=2 * confirm + 2)
        self._pending = -1  # samples still to come before a candidate is judged (-1: none)
        self._scale_sq = 0.0  # running mean square of the residual, clipped at the limit
        self._seen = 0
        self.bias: tuple[float, float, float] | None = None  # (x m, y m, θ rad) held

    def reset(self) -> None:
        self.gap()
        self._scale_sq, self._seen = 0.0, 0
        self.bias = None

    def gap(self) -> None:
        """A tick without a residual: the integrated residual starts again."""
        self._chain.clear()
        self._pending = -1

    @property
    def holding(self) -> bool:
        """A candidate step is waiting for its confirmation."""
        return self._pending >= 0

    def step(self, x_m: float, y_m: float, theta_rad: float) -> bool | None:
        """One residual (world frame, after the bias held is subtracted). None: nothing to
        see; False: the sample is part of a candidate step (not evidence); True: a step has
        just been confirmed and the bias held updated."""
        limit = max(self._min_m, self._sigma * math.sqrt(self._scale_sq))
        size = hypot(x_m, y_m)
        self._seen += 1
        clipped = min(size, limit)
        self._scale_sq += (clipped * clipped - self._scale_sq) / min(self._seen, 100)
        cx, cy, ct = self._chain.last() if self._chain else (0.0, 0.0, 0.0)
        self._chain.append((cx + x_m, cy + y_m, ct + theta_rad))
        if self._pending < 0:
            if size <= limit and abs(theta_rad) <= self._min_rad:
                return None
            self._pending = self._confirm - 1
            return False
        if self._pending > 0:
            self._pending -= 1
            return False
        self._pending = -1
        points = self._chain.items()
        after = points[-self._confirm :]
        before = points[: -self._confirm - 1][-self._confirm :] or [(0.0, 0.0, 0.0)]
        shift = [
            sum(p[i] for p in after) / len(after) - sum(p[i] for p in before) / len(before)
            for i in range(3)
        ]
        if hypot(shift[0], shift[1]) <= self._min_m and abs(shift[2]) <= self._min_rad:
            return False  # the measurement came back: noise, not an offset
        self._chain.clear()  # the next residuals are taken with the new bias subtracted
        bx, by, bt = self.bias or (0.0, 0.0, 0.0)
        nx, ny, nt = bx + shift[0], by + shift[1], bt + shift[2]
        held = hypot(bx, by) + abs(bt)
        if held > 0.0 and hypot(nx, ny) + abs(nt) <= _GONE_FRACTION * held:
            self.bias = None  # the step undid the offset: the sensor is right again
        else:
            self.bias = (nx, ny, nt)
        return True

    @property
    def sigma_m(self) -> float:
        """The pose noise the residuals show: their running RMS (2D, clipped at the step
        limit) / 2, since a residual is the difference of two poses' noise, σ√2 per axis."""
        return 0.5 * math.sqrt(self._scale_sq)

    def report(self) -> FaultReport | None:
        if self.bias is None:
            return None
        x, y, t = self.bias
        return FaultReport(
            FaultClass.SENSOR_BIAS,
            bias_x_m=min(max(x, -1.0e3), 1.0e3),
            bias_y_m=min(max(y, -1.0e3), 1.0e3),
            bias_theta_rad=remainder(t, math.tau),
        )


class HeadingNoise:
    """The power of the heading residual's noise (as wheel arc, m²), from the differences of
    consecutive residuals: a loss or a weak wheel changes the residual smoothly, noise σ_θ
    makes each difference n₂ − 2n₁ + n₀ (variance 6σ², against 2σ² for a residual, so the
    power is a third of the differences'). A fast EWMA (`ticks` samples): a heading that turns
    noisy must not read as a loss on rotation while the floor learns it."""

    __slots__ = ("_ticks", "_sigma", "_min", "_last", "_n", "power_m2")

    def __init__(self, ticks: int = 10, sigma: float = 8.0, min_m: float = 5.0e-6) -> None:
        self._ticks = ticks
        self._sigma = sigma
        self._min = min_m
        self._last: float | None = None
        self._n = 0
        self.power_m2 = 0.0

    def gap(self) -> None:
        self._last = None

    def add(self, y_m: float) -> bool:
        """One consecutive heading residual (wheel arc, m); True when its change from the last
        one exceeds `sigma` × the differences' RMS + `min_m` (a jolt: the onset of a loss, one
        sample, or of a noisy heading, until the power is learnt), which the rotation channel
        then skips."""
        jolt = False
        if self._last is not None:
            d = y_m - self._last
            jolt = abs(d) > self._sigma * math.sqrt(3.0 * self.power_m2) + self._min
            self._n += 1
            self.power_m2 += (d * d / 3.0 - self.power_m2) / min(self._n, self._ticks)
        self._last = y_m
        return jolt


class LinkRate:
    """Fraction of one robot's states missing over its last `window` states."""

    __slots__ = ("_gaps", "_lost")

    def __init__(self, window: int) -> None:
        self._gaps: Fifo[int] = Fifo(maxlen=window)
        self._lost = 0

    def reset(self) -> None:
        self._gaps.clear()
        self._lost = 0

    def arrived(self, missing: int) -> None:
        """A fresh state arrived, `missing` states after the previous one (0: none lost)."""
        missing = max(0, min(missing, 10**6))
        if self._gaps.full:
            self._lost -= self._gaps.first()
        self._gaps.append(missing)
        self._lost += missing

    @property
    def rate(self) -> float:
        seen = len(self._gaps)
        return self._lost / (self._lost + seen) if seen else 0.0

    @property
    def full(self) -> bool:
        return self._gaps.full


def is_bias(report: FaultReport | None) -> bool:
    return report is not None and report.fault_class is FaultClass.SENSOR_BIAS


def condition(
    link: LinkRate, sigma_m: float, *, link_flag: float, noise_flag_m: float
) -> FaultReport | None:
    """The sensor or link condition of a robot without an actuator fault: `link` when its
    drop rate is at least `link_flag` (over a full window), else `sensor_noise` when its pose
    noise is at least `noise_flag_m`, else None."""
    if link.full and link.rate >= link_flag:
        return FaultReport(FaultClass.LINK, drop_rate=min(link.rate, 1.0))
    if sigma_m >= noise_flag_m:
        return FaultReport(FaultClass.SENSOR_NOISE, sigma_m=sigma_m)
    return None
