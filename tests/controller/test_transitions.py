"""Every transition of the mode table is exercised, through the Controller, by scripted runs of
one robot in the kinematic plant: faults, lost states, plant restarts and target changes."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from controller.core.api import TickInput
from controller.core.modes import TRANSITIONS, Trigger
from protocol.messages import Event, GoalOp, GoalRequest, Mode, Strategy, Waypoint
from tests.controller.sim import KinematicPlant, solo

M = Mode


@dataclass
class Script:
    ticks: int
    gamma: dict[int, float] = field(default_factory=dict)  # tick -> loe from then on
    drop: tuple[range, ...] = ()  # ticks whose states the core does not get
    restart: tuple[int, ...] = ()  # ticks at which the plant restarts (new session)
    target: dict[int, float] = field(default_factory=dict)  # tick -> y_target request
    stuck: tuple[int, ...] = ()  # ticks from which the robot's wheels are frozen
    unstuck: tuple[int, ...] = ()  # ticks at which they turn again
    reset: tuple[int, ...] = ()  # ticks at which an operator asks for a re-test
    goals: dict[int, tuple[float, float]] = field(default_factory=dict)  # tick -> new goal
    config: dict[str, object] = field(default_factory=dict)


def play(script: Script) -> list[Event]:
    ctl, plant = solo(**script.config)
    events: list[Event] = []
    for k in range(script.ticks):
        if k in script.restart:
            pose = plant.robots["R"].pose
            plant = KinematicPlant({"R": pose}, limits=plant.limits, session=plant.session + 1)
        if k in script.gamma:
            plant.robots["R"].gamma = script.gamma[k]
        if k in script.stuck:
            plant.robots["R"].stuck = True
        if k in script.unstuck:
            plant.robots["R"].stuck = False
        states = plant.states()
        if any(k in r for r in script.drop):
            states = ()
        reqs: tuple[GoalRequest, ...] = ()
        if k in script.target:
            reqs = (GoalRequest(GoalOp.TARGET, target_settling_s=script.target[k]),)
        if k in script.reset:
            reqs = (GoalRequest(GoalOp.RESET, robot="R"),)
        if k in script.goals:
            reqs = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(*script.goals[k]),)),)
        out = ctl.step(TickInput(k, k * 0.01, states, requests=reqs))
        events += out.events
        plant.receive(out.commands)
        plant.advance()
    return events


def edges(events: list[Event]) -> list[tuple[Mode, Trigger, Mode]]:
    moves = [e for e in events if e.from_mode is not e.to_mode]
    return [(e.from_mode, e.trigger, e.to_mode) for e in moves if e.trigger is not None]


D, C, S, N, X, ST = M.DETECTED, M.COMPENSATED, M.SATURATED, M.NOMINAL, M.FAILED, M.STALE
T = Trigger
SCRIPTS: dict[str, tuple[Script, list[tuple[Mode, Trigger, Mode]]]] = {
    "compensate-saturate-stale-clear": (
        Script(
            800,
            gamma={100: 0.4, 330: 0.0},
            drop=(range(260, 290), range(650, 680)),
            target={200: 1.6, 230: 2.0},
        ),
        [
            (N, T.DETECT, D),
            (D, T.COMPENSATE, C),
            (C, T.SATURATE, S),
            (S, T.COMPENSATE, C),
            (C, T.LOSE, ST),
            (ST, T.RESUME, C),
            (C, T.CLEAR, N),
            (N, T.LOSE, ST),
            (ST, T.RESUME, N),
        ],
    ),
    "saturate-stale-clear": (
        # y_target 1.52 s is below the floor c of every γ ≥ 0.21 (a target below every
        # level's floor, 1.51 s, is refused at start): saturated while γ̂ is near 0.4
        Script(
            600,
            gamma={100: 0.4, 300: 0.0},
            drop=(range(200, 230),),
            config={"target_settling_s": 1.52},
        ),
        [
            (N, T.DETECT, D),
            (D, T.SATURATE, S),
            (S, T.LOSE, ST),
            (ST, T.RESUME, S),
            (S, T.CLEAR, N),
        ],
    ),
    "detected-stale-clear (off)": (
        Script(
            600,
            gamma={100: 0.4, 300: 0.0},
            drop=(range(200, 230),),
            config={"strategy": Strategy.OFF},
        ),
        [(N, T.DETECT, D), (D, T.LOSE, ST), (ST, T.RESUME, D), (D, T.CLEAR, N)],
    ),
    "fail-stale-reset (off)": (
        Script(
            400,
            gamma={100: 0.97},
            drop=(range(200, 230),),
            restart=(300,),
            config={"strategy": Strategy.OFF},
        ),
        [
            (N, T.DETECT, D),
            (D, T.FAIL, X),
            (X, T.LOSE, ST),
            (ST, T.RESUME, X),
            (X, T.RESET, N),
        ],
    ),
    "compensated-fail": (
        Script(500, gamma={100: 0.4, 200: 0.97}, config={"target_settling_s": 10.0}),
        [(N, T.DETECT, D), (D, T.COMPENSATE, C), (C, T.FAIL, X)],
    ),
    "saturated-fail": (
        Script(500, gamma={100: 0.7, 200: 0.97}),
        [(N, T.DETECT, D), (D, T.SATURATE, S), (S, T.FAIL, X)],
    ),
    "detected-reset (off)": (
        Script(300, gamma={100: 0.4}, restart=(200,), config={"strategy": Strategy.OFF}),
        [(N, T.DETECT, D), (D, T.RESET, N)],
    ),
    "compensated-reset": (
        Script(300, gamma={100: 0.4}, restart=(200,)),
        [(N, T.DETECT, D), (D, T.COMPENSATE, C), (C, T.RESET, N)],
    ),
    "saturated-reset": (
        Script(300, gamma={100: 0.7}, restart=(200,)),
        [(N, T.DETECT, D), (D, T.SATURATE, S), (S, T.RESET, N)],
    ),
    # A frozen actuator is found once the command moves away from what it delivers: a new goal
    # behind the robot asks it to turn.
    "stuck-recover": (
        Script(
            700,
            stuck=(100,),
            unstuck=(300,),
            goals={110: (-5.0, 3.0)},
            config={"probe_interval_s": 1.0},
        ),
        [(N, T.STUCK, X), (X, T.RECOVER, N)],
    ),
    "detected-stuck (off)": (
        Script(
            400,
            gamma={100: 0.4},
            stuck=(200,),
            goals={210: (-5.0, 3.0)},
            config={"strategy": Strategy.OFF},
        ),
        [(N, T.DETECT, D), (D, T.STUCK, X)],
    ),
    # The operator's reset of a robot still stuck: found stuck again at once.
    "compensated-stuck-operator": (
        Script(500, gamma={100: 0.4}, stuck=(200,), goals={210: (-5.0, 3.0)}, reset=(400,)),
        [
            (N, T.DETECT, D),
            (D, T.COMPENSATE, C),
            (C, T.STUCK, X),
            (X, T.OPERATOR, N),
            (N, T.STUCK, X),
        ],
    ),
    "saturated-stuck": (
        Script(400, gamma={100: 0.7}, stuck=(200,), goals={210: (-5.0, 3.0)}),
        [(N, T.DETECT, D), (D, T.SATURATE, S), (S, T.STUCK, X)],
    ),
    # A reset re-tests from nothing: a loss still there is found again (after the noise
    # warm-up of a fresh estimator).
    "operator (compensated, saturated)": (
        Script(600, gamma={100: 0.4, 300: 0.7}, reset=(200, 400)),
        [
            (N, T.DETECT, D),
            (D, T.COMPENSATE, C),
            (C, T.OPERATOR, N),
            (N, T.DETECT, D),
            (D, T.COMPENSATE, C),
            (C, T.SATURATE, S),
            (S, T.OPERATOR, N),
            (N, T.DETECT, D),
            (D, T.SATURATE, S),
        ],
    ),
    "detected-operator (off)": (
        Script(300, gamma={100: 0.4}, reset=(200,), config={"strategy": Strategy.OFF}),
        [(N, T.DETECT, D), (D, T.OPERATOR, N), (N, T.DETECT, D)],
    ),
    "stale-reset": (
        Script(200, drop=(range(100, 140),), restart=(120,)),
        [(N, T.LOSE, ST), (ST, T.RESET, N)],
    ),
}


@pytest.fixture(scope="module")
def played() -> dict[str, list[tuple[Mode, Trigger, Mode]]]:
    return {name: edges(play(script)) for name, (script, _) in SCRIPTS.items()}


@pytest.mark.parametrize("name", SCRIPTS)
def test_script(name: str, played: dict[str, list[tuple[Mode, Trigger, Mode]]]) -> None:
    assert played[name] == SCRIPTS[name][1]


def test_every_transition_is_exercised(played: dict[str, list[tuple[Mode, Trigger, Mode]]]) -> None:
    seen = {edge for run in played.values() for edge in run}
    table = {(t.source, t.trigger, t.target) for t in TRANSITIONS}
    assert seen <= table  # nothing outside the table ever happens
    assert table - seen == set()
