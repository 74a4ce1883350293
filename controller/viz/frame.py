"""One picture of the fleet at one plant time, made by the same code from the wire (the live view)
and from a recording's ticks (the MCAP export), so the two show the same thing.

A `Frame` holds the newest measured (and true, when the plant sends them) state of each robot,
the controller's newest per-robot rows, each robot's desired pose, the goal holder's remaining
route and a trail per robot. Desired poses are rebuilt from what the wire carries — each row's
`ref`, the formation's offsets, the measured poses and the route — by the rule the core uses
(docs/CONTROLLER.md): the goal holder's desired pose is its current waypoint; any other robot's
is its offset composed onto its reference robot's frame, that robot's measured position with the
heading it is meant to have.

Pure: knows nothing of Foxglove, Zenoh or files, and reads no clock, so an export is a function
of the recording alone.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from controller.core.formation import Formation
from controller.core.kinematics import Pose2, compose
from protocol.messages import (
    ActiveFault,
    Mode,
    RobotState,
    RobotStatus,
    RobotTruth,
    Status,
    Strategy,
    Waypoint,
)

TRAIL_SPACING_M = 0.05  # a trail point at most every 5 cm of travel
TRAIL_POINTS = 100  # and the newest 100 of them (about 5 m of path): bounded message size


@dataclass(frozen=True, slots=True)
class StatusView:
    """The controller's rows at one tick, as a Status (live) or a recorded tick carries them."""

    tick: int
    t_s: float  # controller time, s (plant time in lockstep)
    strategy: Strategy
    target_settling_s: float
    rows: tuple[RobotStatus, ...]  # formation order

    @classmethod
    def of(cls, status: Status) -> StatusView:
        return cls(status.tick, status.t, status.strategy, status.target_settling_s, status.robots)

    def row(self, robot: str) -> RobotStatus | None:
        return next((r for r in self.rows if r.robot == robot), None)


@dataclass(frozen=True, slots=True)
class Frame:
    """Everything the scene, the transforms and the pose channels show at plant time `t_s`."""

    t_s: float  # plant time of the newest state in the frame, s
    robots: tuple[str, ...]  # formation order
    parents: Mapping[str, str | None]  # each robot's parent in the formation (None: the root)
    states: Mapping[str, RobotState]  # newest measured state per robot (a robot may be missing)
    truths: Mapping[str, RobotTruth]  # newest true state per robot; empty without ground truth
    status: StatusView | None  # None before the controller has reported
    desired: Mapping[str, Pose2]  # robots whose desired pose is known now
    route: tuple[Waypoint, ...]  # the goal holder's remaining waypoints, current goal first
    trails: Mapping[str, tuple[tuple[float, float], ...]]  # (x, y) in m, oldest first


def pose_of(state: RobotState | RobotTruth) -> Pose2:
    return Pose2(state.pose.x, state.pose.y, state.pose.theta)


def references(formation: Formation, status: StatusView | None) -> dict[str, str | None]:
    """Each working robot's reference robot (None: it holds the goal). Failed robots are absent.

    From the controller's rows when there are any (so a re-reference after a FAILED parent shows),
    else the formation's own tree."""
    if status is None or not status.rows:
        return {rid: ref.ref for rid, ref in formation.references(frozenset()).items()}
    return {r.robot: r.ref for r in status.rows if r.mode is not Mode.FAILED}


def desired_poses(
    formation: Formation,
    refs: Mapping[str, str | None],
    poses: Mapping[str, Pose2],
    route: Sequence[Waypoint],
) -> dict[str, Pose2]:
    """Desired pose of every robot for which it is defined now (see the module docstring)."""
    memo: dict[str, Pose2 | None] = {}

    def desired(rid: str) -> Pose2 | None:
        if rid in memo:
            return memo[rid]
        memo[rid] = None  # a malformed set of refs with a cycle ends here instead of recursing
        result: Pose2 | None = None
        if rid in refs:
            ref = refs[rid]
            if ref is None:
                result = Pose2(route[0].x, route[0].y, route[0].theta) if route else None
            elif ref in formation.robots and rid in formation.robots:
                anchor = frame_of(ref)
                if anchor is not None:
                    result = compose(anchor, formation.relative(ref, rid))
        memo[rid] = result
        return result

    def frame_of(rid: str) -> Pose2 | None:
        pose = poses.get(rid)
        if pose is None or refs.get(rid) is None:
            return pose  # the goal holder (or a failed robot) is placed in its measured frame
        meant = desired(rid)
        return pose if meant is None else Pose2(pose.x, pose.y, meant.theta)

    out: dict[str, Pose2] = {}
    for rid in formation.robots:
        d = desired(rid)
        if d is not None:
            out[rid] = d
    return out


class Trails:
    """Where each robot has been: a point every `spacing_m` of travel, the newest `points`."""

    def __init__(self, spacing_m: float = TRAIL_SPACING_M, points: int = TRAIL_POINTS) -> None:
        self._spacing_m = spacing_m
        self._points = points
        self._trails: dict[str, deque[tuple[float, float]]] = {}

    def add(self, robot: str, x_m: float, y_m: float) -> None:
        trail = self._trails.setdefault(robot, deque(maxlen=self._points))
        if trail:
            last_x, last_y = trail[-1]
            if math.hypot(x_m - last_x, y_m - last_y) < self._spacing_m:
                return
        trail.append((x_m, y_m))

    def snapshot(self) -> dict[str, tuple[tuple[float, float], ...]]:
        return {robot: tuple(points) for robot, points in self._trails.items()}


class FrameBuilder:
    """Turns the newest messages into Frames; keeps the trails between frames."""

    def __init__(self, formation: Formation) -> None:
        self.formation = formation
        self._parents = {n.id: n.parent for n in formation.nodes}
        self._trails = Trails()

    def build(
        self,
        states: Iterable[RobotState],
        truths: Iterable[RobotTruth],
        status: StatusView | None,
        route: Sequence[Waypoint],
    ) -> Frame | None:
        """The frame of these messages; None when there is no state of a known robot yet."""
        robots = self.formation.robots
        by_robot = {s.robot: s for s in states if s.robot in robots}
        if not by_robot:
            return None
        for rid in robots:
            if rid in by_robot:
                pose = by_robot[rid].pose
                self._trails.add(rid, pose.x, pose.y)
        poses = {rid: pose_of(s) for rid, s in by_robot.items()}
        refs = references(self.formation, status)
        return Frame(
            t_s=max(s.t for s in by_robot.values()),
            robots=robots,
            parents=self._parents,
            states={rid: by_robot[rid] for rid in robots if rid in by_robot},
            truths={t.robot: t for t in truths if t.robot in robots},
            status=status,
            desired=desired_poses(self.formation, refs, poses, route),
            route=tuple(route),
            trails=self._trails.snapshot(),
        )


def in_force(faults: Iterable[ActiveFault], t_s: float) -> tuple[ActiveFault, ...]:
    """The faults in effect at plant time `t_s` (started, not yet ended), by id."""
    return tuple(
        sorted(
            (f for f in faults if f.start_t <= t_s and (f.end_t is None or t_s < f.end_t)),
            key=lambda f: f.id,
        )
    )
