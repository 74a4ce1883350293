"""The controller core: `Controller.step(TickInput) -> TickOutput`, a pure state machine.

One tick: apply the goal requests; let each robot's channel take its states (fresh, repeated,
old, or from a restarted plant) and turn them into evidence; let the mode table
(controller.core.modes) decide on that evidence; mark robots without fresh data STALE;
re-reference the children of FAILED robots; steer each robot toward its desired pose
(controller.core.steering, .placement); limit it to the robot's wheel speed and acceleration;
report. The controller gathers evidence, asks the table, and carries out the row it returns.

No clock, no randomness, no I/O: the same input sequence gives the same outputs bit for bit.
This module does not know who drives it, nor any transport.
"""

from __future__ import annotations

from collections.abc import Iterable

from controller.core.accommodate import invert
from controller.core.api import TickInput, TickOutput
from controller.core.channel import RobotChannel, Watch
from controller.core.config import CoreConfig, Law
from controller.core.formation import Formation
from controller.core.gains import GainResolution
from controller.core.kinematics import Pose2
from controller.core.modes import Evidence
from controller.core.placement import Placement
from controller.core.policy import ModePolicy
from controller.core.probe import Probe, ProbePhase
from controller.core.promise import healthy_settling_s, promises
from controller.core.robot import Robot, resolved
from controller.core.screen import Exclusion, nearest_neighbours
from controller.core.settling import SettleTracker
from controller.core.statics import FAILED, STALE, isfinite
from controller.core.steering import Steering, clamp_t
from controller.core.table import CoefficientTable
from controller.core.tracking import Held, held
from protocol.build import constructor
from protocol.errors import ConfigError
from protocol.messages import (
    Command,
    GoalOp,
    GoalReply,
    GoalRequest,
    Mode,
    RobotStatus,
    Strategy,
    Twist,
    Waypoint,
)

