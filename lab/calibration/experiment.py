"""One experiment of the paper's method, in-process: the plant's physics and the controller core in
lockstep, tick by tick, and the settling time of every robot measured from the error series.

    setup = Setup(default_scene(), default_formation())
    result = run_trial(setup, Trial(gamma=0.4, gain=2.0, seed=0))
    result.settling_s        # per robot, formation order; NaN: never settled within the horizon
    result.formation_s       # max over robots; NaN if any robot never settled

A calibration trial (§9.2, §13 of the paper) has the loss of effectiveness γ on every robot and
the scalar gain held at x for the whole run (strategy `off`, x_nom = x), and measures one leg:
the leader drives to a goal `goal_ahead_m` straight ahead of its pose, keeping its heading. Where
the leg starts is the setup's `start`: SCATTERED (the paper's) from the scene's seeded poses,
with the fault from t = 0; SETTLED from a formation that first drove, healthy, to such a goal and
came to rest, the fault appearing with the measured leg's goal. SETTLED is the leg a fault at
runtime disturbs. A *per-robot* trial (`Setup.robot`, what `calibrate --per-tier` runs for one
robot of each formation tier) is that leg as the controller lives it at runtime: the fault on
that robot alone, detected, estimated and compensated by the running core (strategy `table`)
with the gain held at x, the other robots healthy at x_nom; what is fitted is that robot's
*arrival*: its settling time to its final place. Those tables are what the controller's promise
(predicted_settling_s) speaks of. A compensation trial (`run_compensation`) starts the same way,
with the strategy under test instead of a held gain and the fault on the chosen robots.

Settling time (paper §11): the time after which a robot's error stays within `settle_fraction` of
its value at the start of the leg (the first tick, with the goal already set), never narrower
than `settle_floor_m` (default: the law's precision ε, see docs/CALIBRATION.md); NaN when the
error is still outside at the end of the leg. A robot's *arrival* is the same rule applied to
its ground-truth distance from its final place (the leg's goal composed with its place in the
formation), with the band's floor widened by one floor per tier (a place k references below the
leader is known only to within the k + 1 bands of the chain above it), and never before the
robot's parent has arrived; the controller's `settled` is the same rule online. For the leader
the two agree; a follower's error is to its moving place, small all the way, while its arrival
is when the formation has brought it where it ends. A leg ends at its horizon, or earlier once
every robot has been inside its band and at rest for `REST_S`: nothing can then move it out.

This module does not know Zenoh, the wall clock, processes, the command line or the fitting.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import Formation
from controller.core.kinematics import Pose2, compose, wrap
from controller.core.settling import settling_time
from controller.core.table import CoefficientTable, Level, builtin_table
from plant.scene import Scene
from plant.sim import Simulator
from protocol.errors import ConfigError
from protocol.messages import (
    FaultKind,
    FaultSpec,
    GoalOp,
    GoalRequest,
    Mode,
    RobotStatus,
    Strategy,
    Waypoint,
)

PLANT_SESSION = 1  # fixed ids: a trial is a function of its inputs
CONTROLLER_SESSION = 2
# At rest: every commanded |v| and |w| below these for REST_S while every error is in its band.
REST_V_MPS = 0.005
REST_W_RADPS = 0.02
REST_S = 0.5


class Start(enum.StrEnum):
    """Where a calibration trial's measured leg starts (module docstring)."""

    SCATTERED = "scattered"  # the scene's seeded poses, the fault from t = 0 (the paper's)
    SETTLED = "settled"  # a formation at rest after a healthy first leg, the fault with the goal


