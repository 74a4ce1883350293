"""Closed loop with the paper's kinematic model in-process: the formation converges from random
poses, and with a loss of effectiveness on one robot the `table` strategy settles it faster
than `off` (settling time as the paper defines it, from t = 0)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.core.config import Law
from controller.core.controller import Controller
from controller.core.formation import default_formation
from controller.core.kinematics import Pose2, compose, inverse, wrap
from controller.core.settling import settling_time
from controller.core.table import builtin_table
from protocol.messages import GoalOp, GoalRequest, Mode, Strategy, Waypoint
from tests.controller.sim import TABLE_4_CONFIG, KinematicPlant, loe_at, run_lockstep

F = default_formation()
GOAL = {0: (GoalRequest(GoalOp.GOAL, (Waypoint(2.0, 0.0, 0.0),)),)}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_formation_converges_from_random_poses(seed: int) -> None:
    rng = np.random.default_rng(seed)
    poses = {
        rid: Pose2(float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
        for rid in F.robots
    }
    plant = KinematicPlant(poses)
    ctl = Controller(TABLE_4_CONFIG, F, builtin_table(), 1)
    goal = {0: (GoalRequest(GoalOp.GOAL, (Waypoint(4.0, 1.0, 0.5),)),)}
    trace = run_lockstep(ctl, plant, 3000, requests=goal)
    assert trace.transitions() == []
    last = trace.outputs[-1]
    assert all(r.mode is Mode.NOMINAL for r in last.robots)
    assert max(r.error_m for r in last.robots) < 0.03  # ε = 2 cm bounds the lateral error
    assert all(r.settled for r in last.robots)
    lead = plant.robots["L"].pose
    assert math.hypot(lead.x - 4.0, lead.y - 1.0) < 0.03
    for rid in F.robots[1:]:  # the geometry: each robot where its offset says
        node = F.node(rid)
        assert node.parent is not None
        rel = compose(inverse(plant.robots[node.parent].pose), plant.robots[rid].pose)
        assert math.hypot(rel.x - node.dx, rel.y - node.dy) < 0.06, rid
        assert abs(wrap(rel.theta - node.dtheta)) < 0.1, rid


def _settle(strategy: Strategy, robot: str, gamma: float, seed: int) -> float:
    rng = np.random.default_rng(seed)
    poses = {}
    for rid in F.robots:
        p = F.placement(rid)
        poses[rid] = Pose2(
            p.x + float(rng.uniform(-1, 1)),
            p.y + float(rng.uniform(-1, 1)),
            float(rng.uniform(-1, 1)),
        )
    plant = KinematicPlant(poses)
    # The paper's method on the paper's law.
    cfg = dataclasses.replace(TABLE_4_CONFIG, strategy=strategy, law=Law.PAPER)
    ctl = Controller(cfg, F, builtin_table(), 1)
    trace = run_lockstep(ctl, plant, 1500, schedule=loe_at({10: {robot: gamma}}), requests=GOAL)
    modes = {r.mode for o in trace.outputs for r in o.robots if r.robot == robot}
    expected = Mode.COMPENSATED if strategy is Strategy.TABLE else Mode.DETECTED
    assert expected in modes
    return settling_time(trace.t, trace.errors(robot))


@pytest.mark.parametrize(("robot", "gamma"), [("L", 0.5), ("F1", 0.4)])
@pytest.mark.parametrize("seed", [2, 4])
def test_table_settles_faster_than_off(robot: str, gamma: float, seed: int) -> None:
    table = _settle(Strategy.TABLE, robot, gamma, seed)
    off = _settle(Strategy.OFF, robot, gamma, seed)
    assert math.isfinite(table)
    assert table < (off if math.isfinite(off) else math.inf)
    assert table < 0.8 * off or not math.isfinite(off)
