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
whatever the gain). The law is only locally stable: a robot facing away from its place (|e_θ|
near π) would drive backwards in step with it for ever, and a far one comes back slowly. So
beyond `capture_m` of its place, or facing more than 90° away from its heading, the robot is
steered by the paper's point law toward the place plus the place's own motion as feedforward
(v += v_r·cos(θ_r − θ), ω += ω_r), which turns it toward the place and catches up. It cannot
steer out a lateral error of a reference that does not move (ω then has no term in e_y), so for
|v_r| below `v_track_min_mps` the paper's point law alone brings the robot to rest on its place.

The reference's motion comes from the formation: a follower's place is its reference's frame
composed with an offset, and the frame moves with its reference robot. `reference_twist` carries
that motion through the offset. This module knows nothing of robots' names or modes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.core.kinematics import Pose2, wrap
from controller.core.law import LawOutput, control
from controller.core.statics import atan2, hypot


@dataclass(frozen=True, slots=True)
class TrackingGains:
    k_x: float  # 1/s: along-track error → speed
    k_y: float  # 1/m²: cross-track error → turn rate, per m/s of reference speed
    k_theta: float  # 1/m: heading error → turn rate, per m/s of reference speed
    v_track_min_mps: float  # below this reference speed the point law takes over
    capture_m: float  # beyond this distance from its place the robot catches up first


def reference_twist(
    frame: Pose2,
    frame_v_mps: float,
    frame_w_radps: float,
    offset: Pose2,
    motion_heading_rad: float,
) -> tuple[float, float, float]:
    """(v_r, ω_r, θ_r) of the place at `offset` in a frame that moves with speed `frame_v_mps`
    along `motion_heading_rad` (the reference robot's heading) and turns at `frame_w_radps`.
    In a turn a place beside or behind the turning point moves partly sideways to the frame's
    heading, so the unicycle the robot tracks heads along the place's path: θ_r the direction
    of the place's velocity, v_r its speed (signed: negative when the place backs up), ω_r the
    frame's turn rate (the velocity of a point of a rigid frame turns with it)."""
    c, s = math.cos(frame.theta), math.sin(frame.theta)
    rx = c * offset.x - s * offset.y  # the offset in the world frame
    ry = s * offset.x + c * offset.y
    vx = frame_v_mps * math.cos(motion_heading_rad) - frame_w_radps * ry
    vy = frame_v_mps * math.sin(motion_heading_rad) + frame_w_radps * rx
    heading = frame.theta + offset.theta
    speed = hypot(vx, vy)
    if speed <= 1e-9:
        return 0.0, frame_w_radps, heading
    along = vx * math.cos(heading) + vy * math.sin(heading)
    path = atan2(vy, vx)
    if along < 0.0:  # the place backs up: a unicycle reversing along the path
        return -speed, frame_w_radps, wrap(path + math.pi)
    return speed, frame_w_radps, path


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
    feedforward: float = 1.0,
) -> LawOutput:
    """The command that keeps `pose` on the moving `reference` (see the module docs). Below
    `v_track_min_mps` of reference speed: the paper's point law toward it (k1, k3, ε).
    `feedforward` scales the translational feedforward v_r·cos e_θ alone: 1/(1 − γ̂) gives a
    robot with a loss γ̂ its place's speed back, while the gain x scales the feedback."""
    if abs(v_r_mps) < gains.v_track_min_mps:
        return control(pose, reference, k1, k3, gain, epsilon_m)
    dx = reference.x - pose.x
    dy = reference.y - pose.y
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    e_x = c * dx + s * dy
    e_y = -s * dx + c * dy
    e_th = wrap(reference.theta - pose.theta)
    if hypot(dx, dy) > gains.capture_m or abs(e_th) > math.pi / 2:
        out = control(pose, reference, k1, k3, gain, epsilon_m)
        return LawOutput(
            out.v_mps + feedforward * v_r_mps * math.cos(e_th),
            out.w_radps + w_r_radps,
            out.distance_m,
            out.psi_rad,
        )
    v = feedforward * v_r_mps * math.cos(e_th) + gain * gains.k_x * e_x
    w = w_r_radps + v_r_mps * (gain * gains.k_y * e_y + gain * gains.k_theta * math.sin(e_th))
    return LawOutput(v, w, hypot(dx, dy), e_th)
