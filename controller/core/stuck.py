"""The frozen-actuator test: the robot's measured motion stays constant while the motion its
drive should deliver changes.

A stuck actuator keeps delivering what it delivered when it froze. While the commands stay the
same it is indistinguishable from a healthy one (and harmless); as soon as the commands move
away, the measured twist does not follow. A loss of effectiveness or a weak wheel scales the
motion, so the measured twist still follows every change of the command, only by less. The
test therefore asks: has the measured twist stayed within `tolerance` of constant over the last
`window` consecutive samples, and did the predicted motion change by at least `min_change` over
the whole run of samples the twist has stayed constant for, and has the prediction stood apart
from the measured twist for the last `confirm` samples? The last
condition keeps one lost or late command from looking like a frozen actuator: a robot that
missed the first command of a turn holds its twist for one sample and then follows (seen on
the loopback ROS fleet, whose commands go with congestion control DROP).

Noise-free it needs one command change larger than `min_change` held for `confirm` samples
(well within 0.3 s of a cruising follower's corrections, measured on the pymunk plant); a noisy
twist wider than
`tolerance` never looks frozen, so noise can delay the test but not fire it. This module knows
nothing of modes, messages or the loss estimator.
"""

from __future__ import annotations

from controller.core.fifo import Fifo


class StuckTest:
    """Per robot. `add` one consecutive sample; `gap` when the stream breaks or is excluded."""

    __slots__ = (
        "_window",
        "_confirm",
        "_tol_v",
        "_tol_w",
        "_min_v",
        "_min_w",
        "_samples",
        "_apart",
        "_run_n",
        "_v0",
        "_v1",
        "_w0",
        "_w1",
        "_p0",
        "_p1",
        "_q0",
        "_q1",
        "suspect",
        "frozen",
    )

    def __init__(
        self,
        window: int,
        tolerance_mps: float,
        tolerance_radps: float,
        min_change_mps: float,
        min_change_radps: float,
        confirm: int = 1,
    ) -> None:
        self._window = window
        self._confirm = confirm
        self._tol_v, self._tol_w = tolerance_mps, tolerance_radps
        self._min_v, self._min_w = min_change_mps, min_change_radps
        # (measured v, measured w, predicted v, predicted w), oldest first
        self._samples: Fifo[tuple[float, float, float, float]] = Fifo(maxlen=window)
        self._apart = 0  # consecutive newest samples whose prediction is apart from the twist
        # The run of consecutive samples whose measured twist has stayed within the tolerance:
        # its length (0: none yet) and the ranges over it of the measured v (_v0 to _v1) and
        # w (_w0, _w1) and the predicted v (_p0, _p1) and w (_q0, _q1). Fields, not a tuple of
        # pairs: compiled, they stay C doubles, where the pairs were five tuples a sample.
        self._run_n = 0
        self._v0 = self._v1 = self._w0 = self._w1 = 0.0
        self._p0 = self._p1 = self._q0 = self._q1 = 0.0
        # the twist has stayed put for `confirm` samples while the prediction moved away from
        # it: a frozen drive is likely, and no loss should be named for it yet (a frozen turn
        # rate reads as a loss on rotation until the window is full: channel.isolate)
        self.suspect = False
        self.frozen: tuple[float, float] | None = None  # the twist it is stuck at, once found

    def gap(self) -> None:
        self._samples.clear()
        self._apart = 0
        self._run_n = 0
        self.suspect = False

    def reset(self) -> None:
        self.gap()
        self.frozen = None

    def add(
        self, measured_v: float, measured_w: float, predicted_v: float, predicted_w: float
    ) -> bool:
        """One sample; True when the window now shows a frozen actuator."""
        samples = self._samples
        samples.append((measured_v, measured_w, predicted_v, predicted_w))
        # A command that came back to the measured value is being obeyed, as far as anyone
        # can tell: the prediction must stand apart from the twist on each of the last samples.
        apart = (
            abs(predicted_v - measured_v) >= self._min_v
            or abs(predicted_w - measured_w) >= self._min_w
        )
        self._apart = self._apart + 1 if apart else 0
        self._extend_run(measured_v, measured_w, predicted_v, predicted_w)
        # The prediction must have moved while the twist stayed put over the whole run of
        # samples the twist has stayed put for (a command that drifts slowly away from a
        # frozen drive, 1 mm/s per tick, moves less than min_change in a window but more over
        # the run; a scaled drive follows the drift and breaks the run at once).
        moved = self._p1 - self._p0 >= self._min_v or self._q1 - self._q0 >= self._min_w
        self.suspect = apart and moved and self._run_n >= self._confirm
        if len(samples) < self._window or self._apart < self._confirm or not moved:
            return False
        window = samples.items()
        mv = [s[0] for s in window]
        mw = [s[1] for s in window]
        if max(mv) - min(mv) > self._tol_v or max(mw) - min(mw) > self._tol_w:
            return False
        self.frozen = (mv[-1], mw[-1])
        return True

    @property
    def steady_samples(self) -> int:
        """How many of the newest consecutive samples the measured twist has stayed put for."""
        return self._run_n

    def _extend_run(self, mv: float, mw: float, pv: float, pw: float) -> None:
        if self._run_n > 0:
            v0, v1 = min(self._v0, mv), max(self._v1, mv)
            w0, w1 = min(self._w0, mw), max(self._w1, mw)
            if v1 - v0 <= self._tol_v and w1 - w0 <= self._tol_w:
                self._run_n += 1
                self._v0, self._v1, self._w0, self._w1 = v0, v1, w0, w1
                self._p0, self._p1 = min(self._p0, pv), max(self._p1, pv)
                self._q0, self._q1 = min(self._q0, pw), max(self._q1, pw)
                return
        self._run_n = 1
        self._v0 = self._v1 = mv
        self._w0 = self._w1 = mw
        self._p0 = self._p1 = pv
        self._q0 = self._q1 = pw
