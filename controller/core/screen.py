"""Which residual samples are evidence about a robot's actuators, and which are not.

The loss estimator assumes that a robot moves as its drive makes it move. A sample breaks that
assumption, and must not reach the estimator, when:

* **contact**: the robot is within touching distance of another robot (or parted from it less
  than `contact_holdoff_ticks` ago). A push moves a robot along *and* across its path, suddenly;
  measured on the pymunk plant, a follower driving into a neighbour at 1 m/s reads as a loss of
  0.43–0.48 with a lateral residual of 0.8–5 mm per tick, where a loss of effectiveness has none.
* **push**: the lateral residual is larger than any actuator fault of the model explains (an
  obstacle the controller does not know of), with the same hold-off.
* **transient**: within `transient_holdoff_ticks` after the stream was broken in a way that
  leaves the drive's state unknown (a resume from STALE, a command timeout, a new plant session).

Each rule is a pure function of the tick's poses, the sample and a per-robot hold-off; ticks
are the plant's (`RobotState.tick`), so a stalled controller or a replay decides identically.
This module knows nothing of modes, gains, messages or the estimator's statistics.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from controller.core.pairs import ARRAY_MIN_POINTS, Pairs, near_pair_arrays, near_pairs
from controller.core.statics import hypot


class Exclusion(enum.Enum):
    """Why a sample is not evidence (docs/CONTROLLER.md, "Exclusion rules")."""

    CONTACT = "contact"
    PUSH = "push"
    TRANSIENT = "transient"


def nearest_neighbours(
    ids: list[str], xs: list[float], ys: list[float], within_m: float
) -> dict[str, tuple[str, float]]:
    """For each robot `ids[k]` at (`xs[k]`, `ys[k]`) with another robot closer than `within_m`:
    (that robot, distance in m), the nearest one (the smaller id between two as near). Linear
    in the number of robots: the pairs that may be that close come from the grid of
    controller.core.pairs (on numpy arrays from ARRAY_MIN_POINTS robots on), and each is
    measured once, with `math.hypot`. The caller's lists, not poses: it has the numbers."""
    if within_m <= 0.0 or len(ids) < 2:
        return {}
    pairs: Pairs | None = None
    if len(ids) >= ARRAY_MIN_POINTS:
        x, y = np.array(xs), np.array(ys)
        found_pairs = near_pair_arrays(x, y, within_m)
        if found_pairs is not None:
            first, second = found_pairs
            dx, dy = x[second] - x[first], y[second] - y[first]
            # A superset of the pairs hypot puts within reach (its rounding is ~1e-16).
            close = dx * dx + dy * dy <= within_m * within_m * (1.0 + 1e-9)
            pairs = tuple(zip(first[close].tolist(), second[close].tolist(), strict=True))
    if pairs is None:
        pairs = near_pairs(xs, ys, within_m)
    found: dict[str, tuple[str, float]] = {}
    reach2 = within_m * within_m * (1.0 + 1e-9)  # as on arrays: hypot only for the near ones
    for i, j in pairs:
        dx, dy = xs[j] - xs[i], ys[j] - ys[i]
        if dx * dx + dy * dy > reach2:
            continue
        d = hypot(dx, dy)
        if d < within_m:
            _offer(found, ids[i], ids[j], d)
            _offer(found, ids[j], ids[i], d)
    return found


def _offer(found: dict[str, tuple[str, float]], rid: str, other: str, d: float) -> None:
    """`other`, `d` away, is `rid`'s nearest if it is nearer than the one held (or as near,
    with the smaller id): the order in which the pairs come does not change the answer."""
    held = found.get(rid)
    if held is None or (d, other) < (held[1], held[0]):
        found[rid] = (other, d)


class SampleScreen:
    """The hold-offs of one robot: until which plant tick its samples are not evidence, and why.

    The push test compares each sample's lateral residual with a running scale of the lateral
    residuals of *every* consecutive sample (an EWMA of lateral², each update clipped at the
    test's own threshold, so one push cannot inflate it while a real change of the sensor noise
    is followed within a few samples), not with the estimator's noise floor, which only learns
    from the samples this screen lets through."""

    __slots__ = (
        "_contact_holdoff",
        "_transient_holdoff",
        "_push_sigma",
        "_push_min",
        "_scale_ticks",
        "_warmup",
        "_until",
        "_why",
        "_scale_sq",
        "_seen",
        "touching",
    )

    def __init__(
        self,
        contact_holdoff_ticks: int,
        transient_holdoff_ticks: int,
        *,
        push_sigma: float = 8.0,
        push_min_m: float = 5.0e-4,
        scale_ticks: int = 100,
        warmup: int = 25,
    ) -> None:
        self._contact_holdoff = contact_holdoff_ticks
        self._transient_holdoff = transient_holdoff_ticks
        self._push_sigma = push_sigma
        self._push_min = push_min_m
        self._scale_ticks = scale_ticks
        self._warmup = warmup
        self._until = -1  # samples ending at a tick <= this are excluded
        self._why: Exclusion | None = None
        self._scale_sq = 0.0
        self._seen = 0
        self.touching: str | None = None  # the robot it is in contact with now, if any

    def lateral(self, tick: int, lateral_m: float) -> bool:
        """Screen one sample's lateral residual; True (and a hold-off) when it was pushed."""
        limit = self._push_sigma * math.sqrt(self._scale_sq) + self._push_min
        pushed = self._seen >= self._warmup and abs(lateral_m) > limit
        self._seen += 1
        clipped = min(abs(lateral_m), limit) if self._seen > self._warmup else abs(lateral_m)
        self._scale_sq += (clipped * clipped - self._scale_sq) / min(self._seen, self._scale_ticks)
        if pushed:
            self._hold(tick + self._contact_holdoff, Exclusion.PUSH)
        return pushed

    def transient(self, tick: int) -> None:
        """The stream broke at `tick` in a way that leaves the drive's state unknown."""
        self._hold(tick + self._transient_holdoff, Exclusion.TRANSIENT)

    def contact(self, tick: int, other: str | None) -> bool:
        """The robot is (`other` set) or is not in contact at `tick`; True when a contact begins."""
        began = other is not None and self.touching is None
        self.touching = other
        if other is not None:
            self._hold(tick + self._contact_holdoff, Exclusion.CONTACT)
        return began

    def excluded(self, tick: int) -> Exclusion | None:
        """Why the sample ending at plant tick `tick` is not evidence; None when it is."""
        return self._why if tick <= self._until else None

    def reset(self) -> None:
        self._until, self._why, self.touching = -1, None, None
        self._scale_sq, self._seen = 0.0, 0

    def _hold(self, until: int, why: Exclusion) -> None:
        if until >= self._until:
            self._until, self._why = until, why
