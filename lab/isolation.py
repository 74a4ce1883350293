"""One trial of the isolation benchmark: the formation drives a route in lockstep on the pymunk
plant (lab.closedloop) and one fault of a drawn class, robot, onset and size starts (or none);
what the core reported about each robot, tick by tick. `bench/isolation.py` runs many.

The route is a loop of straights and corners, so every robot both drives straight and turns
(a rotation loss shows only in turns). Everything comes from `numpy.random.default_rng(seed)`.
This module knows nothing of processes, the command line or JSON.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controller.core.formation import default_formation
from lab.closedloop import Scenario, TickRecord, run_closed_loop
from protocol.messages import (
    FaultClass,
    FaultKind,
    FaultSpec,
    GoalOp,
    GoalRequest,
    LossAxis,
    Mode,
    Waypoint,
    WheelSide,
)

PERIOD_S = 0.01
ROBOTS = default_formation().robots  # the default fleet's, in formation order
# The classes drawn, and "none" for a fault-free trial.
CLASSES = (
    FaultClass.LOE,
    FaultClass.LOE_ROTATION,
    FaultClass.WHEEL_LEFT,
    FaultClass.WHEEL_RIGHT,
    FaultClass.STUCK,
    FaultClass.SENSOR_BIAS,
    FaultClass.SENSOR_NOISE,
    FaultClass.LINK,
    None,
)
FAULT_MODES = (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.FAILED)


@dataclass(frozen=True, slots=True)
class Trial:
    seed: int
    truth: FaultClass | None  # None: fault-free
    robot: str | None
    size: float  # γ, |bias| (m), σ (m) or drop probability; 0 for stuck and none
    onset_t: float
    isolated: FaultClass | None  # the first class other than unknown reported after onset
    isolated_after_s: float | None
    # ... counting only the ticks after onset the robot was commanded to move (|v| ≥ 0.1 m/s;
    # for loe_rotation to turn, |ω| ≥ 0.1 rad/s; for stuck to change its motion by 0.03 m/s or
    # 0.1 rad/s from the onset's): while it is not, no residual can show the fault
    isolated_after_moving_s: float | None
    final: FaultClass | None  # the class reported at the end
    gamma_error: float | None  # |identified − true| for the γ classes, at the end
    false_alarms: tuple[tuple[str, str, float], ...]  # (robot, what, t) on a healthy robot
    # the drawn robot's mean path error over the last 2 s (faulty or not), m: a follower's
    # distance to its place, the goal holder's distance from its route; and the same in the
    # same trial without its fault (`paired` only; else None)
    error_end_m: float
    error_end_fault_free_m: float | None = None


def fault_for(truth: FaultClass, robot: str, rng: np.random.Generator) -> tuple[FaultSpec, float]:
    """The plant fault of `truth` with a size drawn at or above the issue's magnitudes."""
    gamma = round(float(rng.uniform(0.2, 0.5)), 3)
    if truth is FaultClass.LOE:
        return FaultSpec(robot, FaultKind.LOE, gamma=gamma), gamma
    if truth is FaultClass.LOE_ROTATION:
        return FaultSpec(robot, FaultKind.LOE, gamma=gamma, axis=LossAxis.W), gamma
    if truth in (FaultClass.WHEEL_LEFT, FaultClass.WHEEL_RIGHT):
        side = WheelSide.LEFT if truth is FaultClass.WHEEL_LEFT else WheelSide.RIGHT
        return FaultSpec(robot, FaultKind.WHEEL, gamma=gamma, side=side), gamma
    if truth is FaultClass.STUCK:
        return FaultSpec(robot, FaultKind.STUCK), 0.0
    if truth is FaultClass.SENSOR_BIAS:
        size = round(float(rng.uniform(0.05, 0.2)), 3)
        angle = float(rng.uniform(-math.pi, math.pi))
        spec = FaultSpec(
            robot, FaultKind.BIAS, bias_x_m=size * math.cos(angle), bias_y_m=size * math.sin(angle)
        )
        return spec, size
    if truth is FaultClass.SENSOR_NOISE:
        sigma = round(float(rng.uniform(0.005, 0.01)), 4)
        return FaultSpec(robot, FaultKind.NOISE, sigma_pos_m=sigma), sigma
    probability = round(float(rng.uniform(0.3, 0.6)), 3)
    return FaultSpec(robot, FaultKind.DROP, probability=probability), probability


def route(rng: np.random.Generator) -> tuple[Waypoint, ...]:
    """A loop of four straights (2.5–4 m) and corners, in a random direction."""
    side = float(rng.uniform(2.5, 4.0))
    turn = 1.0 if float(rng.random()) < 0.5 else -1.0
    points = [(side, 0.0), (side, turn * side), (0.0, turn * side), (0.0, 0.0)]
    return tuple(Waypoint(x, y) for x, y in points * 2)


def _gamma_error(truth: FaultClass, size: float, report: object) -> float | None:
    values = {
        FaultClass.LOE: "gamma_v",
        FaultClass.LOE_ROTATION: "gamma_w",
        FaultClass.WHEEL_LEFT: "gamma_left",
        FaultClass.WHEEL_RIGHT: "gamma_right",
    }
    name = values.get(truth)
    if name is None or report is None:
        return None
    got = getattr(report, name)
    return None if got is None else round(abs(float(got) - size), 4)


