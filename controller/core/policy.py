"""The mode policy: from a robot's evidence to the row of the mode table it takes, and what
taking it does (gains, estimates, the probe schedule, the event).

`ModePolicy` asks `modes.decide` for the row, carries out its entry actions, and records the
Event; it resolves gains from the coefficient table when a row or a moved estimate asks for one.
It knows the robots only as `Robot` records and what their channels observed, and nothing of
poses or commands.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Final

from controller.core import reasons
from controller.core.accommodate import INVERTED
from controller.core.channel import Observation
from controller.core.classify import held
from controller.core.config import CoreConfig
from controller.core.formation import Formation
from controller.core.gains import resolve_gain
from controller.core.modes import Entry, Evidence, Transition, decide
from controller.core.recurrence import Recurrence
from controller.core.robot import Robot, resolved
from controller.core.sensor import is_bias
from controller.core.statics import DETECTED, FAILED, NOMINAL
from controller.core.student import critical
from controller.core.table import CoefficientTable
from controller.core.tracking import Arrival, Held
from protocol.messages import Event, FaultClass, FaultReport, Mode, Strategy, Trigger

_ROTATING: Final = (None, FaultClass.LOE_ROTATION, FaultClass.UNKNOWN)  # clear on both channels


class ModePolicy:
    """Decisions and their consequences for every robot of one controller session."""

    def __init__(
        self,
        *,
        config: CoreConfig,
        table: CoefficientTable,
        formation: Formation,
        session: int,
        clock: Callable[[], float],
    ) -> None:
        """`clock()` is now on the plant's clock, for events no state caused."""
        self.config = config
        self.table = table
        self.formation = formation
        self.session = session
        self._clock = clock
        self.target_s = config.target_settling_s
        self._detect_ticks = config.detect_ticks  # read per sample: the compiled class's own
        self.tick = 0
        self.events: list[Event] = []
        self._event_seq = 0

    def begin_tick(self, tick: int) -> None:
        self.tick = tick
        self.events = []

    def react(self, robot: Robot, obs: Observation, state: Held, t: float) -> None:
        """What the robot's channel observed in its newest state, in the order it matters: a
        restart, a contact (a notice), a return from STALE, a frozen actuator, a sample."""
        mode = robot.mode
        if obs.arrival is Arrival.NEW_SESSION:
            robot.recur = Recurrence()  # a new plant: nothing of the old one's faults recurs
            self.take(robot, Evidence(new_session=True), f"new plant session {state.session:#x}", t)
            return
        if obs.contact is not None:
            self.notice(robot, Trigger.CONTACT, reasons.contact(self.config, *obs.contact), t)
        if obs.resumed:
            why = f"fresh states for {obs.quiet_s:.3f} s (seq {state.seq})"
            self.take(robot, Evidence(resumed=True), why, t)
        elif obs.jumped:
            self._jumped(robot, t)
        elif obs.stuck_drive is not None and mode is not FAILED:
            frozen = robot.ch.stuck.frozen
            assert frozen is not None
            parent = self.formation.node(robot.id).parent
            why = reasons.stuck(self.config, frozen, obs.stuck_drive, parent)
            robot.fault = FaultReport(FaultClass.STUCK)
            self.take(robot, Evidence(stuck=True), why, t)
        elif (obs.sampled or obs.turned) and mode is NOMINAL:
            self.detect(robot, t, moved=obs.sampled, turned=obs.turned)
        elif (obs.sampled or obs.turned) and mode is not FAILED:
            self.decide(robot, t)

    def lose(
        self, robot: Robot, plant_alive: bool, quiet_s: float, ever_seen: bool, t: float
    ) -> None:
        """No fresh state for the stale timeout (or the plant is gone): STALE, unless it is.
        `t`: the plant time now as this robot's own last state tells it."""
        why = reasons.lose(self.config, plant_alive, quiet_s, ever_seen)
        if self.take(robot, Evidence(silent=True), why, t):
            robot.ch.stuck.gap()
            robot.ch.track.unsteady()

    def judge_probe(self, robot: Robot, t: float) -> None:
        """A FAILED robot's probe move is over: it recovers if the move followed its commands
        and the loss fitted on it (plus its margin) is below γ_fail; else the next probe waits."""
        cfg = self.config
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
            self.take(robot, Evidence(probe_healthy=True), why, t)

    def detect(self, robot: Robot, t: float, *, moved: bool = True, turned: bool = False) -> None:
        """The detector of each channel that took the sample: translation (the paper's fault)
        first, then rotation, by the same rules."""
        if moved and self._detect(robot, t, rotation=False):
            return
        if turned:
            self._detect(robot, t, rotation=True)

    def _detect(self, robot: Robot, t: float, *, rotation: bool) -> bool:
        cfg = self.config
        ch = robot.ch
        est = ch.rot if rotation else ch.est
        if not est.evidence_held(self._detect_ticks):
            return False
        onset = est.locate_onset()
        fit = est.fit_since(onset)
        # Not yet the margin its own statistics need: detect_z standard errors as Student's t
        # at the fit's degrees of freedom (a standard error estimated from 1 or 2 of them is
        # itself mostly noise; under sensor noise a 2-sample fit of 1.01 ± 0.19 was declared),
        # and a rotation's samples are small: its standard error needs a few to mean anything.
        margin = critical(cfg.detect_z, fit.dof) * fit.se
        if fit.slope - margin < cfg.detect_threshold or (
            rotation and fit.samples < cfg.converge_ticks
        ):
            return False
        tick = ch.rotation_onset_tick(onset) if rotation else ch.onset_tick(onset)
        why = reasons.detect(cfg, tick, fit, est.noise_floor_m, rotation=rotation)
        robot.recur.detected(t, cfg.recur_window_s)
        self.take(robot, Evidence(detected=True), why, t, onset=onset, rotation=rotation)
        return True

    def _jumped(self, robot: Robot, t: float) -> None:
        """The measured pose stepped: a NOMINAL robot is flagged (DETECTED, sensor_bias, the
        gain left alone) until a later step cancels the bias held (CLEAR)."""
        report = robot.ch.bias.report()
        flagged = is_bias(robot.fault)
        if report is None:
            if flagged:
                self.take(robot, Evidence(clearing=True), reasons.bias_gone(), t)
        elif robot.mode is NOMINAL:
            robot.fault = report
            why = reasons.bias(report)
            self.take(robot, Evidence(detected=True), why, t, onset=robot.ch.est.count)
        elif flagged:
            robot.fault = report

    def decide(self, robot: Robot, t: float) -> None:
        cfg = self.config
        ch = robot.ch
        if is_bias(robot.fault):
            return  # a sensor fault: no gain change, no clear but by the bias going
        was = robot.inverted
        self._isolate(robot)
        if resolved(robot.mode) and robot.inverted != was:
            self.resolve(robot, t, "the fault's class changed its accommodation")
        converged = ch.count_runs(getattr(robot.fault, "fault_class", None) in _ROTATING)
        # a fault that keeps coming back needs a longer clean run each time (recurrence)
        clear_ticks = robot.recur.clear_ticks(cfg.clear_ticks, cfg.clear_ticks_max)
        evidence = Evidence(
            failing=ch.fail_run >= cfg.fail_ticks, clearing=ch.clear_run >= clear_ticks
        )
        gamma = ch.est.gamma
        if evidence.failing:
            self.take(
                robot,
                evidence,
                reasons.fail(cfg, gamma, ch.fail_run, self.formation.node(robot.id).parent),
                t,
            )
        elif evidence.clearing:
            self.take(robot, evidence, reasons.clear(cfg, gamma, ch.clear_run), t)
        elif cfg.strategy is not Strategy.OFF:
            if robot.mode is DETECTED:
                if converged:
                    self.resolve(robot, t, "estimate converged")
            elif (
                cfg.strategy is Strategy.TABLE and abs(gamma - robot.gamma_used) >= cfg.regain_delta
            ):
                self.resolve(robot, t, "γ̂ moved")

    def _isolate(self, robot: Robot) -> None:
        report = held(robot.ch.isolate(), robot.fault)
        robot.recur.named(report.fault_class)
        recurrences = robot.recur.count or None
        if report.recurrences != recurrences:
            report = dataclasses.replace(report, recurrences=recurrences)
        robot.fault = report

    def resolve(self, robot: Robot, t: float, why: str) -> None:
        cfg = self.config
        est = robot.ch.est
        # `inverse` cancels the loss in the command and keeps the nominal gain: what it
        # promises is the healthy robot's settling time. So does the inversion through a loss
        # on rotation or a weak wheel (controller.core.accommodate), whatever the strategy.
        inverse = cfg.strategy is Strategy.INVERSE or (
            getattr(robot.fault, "fault_class", None) in INVERTED
        )
        res = resolve_gain(
            self.table,
            0.0 if inverse else est.gamma,
            self.target_s,
            cfg.x_nom,
            cfg.x_nom if inverse else cfg.x_max,
            cfg.out_of_range,
            plateau_eps_s=cfg.plateau_eps_s,
            tier=robot.tier,
        )
        robot.resolution = res
        robot.gamma_used = est.gamma
        evidence = Evidence(resolved=True, saturated=res.saturated and not inverse)
        text = reasons.resolution(why, est.gamma, est.se, est.since_restart, res)
        if not self.take(robot, evidence, text, t):
            robot.gain = res.x  # the same mode: a new gain, no event

    def take(
        self,
        robot: Robot,
        evidence: Evidence,
        reason: str,
        t: float | None = None,
        onset: int = 0,
        *,
        rotation: bool = False,
    ) -> Transition | None:
        """Take the row the table gives for `evidence` (None: stay), with its entry actions."""
        row = decide(robot.mode, evidence, robot.machine.resume_mode)
        if row is None:
            return None
        before = robot.mode
        robot.machine.take(row)
        when = self._clock() if t is None else t
        self._enter(robot, row.entry, when, onset, rotation)
        self._emit(robot, row.trigger, before, row.target, reason, when)
        if row.target is NOMINAL:
            if row.trigger is Trigger.CLEAR and not is_bias(robot.fault):
                robot.recur.cleared(when, getattr(robot.fault, "fault_class", None))
            robot.fault = None  # its event said what was cleared
        robot.disturb(when)
        if Entry.RESOLVE_AGAIN in row.entry:
            self.resolve(robot, when, "resumed")
        return row

    def _enter(
        self, robot: Robot, entry: tuple[Entry, ...], t: float, onset: int, rotation: bool
    ) -> None:
        ch = robot.ch
        for action in entry:
            if action is Entry.RESTART_AT_ONSET:
                ch.restart(onset, rotation=rotation)
                ch.clear_run = ch.fail_run = 0
                if robot.fault is None:  # a sensor bias is known already
                    self._isolate(robot)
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

    def notice(
        self,
        robot: Robot,
        trigger: Trigger,
        reason: str,
        t: float,
        achieved_settling_s: float | None = None,
    ) -> None:
        """An event that is not a transition: the mode stays as it is."""
        self._emit(robot, trigger, robot.mode, robot.mode, reason, t, achieved_settling_s)

    def _emit(
        self,
        robot: Robot,
        trigger: Trigger,
        before: Mode,
        after: Mode,
        reason: str,
        t: float,
        achieved_settling_s: float | None = None,
    ) -> None:
        self.events.append(
            Event(
                session=self.session,
                seq=self._event_seq,
                tick=self.tick,
                t=t,
                robot=robot.id,
                from_mode=before,
                to_mode=after,
                reason=f"{trigger.value}: {reason}"[:512],
                gamma_est=robot.ch.est.gamma,
                gain=robot.gain,
                trigger=trigger,
                achieved_settling_s=achieved_settling_s,
                fault=robot.fault,
            )
        )
        self._event_seq += 1