@dataclass(frozen=True, slots=True)
class Setup:
    """What every trial of a sweep shares. Raises ConfigError when it cannot describe a trial."""

    scene: Scene
    formation: Formation
    base: CoreConfig = field(default_factory=CoreConfig)  # every field but the gain, strategy
    horizon_s: float = 20.0  # length of the measured leg
    goal_ahead_m: float = 1.0  # the leader's goal: this far straight ahead, same heading
    settle_fraction: float = 0.02  # the paper's 2 % rule
    settle_floor_m: float | None = None  # narrowest band; None: base.epsilon_m; 0: paper exactly
    physics_dt_s: float = 0.001
    start: Start = Start.SCATTERED  # calibration trials only (the studies choose their own)
    robot: str | None = None  # per-robot trials: the robot faulted and measured (docstring)

    def __post_init__(self) -> None:
        if set(self.scene.ids) != set(self.formation.robots):
            raise ConfigError(
                f"the scene's robots ({', '.join(self.scene.ids)}) are not the formation's "
                f"({', '.join(self.formation.robots)})"
            )
        _check(self.horizon_s, "horizon", 0.1, 3600.0, "s")
        _check(self.goal_ahead_m, "goal distance", 0.05, 1000.0, "m")
        _check(self.settle_fraction, "settle fraction", 1e-6, 1.0, "")
        if self.settle_floor_m is not None:
            _check(self.settle_floor_m, "settle floor", 0.0, 10.0, "m")
        if self.robot is not None and self.robot not in self.formation.robots:
            raise ConfigError(f"robot {self.robot!r} is not in the formation")

    @property
    def floor_m(self) -> float:
        return self.base.epsilon_m if self.settle_floor_m is None else self.settle_floor_m

    @property
    def ticks(self) -> int:
        return max(1, round(self.horizon_s / self.base.period_s))


@dataclass(frozen=True, slots=True)
class Trial:
    """One calibration run: loss γ on every robot from t = 0, gain fixed at x."""

    gamma: float
    gain: float
    seed: int

    def __post_init__(self) -> None:
        _check(self.gamma, "fault level", 0.0, 1.0, "")
        _check(self.gain, "gain", 1e-3, 1e3, "")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")


@dataclass(frozen=True, slots=True)
class Leg:
    """The measured part of a run: per robot, its settling time and what its modes were."""

    robots: tuple[str, ...]  # formation order
    settling_s: tuple[float, ...]  # NaN: still outside its band when the leg ended
    initial_error_m: tuple[float, ...]  # error at the leg's first tick (the 2 % reference)
    final_error_m: tuple[float, ...]
    modes: tuple[frozenset[Mode], ...]  # every mode each robot was in during the leg
    max_gain: tuple[float, ...]  # the largest gain in force during the leg, per robot
    duration_s: float  # how long the leg ran (the horizon, or less when it came to rest)
    at_rest: bool  # it ended because every robot was in its band and at rest
    # The last promise (RobotStatus.predicted_settling_s) in force during the leg, per robot;
    # None: the robot was never compensated.
    predicted_s: tuple[float | None, ...] = ()
    # Settling time of the ground-truth distance to the robot's final place (docstring).
    arrival_s: tuple[float, ...] = ()
    # What the controller itself reported: the last `settled` event's achieved_settling_s
    # during the leg, per robot; None: it reported none.
    achieved_s: tuple[float | None, ...] = ()

    @property
    def failed(self) -> tuple[str, ...]:
        """Robots that went FAILED during the leg."""
        return tuple(r for r, m in zip(self.robots, self.modes, strict=True) if Mode.FAILED in m)

    @property
    def stale(self) -> tuple[str, ...]:
        """Robots that went STALE during the leg."""
        return tuple(r for r, m in zip(self.robots, self.modes, strict=True) if Mode.STALE in m)

    @property
    def formation_s(self) -> float:
        """Settling time of the formation: the slowest robot's; NaN if any never settled."""
        return max(self.settling_s) if all(math.isfinite(s) for s in self.settling_s) else math.nan

    @property
    def mean_s(self) -> float:
        """Mean of the robots' settling times; NaN if any never settled."""
        return math.fsum(self.settling_s) / len(self.settling_s)


@dataclass(frozen=True, slots=True)
class TrialResult:
    trial: Trial
    leg: Leg
    robot: str | None = None  # the setup's: the one robot faulted and measured, if any

    @property
    def arrival_s(self) -> float:
        """The measured robot's arrival; without one the formation's (the slowest robot's,
        NaN if any never arrived)."""
        leg = self.leg
        if self.robot is not None:
            return leg.arrival_s[leg.robots.index(self.robot)]
        return max(leg.arrival_s) if all(math.isfinite(s) for s in leg.arrival_s) else math.nan