# Per robot per tick: the same validated messages at half the cost of __init__ (protocol.build);
# the TickOutput too (1.6 µs through the frozen __init__, 0.3 µs so).
_command, _twist = constructor(Command), constructor(Twist)
_robot_status, _tick_output = constructor(RobotStatus), constructor(TickOutput)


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
        tiers = {rid: len(formation.ancestors(rid)) for rid in formation.robots}
        self._robots = {
            rid: Robot(
                rid,
                RobotChannel(config),
                Probe(
                    config.probe_interval_s, config.probe_interval_max_s, config.probe_duration_s
                ),
                # A place k references below the goal holder is known only to within the
                # k + 1 bands of the chain above it: the band widens by one per tier.
                SettleTracker(config.settle_fraction, config.settle_floor_m * (1 + tiers[rid])),
                gain=config.x_nom,
                tier=tiers[rid],
            )
            for rid in formation.robots
        }
        self._order = formation.robots
        self._in_order = tuple(self._robots[rid] for rid in self._order)  # no lookups per tick
        # Read every tick: the compiled class's own attributes, not lookups on the Python config.
        self._tracking, self._stale_timeout_s = config.law is Law.TRACKING, config.stale_timeout_s
        self._healthy_s = {
            rid: healthy_settling_s(table, tier, config.x_nom, config.out_of_range)
            for rid, tier in tiers.items()
        }
        self._place = Placement(
            formation=formation,
            waypoint_tol_m=config.waypoint_tol_m,
            initial_goal=config.initial_goal,
        )
        self._plant_session: int | None = None
        self._tick, self._t = 0, 0.0
        self._t0: float | None = None  # controller time of the first tick
        self._policy = ModePolicy(
            config=config, table=table, formation=formation, session=session, clock=self._clock_t
        )
        self._steer = Steering(
            config, self._robots, self._order, self._place, self._policy, self._clock_t
        )
        # The plant's clock as last seen: the newest state's time and the controller time it
        # arrived. Events with no state (timeouts, requests) are stamped from it (`_clock_t`).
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
        now = inputs.t if isfinite(inputs.t) else self._t
        self._t = now
        if self._t0 is None:
            self._t0 = now
        self._policy.begin_tick(self._tick)
        replies = tuple(self._apply(req) for req in inputs.requests)
        arrived: dict[str, list[Held]] = {}  # each message read once, into its numbers
        for s in inputs.states:
            if s.robot in self._robots:
                arrived.setdefault(s.robot, []).append(held(s))
        if inputs.plant_alive:
            # Every state, oldest first: two states of one robot in one tick (the loop's phase
            # against the plant's) are two residual samples; keeping only the newest would
            # break the drive model's chain at every such tick (docs/CONTROLLER.md).
            near = self._neighbours(arrived)
            for robot in self._in_order:
                for state in arrived.get(robot.id, ()):
                    self._ingest(robot, state, now, near.get(robot.id))
        self._check_stale(inputs.plant_alive, now)
        failed = (r for r in self._order if self._robots[r].mode is FAILED)
        self._disturb(self._place.set_failed(failed))
        if self._place.advance_route(self._pose_of, self._tracking):
            self._disturb(self._order)
        self._place.begin_tick(self._pose_of)
        answers = self._command_tick()
        pace = self._steer.pace()
        self._steer.announce_pace(pace)
        self._promise()
        wanted = {r.id: self._steer.shape(r, pace) for r in self._in_order}
        safe, min_sep = self._steer.keep_apart(wanted)
        commands = tuple(self._send(r, safe[r.id], answers) for r in self._in_order)
        # By position, in the fields' order: a call by keyword costs a third more.
        statuses = tuple(self._status(r) for r in self._in_order)
        events = tuple(self._policy.events)
        return _tick_output(inputs.tick, commands, statuses, events, replies, min_sep, pace)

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
                for robot in self._in_order:
                    if resolved(robot.mode):
                        self._policy.resolve(robot, self._clock_t(), "y_target changed")
        elif req.op is GoalOp.RESET:
            assert req.robot is not None  # GoalRequest validates it
            ok, reason = self._operator_reset(req.robot)
        return GoalReply(ok, reason, self._tick, self._place.route, self._policy.target_s)

    def _operator_reset(self, rid: str) -> tuple[bool, str]:
        robot = self._robots.get(rid)
        if robot is None:
            return False, f"unknown robot {rid!r}: the formation has {', '.join(self._order)}"
        if robot.mode is STALE:
            return False, f"{rid} is stale: there is no data to re-test it with"
        if not self._policy.take(
            robot, Evidence(operator=True), "the operator asked for a re-test"
        ):
            robot.ch.fresh()  # NOMINAL already: only the estimates start again
        return True, ""

    # --- states, evidence and modes -----------------------------------------------------------
    def _neighbours(self, arrived: dict[str, list[Held]]) -> dict[str, tuple[str, float]]:
        """Each robot's nearest neighbour within contact distance, from its newest pose."""
        ids: list[str] = []
        xs: list[float] = []
        ys: list[float] = []
        for robot in self._in_order:
            states = arrived.get(robot.id)
            if states is not None:  # each type read on its own: compiled, a field each
                x, y = states[-1].x, states[-1].y
            elif (pose := robot.ch.track.pose) is not None:
                x, y = pose.x, pose.y
            else:
                continue
            ids.append(robot.id)
            xs.append(x)
            ys.append(y)
        return nearest_neighbours(ids, xs, ys, self.config.contact_distance_m)

    def _ingest(
        self, robot: Robot, state: Held, now: float, near: tuple[str, float] | None
    ) -> None:
        mode = robot.mode
        watch = Watch.ESTIMATING
        if mode is STALE:
            watch = Watch.RESUMING
        elif mode is FAILED:
            watch = Watch.PROBING if robot.probe.phase is ProbePhase.DRIVING else Watch.IDLE
        assert self._t0 is not None
        obs = robot.ch.observe(state, now, self._t0, near, robot.loss, watch)
        if obs.arrival is None:
            return
        self._plant_session = state.session
        t = clamp_t(state.t)
        if self._plant_t_at is None or t >= self._plant_t:
            self._plant_t, self._plant_t_at = t, now
        self._policy.react(robot, obs, state, t)

    def _check_stale(self, plant_alive: bool, now: float) -> None:
        assert self._t0 is not None
        for robot in self._in_order:
            last = robot.ch.track.last_fresh_t
            quiet = now - (self._t0 if last is None else last)
            if plant_alive and quiet <= self._stale_timeout_s:
                continue
            self._policy.lose(robot, plant_alive, quiet, last is not None, self._clock_t(robot))

    # --- commands --------------------------------------------------------------------------
    def _send(self, robot: Robot, vw: tuple[float, float], answers: int) -> Command:
        v, w = vw  # one tuple at a time: a nested unpacking is Python's, through iterators
        track = robot.ch.track
        if robot.inverted and robot.fault is not None:
            v, w = invert(v, w, robot.fault, self.config.limits.track_m)
        v, w = track.limited(v, w)
        seq = track.record(v, w)
        return _command(robot.id, self.session, seq, answers, _twist(v, w))

    def _command_tick(self) -> int:
        newest = -1
        for robot in self._in_order:
            state = robot.ch.track.state
            if state is not None and state.session == self._plant_session:
                newest = max(newest, state.tick)
        return newest

    def _status(self, robot: Robot) -> RobotStatus:
        ref = self._place.ref(robot.id)
        track = robot.ch.track
        return _robot_status(  # by position, in the fields' order (see `step`)
            robot.id,
            robot.mode,
            None if ref is None else ref.ref,  # ref
            robot.ch.est.gamma,  # gamma_est
            robot.gain,
            robot.ch.residual,
            robot.error_m,
            robot.settle.settled,
            track.cmd_v,  # v
            track.cmd_w,  # w
            robot.promised_s,  # predicted_settling_s
            None,  # link: the service's
            robot.fault if robot.fault is not None else robot.ch.condition(),  # fault
        )

    def _promise(self) -> None:
        """Every compensated robot's promise this tick (controller.core.promise)."""
        own = {
            rid: robot.resolution.predicted_settling_s
            for rid, robot in self._robots.items()
            if robot.resolution is not None and resolved(robot.mode)
        }
        out = promises(self._place.order, self._anchor, own, self._healthy_s)
        for robot in self._in_order:
            robot.promised_s = out.get(robot.id)

    # --- helpers -----------------------------------------------------------------------------
    def _pose_of(self, rid: str) -> Pose2 | None:
        return self._robots[rid].ch.track.pose

    def _disturb(self, robots: Iterable[str]) -> None:
        now = self._clock_t()
        for rid in robots:
            self._robots[rid].disturb(now)

    def _clock_t(self, robot: Robot | None = None) -> float:
        """Now on the plant's clock, for events no state caused (a timeout, a request): the
        newest state's plant time plus the controller time since it arrived — `robot`'s own when
        it has one (its timeout then comes after its last state), else any robot's; else ours."""
        track = robot.ch.track if robot is not None else None
        if track is not None and track.state is not None and track.last_fresh_t is not None:
            elapsed = max(0.0, self._t - track.last_fresh_t)
            return clamp_t(track.state.t + elapsed)
        if self._plant_t_at is None:
            return clamp_t(self._t - (self._t0 or 0.0))
        return clamp_t(self._plant_t + max(0.0, self._t - self._plant_t_at))

    def _anchor(self, rid: str) -> str | None:
        ref = self._place.ref(rid)
        return None if ref is None else ref.ref
