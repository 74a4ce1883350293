"""The core's configuration: one frozen dataclass, every field with its unit, default and reason.

The defaults are documented (generated from the `metadata` below) in docs/CONTROLLER.md;
`dataclasses.replace(config, field=value)` makes a variant and validates it again. This module
knows nothing of files or command lines: the service builds a `CoreConfig` from its flags.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from controller.core.kinematics import RobotLimits
from controller.core.laws import Law as Law  # re-exported: the configuration names it
from controller.core.table import OutOfRangePolicy
from protocol.errors import ConfigError
from protocol.messages import Strategy, Waypoint


def _f(default: Any, unit: str, doc: str) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True, slots=True)
class CoreConfig:
    """Every tunable of the controller core. Construction validates; raises ConfigError."""

    # --- timing ---------------------------------------------------------------------------
    period_s: float = _f(
        0.01, "s", "control period T (100 Hz): the plant's step; used for the acceleration limit"
    )
    # --- control law (paper §5) -----------------------------------------------------------
    k1: float = _f(
        1.0, "1/s", "forward gain: v = x·k1·(forward error); 1 m of error asks for 1 m/s at x = 1"
    )
    k3: float = _f(
        3.0,
        "1/s",
        "turn gain: w = x·k3·ψ; 3× k1 so a robot points at its goal before it has moved far",
    )
    epsilon_m: float = _f(
        0.02,
        "m",
        "ε: below this distance to the desired point the robot aligns with the desired heading "
        "instead of turning toward the point. The law cannot remove a lateral error smaller "
        "than ε, so ε bounds the formation's precision; 2 cm is 20× the sensor noise (smaller "
        "values chatter between the two branches) and inside the 2 % band of a 1 m error",
    )
    leader_speed_max_mps: float = _f(
        0.5,
        "m/s",
        "the goal holder's speed limit, half the robots' top speed: a follower chasing a "
        "leader at full speed could never close a gap, nor keep up when a fault takes part of "
        "its speed (the paper's kinematic model has no speed limit at all)",
    )
    law: Law = _f(
        Law.TRACKING,
        "—",
        "`tracking`: Kanayama trajectory tracking with feedforward of how each robot's place "
        "moves (the paper's point law once the place stands still); `paper`: the paper's point "
        "law throughout. Chosen by measurement (docs/CONTROLLER.md, Control quality)",
    )
    k_x: float = _f(
        3.0, "1/s", "tracking law: along-track error → speed (v = v_r cos e_θ + x·k_x·e_x)"
    )
    k_y: float = _f(
        15.0, "1/m²", "tracking law: cross-track error → turn rate, per m/s of the place's speed"
    )
    k_theta: float = _f(
        8.0, "1/m", "tracking law: heading error → turn rate, per m/s of the place's speed"
    )
    track_capture_m: float = _f(
        1.0,
        "m",
        "tracking law: within this distance of its place (and facing within 90° of its heading) "
        "a robot tracks it; farther out it catches up with the point law plus feedforward",
    )
    pursuit_lookahead_m: float = _f(
        2.0,
        "m",
        "tracking law: the goal holder pursues the point this far ahead on its route's polyline "
        "(a smooth curve the formation can follow), and approaches the last waypoint with the "
        "point law from this far out",
    )
    pursuit_margin: float = _f(
        0.8,
        "—",
        "tracking law: in a turn the goal holder slows so that the formation's farthest place "
        "moves at most this fraction of the robots' top speed",
    )
    v_track_min_mps: float = _f(
        0.05,
        "m/s",
        "below this speed of its place a robot is brought to rest on it by the point law (the "
        "tracking law cannot steer out a lateral error of a place that does not move)",
    )
    x_nom: float = _f(1.0, "—", "nominal scalar gain x: the gains k1, k3 as given")
    x_max: float = _f(
        5.0,
        "—",
        "largest gain compensation may use; the shipped tracking table asks at most 3.1 (the "
        "leader at γ = 0.8 for the default 7.5 s target), Table 4 4.65 (γ = 0.5 at 2 s), and "
        "x_max·k3·T = 0.15 keeps the loop well-sampled",
    )
    # --- compensation (paper §9) ----------------------------------------------------------
    strategy: Strategy = _f(
        Strategy.TABLE,
        "—",
        "`table`: the paper's gain scheduling; `inverse`: the command divided by 1 − γ̂ (the loss "
        "cancelled within the robot's limits); `off`: gain stays x_nom",
    )
    target_settling_s: float = _f(
        7.5,
        "s",
        "y_target: the settling time compensation aims for, after a goal step with the fault; "
        "7.5 s is the shortest round figure the shipped tracking table meets for a robot of "
        "every tier at every level it covers, up to γ = 0.8 (the followers arrive with the "
        "leader there in 7.08 s whatever their gain; the leader needs gain 3.1); a shorter "
        "target buys more gain below 0.8 and saturates at 0.8 (docs/CALIBRATION.md)",
    )
    out_of_range: OutOfRangePolicy = _f(
        OutOfRangePolicy.CLAMP,
        "—",
        "γ̂ outside the table: `clamp` to the nearest level (default) or `extrapolate`",
    )
    plateau_eps_s: float = _f(
        0.1, "s", "ε_y of the plateau gain x* = (1/b)·ln(a/ε_y) reported with each resolution"
    )
    # --- residual and estimation (paper §8) -----------------------------------------------
    v_min_mps: float = _f(
        0.1,
        "m/s",
        "excitation: a tick counts only when |v| ≥ v_min (1 mm of motion per tick); below it "
        "the along-track residual says nothing about γ and γ̂ is held",
    )
    w_min_radps: float = _f(
        0.1,
        "rad/s",
        "excitation of the rotation channel: a tick tells γ_ω only when the drive turns at "
        "|ω| ≥ w_min (0.15 mm of wheel arc per tick); below it the heading residual says "
        "nothing about γ_ω, which is held. A goal holder pursuing a route turns its corners "
        "at 0.15–0.2 rad/s",
    )
    window_ticks: int = _f(
        100, "ticks", "estimation window: the last N excited samples (1 s at 100 Hz)"
    )
    gamma_se_max: float = _f(
        0.02,
        "—",
        "while no fault is declared, γ̂ is only updated when its standard error is below this; "
        "otherwise the last credible value is held (one noisy sample alone would read anything "
        "from 0 to 1). After a declared onset the converging estimate is shown as it is",
    )
    max_sample_dt_s: float = _f(
        0.05,
        "s",
        "a residual needs consecutive states at most this far apart (plant time); else skipped",
    )
    actuation_delay_s: float = _f(
        0.0,
        "s",
        "how long the previous command keeps acting at the start of a step (the predictor "
        "then uses both); 0 for an ideal actuator. A physics engine that integrates positions "
        "with the old velocity for one substep has a delay of one substep: 1 ms makes an "
        "apparent loss ≤ 0.002/v during full acceleration, harmless; set it for coarser steps",
    )
    resume_skip_ticks: int = _f(
        2,
        "ticks",
        "samples skipped after the robot resumes from stale, a plant restart or a command "
        "timeout, while its wheels catch up with the commands",
    )
    # --- detection -------------------------------------------------------------------------
    detect_threshold: float = _f(
        0.05,
        "—",
        "γ threshold: a fault is a loss of at least 5 % (the paper's residual threshold 0.01 "
        "is per tick; 5 % is clear of model error and 2× below the smallest fault to detect)",
    )
    detect_ticks: int = _f(
        3, "ticks", "consecutive excited ticks the evidence must hold before DETECTED"
    )
    detect_z: float = _f(
        3.0,
        "—",
        "a fault is declared only when the loss fitted since its located onset exceeds "
        "detect_threshold by this many of the fit's own standard errors, as Student's t at the "
        "fit's degrees of freedom (and so never with a fit below the threshold): one-sided 3σ, "
        "the tail of 0.13 % at any number of samples",
    )
    detect_sigma: float = _f(
        5.0,
        "—",
        "the along-track evidence must also exceed this many times the residual noise floor "
        "(estimated online from the lateral residual); 4 gave 5 false alarms in 600 000 noisy "
        "ticks, 5 gave none",
    )
    detect_span_ticks: int = _f(
        50, "ticks", "how far back the detector looks for the onset of a fault"
    )
    detect_min_m: float = _f(
        1.0e-5,
        "m",
        "absolute floor of the evidence (10 µm of missing motion): below it a deficit is "
        "floating point or physics-engine noise",
    )
    noise_ticks: int = _f(
        100, "ticks", "time constant of the running estimate of the residual noise floor"
    )
    noise_warmup_ticks: int = _f(
        25,
        "ticks",
        "excited samples needed (per robot, per plant session) before detection is armed, so "
        "that the noise floor is known",
    )
    clear_threshold: float = _f(
        0.025, "—", "hysteresis: a fault clears when γ̂ stays below this (half the threshold)"
    )
    clear_ticks: int = _f(20, "ticks", "consecutive excited ticks below clear_threshold to clear")
    recur_window_s: float = _f(
        10.0,
        "s",
        "an actuator fault detected again within this long after it cleared recurs (an "
        "intermittent fault): each recurrence in a row doubles the clear_ticks the next clear "
        "needs, up to clear_ticks_max",
    )
    clear_ticks_max: int = _f(
        400,
        "ticks",
        "the longest clean run a recurring fault needs to clear (4 s of excited ticks)",
    )
    converge_ticks: int = _f(
        5, "ticks", "excited samples since onset before DETECTED may become COMPENSATED"
    )
    converge_se: float = _f(
        0.01,
        "—",
        "and the standard error of γ̂ must be below this (noise-free: at once; σ = 1 mm at "
        "0.2 m/s: about 30 samples)",
    )
    regain_delta: float = _f(
        0.02,
        "—",
        "while compensated, the gain is re-resolved when γ̂ moves this far from the γ̂ it was "
        "resolved for (no event unless the mode changes)",
    )
    gamma_fail: float = _f(
        0.9, "—", "γ_fail: at or above it the robot is FAILED, stopped and bypassed"
    )
    fail_ticks: int = _f(
        25,
        "ticks",
        "FAILED needs γ̂ ≥ γ_fail (converged) for this many consecutive excited ticks since the "
        "onset: 0.25 s of commanded motion that does not happen, not one burst",
    )
    stuck_window_ticks: int = _f(
        15,
        "ticks",
        "the frozen-actuator test looks at this many consecutive samples (0.15 s)",
    )
    stuck_tolerance_mps: float = _f(
        0.002,
        "m/s",
        "measured forward speed within this of constant over the window counts as frozen",
    )
    stuck_tolerance_radps: float = _f(
        0.01,
        "rad/s",
        "measured turn rate within this of constant over the window counts as frozen",
    )
    stuck_min_change_mps: float = _f(
        0.03,
        "m/s",
        "the motion the drive should deliver must have changed by this much (or the turn rate by "
        "stuck_min_change_radps) while the measured one did not",
    )
    stuck_min_change_radps: float = _f(
        0.1, "rad/s", "see stuck_min_change_mps: the same for the turn rate"
    )
    stuck_confirm_ticks: int = _f(
        3,
        "ticks",
        "the motion the drive should deliver must stand apart from the measured one on this "
        "many consecutive samples: one lost or late command is not a frozen actuator",
    )
    # --- sensor and link (controller.core.sensor) --------------------------------------------
    jump_min_m: float = _f(
        0.03,
        "m",
        "a residual larger than this in one step is a step in the measured pose (sensor_bias): "
        "3 m/s of error at 100 Hz, beyond any drive of the model (top speed 1 m/s; a push by a "
        "neighbour is screened as contact first)",
    )
    jump_min_rad: float = _f(
        0.1,
        "rad",
        "the same for the heading residual: 10 rad/s of error at 100 Hz, above the robots' "
        "top turn rate (6.7 rad/s), so a drive model rebased wrongly after a gap cannot reach it",
    )
    jump_sigma: float = _f(
        10.0,
        "—",
        "and a candidate step must exceed this many times the residual's running RMS (σ = 5 mm "
        "of pose noise: 7 cm), so that noise makes few candidates to confirm",
    )
    jump_confirm_ticks: int = _f(
        5,
        "ticks",
        "a step is confirmed when the integrated residual's mean over this many samples from "
        "it on has shifted from its mean over as many before (noise: σ·√(2/5) ≈ 0.6 σ per axis)",
    )
    noise_flag_m: float = _f(
        0.002,
        "m",
        "pose noise σ (from the residuals' RMS) at or above this is reported as sensor_noise "
        "(the pymunk plant's is below 1 µm)",
    )
    link_flag: float = _f(
        0.1,
        "—",
        "a robot whose states go missing at this rate or more (over link_window_states) is "
        "reported as link",
    )
    link_window_states: int = _f(
        25,
        "states",
        "the states the drop rate of link is measured over (0.25 s at 100 Hz): a drop rate of "
        "30 % needs 3 states lost to show, 0.1 s on average and within 0.3 s in 99 % of onsets "
        "(50 states needed 6: 8 % of onsets took longer than 0.3 s)",
    )
    # --- keeping robots apart, and the pace of the weakest ----------------------------------
    safety: bool = _f(
        True,
        "—",
        "the pairwise barrier (controller.core.safety) between the law and the limits: the "
        "commands closest to the law's that keep every pair at least safety_clearance_m apart",
    )
    safety_clearance_m: float = _f(
        0.5,
        "m",
        "closest two robot centres may come: the chassis' circumscribed diameter (0.39 m) plus "
        "a margin for the acceleration limit the barrier does not see",
    )
    safety_lookahead_m: float = _f(
        0.15,
        "m",
        "the barrier steers a point this far ahead of each robot's centre: 15 cm keeps the turn "
        "rates it asks for within what the wheels give (5 cm asked for 20 rad/s)",
    )
    safety_gain_per_s: float = _f(
        3.0, "1/s", "γ of the barrier: how fast a pair may close on the clearance"
    )
    safety_sensing_m: float = _f(
        2.0, "m", "pairs farther apart than this are not constrained (the barrier is local)"
    )
    pace_margin: float = _f(
        0.8,
        "—",
        "the goal holder's speed is held to this fraction of the slowest robot's deliverable "
        "speed (its top speed × (1 − γ̂)) while that is below the leader's cap, so every "
        "robot keeps its place",
    )
    # --- the way back from FAILED ------------------------------------------------------------
    probe_interval_s: float = _f(
        5.0,
        "s",
        "plant time between a FAILED robot's probe moves (doubling after each probe that shows "
        "it still failed, up to probe_interval_max_s)",
    )
    probe_interval_max_s: float = _f(60.0, "s", "longest wait between two probes")
    probe_speed_mps: float = _f(
        0.15,
        "m/s",
        "a probe drives straight ahead this fast: above v_min so its samples are excited, slow "
        "enough to stop within 1 cm",
    )
    probe_duration_s: float = _f(
        0.4, "s", "how long a probe drives: about 5 cm, and 30 excited samples to estimate γ"
    )
    probe_clearance_m: float = _f(
        0.8,
        "m",
        "a probe starts only when no other robot's centre is within this distance",
    )
    # --- exclusion rules (docs/CONTROLLER.md: which samples are not evidence) ---------------
    contact_distance_m: float = _f(
        0.45,
        "m",
        "robots whose centres are closer than this may touch: their samples are not evidence. "
        "Twice the chassis' circumscribed radius (0.30 × 0.25 m box: 0.39 m) plus 6 cm for a "
        "tick of motion at 1 m/s and the lag of the measured poses",
    )
    contact_holdoff_ticks: int = _f(
        20,
        "ticks",
        "samples stay excluded this long after a contact (or push) ends, while the pushed "
        "body's motion returns to the drive's",
    )
    push_sigma: float = _f(
        8.0,
        "—",
        "a sample whose lateral residual exceeds push_sigma × the noise floor + push_min_m was "
        "pushed (an obstacle the controller does not know of): excluded like a contact",
    )
    push_min_m: float = _f(
        5.0e-4,
        "m",
        "floor of the push test: 0.5 mm sideways in one tick, 25× the most a wheel fault of "
        "γ = 0.4 at 0.5 m/s gives (a loss of effectiveness gives none)",
    )
    transient_holdoff_ticks: int = _f(
        10,
        "ticks",
        "samples excluded after a resume from STALE, a command timeout or a new plant session, "
        "while the drive, whose state the predictor does not know, catches up",
    )
    # --- staleness -------------------------------------------------------------------------
    stale_timeout_s: float = _f(
        0.1,
        "s",
        "no fresh state for this long (controller time) makes a robot STALE: 10 periods, half "
        "the plant's command timeout, so the controller stops a robot before the robot does",
    )
    # --- robot, goal, settling -------------------------------------------------------------
    limits: RobotLimits = field(
        default_factory=RobotLimits,
        metadata={"unit": "—", "doc": "actuator limits applied to every command (see below)"},
    )
    waypoint_tol_m: float = _f(
        0.1, "m", "a route's waypoint is reached (the next one becomes the goal) within this"
    )
    initial_goal: Waypoint | None = _f(
        None, "—", "the leader's goal at start; None: hold the leader's first measured pose"
    )
    settle_fraction: float = _f(
        0.02, "—", "settled: error below this fraction of its value at the last disturbance"
    )
    settle_floor_m: float = _f(
        0.025,
        "m",
        "the settled band is never narrower than this: just above ε, because the law leaves "
        "up to ε of lateral error when it switches to aligning the heading (measured on the "
        "pymunk plant: 1.1-1.2 cm left over after a 0.5 m approach)",
    )
    command_history: int = _f(
        64, "commands", "commands remembered per robot to match `RobotState.cmd_seq`"
    )

    def __post_init__(self) -> None:
        positive = (
            "period_s",
            "k1",
            "k3",
            "epsilon_m",
            "leader_speed_max_mps",
            "x_nom",
            "x_max",
            "target_settling_s",
            "plateau_eps_s",
            "v_min_mps",
            "w_min_radps",
            "max_sample_dt_s",
            "detect_threshold",
            "detect_sigma",
            "detect_z",
            "contact_distance_m",
            "stuck_tolerance_mps",
            "stuck_tolerance_radps",
            "stuck_min_change_mps",
            "stuck_min_change_radps",
            "probe_interval_s",
            "probe_interval_max_s",
            "probe_speed_mps",
            "probe_duration_s",
            "probe_clearance_m",
            "k_x",
            "k_y",
            "k_theta",
            "v_track_min_mps",
            "pursuit_lookahead_m",
            "track_capture_m",
            "pursuit_margin",
            "safety_clearance_m",
            "safety_lookahead_m",
            "safety_gain_per_s",
            "safety_sensing_m",
            "pace_margin",
            "push_sigma",
            "clear_threshold",
            "converge_se",
            "gamma_se_max",
            "regain_delta",
            "recur_window_s",
            "gamma_fail",
            "stale_timeout_s",
            "waypoint_tol_m",
            "settle_fraction",
            "jump_min_m",
            "jump_min_rad",
            "jump_sigma",
            "noise_flag_m",
            "link_flag",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("detect_min_m", "settle_floor_m", "actuation_delay_s", "push_min_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {value!r}")
        counts = (
            "window_ticks",
            "detect_ticks",
            "detect_span_ticks",
            "noise_ticks",
            "clear_ticks",
            "clear_ticks_max",
            "converge_ticks",
            "command_history",
            "fail_ticks",
            "stuck_window_ticks",
            "stuck_confirm_ticks",
            "link_window_states",
            "jump_confirm_ticks",
        )
        for name in counts:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")
        for name in (
            "noise_warmup_ticks",
            "resume_skip_ticks",
            "contact_holdoff_ticks",
            "transient_holdoff_ticks",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{name} must be an integer >= 0, got {value!r}")
        if self.clear_ticks_max < self.clear_ticks:
            raise ConfigError("clear_ticks_max must not be below clear_ticks")
        if self.window_ticks < 2:
            raise ConfigError(f"window_ticks must be >= 2, got {self.window_ticks}")
        if self.actuation_delay_s > self.period_s:
            raise ConfigError(
                f"actuation_delay_s ({self.actuation_delay_s}) must not exceed period_s"
            )
        if self.probe_interval_max_s < self.probe_interval_s:
            raise ConfigError("probe_interval_max_s must not be below probe_interval_s")
        if self.x_max > 1.0e6:
            raise ConfigError(f"x_max must be <= 1e6, got {self.x_max}")
        if self.target_settling_s > 3600.0:
            raise ConfigError(f"target_settling_s must be <= 3600, got {self.target_settling_s}")
        if self.x_nom > self.x_max:
            raise ConfigError(f"x_nom ({self.x_nom}) must not exceed x_max ({self.x_max})")
        if not self.clear_threshold < self.detect_threshold < self.gamma_fail <= 1.0:
            raise ConfigError(
                "thresholds must satisfy clear_threshold < detect_threshold < gamma_fail <= 1, "
                f"got {self.clear_threshold}, {self.detect_threshold}, {self.gamma_fail}"
            )
        if not isinstance(self.law, Law):
            raise ConfigError(f"law must be a Law, got {self.law!r}")
        if not isinstance(self.safety, bool):
            raise ConfigError(f"safety must be true or false, got {self.safety!r}")
        if self.pursuit_margin > 1.0:
            raise ConfigError(f"pursuit_margin must be in (0, 1], got {self.pursuit_margin}")
        if self.pace_margin > 1.0:
            raise ConfigError(f"pace_margin must be in (0, 1], got {self.pace_margin}")
        if not isinstance(self.strategy, Strategy):
            raise ConfigError(f"strategy must be a Strategy, got {self.strategy!r}")
        if not isinstance(self.out_of_range, OutOfRangePolicy):
            raise ConfigError(
                f"out_of_range must be an OutOfRangePolicy, got {self.out_of_range!r}"
            )
        if not isinstance(self.limits, RobotLimits):
            raise ConfigError(f"limits must be RobotLimits, got {self.limits!r}")
        if self.initial_goal is not None and not isinstance(self.initial_goal, Waypoint):
            raise ConfigError(f"initial_goal must be a Waypoint or None, got {self.initial_goal!r}")

    @property
    def rate_hz(self) -> float:
        """Control rate, 1/period."""
        return 1.0 / self.period_s


def describe_fields(cls: type[Any]) -> list[tuple[str, str, str, str]]:
    """(name, default, unit, doc) for each field of a config dataclass, for the docs."""
    rows = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:  # pragma: no cover - every config field has a default
            default = None
        if isinstance(default, RobotLimits):
            shown = "RobotLimits()"
        elif hasattr(default, "value"):
            shown = f"`{default.value}`"
        else:
            shown = f"`{default!r}`"
        rows.append((f.name, shown, f.metadata.get("unit", ""), f.metadata.get("doc", "")))
    return rows
