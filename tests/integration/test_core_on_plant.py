"""The controller core on the real pymunk plant, in-process and in lockstep (no Zenoh): the
two halves agree on the kinematics, so a healthy fleet never looks faulty."""

from __future__ import annotations

import pytest

from controller.core.api import TickInput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import default_formation
from controller.core.table import builtin_table
from plant.scene import default_scene
from plant.sim import Simulator
from protocol.messages import Event, GoalOp, GoalRequest, Mode, Waypoint

pytestmark = pytest.mark.timeout(120)
GOAL = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(4.0, 0.0),)),)


def _run(seed: int, ticks: int, double_every: int = 0) -> tuple[list[Event], Controller]:
    sim = Simulator(default_scene(), seed=seed, session=1)
    core = Controller(CoreConfig(), default_formation(), builtin_table(), 7)
    events: list[Event] = []
    for k in range(ticks):
        steps = 2 if double_every and k % double_every == 0 else 1
        for _ in range(steps):
            out = core.step(TickInput(k, sim.t, sim.states(), True, GOAL if k == 0 else ()))
            for cmd in out.commands:
                sim.command(cmd)  # the plant keeps the newest: the first of two is skipped
            events.extend(out.events)
        sim.step()
    return events, core


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_healthy_formation_converges_without_false_detection(seed: int) -> None:
    events, core = _run(seed, 1800)
    assert events == []
    assert all(core.mode(r) is Mode.NOMINAL for r in core.robots)


def test_commands_the_plant_skips_are_not_mistaken_for_a_fault() -> None:
    """In real time two commands can arrive within one plant step; the plant applies the newest
    from the motion it delivered last, so its acceleration limit can shape the jump. The
    predictor models that (tracking.RobotTrack.drive), or this reads as a loss of ~7 %."""
    events, _ = _run(2, 600, double_every=3)
    assert [e for e in events if e.to_mode is Mode.DETECTED] == []
