"""A tiny in-process plant for the core's tests: the paper's kinematic model with the plant's
actuator (wheel speed saturation keeping curvature, per-wheel acceleration limit per step), loss
of effectiveness faults, optional Gaussian pose noise, and a lockstep driver. No Zenoh.

It honours `cmd_seq` (the command in effect during the step that ended), Δt (states stamped
t = k·period) and a command timeout, like docs/PROTOCOL.md asks of a real driver.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import Formation, FormationNode
from controller.core.kinematics import Pose2, RobotLimits, arc_step
from controller.core.table import builtin_table
from protocol.messages import (
    Command,
    Event,
    GoalRequest,
    Pose,
    RobotState,
    StateFlag,
    Twist,
    Waypoint,
)

# The kinematic tests resolve gains with the paper's Table 4, so they aim for the paper's
# y_target (2 s, feasible in it up to γ ≈ 0.57), not the default one of the shipped tables.
TABLE_4_CONFIG = CoreConfig(target_settling_s=2.0)


@dataclass
class SimRobot:
    pose: Pose2
    wheels: tuple[float, float] = (0.0, 0.0)  # right, left, rad/s (actual)
    cmd: Command | None = None
    cmd_at: float = -math.inf
    seq: int = 0
    gamma: float = 0.0  # loe
    stuck: bool = False  # the wheels keep the speeds they had: a frozen actuator
    accel_clipped: int = 0  # steps where this plant's own limiter had to act


@dataclass
class KinematicPlant:
    poses: Mapping[str, Pose2]
    limits: RobotLimits = field(default_factory=RobotLimits)
    period_s: float = 0.01
    session: int = 7
    sigma_pos_m: float = 0.0
    sigma_theta_rad: float = 0.0
    seed: int = 0
    cmd_timeout_s: float = 0.2
    actuation_delay_s: float = 0.0  # the old wheel speeds act this long into each step
    robots: dict[str, SimRobot] = field(init=False)
    tick: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.robots = {rid: SimRobot(p) for rid, p in self.poses.items()}
        self._rng = np.random.default_rng(self.seed)

    @property
    def t(self) -> float:
        return self.tick * self.period_s

    def states(self) -> tuple[RobotState, ...]:
        out = []
        for rid, r in self.robots.items():
            p = r.pose
            if self.sigma_pos_m or self.sigma_theta_rad:
                nx, ny = self._rng.normal(0.0, self.sigma_pos_m, 2) if self.sigma_pos_m else (0, 0)
                nt = self._rng.normal(0.0, self.sigma_theta_rad) if self.sigma_theta_rad else 0.0
                p = Pose2(float(p.x + nx), float(p.y + ny), float(p.theta + nt))
            v, w = self._twist(r.wheels)
            timed_out = r.cmd is None or self.t - r.cmd_at > self.cmd_timeout_s
            out.append(
                RobotState(
                    rid,
                    self.session,
                    r.seq,
                    self.tick,
                    self.t,
                    Pose(p.x, p.y, p.theta),
                    Twist(v * (1.0 - r.gamma), w),
                    r.cmd.seq if r.cmd is not None else -1,
                    int(StateFlag.CMD_TIMEOUT) if timed_out else 0,
                )
            )
            r.seq += 1
        return tuple(out)

    def receive(self, commands: tuple[Command, ...]) -> None:
        for c in commands:
            r = self.robots[c.robot]
            if r.cmd is None or c.seq > r.cmd.seq or c.session != r.cmd.session:
                r.cmd, r.cmd_at = c, self.t

    def _twist(self, wheels: tuple[float, float]) -> tuple[float, float]:
        lim = self.limits
        right, left = wheels
        return (
            lim.wheel_radius_m * (right + left) / 2.0,
            lim.wheel_radius_m * (right - left) / lim.track_m,
        )

    def advance(self) -> None:
        lim = self.limits
        dt = self.period_s
        for r in self.robots.values():
            if r.stuck:
                v_act, w_act = self._twist(r.wheels)
                r.pose = arc_step(r.pose, (1.0 - r.gamma) * v_act, w_act, dt)
                continue
            timed_out = r.cmd is None or self.t - r.cmd_at > self.cmd_timeout_s
            v, w = (0.0, 0.0) if timed_out or r.cmd is None else (r.cmd.twist.v, r.cmd.twist.w)
            v, w = lim.saturate(v, w)  # curvature kept
            target = lim.wheel_speeds(v, w)
            step = lim.wheel_accel_max_radps2 * dt
            new = []
            for now_w, want in zip(r.wheels, target, strict=True):
                delta = want - now_w
                if abs(delta) > step:
                    r.accel_clipped += 1
                    delta = math.copysign(step, delta)
                new.append(now_w + delta)
            v_old, w_old = self._twist(r.wheels)
            r.wheels = (new[0], new[1])
            v_act, w_act = self._twist(r.wheels)
            lag = self.actuation_delay_s
            if lag > 0.0:
                r.pose = arc_step(r.pose, (1.0 - r.gamma) * v_old, w_old, lag)
            r.pose = arc_step(r.pose, (1.0 - r.gamma) * v_act, w_act, dt - lag)
        self.tick += 1


@dataclass
class Trace:
    outputs: list[TickOutput] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    poses: list[dict[str, Pose2]] = field(default_factory=list)

    def errors(self, robot: str) -> list[float]:
        i = [r.robot for r in self.outputs[0].robots].index(robot)
        return [o.robots[i].error_m for o in self.outputs]

    def events(self) -> list[Event]:
        """Every event, notices (contact) included."""
        return [e for o in self.outputs for e in o.events]

    def transitions(self) -> list[Event]:
        """The events that changed a robot's mode."""
        return [e for e in self.events() if e.from_mode is not e.to_mode]


