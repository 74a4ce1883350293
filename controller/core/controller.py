"""The controller core: `Controller.step(TickInput) -> TickOutput`, a pure state machine.

One tick: apply the goal requests; let each robot's channel take its newest state (fresh,
repeated, old, or from a restarted plant) and turn it into evidence; let the mode table
(controller.core.modes) decide on that evidence; mark robots without fresh data STALE;
re-reference the children of FAILED robots; shape each robot's command toward its desired pose
(controller.core.shaper, .placement); limit it to the robot's wheel speed and acceleration;
report. The controller gathers evidence, asks the table, and carries out the row it returns.

No clock, no randomness, no I/O: the same input sequence gives the same outputs bit for bit.
This module does not know who drives it, nor any transport.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from controller.core.api import TickInput, TickOutput
from controller.core.channel import RobotChannel, Watch
from controller.core.config import CoreConfig, Law
from controller.core.formation import Formation
from controller.core.gains import GainResolution
from controller.core.kinematics import Pose2
from controller.core.modes import Evidence
from controller.core.placement import Placement
from controller.core.policy import RESOLVED, ModePolicy, Robot
from controller.core.probe import Probe, ProbePhase
from controller.core.pursuit import pursue, pursued_point
from controller.core.safety import SafetySettings, safe_commands
from controller.core.screen import Exclusion, nearest_neighbours
from controller.core.settling import SettleTracker
from controller.core.shaper import CommandShaper
from controller.core.table import CoefficientTable
from controller.core.tracking_law import reference_twist
from protocol.errors import ConfigError
from protocol.messages import (
    Command,
    GoalOp,
    GoalReply,
    GoalRequest,
    Mode,
    RobotState,
    RobotStatus,
    Strategy,
    Trigger,
    Twist,
    Waypoint,
)

_TIME_MAX_S = 1.0e9


class Controller:
    """The fault-tolerant formation controller for one formation and one controller session."""

    def __init__(
        self, config: CoreConfig, formation: Formation, table: CoefficientTable, session: int
    ) -> None:
        """Raises ConfigError when `session` is not a 64-bit unsigned integer."""
        if isinstance(session, bool) or not isinstance(session, int) or not 0 <= session < 2**64:
            raise ConfigError(f"controller session must be in [0, 2^64), got {session!r}")
        if config.strategy is Strategy.TABLE:
            refusal = table.refusal(config.law, config.target_settling_s)
            if refusal is not None:
                raise ConfigError(refusal)
        self.config = config
        self.formation = formation
        self.table = table
        self.session = session
        self._robots = {
            rid: Robot(
                rid,
                RobotChannel(config),
                Probe(
                    config.probe_interval_s, config.probe_interval_max_s, config.probe_duration_s
                ),
                SettleTracker(config.settle_fraction, config.settle_floor_m),
                gain=config.x_nom,
            )
            for rid in formation.robots
        }
        self._order = formation.robots
        self._place = Placement(
            formation=formation,
            waypoint_tol_m=config.waypoint_tol_m,
            initial_goal=config.initial_goal,
        )
        self._shaper = CommandShaper(config)
        self._safety = SafetySettings(
            clearance_m=config.safety_clearance_m,
            lookahead_m=config.safety_lookahead_m,
            gain_per_s=config.safety_gain_per_s,
            sensing_m=config.safety_sensing_m,
            iterations=50,
        )
        self._pace_mps: float | None = None
        self._plant_session: int | None = None
        self._tick = 0
        self._t = 0.0
        self._t0: float | None = None  # controller time of the first tick
        self._policy = ModePolicy(
            config=config, table=table, formation=formation, session=session, clock=self._clock_t
        )
        # The plant's clock as last seen: the newest state's time and the controller time it
        # arrived. Events without a state of their own (timeouts, requests) are stamped with
        # the plant time extrapolated from it, so every Event.t is on the plant's clock.
        self._plant_t = 0.0
        self._plant_t_at: float | None = None

    # --- read-only views for the service ------------------------------------------------
    @property
    def robots(self) -> tuple[str, ...]:
        """Robot ids in formation order."""
        return self._order

    @property
    def target_settling_s(self) -> float:
        return self._policy.target_s

    @property
    def strategy(self) -> Strategy:
        return self.config.strategy

    @property
    def plant_session(self) -> int | None:
        """The plant session of the most recent fresh state; None before any state."""
        return self._plant_session

    @property
    def route(self) -> tuple[Waypoint, ...]:
        """The goal holder's remaining waypoints (the first is the current goal)."""
        return self._place.route

    def mode(self, robot: str) -> Mode:
        return self._robots[robot].mode

    def resolution(self, robot: str) -> GainResolution | None:
        """The last gain resolution of `robot` (None if never compensated)."""
        return self._robots[robot].resolution

    def excluded(self, robot: str) -> Exclusion | None:
        """Why `robot`'s newest sample was not evidence (contact, push, transient), or None."""
        return self._robots[robot].ch.excluded()

    # --- the entry point ---------------------------------------------------------------
    def step(self, inputs: TickInput) -> TickOutput:
        """Run one tick. Never raises for valid messages and finite times."""
        self._tick = max(0, inputs.tick)
        now = inputs.t if math.isfinite(inputs.t) else self._t
        self._t = now
        if self._t0 is None:
            self._t0 = now
        self._policy.begin_tick(self._tick)
        replies = tuple(self._apply(req) for req in inputs.requests)
        arrived: dict[str, list[RobotState]] = {}
        for s in inputs.states:
            if s.robot in self._robots:
                arrived.setdefault(s.robot, []).append(s)
        if inputs.plant_alive:
            # Every state, oldest first: two states of one robot in one tick (the loop's phase
            # against the plant's) are two residual samples; keeping only the newest would
            # break the drive model's chain at every such tick (docs/CONTROLLER.md).
            near = self._neighbours({rid: states[-1] for rid, states in arrived.items()})
            for rid in self._order:
                for state in arrived.get(rid, ()):
                    self._ingest(self._robots[rid], state, now, near.get(rid))
        self._check_stale(inputs.plant_alive, now)
        self._disturb(self._place.set_failed(r for r in self._order if self._failed(r)))
        if self._place.advance_route(self._pose_of, self.config.law is Law.TRACKING):
            self._disturb(self._order)
        self._place.begin_tick(self._pose_of)
        answers = self._command_tick()
        pace = self._pace()
        self._announce_pace(pace)
        wanted = {rid: self._shape(self._robots[rid], pace) for rid in self._order}
        safe, min_sep = self._keep_apart(wanted)
        commands = tuple(self._send(self._robots[rid], *safe[rid], answers) for rid in self._order)
        return TickOutput(
            tick=inputs.tick,
            commands=commands,
            robots=tuple(self._status(self._robots[rid]) for rid in self._order),
            events=tuple(self._policy.events),
            replies=replies,
            min_separation_m=min_sep,
            pace_mps=pace,
        )

    # --- requests ------------------------------------------------------------------------
    def _apply(self, req: GoalRequest) -> GoalReply:
        ok, reason = True, ""
        if req.op in (GoalOp.GOAL, GoalOp.ROUTE):
            if not self._place.anyone_left:
                ok, reason = False, "every robot has FAILED: no robot can take the goal"
            else:
                self._place.replace_route(req.waypoints)
                self._disturb(self._order)
        elif req.op is GoalOp.TARGET:
            assert req.target_settling_s is not None  # GoalRequest validates it
            refusal = (
                self.table.refusal(self.config.law, req.target_settling_s)
                if self.config.strategy is Strategy.TABLE
                else None
            )
            if refusal is not None:
                ok, reason = False, refusal
            else:
                self._policy.target_s = req.target_settling_s
                for rid in self._order:
                    if self._robots[rid].mode in RESOLVED:
                        self._policy.resolve(self._robots[rid], self._clock_t(), "y_target changed")
        elif req.op is GoalOp.RESET:
            assert req.robot is not None  # GoalRequest validates it
            ok, reason = self._operator_reset(req.robot)
        return GoalReply(ok, reason, self._tick, self._place.route, self._policy.target_s)

    def _operator_reset(self, rid: str) -> tuple[bool, str]:
        robot = self._robots.get(rid)
        if robot is None:
            return False, f"unknown robot {rid!r}: the formation has {', '.join(self._order)}"
        if robot.mode is Mode.STALE:
            return False, f"{rid} is stale: there is no data to re-test it with"
        if not self._policy.take(
            robot, Evidence(operator=True), "the operator asked for a re-test"
        ):
            robot.ch.fresh()  # NOMINAL already: only the estimates start again
        return True, ""

    # --- states, evidence and modes -----------------------------------------------------------
    def _neighbours(self, latest: dict[str, RobotState]) -> dict[str, tuple[str, float]]:
        """Each robot's nearest neighbour within contact distance, from this tick's poses."""
        poses: dict[str, Pose2] = {}
        for rid in self._order:
            state = latest.get(rid)
            if state is not None:
                p = state.pose
                poses[rid] = Pose2(float(p.x), float(p.y), float(p.theta))
            elif (pose := self._pose_of(rid)) is not None:
                poses[rid] = pose
        return nearest_neighbours(poses, self.config.contact_distance_m)

    def _ingest(
        self, robot: Robot, state: RobotState, now: float, near: tuple[str, float] | None
    ) -> None:
        mode = robot.mode
        watch = Watch.ESTIMATING
        if mode is Mode.STALE:
            watch = Watch.RESUMING
        elif mode is Mode.FAILED:
            watch = Watch.PROBING if robot.probe.phase is ProbePhase.DRIVING else Watch.IDLE
        assert self._t0 is not None
        obs = robot.ch.observe(state, now, self._t0, near, robot.loss, watch)
        if obs.arrival is None:
            return
        self._plant_session = state.session
        t = _clamp_t(state.t)
        if self._plant_t_at is None or t >= self._plant_t:
            self._plant_t, self._plant_t_at = t, now
        self._policy.react(robot, obs, state, t)

    def _check_stale(self, plant_alive: bool, now: float) -> None:
        assert self._t0 is not None
        for rid in self._order:
            robot = self._robots[rid]
            last = robot.ch.track.last_fresh_t
            quiet = now - (self._t0 if last is None else last)
            if plant_alive and quiet <= self.config.stale_timeout_s:
                continue
            self._policy.lose(robot, plant_alive, quiet, last is not None, self._clock_t(robot))

    # --- commands --------------------------------------------------------------------------
    def _pace(self) -> float | None:
        """The goal holder's delivered-speed cap while the slowest other robot cannot follow the
        usual one: `pace_margin` of its deliverable speed, its top speed × (1 − γ̂)."""
        cfg = self.config
        holder = self._place.holder()
        slowest = min(
            (cfg.limits.v_max_mps * (1.0 - r.ch.est.gamma) for r in self._robots.values()
             if r.mode in RESOLVED and r.id != holder),
            default=math.inf,
        )  # fmt: skip
        pace = cfg.pace_margin * slowest
        return pace if pace < cfg.leader_speed_max_mps else None

    def _announce_pace(self, pace: float | None) -> None:
        """A `pace` notice on the goal holder when the pace starts, moves by 5 cm/s from what
        was announced, or ends."""
        was = self._pace_mps
        moved = (was is None) != (pace is None) or (
            was is not None and pace is not None and abs(pace - was) >= 0.05
        )
        holder = self._place.holder()
        if not moved or holder is None:
            return
        self._pace_mps = pace
        why = (
            "the formation moves at its usual pace again"
            if pace is None
            else f"the formation slows to {pace:.2f} m/s: its slowest robot keeps its place"
        )
        self._policy.notice(self._robots[holder], Trigger.PACE, why, self._clock_t())

    def _reference_motion(self, rid: str) -> tuple[float, float, float | None]:
        """How `rid`'s place moves: its reference's measured speed along its heading and the
        goal holder's turn rate (every frame's heading is the holder's plus fixed offsets),
        carried through the offset. (0, 0) for the goal holder: its waypoints stand still."""
        placed = self._place.placed_in(rid)
        holder = self._place.holder()
        if placed is None or holder is None:
            return 0.0, 0.0, None
        ref, frame, offset = placed
        ref_state = self._robots[ref].ch.track.state
        top = self._robots[holder].ch.track.state
        if ref_state is None or top is None:
            return 0.0, 0.0, None
        return reference_twist(
            frame,
            float(ref_state.twist.v),
            float(top.twist.w),
            offset,
            float(ref_state.pose.theta),
        )

    def _shape(self, robot: Robot, pace: float | None) -> tuple[float, float]:
        """The command the law and the shaping rules give `robot`, before the safety layer."""
        pose = robot.ch.track.pose
        desired = self._place.desired(robot.id)
        v = w = 0.0
        if pose is not None and desired is not None:
            v_ref, w_ref, path = self._reference_motion(robot.id)
            target = desired if path is None else Pose2(desired.x, desired.y, path)
            out = self._shaper.law(pose, target, robot.gain, v_ref, w_ref)
            if not self._shaper.tracks(v_ref):
                out = self._shaper.law(pose, desired, robot.gain, v_ref, w_ref)
            robot.error_m = out.distance_m
            if robot.settle.update(out.distance_m):
                self._announce_settled(robot)
            holder = self._place.is_holder(robot.id)
            pursuit = self._pursuit(robot, pose, pace) if holder else None
            if robot.mode in (Mode.STALE, Mode.FAILED):
                pass
            elif pursuit is not None:
                v, w = pursuit
            else:
                v, w = self._shaper.drive(
                    out,
                    robot.loss,
                    holder,
                    tracking=self._shaper.tracks(v_ref),
                    cancel=self.config.strategy is Strategy.INVERSE,
                    pace_mps=pace,
                )
        else:
            robot.settle.reset()
        if robot.mode is Mode.FAILED:
            v, w = self._probe(robot)
        return v, w

    def _pursuit(self, robot: Robot, pose: Pose2, pace: float | None) -> tuple[float, float] | None:
        """The goal holder's command along its route (tracking law), or None for the final
        approach to the last waypoint (the point law's) and for the paper's law."""
        cfg = self.config
        start = self._place.route_start
        route = self._place.route
        if cfg.law is not Law.TRACKING or start is None or not route:
            return None
        target, rest = pursued_point((pose.x, pose.y), start, route, cfg.pursuit_lookahead_m)
        if rest <= 0.0:
            return None
        loss = robot.loss
        keep = 1.0 - loss if loss < 1.0 else 1.0
        # Speeds here are delivered speeds; a compensated holder is commanded 1/(1 − γ̂) more.
        cap = self._shaper.leader_cap(0.0, pace)
        v, w = pursue(
            pose,
            target,
            cap,
            cfg.limits.v_max_mps,
            self._place.reach_m,
            cfg.pursuit_margin,
            robot.gain * cfg.k3,
        )
        return v / keep, w

    def _announce_settled(self, robot: Robot) -> None:
        if robot.announced or robot.mode not in RESOLVED:
            return
        robot.announced = True
        now = self._clock_t()
        took = max(0.0, now - robot.disturbed_t)
        promised = robot.resolution.predicted_settling_s if robot.resolution else math.nan
        why = f"settled {took:.2f} s after the last change; promised {promised:.2f} s"
        self._policy.notice(robot, Trigger.SETTLED, why, now, achieved_settling_s=took)

    def _keep_apart(
        self, wanted: dict[str, tuple[float, float]]
    ) -> tuple[dict[str, tuple[float, float]], float | None]:
        """The safety layer over every robot with a pose, and the closest two robot centres
        this tick. The barrier reasons about the motion robots *deliver*: a compensated robot's
        command is scaled by 1 − γ̂ going in and back coming out, and a robot that is not
        steered (STALE, FAILED) moves as it was last measured to."""
        ids = [rid for rid in self._order if self._pose_of(rid) is not None]
        if len(ids) < 2:
            return wanted, None
        poses = [p for rid in ids if (p := self._pose_of(rid)) is not None]
        movable: list[bool] = []
        delivered: list[tuple[float, float]] = []
        keeps: list[float] = []
        for rid in ids:
            robot = self._robots[rid]
            steered = self.config.safety and robot.mode not in (Mode.STALE, Mode.FAILED)
            keep = 1.0 - robot.loss if robot.loss < 1.0 else 1.0
            state = robot.ch.track.state
            if not steered and state is not None:
                delivered.append((float(state.twist.v), float(state.twist.w)))
            else:
                # What the robot can do at all: the barrier's answer then stays near feasible.
                v, w = self.config.limits.saturate(*wanted[rid])
                delivered.append((v * keep, w))
            movable.append(steered)
            keeps.append(keep)
        result = safe_commands(poses, delivered, movable, self._safety)
        safe = dict(wanted)
        for rid, steered, keep, (v, w), before in zip(
            ids, movable, keeps, result.commands, delivered, strict=True
        ):
            if steered and (v, w) != before:
                safe[rid] = (v / keep, w)
        return safe, result.min_separation_m

    def _send(self, robot: Robot, v: float, w: float, answers: int) -> Command:
        track = robot.ch.track
        v, w = track.limited(v, w)
        seq = track.record(v, w)
        return Command(robot.id, self.session, seq, answers, Twist(v, w))

    def _probe(self, robot: Robot) -> tuple[float, float]:
        """A FAILED robot's command: stop, except during a probe move (and judge the probe)."""
        cfg = self.config
        state = robot.ch.track.state
        pose = robot.ch.track.pose
        if state is None or pose is None:
            return 0.0, 0.0
        t = _clamp_t(state.t)
        clear = all(
            (p := self._pose_of(rid)) is None
            or math.hypot(p.x - pose.x, p.y - pose.y) > cfg.probe_clearance_m
            for rid in self._order
            if rid != robot.id
        )
        was = robot.probe.phase
        driving = robot.probe.drive(t, clear)
        if was is ProbePhase.WAITING and driving:
            robot.ch.fresh()
        if robot.probe.phase is ProbePhase.DONE:
            self._policy.judge_probe(robot, t)
        return (cfg.probe_speed_mps, 0.0) if driving else (0.0, 0.0)

    def _command_tick(self) -> int:
        newest = -1
        for robot in self._robots.values():
            state = robot.ch.track.state
            if state is not None and state.session == self._plant_session:
                newest = max(newest, state.tick)
        return newest

    def _status(self, robot: Robot) -> RobotStatus:
        ref = self._place.ref(robot.id)
        track = robot.ch.track
        return RobotStatus(
            robot=robot.id,
            mode=robot.mode,
            ref=None if ref is None else ref.ref,
            gamma_est=robot.ch.est.gamma,
            gain=robot.gain,
            residual=robot.ch.residual,
            error_m=robot.error_m,
            settled=robot.settle.settled,
            v=track.cmd_v,
            w=track.cmd_w,
            predicted_settling_s=(
                robot.resolution.predicted_settling_s
                if robot.resolution is not None and robot.mode in RESOLVED
                else None
            ),
        )

    # --- helpers -----------------------------------------------------------------------------
    def _pose_of(self, rid: str) -> Pose2 | None:
        return self._robots[rid].ch.track.pose

    def _failed(self, rid: str) -> bool:
        return self._robots[rid].mode is Mode.FAILED

    def _disturb(self, robots: Iterable[str]) -> None:
        now = self._clock_t()
        for rid in robots:
            self._robots[rid].disturb(now)

    def _clock_t(self, robot: Robot | None = None) -> float:
        """Now on the plant's clock, for events no state caused (a timeout, a request): the
        newest state's plant time plus the controller time since it arrived — `robot`'s own
        when it has one (a timeout's event then comes after the last state it saw), else the
        newest of any robot; the controller's own time before any state."""
        track = robot.ch.track if robot is not None else None
        if track is not None and track.state is not None and track.last_fresh_t is not None:
            elapsed = max(0.0, self._t - track.last_fresh_t)
            return _clamp_t(float(track.state.t) + elapsed)
        if self._plant_t_at is None:
            return _clamp_t(self._t - (self._t0 or 0.0))
        return _clamp_t(self._plant_t + max(0.0, self._t - self._plant_t_at))


def _clamp_t(t: float) -> float:
    return min(max(t, 0.0), _TIME_MAX_S) if math.isfinite(t) else 0.0
