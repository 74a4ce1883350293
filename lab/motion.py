"""How well the formation holds its shape while it moves: the largest error of the pairwise
distances between robots (ground truth, so independent of any frame convention), the closest two
robots came, and the compensated robots' settling against its promise.

    run = shape_run(law=Law.TRACKING, fault=("F2", 0.4, 5.0))
    run.shape_error_m      # per tick from `from_s` after the route starts: max |d_ij − d*_ij|

The route drives the leader at its speed cap along a closed loop with turns. This module knows
nothing of processes or the command line.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.core.config import CoreConfig, Law
from controller.core.formation import Formation, default_formation
from controller.core.kinematics import Pose2, compose
from lab.closedloop import Scenario, TickRecord, run_closed_loop
from protocol.messages import FaultKind, FaultSpec, GoalOp, GoalRequest, Strategy, Trigger, Waypoint

PERIOD_S = 0.01
# A loop of straights and turns, 6 m across: long enough that the formation settles into motion.
LOOP: tuple[tuple[float, float], ...] = (
    (1.5, 0.0),
    (6.0, 0.0),
    (9.0, 3.0),
    (6.0, 6.0),
    (0.0, 6.0),
    (-3.0, 3.0),
    (0.0, 0.0),
    (1.5, 0.0),
)


def places(formation: Formation) -> dict[str, Pose2]:
    """Every robot's place relative to the root, in the root's frame (the V at rest)."""
    out: dict[str, Pose2] = {}
    for rid in formation.robots:
        chain = []
        node = formation.node(rid)
        while node.parent is not None:
            chain.append(node.offset)
            node = formation.node(node.parent)
        pose = Pose2(0.0, 0.0, 0.0)
        for offset in reversed(chain):
            pose = compose(pose, offset)
        out[rid] = pose
    return out


def pairwise_error(truth: dict[str, Pose2], ideal: dict[str, Pose2]) -> float:
    """max over pairs of | ‖p_i − p_j‖ − ‖p*_i − p*_j‖ |, m."""
    ids = sorted(truth)
    worst = 0.0
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            d = math.hypot(truth[a].x - truth[b].x, truth[a].y - truth[b].y)
            d_star = math.hypot(ideal[a].x - ideal[b].x, ideal[a].y - ideal[b].y)
            worst = max(worst, abs(d - d_star))
    return worst


@dataclass(frozen=True, slots=True)
class ShapeRun:
    law: Law
    strategy: Strategy
    fault: tuple[str, float, float] | None  # (robot, γ, onset after the route start, s)
    shape_error_m: tuple[float, ...]  # per tick in the measured span
    min_separation_m: float
    settled: tuple[tuple[str, float, float], ...]  # (robot, achieved, promised) of `settled`


def shape_run(
    *,
    law: Law = Law.TRACKING,
    strategy: Strategy = Strategy.TABLE,
    fault: tuple[str, float, float] | None = None,
    seed: int = 0,
    duration_s: float = 45.0,
    from_s: float = 1.5,
    route: Sequence[tuple[float, float]] = LOOP,
    config: CoreConfig | None = None,
) -> ShapeRun:
    """Drive the route from a settled V; measure the shape from `from_s` after the route starts
    (or after the fault's onset plus 3 s, when there is one) to the end of the route."""
    base = config or CoreConfig()
    cfg = dataclasses.replace(base, law=law, strategy=strategy)
    settle_ticks = round(6.0 / PERIOD_S)  # the V forms at the origin first
    send = GoalRequest(GoalOp.ROUTE, waypoints=tuple(Waypoint(x, y) for x, y in route))
    faults: tuple[tuple[int, FaultSpec], ...] = ()
    start_measure = settle_ticks + round(from_s / PERIOD_S)
    if fault is not None:
        robot, gamma, after_s = fault
        onset = settle_ticks + round(after_s / PERIOD_S)
        faults = ((onset, FaultSpec(robot, FaultKind.LOE, gamma=gamma)),)
        start_measure = max(start_measure, onset + round(3.0 / PERIOD_S))
    scenario = Scenario(
        seed=seed,
        duration_s=duration_s + settle_ticks * PERIOD_S,
        requests=(
            # ahead of the spawn: the V forms facing +x, as a fleet at rest would be
            (0, GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(1.5, 0.0),))),
            (settle_ticks, send),
        ),
        faults=faults,
        config=cfg,
    )
    ideal = places(default_formation())
    errors: list[float] = []
    done = [False]

    def observe(rec: TickRecord) -> None:
        if rec.tick < start_measure or done[0]:
            return
        if not rec.core.route or len(rec.core.route) == 1:
            holder = rec.output.robots[0]
            if holder.settled:
                done[0] = True  # the route is over: the V at rest is not "in motion"
                return
        truth = {t.robot: Pose2(t.pose.x, t.pose.y, t.pose.theta) for t in rec.truths}
        errors.append(pairwise_error(truth, ideal))

    run = run_closed_loop(scenario, observe)
    settled = tuple(
        (e.robot, float(e.achieved_settling_s or 0.0), math.nan)
        for e in run.events
        if e.trigger is Trigger.SETTLED
    )
    return ShapeRun(law, strategy, fault, tuple(errors), run.min_separation_m, settled)