def run_lockstep(
    controller: Controller,
    plant: KinematicPlant,
    ticks: int,
    *,
    schedule: Callable[[int, KinematicPlant], None] | None = None,
    requests: Mapping[int, tuple[GoalRequest, ...]] | None = None,
) -> Trace:
    """Plant publishes the states of tick k, the core computes, the plant advances with them."""
    trace = Trace()
    for k in range(ticks):
        if schedule is not None:
            schedule(k, plant)
        states = plant.states()
        out = controller.step(TickInput(k, plant.t, states, requests=(requests or {}).get(k, ())))
        trace.outputs.append(out)
        trace.t.append(plant.t)
        trace.poses.append({rid: r.pose for rid, r in plant.robots.items()})
        plant.receive(out.commands)
        plant.advance()
    return trace


def solo(
    *,
    v_max_mps: float = 1.0,
    sigma_pos_m: float = 0.0,
    sigma_theta_rad: float = 0.0,
    seed: int = 0,
    goal: Waypoint | None = None,
    **config: object,
) -> tuple[Controller, KinematicPlant]:
    """One robot `R` at the origin heading +x, driving to a goal far ahead (so it keeps moving),
    its top speed set by the wheel speed limit (alone, it has no followers to wait for: the
    leader's speed cap is lifted unless a test sets it)."""
    limits = RobotLimits(wheel_speed_max_radps=v_max_mps / 0.05)
    config.setdefault("leader_speed_max_mps", v_max_mps)
    cfg = dataclasses.replace(
        TABLE_4_CONFIG, limits=limits, initial_goal=goal or Waypoint(1.0e4, 0.0), **config
    )
    formation = Formation((FormationNode("R"),))
    plant = KinematicPlant(
        {"R": Pose2(0.0, 0.0, 0.0)},
        limits=limits,
        sigma_pos_m=sigma_pos_m,
        sigma_theta_rad=sigma_theta_rad,
        seed=seed,
    )
    return Controller(cfg, formation, builtin_table(), session=99), plant


def loe_at(onsets: Mapping[int, Mapping[str, float]]) -> Callable[[int, KinematicPlant], None]:
    """A schedule: at tick k (before the states of k are published), set these robots' loe γ;
    the first step it affects is k -> k+1, seen in the state of tick k+1."""

    def schedule(k: int, plant: KinematicPlant) -> None:
        for rid, gamma in onsets.get(k, {}).items():
            plant.robots[rid].gamma = gamma

    return schedule
