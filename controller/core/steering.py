"""Steering: each robot's command from its desired pose, before the drive limits.

The control law toward the robot's place (controller.core.shaper), the goal holder's pursuit of
its route (.pursuit) and the formation's pace when its slowest robot cannot keep up, the
probe move of a FAILED robot, and the safety layer that keeps every pair apart (.safety). It
announces what it decides (`pace`, `settled` notices) through the mode policy, and changes no
mode itself. Pure like the rest of the core: no clock (`clock` is the core's plant-time
reckoning), no I/O; it does not know messages beyond the ones it reads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Final

from controller.core.config import CoreConfig, Law
from controller.core.effect import kept
from controller.core.kinematics import Pose2
from controller.core.pace import Demand, pace_mps
from controller.core.placement import Placement
from controller.core.policy import ModePolicy
from controller.core.probe import ProbePhase
from controller.core.pursuit import pursue, pursued_point
from controller.core.robot import Robot, resolved
from controller.core.safety import SafetySettings, safe_commands
from controller.core.shaper import CommandShaper
from controller.core.statics import FAILED, STALE, hypot, isfinite
from controller.core.tracking_law import reference_twist
from protocol.messages import Strategy, Trigger

_TIME_MAX_S: Final = 1.0e9


class Steering:
    """The commands of one formation's robots, tick by tick (`pace`, `shape`, `keep_apart`)."""

    def __init__(
        self,
        config: CoreConfig,
        robots: dict[str, Robot],  # a dict: compiled, a lookup is a C call, a Mapping's Python's
        order: tuple[str, ...],
        place: Placement,
        policy: ModePolicy,
        clock: Callable[[], float],
    ) -> None:
        self.config = config
        self.robots = robots
        self.order = order
        self.place = place
        self.policy = policy
        self.clock = clock
        self.shaper = CommandShaper(config)
        # Read on every robot's every tick: as the compiled core's own attributes.
        self._tracking = config.law is Law.TRACKING
        self._table = config.strategy is Strategy.TABLE
        self._inverse = config.strategy is Strategy.INVERSE
        self._safety_on, self._limits = config.safety, config.limits
        self.safety = SafetySettings(
            clearance_m=config.safety_clearance_m,
            lookahead_m=config.safety_lookahead_m,
            gain_per_s=config.safety_gain_per_s,
            sensing_m=config.safety_sensing_m,
            iterations=50,
        )
        self._pace_mps: float | None = None  # the pace last announced
        # The safety layer's multipliers of the last tick, by pair of robots: this tick's start.
        self._multipliers: dict[tuple[str, str], float] = {}

    def pace(self) -> float | None:
        """The goal holder's delivered-speed cap while a compensated robot could not deliver
        its place's motion under the usual one (controller.core.pace): `pace_margin` of its
        wheels' limit, through its fault, at the holder's curvature."""
        cfg = self.config
        holder = self.place.holder()
        top = None if holder is None else self.robots[holder].ch.track.state
        holder_v = 0.0 if top is None else top.v
        demands = []
        for r in self.robots.values():
            if not resolved(r.mode) or r.id == holder:
                continue
            v_ref, w_ref, path = self._reference_motion(r.id)
            # The paper's point law does not follow a moving place (its followers catch up
            # once the place stops), so slowing the holder for a place's speed in a turn
            # keeps no shape there: it is paced as if straight. So is a robot without a place.
            if path is None or not self._tracking:
                v_ref, w_ref = holder_v, 0.0
            demands.append(Demand(abs(v_ref), w_ref, r.loss, r.fault if r.inverted else None))
        pace = pace_mps(holder_v, demands, cfg.limits, cfg.pace_margin)
        return pace if pace < cfg.leader_speed_max_mps else None

    def announce_pace(self, pace: float | None) -> None:
        """A `pace` notice on the goal holder when the pace starts, moves by 5 cm/s from what
        was announced, or ends."""
        was = self._pace_mps
        moved = (was is None) != (pace is None) or (
            was is not None and pace is not None and abs(pace - was) >= 0.05
        )
        holder = self.place.holder()
        if not moved or holder is None:
            return
        self._pace_mps = pace
        why = (
            "the formation moves at its usual pace again"
            if pace is None
            else f"the formation slows to {pace:.2f} m/s: its slowest robot keeps its place"
        )
        self.policy.notice(self.robots[holder], Trigger.PACE, why, self.clock())

    def _reference_motion(self, rid: str) -> tuple[float, float, float | None]:
        """How `rid`'s place moves: its reference's measured speed along its heading and the
        goal holder's turn rate (every frame's heading is the holder's plus fixed offsets),
        carried through the offset. (0, 0) for the goal holder: its waypoints stand still."""
        placed = self.place.placed_in(rid)
        holder = self.place.holder()
        if placed is None or holder is None:
            return 0.0, 0.0, None
        ref, frame, offset = placed
        ref_state = self.robots[ref].ch.track.state
        top = self.robots[holder].ch.track.state
        if ref_state is None or top is None:
            return 0.0, 0.0, None
        return reference_twist(frame, ref_state.v, top.w, offset, ref_state.theta)

    def shape(self, robot: Robot, pace: float | None) -> tuple[float, float]:
        """The command the law and the shaping rules give `robot`, before the safety layer."""
        pose = robot.ch.track.pose
        desired = self.place.desired(robot.id)
        v = w = 0.0
        if pose is not None and desired is not None:
            v_ref, w_ref, path = self._reference_motion(robot.id)
            target = desired if path is None else Pose2(desired.x, desired.y, path)
            # A loss scales the feedforward too, and a gain change alone leaves the place's
            # motion short of it: the table strategy gives a compensated robot its place's
            # speed back (`inverse` divides the whole command instead, in the shaper).
            ff = 1.0
            if self._table and robot.loss > 0.0:
                ff = 1.0 / kept(robot.loss)
            out = self.shaper.law(pose, target, robot.gain, v_ref, w_ref, ff)
            if not self.shaper.tracks(v_ref):
                out = self.shaper.law(pose, desired, robot.gain, v_ref, w_ref)
            robot.error_m = out.distance_m
            # Settled means arrived: within its band of where the route ends for it, and not
            # before the robot its place hangs on (docs/CONTROLLER.md, "Settled"). A follower
            # that keeps up with its moving place (error_m within a centimetre all the way)
            # has not arrived yet.
            final = self.place.final(robot.id)
            away_m = out.distance_m if final is None else hypot(pose.x - final.x, pose.y - final.y)
            ref = self.place.ref(robot.id)
            held = (
                ref is not None and ref.ref is not None and not self.robots[ref.ref].settle.settled
            )
            if robot.settle.update(away_m, held):
                self._announce_settled(robot)
            holder = self.place.is_holder(robot.id)
            pursuit = self._pursuit(robot, pose, pace) if holder else None
            if robot.mode is STALE or robot.mode is FAILED:
                pass
            elif pursuit is not None:
                v, w = pursuit
            else:
                v, w = self.shaper.drive(
                    out,
                    robot.loss,
                    holder,
                    tracking=self.shaper.tracks(v_ref),
                    cancel=self._inverse,
                    pace_mps=pace,
                )
        else:
            robot.settle.reset()
        if robot.mode is FAILED:
            v, w = self._probe(robot)
        return v, w

    def _pursuit(self, robot: Robot, pose: Pose2, pace: float | None) -> tuple[float, float] | None:
        """The goal holder's command along its route (tracking law), or None for the final
        approach to the last waypoint (the point law's) and for the paper's law."""
        cfg = self.config
        start = self.place.route_start
        route = self.place.route
        if not self._tracking or start is None or not route:
            return None
        target, rest = pursued_point((pose.x, pose.y), start, route, cfg.pursuit_lookahead_m)
        if rest <= 0.0 and len(route) == 1:
            return None
        # With waypoints still to pass, the last one within the lookahead is pursued, never
        # left to the point law: that law drove to the *next* waypoint and its heading, an S
        # round the corner at 1.8 rad/s that moved the places 2 m out backwards at 2 m/s, and
        # every follower hooked round to catch its place (seen in the demo's trajectories).
        keep = kept(robot.loss)
        # Speeds here are delivered speeds; a compensated holder is commanded 1/(1 − γ̂) more.
        cap = self.shaper.leader_cap(0.0, pace)
        v, w = pursue(
            pose,
            target,
            cap,
            cfg.limits.v_max_mps,
            self.place.reach_m,
            cfg.pursuit_margin,
            robot.gain * cfg.k3,
        )
        return v / keep, w

    def _announce_settled(self, robot: Robot) -> None:
        if robot.announced or not resolved(robot.mode):
            return
        robot.announced = True
        now = self.clock()
        took = max(0.0, now - robot.disturbed_t)
        promised = math.nan if robot.promised_s is None else robot.promised_s
        why = f"settled {took:.2f} s after the last change; promised {promised:.2f} s"
        self.policy.notice(robot, Trigger.SETTLED, why, now, achieved_settling_s=took)

    def keep_apart(
        self, wanted: dict[str, tuple[float, float]]
    ) -> tuple[dict[str, tuple[float, float]], float | None]:
        """The safety layer over every robot with a pose, and the closest two robot centres
        this tick. The barrier reasons about the motion robots *deliver*: a compensated robot's
        command is scaled by 1 − γ̂ going in and back coming out, and a robot that is not
        steered (STALE, FAILED) moves as it was last measured to."""
        ids = [rid for rid in self.order if self._pose_of(rid) is not None]
        if len(ids) < 2:
            return wanted, None
        poses = [p for rid in ids if (p := self._pose_of(rid)) is not None]
        movable: list[bool] = []
        delivered: list[tuple[float, float]] = []
        keeps: list[float] = []
        for rid in ids:
            robot = self.robots[rid]
            steered = self._safety_on and robot.mode is not STALE and robot.mode is not FAILED
            keep = kept(robot.loss)
            state = robot.ch.track.state
            if not steered and state is not None:
                delivered.append((state.v, state.w))
            else:
                # What the robot can do at all: the barrier's answer then stays near feasible.
                v, w = wanted[rid]
                v, w = self._limits.saturate(v, w)
                delivered.append((v * keep, w))
            movable.append(steered)
            keeps.append(keep)
        index = {rid: i for i, rid in enumerate(ids)}
        warm = {
            (index[a], index[b]): lam
            for (a, b), lam in self._multipliers.items()
            if a in index and b in index
        }
        result = safe_commands(poses, delivered, movable, self.safety, warm)
        self._multipliers = {(ids[i], ids[j]): lam for (i, j), lam in result.multipliers.items()}
        safe = dict(wanted)
        for k, out in enumerate(result.commands):  # by index: a zip's tuples are Python's
            if movable[k] and out != delivered[k]:
                safe[ids[k]] = (out[0] / keeps[k], out[1])
        return safe, result.min_separation_m

    def _probe(self, robot: Robot) -> tuple[float, float]:
        """A FAILED robot's command: stop, except during a probe move (and judge the probe)."""
        cfg = self.config
        state = robot.ch.track.state
        pose = robot.ch.track.pose
        if state is None or pose is None:
            return 0.0, 0.0
        t = clamp_t(state.t)
        clear = all(
            (p := self._pose_of(rid)) is None
            or hypot(p.x - pose.x, p.y - pose.y) > cfg.probe_clearance_m
            for rid in self.order
            if rid != robot.id
        )
        was = robot.probe.phase
        driving = robot.probe.drive(t, clear)
        if was is ProbePhase.WAITING and driving:
            robot.ch.fresh()
        if robot.probe.phase is ProbePhase.DONE:
            self.policy.judge_probe(robot, t)
        return (cfg.probe_speed_mps, 0.0) if driving else (0.0, 0.0)

    def _pose_of(self, rid: str) -> Pose2 | None:
        return self.robots[rid].ch.track.pose


def clamp_t(t: float) -> float:
    """A plant time as events carry it: finite, in [0, 1e9] s (a state's time is validated on
    the wire, but the core must not raise on any float it is handed)."""
    return min(max(t, 0.0), _TIME_MAX_S) if isfinite(t) else 0.0
