"""The controller core: `Controller.step(TickInput) -> TickOutput`, a pure state machine.

One tick: apply the goal requests; take each robot's newest state (fresh, repeated, old, or from
a restarted plant); turn fresh consecutive states into residual samples for the robot's loss
estimator and let the mode machine react; mark robots without fresh data STALE; re-reference
the children of FAILED robots; run the control law toward each robot's desired pose with its
gain; limit every command to the robot's wheel speed and acceleration; report.

No clock, no randomness, no I/O: the same input sequence gives the same outputs bit for bit.
This module does not know who drives it, nor any transport.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.estimator import LossEstimator
from controller.core.formation import Formation, Reference
from controller.core.gains import GainResolution, resolve_gain
from controller.core.kinematics import Pose2, compose
from controller.core.law import control
from controller.core.modes import ModeMachine, Trigger
from controller.core.route import Route
from controller.core.settling import SettleTracker
from controller.core.table import CoefficientTable
from controller.core.tracking import RESUME_HOLD_TIMEOUTS, STEADY_GAP_FRACTION, Arrival, RobotTrack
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
    Twist,
    Waypoint,
)

_TIME_MAX_S = 1.0e9
_FAULTY = (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED)


def make_estimator(config: CoreConfig) -> LossEstimator:
    """The loss estimator and detector of one robot, tuned by `config`."""
    return LossEstimator(
        config.window_ticks,
        config.detect_span_ticks,
        config.detect_threshold,
        config.detect_sigma,
        config.detect_min_m,
        config.noise_ticks,
        config.noise_warmup_ticks,
        config.gamma_se_max,
    )


@dataclass(slots=True)
class _Robot:
    """Everything the core holds for one robot."""

    id: str
    track: RobotTrack
    est: LossEstimator
    machine: ModeMachine = field(default_factory=ModeMachine)
    gain: float = 0.0
    resolution: GainResolution | None = None
    gamma_used: float = 0.0
    clear_run: int = 0
    residual: float = 0.0  # normalised residual of the last excited sample
    error_m: float = 0.0
    settle: SettleTracker = field(default_factory=SettleTracker)
    sample_ticks: list[int] = field(default_factory=list)  # plant tick at each sample's start

    @property
    def mode(self) -> Mode:
        return self.machine.mode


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
        self._robots: dict[str, _Robot] = {}
        for rid in formation.robots:
            robot = _Robot(
                rid,
                RobotTrack(
                    config.limits,
                    config.period_s,
                    config.max_sample_dt_s,
                    config.resume_skip_ticks,
                    config.command_history,
                    config.actuation_delay_s,
                    steady_gap_s=config.stale_timeout_s * STEADY_GAP_FRACTION,
                ),
                make_estimator(config),
                gain=config.x_nom,
                settle=SettleTracker(config.settle_fraction, config.settle_floor_m),
            )
            self._robots[rid] = robot
        self._order = formation.robots
        self._target_s = config.target_settling_s
        self._route = Route(config.waypoint_tol_m, config.initial_goal)
        self._failed: frozenset[str] = frozenset()
        self._refs: dict[str, Reference] = formation.references(self._failed)
        self._ref_order = _reference_order(self._refs)
        self._plant_session: int | None = None
        self._event_seq = 0
        self._tick = 0
        self._t = 0.0
        self._t0 = 0.0  # controller time of the first tick
        self._started = False
        self._events: list[Event] = []
        self._desired_memo: dict[str, Pose2 | None] = {}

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
        return self._route.waypoints

    def mode(self, robot: str) -> Mode:
        return self._robots[robot].mode

    def resolution(self, robot: str) -> GainResolution | None:
        """The last gain resolution of `robot` (None if never compensated)."""
        return self._robots[robot].resolution

    # --- the entry point ---------------------------------------------------------------
    def step(self, inputs: TickInput) -> TickOutput:
        """Run one tick. Never raises for valid messages and finite times."""
        self._tick = max(0, inputs.tick)
        now = inputs.t if math.isfinite(inputs.t) else self._t
        self._t = now
        if not self._started:
            self._t0, self._started = now, True
        self._events = []
        replies = tuple(self._apply(req) for req in inputs.requests)
        latest: dict[str, RobotState] = {}
        for state in inputs.states:
            if state.robot in self._robots:
                latest[state.robot] = state
        if inputs.plant_alive:
            for rid in self._order:
                if rid in latest:
                    self._ingest(self._robots[rid], latest[rid], now)
        self._check_stale(inputs.plant_alive, now)
        self._update_references()
        self._advance_route()
        self._desired_memo.clear()
        for rid in self._ref_order:  # references first: no recursion down a deep chain
            self._desired(self._robots[rid])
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
            if not self._refs:
                ok, reason = False, "every robot has FAILED: no robot can take the goal"
            else:
                self._route.replace(req.waypoints)
                self._disturb(self._order)
        elif req.op is GoalOp.TARGET:
            assert req.target_settling_s is not None  # GoalRequest validates it
            self._target_s = req.target_settling_s
            for rid in self._order:
                robot = self._robots[rid]
                if robot.mode in (Mode.COMPENSATED, Mode.SATURATED):
                    self._resolve(robot, self._plant_t(None, self._t), "y_target changed")
        return GoalReply(ok, reason, self._tick, self._route.waypoints, self._target_s)

    # --- states, residuals and modes ------------------------------------------------------
    def _ingest(self, robot: _Robot, state: RobotState, now: float) -> None:
        was = robot.mode
        step = robot.track.ingest(state, now)
        if step is None:
            return
        self._plant_session = state.session
        t = _clamp_t(state.t)
        if step.arrival is Arrival.NEW_SESSION:
            robot.est.reset()
            robot.sample_ticks.clear()
            robot.clear_run = 0
            robot.residual = 0.0
            if was is not Mode.NOMINAL:
                self._fire(robot, Trigger.RESET, f"new plant session {state.session:#x}", t)
            return
        if was is Mode.STALE:
            # Hysteresis: resume only once fresh states have kept coming for a while.
            steady = robot.track.steady_for(now)
            if steady < RESUME_HOLD_TIMEOUTS * self.config.stale_timeout_s:
                robot.est.gap()
                return
            self._fire(
                robot,
                Trigger.RESUME,
                f"fresh states for {steady:.3f} s (seq {state.seq})",
                t,
            )
            robot.track.expect_resume()
            robot.est.gap()
            return
        if step.residual is None or robot.mode is Mode.FAILED:
            robot.est.gap()
            return
        res = step.residual
        if abs(step.v_cmd) < self.config.v_min_mps:
            robot.est.gap()
            return
        assert robot.track.state is not None
        robot.residual = res.normalised
        prev_tick = state.tick - 1
        robot.sample_ticks.append(prev_tick)
        if len(robot.sample_ticks) > self.config.window_ticks + 1:
            del robot.sample_ticks[0]
        robot.est.add(res.chord_m, res.along_m, res.lateral_m)
        self._decide(robot, t)

    def _onset_tick(self, robot: _Robot, index: int) -> int:
        ticks = robot.sample_ticks
        first = robot.est.count - len(ticks)
        i = min(max(index - first, 0), len(ticks) - 1)
        return ticks[i] if ticks else -1

    def _decide(self, robot: _Robot, t: float) -> None:
        cfg = self.config
        est = robot.est
        mode = robot.mode
        if mode is Mode.NOMINAL:
            if est.evidence_held(cfg.detect_ticks):
                onset = est.locate_onset()
                est.restart(onset)
                robot.clear_run = 0
                self._fire(
                    robot,
                    Trigger.DETECT,
                    f"translation loss since tick {self._onset_tick(robot, onset)}: fit "
                    f"{est.slope:.3f} ± {est.se:.3f} "
                    f"(threshold {cfg.detect_threshold:g}, "
                    f"noise floor {est.noise_floor_m * 1e3:.3f} mm, "
                    f"{cfg.detect_ticks} excited ticks)",
                    t,
                )
            return
        if mode not in _FAULTY:
            return
        robot.clear_run = robot.clear_run + 1 if est.gamma < cfg.clear_threshold else 0
        converged = est.since_restart >= cfg.converge_ticks and est.se <= cfg.converge_se
        if converged and est.gamma >= cfg.gamma_fail:
            parent = self.formation.node(robot.id).parent
            self._fire(
                robot,
                Trigger.FAIL,
                f"γ̂ {est.gamma:.3f} ≥ γ_fail {cfg.gamma_fail:g}: stopping; "
                + (f"children re-reference to {parent}" if parent else "goal passes on"),
                t,
            )
        elif robot.clear_run >= cfg.clear_ticks:
            self._fire(
                robot,
                Trigger.CLEAR,
                f"γ̂ {est.gamma:.3f} < {cfg.clear_threshold:g} for {robot.clear_run} excited ticks",
                t,
            )
        elif cfg.strategy is Strategy.TABLE:
            if mode is Mode.DETECTED:
                if converged:
                    self._resolve(robot, t, "estimate converged")
            elif abs(est.gamma - robot.gamma_used) >= cfg.regain_delta:
                self._resolve(robot, t, "γ̂ moved")

    def _resolve(self, robot: _Robot, t: float, why: str) -> None:
        cfg = self.config
        est = robot.est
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
        want = Mode.SATURATED if res.saturated else Mode.COMPENSATED
        if robot.mode is want:
            robot.gain = res.x
            return
        if res.saturated and not res.feasible:
            detail = f"y_target {res.target_settling_s:g} s ≤ floor c {res.c:.3f} s: gain x_max"
        elif res.saturated:
            detail = f"needs x {res.x_raw:.3f} > x_max: gain x_max"
        else:
            detail = f"gain {res.x:.3f} for y_target {res.target_settling_s:g} s"
        self._fire(
            robot,
            Trigger.SATURATE if res.saturated else Trigger.COMPENSATE,
            f"{why}: γ̂ {est.gamma:.3f} (se {est.se:.4f}, {est.since_restart} samples); {detail}",
            t,
            gain=res.x,
        )

    def _fire(
        self, robot: _Robot, trigger: Trigger, reason: str, t: float, gain: float = 0.0
    ) -> None:
        before = robot.mode
        taken = robot.machine.fire(trigger)
        after = taken.target
        if after in (Mode.NOMINAL, Mode.DETECTED):
            robot.gain = self.config.x_nom
            robot.gamma_used = 0.0
        elif after in (Mode.COMPENSATED, Mode.SATURATED) and trigger is not Trigger.RESUME:
            robot.gain = gain
        elif after is Mode.FAILED and trigger is not Trigger.RESUME:
            robot.gain = 0.0
        if trigger is Trigger.CLEAR:
            robot.est.regate()
        if trigger is Trigger.CLEAR or trigger is Trigger.RESET:
            robot.clear_run = 0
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
                gamma_est=robot.est.gamma,
                gain=robot.gain,
            )
        )
        self._event_seq += 1
        self._disturb((robot.id,))
        if trigger is Trigger.RESUME and after in (Mode.COMPENSATED, Mode.SATURATED):
            self._resolve(robot, t, "resumed")

    def _check_stale(self, plant_alive: bool, now: float) -> None:
        timeout = self.config.stale_timeout_s
        for rid in self._order:
            robot = self._robots[rid]
            if robot.mode is Mode.STALE:
                continue
            last = robot.track.last_fresh_t
            quiet = now - (self._t0 if last is None else last)
            if not plant_alive:
                reason = "the plant's liveliness token is gone"
            elif quiet > timeout:
                reason = (
                    f"no state yet after {quiet:.3f} s"
                    if last is None
                    else f"no fresh state for {quiet:.3f} s (timeout {timeout:g} s)"
                )
            else:
                continue
            robot.track.unsteady()
            self._fire(robot, Trigger.LOSE, reason, self._plant_t(robot, now))

    # --- formation, goal and commands -------------------------------------------------------
    def _update_references(self) -> None:
        failed = frozenset(r for r in self._order if self._robots[r].mode is Mode.FAILED)
        if failed == self._failed:
            return
        old = self._refs
        self._failed = failed
        self._refs = self.formation.references(failed)
        self._ref_order = _reference_order(self._refs)
        self._disturb([rid for rid, ref in self._refs.items() if old.get(rid) != ref])

    def _holder(self) -> str | None:
        return next((rid for rid, ref in self._refs.items() if ref.ref is None), None)

    def _advance_route(self) -> None:
        holder = self._holder()
        if holder is not None and self._route.advance(self._robots[holder].track.pose):
            self._disturb(self._order)

    def _desired(self, robot: _Robot) -> Pose2 | None:
        """Memoised within a step: a deep tree asks for each ancestor's desired pose again."""
        if robot.id in self._desired_memo:
            return self._desired_memo[robot.id]
        ref = self._refs.get(robot.id)
        desired: Pose2 | None
        if ref is None:
            desired = None
        elif ref.ref is None:
            desired = self._route.goal
        else:
            anchor = self._frame(ref.ref)
            desired = None if anchor is None else compose(anchor, ref.offset)
        self._desired_memo[robot.id] = desired
        return desired

    def _frame(self, rid: str) -> Pose2 | None:
        """The frame a robot's children are placed in: its measured position, and the heading
        it is meant to have (its desired heading), not the one it has. A follower turns by tens
        of degrees to remove a few centimetres of lateral error; in its measured frame a child
        1.4 m away would be thrown by metres. The goal holder's frame is its measured pose."""
        pose = self._robots[rid].track.pose
        ref = self._refs.get(rid)
        if pose is None or ref is None or ref.ref is None:
            return pose
        desired = self._desired(self._robots[rid])
        return pose if desired is None else Pose2(pose.x, pose.y, desired.theta)

    def _command(self, robot: _Robot, answers: int) -> Command:
        cfg = self.config
        pose = robot.track.pose
        desired = self._desired(robot)
        v = w = 0.0
        if pose is not None and desired is not None:
            out = control(pose, desired, cfg.k1, cfg.k3, robot.gain, cfg.epsilon_m)
            robot.error_m = out.distance_m
            robot.settle.update(out.distance_m)
            if robot.mode not in (Mode.STALE, Mode.FAILED):
                v, w = self._stoppable(robot, out.v_mps, out.w_radps, out.distance_m, out.psi_rad)
                ref = self._refs.get(robot.id)
                cap = self._leader_cap(robot)
                if ref is not None and ref.ref is None and abs(v) > cap:
                    # The goal holder drives slower than the others can, keeping the curvature,
                    # so that followers can close up, and a faulty follower can keep up.
                    scale = cap / abs(v)
                    v, w = v * scale, w * scale
        else:
            robot.settle.reset()
        v, w = robot.track.limited(v, w)
        seq = robot.track.record(v, w)
        return Command(robot.id, self.session, seq, answers, Twist(v, w))

    def _stoppable(
        self, robot: _Robot, v: float, w: float, distance_m: float, psi_rad: float
    ) -> tuple[float, float]:
        """Never faster than the robot can stop from within what is left to go: |v| ≤
        √(2·a·d/(1 − γ̂)) for the distance (keeping the curvature) and |w| ≤ √(2·α·|ψ|) for the
        heading error, a and α the decelerations the wheels allow, with a margin for the
        discrete steps. The law alone brakes too late at high gain: v = x·k1·e asks for full
        speed until 1/x metres from the goal, the acceleration limit cannot stop in that, and
        the robot overshoots and loops (measured on the pymunk plant: at γ = 0.2 the formation
        settled in 4.8 s at x = 3.75 but in 10.6 s at x = 5 and never at x = 6)."""
        lim = self.config.limits
        wheel = lim.wheel_accel_max_radps2 * lim.wheel_radius_m * STOP_MARGIN  # m/s² per wheel
        gamma = robot.est.gamma if robot.mode in (Mode.COMPENSATED, Mode.SATURATED) else 0.0
        v_cap = math.sqrt(2.0 * wheel * distance_m / max(1.0 - gamma, 0.05))
        if abs(v) > v_cap:
            scale = v_cap / abs(v)
            v, w = v * scale, w * scale
        w_cap = math.sqrt(2.0 * (2.0 * wheel / lim.track_m) * abs(psi_rad))
        if abs(w) > w_cap:
            w = math.copysign(w_cap, w)
        return v, w

    def _leader_cap(self, robot: _Robot) -> float:
        """The goal holder's commanded-speed cap. Compensating a loss γ̂ raises it to
        cap/(1 − γ̂), so the speed the robot delivers is the cap again: the cap is this
        project's addition and must not undo the paper's compensation of a faulty leader."""
        cap = self.config.leader_speed_max_mps
        if robot.mode in (Mode.COMPENSATED, Mode.SATURATED) and robot.est.gamma < 1.0:
            cap /= 1.0 - robot.est.gamma
        return min(cap, self.config.limits.v_max_mps)

    def _command_tick(self) -> int:
        newest = -1
        for robot in self._robots.values():
            state = robot.track.state
            if state is not None and state.session == self._plant_session:
                newest = max(newest, state.tick)
        return newest

    def _status(self, robot: _Robot) -> RobotStatus:
        ref = self._refs.get(robot.id)
        return RobotStatus(
            robot=robot.id,
            mode=robot.mode,
            ref=None if ref is None else ref.ref,
            gamma_est=robot.est.gamma,
            gain=robot.gain,
            residual=robot.residual,
            error_m=robot.error_m,
            settled=robot.settle.settled,
            v=robot.track.cmd_v,
            w=robot.track.cmd_w,
        )

    # --- helpers -----------------------------------------------------------------------------
    def _disturb(self, robots: Iterable[str]) -> None:
        for rid in robots:
            self._robots[rid].settle.reset()

    def _plant_t(self, robot: _Robot | None, now: float) -> float:
        """Plant time now, for events no state caused (a timeout, a request): the newest
        state's plant time plus the controller time since it arrived — `robot`'s own when it has
        one, else the newest of any robot; 0 before any state. Every Event.t is then plant time
        (docs/PROTOCOL.md), and a timeout's event comes after the last state it saw."""
        tracks = (
            [robot.track]
            if robot is not None and robot.track.state is not None
            else [r.track for r in self._robots.values() if r.track.state is not None]
        )
        best = 0.0
        for track in tracks:
            assert track.state is not None and track.last_fresh_t is not None
            best = max(best, float(track.state.t) + max(0.0, now - track.last_fresh_t))
        return _clamp_t(best)


STOP_MARGIN = 0.8  # of the wheels' deceleration, for a stop made of discrete 10 ms steps


def _reference_order(refs: dict[str, Reference]) -> tuple[str, ...]:
    """The robots with a reference, each after the robot it references (linear)."""
    order: list[str] = []
    placed: set[str] = set()
    for rid in refs:
        path: list[str] = []
        cur: str | None = rid
        while cur is not None and cur not in placed and cur in refs:
            path.append(cur)
            placed.add(cur)
            cur = refs[cur].ref
        order.extend(reversed(path))
    return tuple(order)


def _clamp_t(t: float) -> float:
    return min(max(t, 0.0), _TIME_MAX_S) if math.isfinite(t) else 0.0
