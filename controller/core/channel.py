"""One robot's evidence: its stream (tracking), which samples are evidence (screen), the loss
estimators (translation and rotation), the isolation window, the frozen-actuator test, and the
counters the mode guards read.

`RobotChannel.observe` takes the robot's newest state and returns an `Observation`: how the
state relates to what was held, whether a contact began, whether the robot came back after
STALE, whether the stuck test held, and whether an admitted sample reached the estimator. It
decides nothing about modes: the caller says how closely to watch (`Watch`) and reads the
observation. This module knows nothing of gains, formations or messages beyond a RobotState's
numbers (`tracking.Held`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from controller.core.classify import Rules, classify
from controller.core.config import CoreConfig
from controller.core.estimator import LossEstimator
from controller.core.isolation import IsolationWindow
from controller.core.samples import index_at, push, tick_of
from controller.core.screen import Exclusion, SampleScreen
from controller.core.sensor import BiasTracker, HeadingNoise, LinkRate, condition
from controller.core.stuck import StuckTest
from controller.core.tracking import (
    RESUME_HOLD_TIMEOUTS,
    STEADY_GAP_FRACTION,
    Arrival,
    Held,
    RobotTrack,
)
from protocol.messages import CMD_TIMEOUT_BIT, FaultClass, FaultReport


class Watch(enum.Enum):
    """How closely the caller watches the robot (from its mode)."""

    ESTIMATING = "estimating"  # every admitted sample feeds the estimator and the stuck test
    RESUMING = "resuming"  # the robot is STALE: a fresh state brings it back, no sample
    IDLE = "idle"  # FAILED and not probing: states are tracked, nothing is estimated
    PROBING = "probing"  # FAILED, during a probe move: estimate, and keep a stuck finding


@dataclass(frozen=True, slots=True)
class Observation:
    arrival: Arrival | None  # None: an old or repeated state, nothing changed
    quiet_s: float = 0.0  # controller time since the previous fresh state (resumed: steady for)
    contact: tuple[str, float] | None = None  # a contact began: with whom, at what distance
    resumed: bool = False  # the robot was STALE and a fresh state arrived
    stuck_drive: tuple[float, float] | None = None  # the stuck test held: the drive's (v, w)
    sampled: bool = False  # an admitted, excited sample reached the estimator
    turned: bool = False  # an admitted sample turning at ≥ w_min reached the rotation estimator
    jumped: bool = False  # the measured pose stepped by more than any motion explains


def make_estimator(config: CoreConfig) -> LossEstimator:
    """The loss estimator and detector of one robot, tuned by `config`."""
    return LossEstimator(
        window=config.window_ticks,
        span=config.detect_span_ticks,
        threshold=config.detect_threshold,
        sigma=config.detect_sigma,
        min_m=config.detect_min_m,
        noise_ticks=config.noise_ticks,
        warmup=config.noise_warmup_ticks,
        se_max=config.gamma_se_max,
    )


class RobotChannel:
    """Everything the core knows about one robot's motion, and the counters its guards read."""

    __slots__ = (
        "config",
        "track",
        "est",
        "screen",
        "stuck",
        "sample_ticks",
        "residual",
        "clear_run",
        "fail_run",
        "rot",
        "rot_ticks",
        "iso",
        "since_tick",
        "rules",
        "bias",
        "link",
        "heading",
        "_stuck_tick",
        *("_v_min_mps", "_w_min_radps", "_half_track_m", "_window", "_link_flag", "_noise_flag_m"),
    )

    def __init__(self, config: CoreConfig) -> None:
        self.config = config
        # Read on every state: as this compiled class's own attributes, not the Python config's.
        self._v_min_mps, self._w_min_radps = config.v_min_mps, config.w_min_radps
        self._half_track_m, self._window = 0.5 * config.limits.track_m, config.window_ticks
        self._link_flag, self._noise_flag_m = config.link_flag, config.noise_flag_m
        self.track = RobotTrack(
            limits=config.limits,
            period_s=config.period_s,
            max_dt_s=config.max_sample_dt_s,
            resume_skip=config.resume_skip_ticks,
            history=config.command_history,
            delay_s=config.actuation_delay_s,
            steady_gap_s=config.stale_timeout_s * STEADY_GAP_FRACTION,
        )
        self.est = make_estimator(config)
        self.screen = SampleScreen(
            config.contact_holdoff_ticks,
            config.transient_holdoff_ticks,
            push_sigma=config.push_sigma,
            push_min_m=config.push_min_m,
            scale_ticks=config.noise_ticks,
            warmup=config.noise_warmup_ticks,
        )
        self.stuck = StuckTest(
            config.stuck_window_ticks,
            config.stuck_tolerance_mps,
            config.stuck_tolerance_radps,
            config.stuck_min_change_mps,
            config.stuck_min_change_radps,
            config.stuck_confirm_ticks,
        )
        self._stuck_tick = -1  # the plant tick of the stuck test's newest sample
        self.sample_ticks: list[int] = []  # plant tick at each window sample's start
        self.residual = 0.0  # normalised residual of the last excited sample
        self.clear_run = 0  # consecutive excited samples with γ̂ < clear_threshold
        self.fail_run = 0  # consecutive excited samples with a converged γ̂ ≥ γ_fail
        # The rotation channel: the same estimator and detector on the heading residual, as
        # wheel arc (θ·L/2, m), fed with the samples that turn at ≥ w_min.
        self.rot = make_estimator(config)
        self.rot_ticks: list[int] = []  # plant tick at each of its window samples' start
        self.iso = IsolationWindow(config.window_ticks)
        self.since_tick = 0  # the isolation fits use the samples from this plant tick on
        self.rules = Rules(z=config.detect_z)
        self.bias = BiasTracker(
            jump_min_m=config.jump_min_m,
            jump_min_rad=config.jump_min_rad,
            jump_sigma=config.jump_sigma,
            confirm=config.jump_confirm_ticks,
        )
        self.link = LinkRate(config.link_window_states)
        # The heading residual's own noise, for the rotation channel's floor (the lateral
        # residual knows nothing of a noisy heading).
        self.heading = HeadingNoise()

    def excluded(self) -> Exclusion | None:
        """Why the newest sample was not evidence (contact, push, transient), or None."""
        state = self.track.state
        return None if state is None else self.screen.excluded(state.tick)

    def fresh(self) -> None:
        """Forget every estimate: the robot is tested again from nothing."""
        self.est.reset()
        self.stuck.reset()
        self._forget()

    def _forget(self) -> None:
        self.sample_ticks.clear()
        self.clear_run = self.fail_run = 0
        self.residual = 0.0
        self.rot.reset()
        self.rot_ticks.clear()
        self.iso.reset()
        self.since_tick = 0

    def onset_tick(self, index: int) -> int:
        """The plant tick at which the estimator's sample `index` began (-1 if unknown)."""
        return tick_of(self.sample_ticks, self.est.count, index)

    def rotation_onset_tick(self, index: int) -> int:
        """The plant tick at which the rotation estimator's sample `index` began."""
        return tick_of(self.rot_ticks, self.rot.count, index)

    def restart(self, onset: int, *, rotation: bool = False) -> None:
        """A fault declared at sample `onset` of the translation estimator (of the rotation
        estimator if `rotation`): every estimate and the isolation fits from its plant tick."""
        if rotation:
            tick = self.rotation_onset_tick(onset)
            self.est.restart(index_at(self.sample_ticks, self.est.count, tick))
            self.rot.restart(onset)
        else:
            tick = self.onset_tick(onset)
            self.est.restart(onset)
            self.rot.restart(index_at(self.rot_ticks, self.rot.count, tick))
        self.since_tick = tick

    def condition(self) -> FaultReport | None:
        """The sensor or link condition of the robot (link, sensor_noise), or None."""
        return condition(
            self.link, self.bias.sigma_m, link_flag=self._link_flag, noise_flag_m=self._noise_flag_m
        )

    def isolate(self) -> FaultReport:
        """The class of the fault declared, from the samples since its onset (isolation)."""
        fits = self.iso.fit(self.since_tick)
        if fits is None or self.stuck.suspect:  # a frozen drive reads as any loss at first
            return FaultReport(FaultClass.UNKNOWN)
        # A twist that has not moved since before the onset may be a frozen drive whose command
        # has drifted less than stuck_min_change so far: a command drifting 0.01 rad/s away
        # from a frozen turn rate reads as a loss on rotation of 0.07. A loss scales the twist
        # at its onset, which ends the run at once.
        steady = self.stuck.steady_samples
        if steady and self._stuck_tick - steady < self.since_tick:
            return FaultReport(FaultClass.UNKNOWN)
        return classify(fits, self.est.noise_floor_m, self.rules)

    def observe(
        self,
        state: Held,
        now: float,
        start_t: float,
        near: tuple[str, float] | None,
        assumed_loss: float,
        watch: Watch,
    ) -> Observation:
        """Take the robot's newest state (its numbers, `held` from the message; see the module
        docs). `start_t` is the controller time of the first tick, `near` the nearest robot
        within contact distance."""
        last = self.track.last_fresh_t
        before = self.track.state
        step = self.track.ingest(state, now, assumed_loss)  # which holds it as `track.state`
        if step is None:
            return Observation(None)
        if step.arrival is Arrival.FRESH and before is not None:
            self.link.arrived(state.seq - before.seq - 1)
        quiet = now - (start_t if last is None else last)
        screen = self.screen
        if step.arrival is Arrival.NEW_SESSION:
            self.est.reset()
            self._forget()
            # A new plant session: its sensors start from nothing known (a retest keeps them).
            self.bias.reset()
            self.track.set_offset(None)
            self.link.reset()
            screen.reset()
            screen.transient(state.tick)
            return Observation(step.arrival, quiet)
        contact = near if screen.contact(state.tick, None if near is None else near[0]) else None
        if state.flags & CMD_TIMEOUT_BIT:
            screen.transient(state.tick)
        if watch is Watch.RESUMING:
            self._gap()
            self.stuck.gap()
            # Hysteresis: a STALE robot resumes only once fresh states have kept coming for a
            # while (a lossy link degrades visibly instead of flapping).
            steady = self.track.steady_for(now)
            if steady < RESUME_HOLD_TIMEOUTS * self.config.stale_timeout_s:
                return Observation(step.arrival, quiet, contact)
            self.track.expect_resume()
            screen.transient(state.tick)
            return Observation(step.arrival, steady, contact, resumed=True)
        res = step.residual
        seen = None
        if res is None or screen.touching is not None:
            self.bias.gap()
        else:
            seen = self.bias.step(res.x_m, res.y_m, res.theta_rad)
        if seen is not None:
            # A step in the measurement (a candidate, or confirmed: held as a bias and
            # subtracted from now on): no evidence about the drive.
            if seen:
                self.track.set_offset(self.bias.bias)
            self._gap()
            self.stuck.gap()
            return Observation(step.arrival, quiet, contact, jumped=seen)
        if res is None or watch is Watch.IDLE:
            self._gap()
            self.stuck.gap()
            return Observation(step.arrival, quiet, contact)
        if screen.touching is None:
            screen.lateral(state.tick, res.lateral_m)
        if screen.excluded(state.tick) is not None:
            self._gap()
            self.stuck.gap()
            return Observation(step.arrival, quiet, contact)
        drive = self.track.drive
        stuck: tuple[float, float] | None = None
        if drive is not None:
            self._stuck_tick = state.tick
        if drive is not None and self.stuck.add(state.v, state.w, drive[0], drive[1]):
            stuck = drive
            if watch is Watch.ESTIMATING:
                return Observation(step.arrival, quiet, contact, stuck_drive=stuck)
        moved = abs(step.v_cmd) >= self._v_min_mps
        w = 0.0 if drive is None else drive[1]
        turned = abs(w) >= self._w_min_radps
        if not moved:
            self.est.gap()
        if not turned:
            self.rot.gap()
        if not (moved or turned):
            self.iso.gap()
            self.heading.gap()
            return Observation(step.arrival, quiet, contact, stuck_drive=stuck)
        start = state.tick - 1
        half_track = self._half_track_m
        arc = w * step.dt_s * half_track  # the rotation commanded, as wheel arc (m)
        if moved:
            self.residual = res.normalised
            push(self.sample_ticks, start, self._window)
            self.est.add(res.chord_m, res.along_m, res.lateral_m)
        jolt = self.heading.add(res.theta_rad * half_track)
        if turned and jolt:
            self.rot.gap()
            turned = False
        if turned:
            push(self.rot_ticks, start, self._window)
            floor = math.sqrt(res.lateral_m * res.lateral_m + self.heading.power_m2)
            self.rot.add(arc, res.theta_rad * half_track, floor)
        self.iso.add(start, res.chord_m, -res.along_m, arc, -res.theta_rad * half_track)
        return Observation(
            step.arrival, quiet, contact, stuck_drive=stuck, sampled=moved, turned=turned
        )

    def _gap(self) -> None:
        self.est.gap()
        self.rot.gap()
        self.iso.gap()
        self.heading.gap()

    def count_runs(self, rotation: bool = True) -> bool:
        """After a sample in a fault mode: update the clear and fail runs; True if converged.
        With `rotation` (a loss on rotation, or a class not yet known) a fault clears only when
        neither channel shows a loss (the rotation's estimate is held from the last time the
        robot turned); otherwise the translation channel, which shows a weak wheel too, says."""
        cfg = self.config
        est = self.est
        healthy = est.gamma < cfg.clear_threshold and (
            not rotation or self.rot.gamma < cfg.clear_threshold
        )
        self.clear_run = self.clear_run + 1 if healthy else 0
        converged = est.since_restart >= cfg.converge_ticks and est.se <= cfg.converge_se
        self.fail_run = self.fail_run + 1 if converged and est.gamma >= cfg.gamma_fail else 0
        return converged
