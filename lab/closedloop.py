"""The controller core driving the pymunk plant in one process, tick by tick, with the stalls of
real time reproduced on purpose.

    run = run_closed_loop(Scenario(seed=3, duration_s=60.0, requests=..., faults=..., stalls=...))
    run.events            # every Event the core emitted
    run.min_separation_m  # closest two robot centres ever were (ground truth)

One plant tick per core tick, except during a `Stall`:

* `CONTROLLER` stall: the plant keeps stepping but the core is not run (a controller process
  stopped, or starved of CPU): the robots hold the last command until the plant's command timeout
  makes them brake. When the core runs again it first sees, for a few ticks, states that lag
  behind (the backlog its receive buffer delivers), then the current ones.
* `PLANT` stall: the core keeps ticking but the plant neither steps nor publishes (a stopped
  plant process); the robots go STALE. When it resumes, the plant runs the missed steps back to
  back, `CATCH_UP_STEPS` per core tick, as its real-time pacer does, so the core sees only every
  few states.

Everything is a function of the scenario: two runs give identical results. This module knows
nothing of Zenoh, processes, the wall clock or the command line.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import Formation, default_formation
from controller.core.table import CoefficientTable, builtin_table
from plant.scene import Scene, default_scene
from plant.sim import Simulator
from protocol.messages import Event, FaultSpec, GoalRequest, RobotState

PLANT_SESSION = 1
CONTROLLER_SESSION = 2
T = TypeVar("T")
CATCH_UP_STEPS = 8  # plant steps per core tick while a resumed plant catches up
BACKLOG_TICKS = 3  # core ticks that see lagging states after a controller stall


class StallSide(enum.Enum):
    CONTROLLER = "controller"
    PLANT = "plant"


@dataclass(frozen=True, slots=True)
class Stall:
    side: StallSide
    start_tick: int  # wall tick at which it begins
    ticks: int  # how long, in control periods


@dataclass(frozen=True, slots=True)
class Scenario:
    seed: int
    duration_s: float
    requests: tuple[tuple[int, GoalRequest], ...] = ()  # (wall tick, request)
    faults: tuple[tuple[int, FaultSpec], ...] = ()  # (plant tick, fault)
    stalls: tuple[Stall, ...] = ()
    config: CoreConfig = field(default_factory=CoreConfig)
    formation: Formation = field(default_factory=default_formation)
    table: CoefficientTable = field(default_factory=builtin_table)
    scene: Scene = field(default_factory=default_scene)


@dataclass(frozen=True, slots=True)
class TickRecord:
    """What an observer sees after each core tick (for analyses beyond the events)."""

    tick: int  # plant tick the core answered
    t: float  # plant time
    output: TickOutput
    true_min_separation_m: float
    core: Controller  # read-only views (e.g. `excluded(robot)`); do not step it


@dataclass(frozen=True, slots=True)
class ClosedLoopRun:
    scenario: Scenario
    events: tuple[Event, ...]
    fault_ticks: tuple[tuple[int, FaultSpec], ...]  # when each fault took effect (plant tick)
    min_separation_m: float  # closest pair of robot centres over the run (ground truth)
    ticks: int  # plant ticks simulated
    core: Controller


def _true_min_separation(sim: Simulator) -> float:
    poses = [(t.pose.x, t.pose.y) for t in sim.truths()]
    best = math.inf
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            best = min(best, math.hypot(poses[i][0] - poses[j][0], poses[i][1] - poses[j][1]))
    return best


def run_closed_loop(
    scenario: Scenario, observe: Callable[[TickRecord], None] | None = None
) -> ClosedLoopRun:
    """Simulate `scenario` for its duration of real time; `observe` sees every core tick.

    Time runs in control periods of the "wall clock" (`wall`): requests and stalls are given in
    it, faults in plant ticks (the plant schedules them itself). Without plant stalls the two
    are the same tick."""
    sim = Simulator(scenario.scene, seed=scenario.seed, session=PLANT_SESSION)
    core = Controller(scenario.config, scenario.formation, scenario.table, CONTROLLER_SESSION)
    period = sim.control_period_s
    end = round(scenario.duration_s / period)
    requests = _by_tick(scenario.requests)
    faults = _by_tick(scenario.faults)
    starts = _by_tick([(s.start_tick, s) for s in scenario.stalls])
    events: list[Event] = []
    applied: list[tuple[int, FaultSpec]] = []
    history: list[tuple[RobotState, ...]] = [sim.states()]  # newest last: the backlog
    min_sep = _true_min_separation(sim)
    frozen = {StallSide.CONTROLLER: -1, StallSide.PLANT: -1}  # stalled while wall < this
    owed = 0  # plant steps a resumed plant still has to catch up
    backlog = 0  # core ticks still to see lagging states
    for wall in range(end):
        for stall in starts.get(wall, ()):
            frozen[stall.side] = max(frozen[stall.side], wall + stall.ticks)
            if stall.side is StallSide.PLANT:
                owed += stall.ticks
            else:
                backlog = BACKLOG_TICKS
        if wall >= frozen[StallSide.CONTROLLER]:
            states = history[max(0, len(history) - 1 - backlog)]
            backlog = max(0, backlog - 1)
            out = core.step(
                TickInput(
                    wall,
                    wall * period,
                    states,
                    plant_alive=True,
                    requests=tuple(requests.get(wall, ())),
                )
            )
            for cmd in out.commands:
                sim.command(cmd)
            events.extend(out.events)
            if observe is not None:
                observe(TickRecord(sim.tick, sim.t, out, min_sep, core))
        if wall >= frozen[StallSide.PLANT]:
            extra = min(owed, CATCH_UP_STEPS - 1)
            owed -= extra
            for _ in range(1 + extra):
                for spec in faults.get(sim.tick, ()):
                    sim.set_fault(spec)
                    applied.append((sim.tick, spec))
                sim.step()
                history.append(sim.states())
                del history[: -BACKLOG_TICKS - 1]
                min_sep = min(min_sep, _true_min_separation(sim))
    return ClosedLoopRun(scenario, tuple(events), tuple(applied), min_sep, sim.tick, core)


def _by_tick(items: Sequence[tuple[int, T]]) -> dict[int, list[T]]:
    out: dict[int, list[T]] = {}
    for tick, item in items:
        out.setdefault(tick, []).append(item)
    return out
