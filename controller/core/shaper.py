"""From a robot's pose and desired pose to the command it is sent: the control law with the
robot's gain, never faster than it can stop in what is left to go, the goal holder's speed cap;
and a FAILED robot's stop or probe move. The robot's speed and acceleration limits come last, in
the robot's own track (`tracking.RobotTrack.limited`), so the predictor sees what was sent.

This module knows nothing of modes, formations or messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from controller.core.config import CoreConfig, Law
from controller.core.effect import kept
from controller.core.kinematics import Pose2
from controller.core.law import LawOutput, control
from controller.core.tracking_law import TrackingGains, track

STOP_MARGIN: Final = 0.8  # of the wheels' deceleration, for a stop made of discrete 10 ms steps


@dataclass(frozen=True, slots=True)
class Shaped:
    v_mps: float
    w_radps: float
    law: LawOutput  # the law's output before shaping (its distance is the robot's error)


class CommandShaper:
    """The shaping rules, tuned by the core's config."""

    __slots__ = (
        *("config", "_gains", "_tracking", "_v_track_min_mps", "_k1", "_k3", "_epsilon_m"),
        *("_limits", "_leader_speed_max_mps"),
    )

    def __init__(self, config: CoreConfig) -> None:
        self.config = config
        # The shaping runs several times per robot and tick: the settings it reads as this
        # compiled class's own attributes (a read of the Python config costs a lookup each).
        self._tracking = config.law is Law.TRACKING
        self._v_track_min_mps = config.v_track_min_mps
        self._k1, self._k3, self._epsilon_m = config.k1, config.k3, config.epsilon_m
        self._limits = config.limits
        self._leader_speed_max_mps = config.leader_speed_max_mps
        self._gains = TrackingGains(
            config.k_x, config.k_y, config.k_theta, config.v_track_min_mps, config.track_capture_m
        )

    def tracks(self, v_ref_mps: float) -> bool:
        """Whether the tracking law (not the point law) drives toward a place moving this fast."""
        return self._tracking and abs(v_ref_mps) >= self._v_track_min_mps

    def law(
        self,
        pose: Pose2,
        desired: Pose2,
        gain: float,
        v_ref_mps: float,
        w_ref_radps: float,
        feedforward: float = 1.0,
    ) -> LawOutput:
        """The control law in use toward `desired`, which moves with (v_ref, w_ref);
        `feedforward` scales the tracking law's translational feedforward (tracking_law)."""
        if self.tracks(v_ref_mps):
            return track(
                pose, desired, v_ref_mps, w_ref_radps, gain, self._gains, self._k1, self._k3,
                self._epsilon_m, feedforward,
            )  # fmt: skip
        return control(pose, desired, self._k1, self._k3, gain, self._epsilon_m)

    def drive(
        self,
        out: LawOutput,
        loss: float,
        holder: bool,
        *,
        tracking: bool = False,
        cancel: bool = False,
        pace_mps: float | None = None,
    ) -> tuple[float, float]:
        """The law's command, shaped. `loss` is the loss of effectiveness compensated (γ̂ when
        COMPENSATED or SATURATED, else 0); `cancel` divides the speed by 1 − loss (strategy
        `inverse`); a place in motion (`tracking`) is followed, not stopped at, so the stopping
        caps do not apply; the goal holder is capped, at `pace_mps` (delivered) when the
        slowest robot needs it."""
        v, w = out.v_mps, out.w_radps
        if cancel:
            v /= kept(loss)
        if not tracking:
            v, w = self._stoppable(v, w, out.distance_m, out.psi_rad, loss)
        cap = self.leader_cap(loss, pace_mps)
        if holder and abs(v) > cap:
            # The goal holder drives slower than the others can, keeping the curvature,
            # so that followers can close up, and a faulty follower can keep up.
            scale = cap / abs(v)
            v, w = v * scale, w * scale
        return v, w

    def _stoppable(
        self, v: float, w: float, distance_m: float, psi_rad: float, loss: float
    ) -> tuple[float, float]:
        """Never faster than the robot can stop from within what is left to go: |v| ≤
        √(2·a·d/(1 − γ̂)) for the distance (keeping the curvature) and |w| ≤ √(2·α·|ψ|) for the
        heading error, a and α the decelerations the wheels allow, with a margin for the
        discrete steps. The law alone brakes too late at high gain: v = x·k1·e asks for full
        speed until 1/x metres from the goal, the acceleration limit cannot stop in that, and
        the robot overshoots and loops (measured on the pymunk plant: at γ = 0.2 the formation
        settled in 4.8 s at x = 3.75 but in 10.6 s at x = 5 and never at x = 6)."""
        lim = self._limits
        wheel = lim.wheel_accel_max_radps2 * lim.wheel_radius_m * STOP_MARGIN  # m/s² per wheel
        v_cap = math.sqrt(2.0 * wheel * distance_m / kept(loss))
        if abs(v) > v_cap:
            scale = v_cap / abs(v)
            v, w = v * scale, w * scale
        w_cap = math.sqrt(2.0 * (2.0 * wheel / lim.track_m) * abs(psi_rad))
        if abs(w) > w_cap:
            w = math.copysign(w_cap, w)
        return v, w

    def leader_cap(self, loss: float, pace_mps: float | None = None) -> float:
        """The goal holder's commanded-speed cap. Compensating a loss γ̂ raises it to
        cap/(1 − γ̂), so the speed the robot delivers is the cap again: the cap is this
        project's addition and must not undo the paper's compensation of a faulty leader.
        `pace_mps` lowers the delivered cap to what the slowest robot can follow."""
        cap = self._leader_speed_max_mps
        if pace_mps is not None:
            cap = min(cap, pace_mps)
        cap /= kept(loss)
        return min(cap, self._limits.v_max_mps)
