"""Randomised ordinary driving: the operator's goals and routes, and the stalls of a busy
machine, drawn from one seed.

An operator sends, every few seconds, one of: a back-and-forth route (reversals), a goal behind
the formation, a goal beside it, a turn on the spot, or a new route while the last one is still
being driven. Now and then one of the two programs stalls for 0.3–2 s. Optionally one real
loss of effectiveness starts at a random time on a random robot, to show that detection still
works in the same driving. Everything comes from `numpy.random.default_rng(seed)`.

This module knows nothing of the controller's internals, Zenoh or the wall clock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from controller.core.formation import default_formation
from lab.closedloop import Scenario, Stall, StallSide
from protocol.messages import FaultKind, FaultSpec, GoalOp, GoalRequest, Waypoint

PERIOD_S = 0.01
ROBOTS = default_formation().robots  # the default fleet's, in formation order
ARENA_M = 6.0  # goals stay within ±ARENA_M of the origin


class Manoeuvre(enum.Enum):
    REVERSALS = "reversals"  # a route back and forth between two points
    BEHIND = "behind"  # a goal behind the formation: the leader turns through its followers
    BESIDE = "beside"  # a goal to one side
    SPIN = "spin"  # the same position, another heading: a turn on the spot
    REROUTE = "reroute"  # a new route sent soon after the previous one


@dataclass(frozen=True, slots=True)
class DrivingPlan:
    scenario: Scenario
    manoeuvres: tuple[tuple[int, Manoeuvre], ...]  # (wall tick, what was sent)
    fault: tuple[int, FaultSpec] | None  # (plant tick, fault) or None


def _clip(v: float) -> float:
    return min(max(v, -ARENA_M), ARENA_M)


def plan_driving(
    seed: int,
    duration_s: float,
    *,
    stalls: bool = True,
    fault: bool = False,
    gap_s: tuple[float, float] = (4.0, 12.0),
) -> DrivingPlan:
    """A scenario of ordinary driving for `duration_s` seconds (see the module docstring)."""
    rng = np.random.default_rng(seed)
    ticks = round(duration_s / PERIOD_S)
    requests: list[tuple[int, GoalRequest]] = []
    manoeuvres: list[tuple[int, Manoeuvre]] = []
    x, y, heading = 0.0, 0.0, 0.0  # where the last goal put the leader
    tick = round(float(rng.uniform(0.5, 2.0)) / PERIOD_S)
    kinds = tuple(Manoeuvre)
    while tick < ticks - round(3.0 / PERIOD_S):
        kind = kinds[int(rng.integers(len(kinds)))]
        if kind in (Manoeuvre.REVERSALS, Manoeuvre.REROUTE):
            length = float(rng.uniform(2.5, 5.0))
            angle = float(rng.uniform(-math.pi, math.pi))
            far = Waypoint(_clip(x + length * math.cos(angle)), _clip(y + length * math.sin(angle)))
            near = Waypoint(x, y)
            legs = int(rng.integers(2, 7))
            route = tuple(far if i % 2 == 0 else near for i in range(legs))
            requests.append((tick, GoalRequest(GoalOp.ROUTE, waypoints=route)))
            x, y, heading = route[-1].x, route[-1].y, angle
        elif kind is Manoeuvre.BEHIND:
            dist = float(rng.uniform(2.0, 4.0))
            x, y = _clip(x - dist * math.cos(heading)), _clip(y - dist * math.sin(heading))
            heading += math.pi
            requests.append((tick, GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(x, y),))))
        elif kind is Manoeuvre.BESIDE:
            left = 1.0 if float(rng.random()) < 0.5 else -1.0
            dist = float(rng.uniform(2.0, 4.0))
            x = _clip(x - left * dist * math.sin(heading))
            y = _clip(y + left * dist * math.cos(heading))
            heading += left * math.pi / 2
            requests.append((tick, GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(x, y),))))
        else:  # SPIN
            heading += float(rng.choice([-1.0, 1.0])) * float(rng.uniform(math.pi / 3, math.pi))
            wp = Waypoint(x, y, math.remainder(heading, 2 * math.pi))
            requests.append((tick, GoalRequest(GoalOp.GOAL, waypoints=(wp,))))
        manoeuvres.append((tick, kind))
        lo, hi = gap_s if kind is not Manoeuvre.REROUTE else (1.0, 3.0)
        tick += round(float(rng.uniform(lo, hi)) / PERIOD_S)
    stall_list: list[Stall] = []
    if stalls:
        tick = round(float(rng.uniform(5.0, 30.0)) / PERIOD_S)
        while tick < ticks - round(5.0 / PERIOD_S):
            who = StallSide.CONTROLLER if float(rng.random()) < 0.5 else StallSide.PLANT
            length = round(float(rng.uniform(0.3, 2.0)) / PERIOD_S)
            stall_list.append(Stall(who, tick, length))
            tick += length + round(float(rng.uniform(10.0, 40.0)) / PERIOD_S)
    injected: tuple[int, FaultSpec] | None = None
    if fault:
        robot = ROBOTS[int(rng.integers(len(ROBOTS)))]
        gamma = round(float(rng.uniform(0.1, 0.5)), 3)
        at = round(float(rng.uniform(8.0, max(9.0, duration_s - 15.0))) / PERIOD_S)
        injected = (at, FaultSpec(robot, FaultKind.LOE, gamma=gamma))
    scenario = Scenario(
        seed=seed,
        duration_s=duration_s,
        requests=tuple(requests),
        faults=(injected,) if injected else (),
        stalls=tuple(stall_list),
    )
    return DrivingPlan(scenario, tuple(manoeuvres), injected)