def _excited(truth: FaultClass | None, v: float, w: float, onset: tuple[float, float]) -> bool:
    """The robot is commanded so that `truth` can show in its residuals."""
    if truth is FaultClass.LOE_ROTATION:
        return abs(w) >= 0.1
    if truth is FaultClass.STUCK:
        return abs(v - onset[0]) >= 0.03 or abs(w - onset[1]) >= 0.1
    return abs(v) >= 0.1


def _off_route_m(x: float, y: float, route: tuple[tuple[float, float], ...]) -> float:
    """The distance from (x, y) to the polyline `route`."""
    best = math.inf
    for (ax, ay), (bx, by) in zip(route, route[1:], strict=False):
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        u = 0.0 if length2 == 0.0 else min(max(((x - ax) * dx + (y - ay) * dy) / length2, 0.0), 1.0)
        best = min(best, math.hypot(x - ax - u * dx, y - ay - u * dy))
    return best


class _PathError:
    """A robot's path error over the last 2 s of a run: a follower's distance to its place; the
    goal holder's distance from its route (ground truth), since its distance to the waypoint it
    pursues measures how far along it is, not how straight it drives."""

    def __init__(self, scenario: Scenario, robot: str) -> None:
        self.robot = robot
        self.end_t = scenario.duration_s - 2.0
        self.waypoints = tuple((w.x, w.y) for _, r in scenario.requests for w in r.waypoints)
        self.route: tuple[tuple[float, float], ...] = ()
        self.errors: list[float] = []

    def __call__(self, rec: TickRecord) -> None:
        if not self.route:  # the route starts where the holder stands before it moves
            start = next(t.pose for t in rec.truths if t.robot == ROBOTS[0])
            self.route = ((start.x, start.y), *self.waypoints)
        if rec.t < self.end_t:
            return
        if self.robot == ROBOTS[0]:
            pose = next(t.pose for t in rec.truths if t.robot == self.robot)
            self.errors.append(_off_route_m(pose.x, pose.y, self.route))
        else:
            self.errors.extend(r.error_m for r in rec.output.robots if r.robot == self.robot)

    @property
    def mean_m(self) -> float:
        return round(sum(self.errors) / len(self.errors), 4) if self.errors else 0.0


def _error_end(scenario: Scenario, robot: str) -> float:
    """`robot`'s path error over the last 2 s of `scenario` (_PathError)."""
    path = _PathError(scenario, robot)
    run_closed_loop(scenario, path)
    return path.mean_m


def run_trial(
    seed: int, truth: FaultClass | None, after_s: float = 6.0, paired: bool = False
) -> Trial:
    """One trial: the route from t = 0.5 s, the fault from a random onset in [4, 7] s, run for
    `after_s` more; `paired`: the same trial without the fault too, for the path error."""
    rng = np.random.default_rng(seed)
    drawn = ROBOTS[int(rng.integers(len(ROBOTS)))]
    robot = drawn if truth is not None else None
    onset_tick = round(float(rng.uniform(4.0, 7.0)) / PERIOD_S)
    faults: tuple[tuple[int, FaultSpec], ...] = ()
    size = 0.0
    if truth is not None and robot is not None:
        spec, size = fault_for(truth, robot, rng)
        faults = ((onset_tick, spec),)
    request = GoalRequest(GoalOp.ROUTE, waypoints=route(rng))
    scenario = Scenario(
        seed=seed,
        duration_s=onset_tick * PERIOD_S + after_s,
        requests=((50, request),),
        faults=faults,
    )
    onset_t = onset_tick * PERIOD_S
    first: list[tuple[FaultClass, float]] = []
    excited = [0]  # ticks since the onset, up to the isolation, the robot was excited
    at_onset: list[tuple[float, float]] = []
    last: dict[str, object] = {}
    false: dict[tuple[str, str], float] = {}
    path = _PathError(scenario, drawn)

    def observe(rec: TickRecord) -> None:
        path(rec)
        for row in rec.output.robots:
            cls = None if row.fault is None else row.fault.fault_class
            faulty = row.robot == robot and rec.t >= onset_t
            if faulty:
                last[row.robot] = row.fault
                if not at_onset:
                    at_onset.append((row.v, row.w))
                if cls is not None and cls is not FaultClass.UNKNOWN and not first:
                    first.append((cls, rec.t - onset_t))
                # the ticks from the onset's up to the isolation's, as isolated_after_s counts
                if not first and _excited(truth, row.v, row.w, at_onset[0]):
                    excited[0] += 1
            elif cls is not None:
                false.setdefault((row.robot, f"class {cls.value}"), rec.t)
        for e in rec.output.events:
            if e.to_mode in FAULT_MODES and e.from_mode is not e.to_mode:
                if e.robot != robot or e.t < onset_t:
                    false.setdefault((e.robot, f"{e.to_mode.value}: {e.reason[:80]}"), e.t)

    run_closed_loop(scenario, observe)
    final = last.get(robot or "")
    final_cls = getattr(final, "fault_class", None)
    return Trial(
        seed=seed,
        truth=truth,
        robot=robot,
        size=size,
        onset_t=round(onset_t, 3),
        isolated=first[0][0] if first else None,
        isolated_after_s=round(first[0][1], 3) if first else None,
        isolated_after_moving_s=(round(excited[0] * PERIOD_S, 3) if first else None),
        final=final_cls,
        gamma_error=None if truth is None else _gamma_error(truth, size, final),
        false_alarms=tuple((r, what, round(t, 3)) for (r, what), t in false.items()),
        error_end_m=path.mean_m,
        error_end_fault_free_m=(
            _error_end(dataclasses.replace(scenario, faults=()), drawn) if paired else None
        ),
    )