def settling_time_banded(
    times_s: Sequence[float], errors: Sequence[float], fraction: float, floor_m: float
) -> float:
    """The paper's rule with a band of max(fraction·|errors[0]|, floor_m); see settling_time."""
    if not errors:
        return math.nan
    e0 = abs(errors[0])
    if e0 > 0.0:
        return settling_time(times_s, errors, max(fraction, floor_m / e0))
    if len(times_s) != len(errors):
        raise ValueError(f"times_s has {len(times_s)} samples, errors {len(errors)}")
    outside = [i for i, e in enumerate(errors) if not abs(e) <= floor_m]
    if not outside:
        return 0.0
    last = outside[-1]
    return math.nan if last == len(errors) - 1 else float(times_s[last + 1] - times_s[0])


class Rig:
    """A simulator and a controller core in lockstep; `leg` runs one measured leg."""

    def __init__(self, setup: Setup, config: CoreConfig, table: CoefficientTable, seed: int):
        self.setup = setup
        self.sim = Simulator(
            setup.scene,
            seed=seed,
            session=PLANT_SESSION,
            control_period_s=config.period_s,
            physics_dt_s=setup.physics_dt_s,
        )
        self.core = Controller(config, setup.formation, table, CONTROLLER_SESSION)

    def goal_ahead(self) -> Waypoint:
        """`goal_ahead_m` straight ahead of the leader's measured pose, with its heading."""
        root = self.setup.formation.root
        state = next(s for s in self.sim.states() if s.robot == root)
        here = Pose2(state.pose.x, state.pose.y, state.pose.theta)
        goal = compose(here, Pose2(self.setup.goal_ahead_m, 0.0, 0.0))
        return Waypoint(goal.x, goal.y, wrap(goal.theta))

    @property
    def period_s(self) -> float:
        return self.sim.control_period_s

    def _step(self, requests: tuple[GoalRequest, ...] = ()) -> TickOutput:
        sim = self.sim
        out = self.core.step(TickInput(sim.tick, sim.t, sim.states(), True, requests))
        for cmd in out.commands:
            sim.command(cmd)
        sim.step()
        return out

    def leg(
        self, goal: Waypoint, faults: Sequence[FaultSpec] = (), max_s: float | None = None
    ) -> Leg:
        """Set the faults (acting from this tick's step on), send the goal, run until at rest
        or for `max_s` (default: the setup's horizon), and measure every robot.

        errors[i][k] is robot i's error in the core's output for the k-th state of the leg,
        taken k periods after the leg started.
        """
        setup = self.setup
        for spec in faults:
            self.sim.set_fault(spec)
        ticks = setup.ticks if max_s is None else max(1, round(max_s / self.period_s))
        rest_ticks = max(1, round(REST_S / self.period_s))
        formation = setup.formation
        end = Pose2(goal.x, goal.y, goal.theta)
        finals = {r: compose(end, formation.relative(formation.root, r)) for r in formation.robots}
        out = self._step((GoalRequest(GoalOp.GOAL, (goal,)),))
        robots = tuple(r.robot for r in out.robots)
        away = [[d] for d in self._distances(robots, finals)]
        bands = [max(setup.settle_fraction * r.error_m, setup.floor_m) for r in out.robots]
        errors = [[r.error_m] for r in out.robots]
        max_gain = [r.gain for r in out.robots]
        predicted = [r.predicted_settling_s for r in out.robots]
        achieved: dict[str, float] = {}
        modes: list[set[Mode]] = [{r.mode} for r in out.robots]
        at_rest = 0
        for _ in range(ticks):
            if at_rest >= rest_ticks:
                break
            out = self._step()
            for i, d in enumerate(self._distances(robots, finals)):
                away[i].append(d)
            for event in out.events:
                if event.achieved_settling_s is not None:
                    achieved[event.robot] = event.achieved_settling_s
            for i, r in enumerate(out.robots):
                errors[i].append(r.error_m)
                max_gain[i] = max(max_gain[i], r.gain)
                if r.predicted_settling_s is not None:
                    predicted[i] = r.predicted_settling_s
                modes[i].add(r.mode)
            at_rest = at_rest + 1 if _resting(out.robots, bands) else 0
        times = [k * self.period_s for k in range(len(errors[0]))]
        return Leg(
            robots=robots,
            settling_s=tuple(
                settling_time_banded(times, e, setup.settle_fraction, setup.floor_m) for e in errors
            ),
            initial_error_m=tuple(e[0] for e in errors),
            final_error_m=tuple(e[-1] for e in errors),
            modes=tuple(frozenset(m) for m in modes),
            max_gain=tuple(max_gain),
            duration_s=times[-1],
            at_rest=at_rest >= rest_ticks,
            predicted_s=tuple(predicted),
            arrival_s=_arrivals(formation, robots, times, away, setup),
            achieved_s=tuple(achieved.get(r) for r in robots),
        )

    def _distances(self, robots: Sequence[str], places: dict[str, Pose2]) -> list[float]:
        """Ground truth: how far each robot is from its place, m, in the order of `robots`."""
        poses = {truth.robot: truth.pose for truth in self.sim.truths()}
        return [math.hypot(poses[r].x - places[r].x, poses[r].y - places[r].y) for r in robots]


