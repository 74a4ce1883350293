"""Trajectory tracking with feedforward: a robot follows a *moving* reference, not a point.

The paper's law (controller.core.law) drives toward a point: a follower only catches up once its
reference stops, so a formation in motion does not hold its shape. Here the reference is a
unicycle pose q_r = (x_r, y_r, θ_r) moving with (v_r, ω_r), and the law is Kanayama et al.'s
(1990, "A stable tracking control method for an autonomous mobile robot", ICRA), with the errors
in the robot's frame

    e_x = cos θ (x_r − x) + sin θ (y_r − y),   e_y = −sin θ (x_r − x) + cos θ (y_r − y),
    e_θ = wrap(θ_r − θ)
    v = v_r cos e_θ + x·k_x·e_x
    ω = ω_r + v_r (x·k_y·e_y + x·k_θ·sin e_θ)

the scalar gain x scaling the feedback terms only (the feedforward is what the reference does,
whatever the gain). It cannot steer out a lateral error of a reference that does not move
(ω then has no term in e_y), so for |v_r| below `v_track_min_mps` the paper's point law takes
over and brings the robot to rest on its place.

The reference's motion comes from the formation: a follower's place is its reference's frame
composed with an offset, and the frame moves with its reference robot. `reference_twist` carries
that motion through the offset. This module knows nothing of robots' names or modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.core.kinematics import Pose2, wrap
from controller.core.law import LawOutput, control


@dataclass(frozen=True, slots=True)
class TrackingGains:
    k_x: float  # 1/s: along-track error → speed
    k_y: float  # 1/m²: cross-track error → turn rate, per m/s of reference speed
    k_theta: float  # 1/m: heading error → turn rate, per m/s of reference speed
    v_track_min_mps: float  # below this reference speed the point law takes over


def reference_twist(
    frame: Pose2,
    frame_v_mps: float,
    frame_w_radps: float,
    offset: Pose2,
    motion_heading_rad: float,
) -> tuple[float, float]:
    """(v_r, ω_r) of the place at `offset` in a frame that moves with speed `frame_v_mps`
    along `motion_heading_rad` (the reference robot's heading) and turns at `frame_w_radps`:
    the velocity of that point, projected on the place's heading θ_frame + dθ (a unicycle
    reference cannot move sideways), and the frame's turn rate."""
    c, s = math.cos(frame.theta), math.sin(frame.theta)
    rx = c * offset.x - s * offset.y  # the offset in the world frame
    ry = s * offset.x + c * offset.y
    vx = frame_v_mps * math.cos(motion_heading_rad) - frame_w_radps * ry
    vy = frame_v_mps * math.sin(motion_heading_rad) + frame_w_radps * rx
    heading = frame.theta + offset.theta
    return vx * math.cos(heading) + vy * math.sin(heading), frame_w_radps


def track(
    pose: Pose2,
    reference: Pose2,
    v_r_mps: float,
    w_r_radps: float,
    gain: float,
    gains: TrackingGains,
    k1: float,
    k3: float,
    epsilon_m: float,
) -> LawOutput:
    """The command that keeps `pose` on the moving `reference` (see the module docs). Below
    `v_track_min_mps` of reference speed: the paper's point law toward it (k1, k3, ε)."""
    if abs(v_r_mps) < gains.v_track_min_mps:
        return control(pose, reference, k1, k3, gain, epsilon_m)
    dx = reference.x - pose.x
    dy = reference.y - pose.y
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    e_x = c * dx + s * dy
    e_y = -s * dx + c * dy
    e_th = wrap(reference.theta - pose.theta)
    v = v_r_mps * math.cos(e_th) + gain * gains.k_x * e_x
    w = w_r_radps + v_r_mps * (gain * gains.k_y * e_y + gain * gains.k_theta * math.sin(e_th))
    return LawOutput(v, w, math.hypot(dx, dy), e_th)
