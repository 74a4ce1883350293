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
from dataclasses import dataclass, field

from controller.core import reasons
from controller.core.api import TickInput, TickOutput
from controller.core.channel import RobotChannel, Watch
from controller.core.config import CoreConfig
from controller.core.formation import Formation
from controller.core.gains import GainResolution, resolve_gain
from controller.core.kinematics import Pose2
from controller.core.modes import Entry, Evidence, ModeMachine, Transition, decide
from controller.core.placement import Placement
from controller.core.probe import Probe, ProbePhase
from controller.core.screen import Exclusion, nearest_neighbours
from controller.core.settling import SettleTracker
from controller.core.shaper import CommandShaper
from controller.core.table import CoefficientTable
from controller.core.tracking import Arrival
from protocol.errors import ConfigError
from protocol.messages import (
    Command,
    Event,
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
_RESOLVED = (Mode.COMPENSATED, Mode.SATURATED)


@dataclass(slots=True)
class _Robot:
    """One robot: its evidence (channel), its mode, and what the controller does with it."""

    id: str
    ch: RobotChannel
    probe: Probe
    settle: SettleTracker
    gain: float
    machine: ModeMachine = field(default_factory=ModeMachine)
    resolution: GainResolution | None = None
    gamma_used: float = 0.0  # the γ̂ the gain in force was resolved for
    error_m: float = 0.0

    @property
    def mode(self) -> Mode:
        return self.machine.mode

    @property
    def loss(self) -> float:
        """The loss of effectiveness being compensated (γ̂ when COMPENSATED or SATURATED)."""
        return self.ch.est.gamma if self.mode in _RESOLVED else 0.0


class Controller:
    """The fault-tolerant formation controller for one formation and one controller session."""

    def __init__(
        self, config: CoreConfig, formation: Formation, table: CoefficientTable, session: int
    ) -> None:
        """Raises ConfigError when `session` is not a 64-bit unsigned integer."""
        if isinstance(session, bool) or not isinstance(session, int) or not 0 <= session < 2**64:
            raise ConfigError(f"controller session must be in [0, 2^64), got {session!r}")
        self.config = config
        self.formation = formation
        self.table = table
        self.session = session
        self._robots = {
            rid: _Robot(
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
        self._target_s = config.target_settling_s
        self._place = Placement(
            formation=formation,
            waypoint_tol_m=config.waypoint_tol_m,
            initial_goal=config.initial_goal,
        )
        self._shaper = CommandShaper(config)
        self._plant_session: int | None = None
        self._event_seq = 0
        self._tick = 0
        self._t = 0.0
        self._t0: float | None = None  # controller time of the first tick
        self._events: list[Event] = []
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
        return self._target_s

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
        self._events = []
        replies = tuple(self._apply(req) for req in inputs.requests)
        latest = {s.robot: s for s in inputs.states if s.robot in self._robots}
        if inputs.plant_alive:
            near = self._neighbours(latest)
            for rid in self._order:
                if rid in latest:
                    self._ingest(self._robots[rid], latest[rid], now, near.get(rid))
        self._check_stale(inputs.plant_alive, now)
        self._disturb(self._place.set_failed(r for r in self._order if self._failed(r)))
        if self._place.advance_route(self._pose_of):
            self._disturb(self._order)
        self._place.begin_tick(self._pose_of)
        answers = self._command_tick()
        commands = tuple(self._command(self._robots[rid], answers) for rid in self._order)
        return TickOutput(
            tick=inputs.tick,
            commands=commands,
            robots=tuple(self._status(self._robots[rid]) for rid in self._order),
            events=tuple(self._events),
            replies=replies,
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
            self._target_s = req.target_settling_s
            for rid in self._order:
                if self._robots[rid].mode in _RESOLVED:
                    self._resolve(self._robots[rid], self._clock_t(), "y_target changed")
        elif req.op is GoalOp.RESET:
            assert req.robot is not None  # GoalRequest validates it
            ok, reason = self._operator_reset(req.robot)
        return GoalReply(ok, reason, self._tick, self._place.route, self._target_s)

    def _operator_reset(self, rid: str) -> tuple[bool, str]:
        robot = self._robots.get(rid)
        if robot is None:
            return False, f"unknown robot {rid!r}: the formation has {', '.join(self._order)}"
        if robot.mode is Mode.STALE:
            return False, f"{rid} is stale: there is no data to re-test it with"
        if not self._take(robot, Evidence(operator=True), "the operator asked for a re-test"):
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
        self, robot: _Robot, state: RobotState, now: float, near: tuple[str, float] | None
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
        if obs.arrival is Arrival.NEW_SESSION:
            self._take(
                robot, Evidence(new_session=True), f"new plant session {state.session:#x}", t
            )
            return
        if obs.contact is not None:
            self._notice(robot, Trigger.CONTACT, reasons.contact(self.config, *obs.contact), t)
        if obs.resumed:
            why = f"fresh state (seq {state.seq}) after {obs.quiet_s:.3f} s"
            self._take(robot, Evidence(resumed=True), why, t)
        elif obs.stuck_drive is not None and mode is not Mode.FAILED:
            frozen = robot.ch.stuck.frozen
            assert frozen is not None
            why = reasons.stuck(self.config, frozen, obs.stuck_drive, self._parent(robot))
            self._take(robot, Evidence(stuck=True), why, t)
        elif obs.sampled and mode is Mode.NOMINAL:
            self._detect(robot, t)
        elif obs.sampled and mode is not Mode.FAILED:
            self._decide(robot, t)

    def _detect(self, robot: _Robot, t: float) -> None:
        cfg = self.config
        est = robot.ch.est
        if not est.evidence_held(cfg.detect_ticks):
            return
        onset = est.locate_onset()
        fit = est.fit_since(onset)
        if fit[0] - cfg.detect_z * fit[1] < cfg.detect_threshold:
            return  # evidence, but not yet the margin its own statistics need
        why = reasons.detect(cfg, robot.ch.onset_tick(onset), fit, est.noise_floor_m)
        self._take(robot, Evidence(detected=True), why, t, onset=onset)

    def _decide(self, robot: _Robot, t: float) -> None:
        cfg = self.config
        ch = robot.ch
        converged = ch.count_runs()
        evidence = Evidence(
            failing=ch.fail_run >= cfg.fail_ticks, clearing=ch.clear_run >= cfg.clear_ticks
        )
        gamma = ch.est.gamma
        if evidence.failing:
            self._take(
                robot, evidence, reasons.fail(cfg, gamma, ch.fail_run, self._parent(robot)), t
            )
        elif evidence.clearing:
            self._take(robot, evidence, reasons.clear(cfg, gamma, ch.clear_run), t)
        elif cfg.strategy is Strategy.TABLE:
            if robot.mode is Mode.DETECTED:
                if converged:
                    self._resolve(robot, t, "estimate converged")
            elif abs(gamma - robot.gamma_used) >= cfg.regain_delta:
                self._resolve(robot, t, "γ̂ moved")

    def _resolve(self, robot: _Robot, t: float, why: str) -> None:
        cfg = self.config
        est = robot.ch.est
        res = resolve_gain(
            self.table,
            est.gamma,
            self._target_s,
            cfg.x_nom,
            cfg.x_max,
            cfg.out_of_range,
            plateau_eps_s=cfg.plateau_eps_s,
        )
        robot.resolution = res
        robot.gamma_used = est.gamma
        evidence = Evidence(resolved=True, saturated=res.saturated)
        text = reasons.resolution(why, est.gamma, est.se, est.since_restart, res)
        if not self._take(robot, evidence, text, t):
            robot.gain = res.x  # the same mode: a new gain, no event

    def _take(
        self, robot: _Robot, evidence: Evidence, reason: str, t: float | None = None, onset: int = 0
    ) -> Transition | None:
        """Take the row the table gives for `evidence` (None: stay), with its entry actions."""
        row = decide(robot.mode, evidence, robot.machine.resume_mode)
        if row is None:
            return None
        before = robot.mode
        robot.machine.take(row)
        when = self._clock_t() if t is None else t
        self._enter(robot, row.entry, when, onset)
        self._emit(robot, row.trigger, before, row.target, reason, when)
        self._disturb((robot.id,))
        if Entry.RESOLVE_AGAIN in row.entry:
            self._resolve(robot, when, "resumed")
        return row

    def _enter(self, robot: _Robot, entry: tuple[Entry, ...], t: float, onset: int) -> None:
        ch = robot.ch
        for action in entry:
            if action is Entry.RESTART_AT_ONSET:
                ch.est.restart(onset)
                ch.clear_run = ch.fail_run = 0
            elif action is Entry.GAIN_NOMINAL:
                robot.gain, robot.gamma_used = self.config.x_nom, 0.0
            elif action is Entry.GAIN_RESOLVED:
                assert robot.resolution is not None
                robot.gain = robot.resolution.x
            elif action is Entry.STOP:
                robot.gain = 0.0
                robot.probe.arm(t)
            elif action is Entry.FRESH_EVIDENCE:
                ch.fresh()
            elif action is Entry.REGATE:
                ch.est.regate()
            elif action is Entry.ZERO_RUNS:
                ch.clear_run = ch.fail_run = 0

    def _notice(self, robot: _Robot, trigger: Trigger, reason: str, t: float) -> None:
        """An event that is not a transition: the mode stays as it is."""
        self._emit(robot, trigger, robot.mode, robot.mode, reason, t)

    def _emit(
        self, robot: _Robot, trigger: Trigger, before: Mode, after: Mode, reason: str, t: float
    ) -> None:
        self._events.append(
            Event(
                session=self.session,
                seq=self._event_seq,
                tick=self._tick,
                t=t,
                robot=robot.id,
                from_mode=before,
                to_mode=after,
                reason=f"{trigger.value}: {reason}"[:512],
                gamma_est=robot.ch.est.gamma,
                gain=robot.gain,
                trigger=trigger,
            )
        )
        self._event_seq += 1

    def _check_stale(self, plant_alive: bool, now: float) -> None:
        assert self._t0 is not None
        for rid in self._order:
            robot = self._robots[rid]
            last = robot.ch.track.last_fresh_t
            quiet = now - (self._t0 if last is None else last)
            if plant_alive and quiet <= self.config.stale_timeout_s:
                continue
            why = reasons.lose(self.config, plant_alive, quiet, last is not None)
            if self._take(robot, Evidence(silent=True), why):
                robot.ch.stuck.gap()

    # --- commands --------------------------------------------------------------------------
    def _command(self, robot: _Robot, answers: int) -> Command:
        track = robot.ch.track
        pose = track.pose
        desired = self._place.desired(robot.id)
        v = w = 0.0
        if pose is not None and desired is not None:
            out = self._shaper.law(pose, desired, robot.gain)
            robot.error_m = out.distance_m
            robot.settle.update(out.distance_m)
            if robot.mode not in (Mode.STALE, Mode.FAILED):
                v, w = self._shaper.drive(out, robot.loss, self._place.is_holder(robot.id))
        else:
            robot.settle.reset()
        if robot.mode is Mode.FAILED:
            v, w = self._probe(robot)
        v, w = track.limited(v, w)
        seq = track.record(v, w)
        return Command(robot.id, self.session, seq, answers, Twist(v, w))

    def _probe(self, robot: _Robot) -> tuple[float, float]:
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
            est = robot.ch.est
            bound = est.slope + cfg.detect_z * est.se if est.count else math.inf
            healthy = (
                robot.ch.stuck.frozen is None
                and est.count >= cfg.converge_ticks
                and bound < cfg.gamma_fail
            )
            robot.probe.result(t, healthy)
            if healthy:
                why = reasons.recover(cfg, est.slope, est.se, est.count)
                self._take(robot, Evidence(probe_healthy=True), why, t)
        return (cfg.probe_speed_mps, 0.0) if driving else (0.0, 0.0)

    def _command_tick(self) -> int:
        newest = -1
        for robot in self._robots.values():
            state = robot.ch.track.state
            if state is not None and state.session == self._plant_session:
                newest = max(newest, state.tick)
        return newest

    def _status(self, robot: _Robot) -> RobotStatus:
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
        )

    # --- helpers -----------------------------------------------------------------------------
    def _pose_of(self, rid: str) -> Pose2 | None:
        return self._robots[rid].ch.track.pose

    def _failed(self, rid: str) -> bool:
        return self._robots[rid].mode is Mode.FAILED

    def _parent(self, robot: _Robot) -> str | None:
        return self.formation.node(robot.id).parent

    def _disturb(self, robots: Iterable[str]) -> None:
        for rid in robots:
            self._robots[rid].settle.reset()

    def _clock_t(self) -> float:
        """Now on the plant's clock: the newest plant time seen, advanced by the controller
        time since (the controller's own time before any state)."""
        if self._plant_t_at is None:
            return _clamp_t(self._t - (self._t0 or 0.0))
        return _clamp_t(self._plant_t + max(0.0, self._t - self._plant_t_at))


def _clamp_t(t: float) -> float:
    return min(max(t, 0.0), _TIME_MAX_S) if math.isfinite(t) else 0.0