def _arrivals(
    formation: Formation,
    robots: Sequence[str],
    times: Sequence[float],
    away: Sequence[Sequence[float]],
    setup: Setup,
) -> tuple[float, ...]:
    """Each robot's arrival (module docstring): its banded settling time to its final place,
    the floor widened by one per tier, and never before its parent's arrival."""
    own = {
        r: settling_time_banded(
            times, d, setup.settle_fraction, setup.floor_m * (1 + len(formation.ancestors(r)))
        )
        for r, d in zip(robots, away, strict=True)
    }
    out: dict[str, float] = {}
    for r in robots:
        chain = (r, *formation.ancestors(r))
        known = all(math.isfinite(own[a]) for a in chain)
        out[r] = max(own[a] for a in chain) if known else math.nan
    return tuple(out[r] for r in robots)


def _resting(robots: Sequence[RobotStatus], bands: Sequence[float]) -> bool:
    return all(
        r.error_m <= band and abs(r.v) <= REST_V_MPS and abs(r.w) <= REST_W_RADPS
        for r, band in zip(robots, bands, strict=True)
    )


def loe_everywhere(robots: Sequence[str], gamma: float) -> tuple[FaultSpec, ...]:
    """A loss of effectiveness γ on each robot, from now on (none when γ = 0)."""
    if gamma == 0.0:
        return ()
    return tuple(FaultSpec(robot, FaultKind.LOE, gamma=gamma) for robot in robots)


def trial_config(setup: Setup, gain: float) -> CoreConfig:
    """The core for a calibration trial: gain held at x (strategy off, x_nom = x)."""
    return dataclasses.replace(
        setup.base, x_nom=gain, x_max=max(gain, setup.base.x_max), strategy=Strategy.OFF
    )


def fixed_gain_table(gain: float, target_s: float) -> CoefficientTable:
    """A table from which gain resolution gets x = `gain` for every γ̂ at y_target `target_s`
    (c = 0, b = 1, a = y_target·e^x): the running controller's own compensation, with the gain
    under test instead of one the table chose."""
    return CoefficientTable(
        (Level(0.5, target_s * math.exp(gain), 1.0, 0.0),), source=f"gain held at {gain:g}"
    )


def run_trial(setup: Setup, trial: Trial) -> TrialResult:
    """One calibration run (module docstring). Deterministic: a function of its arguments."""
    if setup.robot is None:
        rig = Rig(setup, trial_config(setup, trial.gain), builtin_table(), trial.seed)
        faults = loe_everywhere(setup.formation.robots, trial.gamma)
    else:
        base = setup.base
        if trial.gain < base.x_nom:
            raise ConfigError(
                f"gain {trial.gain:g} is below x_nom {base.x_nom:g}: compensation at runtime "
                "never lowers the gain, so a per-robot trial cannot hold it there"
            )
        config = dataclasses.replace(
            base, strategy=Strategy.TABLE, x_max=max(base.x_max, trial.gain)
        )
        table = fixed_gain_table(trial.gain, base.target_settling_s)
        rig = Rig(setup, config, table, trial.seed)
        faults = loe_everywhere((setup.robot,), trial.gamma)
    if setup.start is Start.SETTLED:
        rig.leg(rig.goal_ahead())
    return TrialResult(trial, rig.leg(rig.goal_ahead(), faults), setup.robot)


def _check(value: float, what: str, lo: float, hi: float, unit: str) -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(
            f"{what} must be in [{lo:g}, {hi:g}] {unit}".rstrip() + f", got {value!r}"
        )
