"""The frozen-actuator test: the robot's measured motion stays constant while the motion its
drive should deliver changes.

A stuck actuator keeps delivering what it delivered when it froze. While the commands stay the
same it is indistinguishable from a healthy one (and harmless); as soon as the commands move
away, the measured twist does not follow. A loss of effectiveness or a weak wheel scales the
motion, so the measured twist still follows every change of the command, only by less. The
test therefore asks, over the last `window` consecutive samples: did the predicted motion change
by at least `min_change` while the measured twist stayed within `tolerance` of constant?

Noise-free it needs one command change larger than `min_change` (well within 0.3 s of a
cruising follower's corrections, measured on the pymunk plant); a noisy twist wider than
`tolerance` never looks frozen, so noise can delay the test but not fire it. This module knows
nothing of modes, messages or the loss estimator.
"""

from __future__ import annotations

from collections import deque


class StuckTest:
    """Per robot. `add` one consecutive sample; `gap` when the stream breaks or is excluded."""

    __slots__ = ("_window", "_tol_v", "_tol_w", "_min_v", "_min_w", "_samples", "frozen")

    def __init__(
        self,
        window: int,
        tolerance_mps: float,
        tolerance_radps: float,
        min_change_mps: float,
        min_change_radps: float,
    ) -> None:
        self._window = window
        self._tol_v, self._tol_w = tolerance_mps, tolerance_radps
        self._min_v, self._min_w = min_change_mps, min_change_radps
        # (measured v, measured w, predicted v, predicted w), oldest first
        self._samples: deque[tuple[float, float, float, float]] = deque(maxlen=window)
        self.frozen: tuple[float, float] | None = None  # the twist it is stuck at, once found

    def gap(self) -> None:
        self._samples.clear()

    def reset(self) -> None:
        self._samples.clear()
        self.frozen = None

    def add(
        self, measured_v: float, measured_w: float, predicted_v: float, predicted_w: float
    ) -> bool:
        """One sample; True when the window now shows a frozen actuator."""
        samples = self._samples
        samples.append((measured_v, measured_w, predicted_v, predicted_w))
        if len(samples) < self._window:
            return False
        mv = [s[0] for s in samples]
        mw = [s[1] for s in samples]
        if max(mv) - min(mv) > self._tol_v or max(mw) - min(mw) > self._tol_w:
            return False
        pv = [s[2] for s in samples]
        pw = [s[3] for s in samples]
        moved = max(pv) - min(pv) >= self._min_v or max(pw) - min(pw) >= self._min_w
        # The newest prediction must also differ from the frozen motion: a command that came
        # back to the frozen value is being obeyed, as far as anyone can tell.
        apart = abs(pv[-1] - mv[-1]) >= self._min_v or abs(pw[-1] - mw[-1]) >= self._min_w
        if moved and apart:
            self.frozen = (mv[-1], mw[-1])
            return True
        return False
