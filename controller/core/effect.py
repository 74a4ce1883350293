"""What a drive with a loss of effectiveness delivers of its command: `kept(loss)`.

Every rule that compensates a loss divides by it: the gain strategy's feedforward and the
`inverse` strategy's command, the goal holder's speed cap, the stopping cap, the pace, the
safety layer's view of what a robot delivers, and the inversion of a loss on rotation or a weak
wheel. A loss near 1 is a failure (γ_fail, 0.9 by default, after `fail_ticks` of it), not
something to divide by: each of them divides by `kept(loss)`, never less than `KEEP_MIN`, so
that they all take the same largest compensation (10×) while a robot waits to be declared
FAILED.

This module knows nothing of robots, modes or messages.
"""

from __future__ import annotations

from typing import Final

KEEP_MIN: Final = 0.1  # = 1 − γ_fail's default: a larger loss is compensated as if it were 0.9


def kept(loss: float) -> float:
    """1 − loss, never below KEEP_MIN (a loss at or above 1 − KEEP_MIN keeps KEEP_MIN)."""
    return max(1.0 - loss, KEEP_MIN)
