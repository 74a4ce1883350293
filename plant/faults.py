"""The fault book: which faults the plant holds, since when and until when.

`FaultBook.set` validates a `FaultSpec` against the robots (the spec validated its own fields),
assigns it the next id (1, 2, ... in this plant session) and snaps its start and end to control
steps; `clear` removes all, one robot's or one id; `list` reports them; `expire` drops the ended.
Refusals raise `FaultRefused` with a reason meant for a human at a shell.

Time is plant time. A fault takes effect at the first control step starting at or after its
start time, and acts on the steps k with start_tick <= k < end_tick: actuator faults on the
motion delivered during step k -> k+1, sensor and comms faults on the state measured at tick k.

This module does not know the fault formulas (plant.fault_models), pymunk, Zenoh or the clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from protocol.errors import FtcError
from protocol.messages import ActiveFault, FaultKind, FaultSpec

ACTUATOR_KINDS = frozenset(
    {FaultKind.LOE, FaultKind.WHEEL, FaultKind.STUCK, FaultKind.RAMP, FaultKind.INTERMITTENT}
)
MEASUREMENT_KINDS = frozenset({FaultKind.NOISE, FaultKind.BIAS, FaultKind.DROP})
# A peer must not be able to grow the plant without bound (docs/PLANT.md).
MAX_FAULTS = 256
# Times within this many control periods of a step boundary are on it (float round-off).
_TICK_EPS = 1e-9


class FaultRefused(FtcError):
    """A fault request the plant will not carry out; `reason` says why, in words."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class HeldFault:
    """A fault in the book with its start and end as control-step indices."""

    fault: ActiveFault
    start_tick: int
    end_tick: int | None  # None: until cleared

    @property
    def id(self) -> int:
        return self.fault.id

    @property
    def spec(self) -> FaultSpec:
        return self.fault.spec

    def active_at(self, tick: int) -> bool:
        return self.start_tick <= tick and (self.end_tick is None or tick < self.end_tick)


class FaultBook:
    """Every fault of one plant session, in the order they were set (= id order)."""

    def __init__(
        self, robots: Sequence[str], control_period_s: float, max_faults: int = MAX_FAULTS
    ) -> None:
        self._robots = tuple(robots)
        self._known = frozenset(self._robots)
        self._period_s = control_period_s
        self._max = max_faults
        self._next_id = 1
        self._held: dict[int, HeldFault] = {}
        self._by_robot: dict[str, tuple[HeldFault, ...]] = {r: () for r in self._robots}
        self._order = {r: i for i, r in enumerate(self._robots)}
        self._faulted: tuple[int, ...] = ()

    def __len__(self) -> int:
        return len(self._held)

    def tick_at(self, t_s: float) -> int:
        """The first control step starting at or after plant time `t_s`."""
        return max(0, math.ceil(t_s / self._period_s - _TICK_EPS))

    def _check_robot(self, robot: str) -> None:
        if robot not in self._known:
            raise FaultRefused(f"unknown robot {robot!r} (known: {', '.join(self._robots)})")

    def set(self, spec: FaultSpec, now_s: float) -> ActiveFault:
        """Hold `spec`, starting at `at_s` (a past time means now), now + `after_s`, or now.

        `now_s` is the plant time of the request: the next step to run starts there. Raises
        FaultRefused for an unknown robot or a full book.
        """
        self._check_robot(spec.robot)
        if len(self._held) >= self._max:
            raise FaultRefused(f"the plant already holds {self._max} faults: clear some first")
        now_tick = self.tick_at(now_s)
        if spec.at_s is not None:
            start_tick = max(now_tick, self.tick_at(spec.at_s))
        elif spec.after_s is not None:
            start_tick = self.tick_at(now_tick * self._period_s + spec.after_s)
        else:
            start_tick = now_tick
        end_tick = None
        if spec.duration_s is not None:
            end_tick = start_tick + max(1, math.ceil(spec.duration_s / self._period_s - _TICK_EPS))
        fault = ActiveFault(
            id=self._next_id,
            spec=spec,
            start_t=start_tick * self._period_s,
            end_t=None if end_tick is None else end_tick * self._period_s,
        )
        self._next_id += 1
        self._held[fault.id] = HeldFault(fault, start_tick, end_tick)
        self._reindex(spec.robot)
        return fault

    def clear(
        self, robot: str | None = None, fault_id: int | None = None
    ) -> tuple[ActiveFault, ...]:
        """Remove one fault (`fault_id`), one robot's, or all; return those removed.

        Raises FaultRefused for an unknown robot, an id not held, or an id of another robot.
        """
        if robot is not None:
            self._check_robot(robot)
        if fault_id is not None:
            held = self._held.get(fault_id)
            if held is None:
                ids = ", ".join(str(i) for i in self._held) or "none"
                raise FaultRefused(f"no fault with id {fault_id} (held: {ids})")
            if robot is not None and held.spec.robot != robot:
                raise FaultRefused(
                    f"fault {fault_id} is on robot {held.spec.robot!r}, not {robot!r}"
                )
            doomed = [held]
        else:
            doomed = [h for h in self._held.values() if robot is None or h.spec.robot == robot]
        return self._remove(doomed)

    def list(self) -> tuple[ActiveFault, ...]:
        """Every fault held (scheduled or in effect), in id order."""
        return tuple(h.fault for h in self._held.values())

    def held(self, robot: str) -> tuple[HeldFault, ...]:
        """The faults of `robot` (scheduled or in effect), in the order they were set."""
        return self._by_robot[robot]

    def faulted(self) -> tuple[int, ...]:
        """The positions (in the robots' order this book was made with) of the robots that hold
        any fault, ascending: the only robots whose motion or measurement a fault can touch."""
        return self._faulted

    def expire(self, tick: int) -> tuple[ActiveFault, ...]:
        """Remove the faults that act on no step from `tick` on; return them."""
        if not self._held:
            return ()
        return self._remove(
            [h for h in self._held.values() if h.end_tick is not None and h.end_tick <= tick]
        )

    def _remove(self, doomed: Sequence[HeldFault]) -> tuple[ActiveFault, ...]:
        for held in doomed:
            del self._held[held.id]
        for robot in {h.spec.robot for h in doomed}:
            self._reindex(robot)
        return tuple(h.fault for h in doomed)

    def _reindex(self, robot: str) -> None:
        # Kept per robot so that the simulator's inner loop reads one tuple per robot and step.
        self._by_robot[robot] = tuple(h for h in self._held.values() if h.spec.robot == robot)
        self._faulted = tuple(sorted(self._order[r] for r, held in self._by_robot.items() if held))
