"""The settling time the controller promises each compensated robot (RobotStatus.
predicted_settling_s): its own tier's curve at its gain, and later by as much as the place it
follows is promised later than a healthy one would settle.

A per-tier curve is measured with the robot faulty alone (docs/CALIBRATION.md): its parents
healthy. A follower cannot settle before the robot its place hangs on, so when that robot is
itself slowed by a fault, the delay passes down the chain:

    promise(i) = own(i) + delay(anchor(i))
    delay(i)   = max(0, promise(i) − healthy(i))   if i is compensated
               = delay(anchor(i))                  otherwise (the goal holder: 0)

`own(i)` is the table's settling time at i's loss and gain (gains.GainResolution), `healthy(i)`
the same tier's at x_nom and the table's smallest loss: γ = 0 in the shipped tables; a table
without that level (Table 4) gives its smallest loss's time, a little slow, so a child's promise
comes out a little early rather than late.

Pure functions of their arguments; this module knows nothing of modes, messages or time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from controller.core.table import CoefficientTable, OutOfRangePolicy


def healthy_settling_s(
    table: CoefficientTable, tier: int, x_nom: float, policy: OutOfRangePolicy
) -> float:
    """The tier's settling time at x_nom and the smallest loss of its curves (docstring)."""
    lowest = table.of_tier(tier)[0].gamma
    return table.coefficients(lowest, policy, tier).settling_s(x_nom)


def promises(
    order: Iterable[str],
    anchor_of: Callable[[str], str | None],
    own_s: Mapping[str, float | None],
    healthy_s: Mapping[str, float],
) -> dict[str, float]:
    """Each compensated robot's promise (those with an `own_s`), from `order`: every robot
    after the robot it references (placement's reference order)."""
    if not own_s:
        return {}  # no robot compensated (every nominal tick): no chain to walk
    delay: dict[str, float] = {}
    out: dict[str, float] = {}
    for rid in order:
        anchor = anchor_of(rid)
        inherited = 0.0 if anchor is None else delay.get(anchor, 0.0)
        own = own_s.get(rid)
        if own is None:
            delay[rid] = inherited
            continue
        out[rid] = own + inherited
        delay[rid] = max(0.0, out[rid] - healthy_s[rid])
    return out
