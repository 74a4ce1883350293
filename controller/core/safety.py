"""Keep every pair of robots apart: a minimal change to the commanded velocities, subject to one
barrier constraint per pair of robots that are near each other.

The unicycle barrier certificate of the Robotarium (Wilson et al., "The Robotarium: Globally
Impactful Opportunities, Challenges, and Lessons Learned in Remote-Access, Distributed Control
of Multirobot Systems", IEEE CSM 2020): each robot's command (v, ω) is mapped to the velocity u of
a point `lookahead_m` ahead of its centre, where a unicycle is fully actuated,

    p = (x + l cos θ, y + l sin θ),    u = T(θ) [v, ω]ᵀ,
    T(θ) = [[cos θ, −l sin θ], [sin θ, l cos θ]]

and for every pair i, j closer than `sensing_m` the safe set h_ij = ‖p_i − p_j‖² − D² ≥ 0 (D the
clearance plus 2l, since the points may be l nearer each other than the centres) is kept
forward-invariant by requiring ḣ_ij ≥ −γ·h_ij:

    −2 (p_i − p_j)ᵀ (u_i − u_j) ≤ γ · h_ij

The safe commands minimise Σ ‖u_i − û_i‖² subject to those constraints: a small quadratic
program, solved by Hildreth's method (dual coordinate ascent over the constraints, in a fixed
order: deterministic, exact when it converges, and untouched commands when no constraint binds).
A robot that cannot be steered (stopped, stale, failed) keeps its velocity and the whole
constraint falls on the other. The result goes through the robot's limits afterwards, so the
predictor still sees exactly the commands sent.

This module knows nothing of modes, formations or messages.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from controller.core.kinematics import Pose2


@dataclass(frozen=True, slots=True)
class SafetySettings:
    clearance_m: float  # centres never closer than this
    lookahead_m: float  # l: the point that is steered, ahead of the centre
    gain_per_s: float  # γ of the barrier: how fast a pair may approach the boundary
    sensing_m: float  # pairs farther apart than this are not constrained
    iterations: int  # Hildreth sweeps over the constraints


@dataclass(frozen=True, slots=True)
class SafetyResult:
    commands: tuple[tuple[float, float], ...]  # (v, ω) per robot, same order
    active: int  # constraints that bound (a robot's command was changed for them)
    min_separation_m: float  # closest pair of centres this tick (inf for fewer than 2 robots)


def _point(p: Pose2, lookahead: float) -> tuple[float, float]:
    return p.x + lookahead * math.cos(p.theta), p.y + lookahead * math.sin(p.theta)


def safe_commands(
    poses: Sequence[Pose2],
    commands: Sequence[tuple[float, float]],
    movable: Sequence[bool],
    settings: SafetySettings,
) -> SafetyResult:
    """The commands closest to `commands` that keep every pair apart (see the module docs)."""
    n = len(poses)
    look = settings.lookahead_m
    points = [_point(p, look) for p in poses]
    u = []
    for p, (v, w) in zip(poses, commands, strict=True):
        c, s = math.cos(p.theta), math.sin(p.theta)
        u.append([c * v - look * s * w, s * v + look * c * w])
    desired = [list(ui) for ui in u]
    reach = settings.clearance_m + 2.0 * look
    min_sep = math.inf
    # constraints: (i, j, a = 2 (p_i − p_j), b = γ h): a·u_j − a·u_i ≤ b, i.e. a·(u_j − u_i) ≤ b
    rows: list[tuple[int, int, float, float, float]] = []
    for i in range(n):
        for j in range(i + 1, n):
            dcx = poses[i].x - poses[j].x
            dcy = poses[i].y - poses[j].y
            min_sep = min(min_sep, math.hypot(dcx, dcy))
            dx = points[i][0] - points[j][0]
            dy = points[i][1] - points[j][1]
            dist2 = dx * dx + dy * dy
            if dist2 > settings.sensing_m * settings.sensing_m:
                continue
            if not (movable[i] or movable[j]):
                continue
            h = dist2 - reach * reach
            rows.append((i, j, 2.0 * dx, 2.0 * dy, settings.gain_per_s * h))
    if not rows:
        return SafetyResult(tuple((float(v), float(w)) for v, w in commands), 0, min_sep)
    # Hildreth: λ_k ≥ 0 per row; u = û − Σ λ_k ∂g_k, g_k(u) = a·(u_j − u_i) − b ≤ 0.
    lam = [0.0] * len(rows)
    norms = []
    for i, j, ax, ay, _ in rows:
        weight = (1.0 if movable[i] else 0.0) + (1.0 if movable[j] else 0.0)
        norms.append(weight * (ax * ax + ay * ay))
    for _ in range(settings.iterations):
        moved = 0.0
        for k, (i, j, ax, ay, b) in enumerate(rows):
            if norms[k] <= 0.0:
                continue
            g = ax * (u[j][0] - u[i][0]) + ay * (u[j][1] - u[i][1]) - b
            new = max(0.0, lam[k] + g / norms[k])
            step = new - lam[k]
            if step == 0.0:
                continue
            lam[k] = new
            moved = max(moved, abs(step))
            if movable[i]:
                u[i][0] += step * ax
                u[i][1] += step * ay
            if movable[j]:
                u[j][0] -= step * ax
                u[j][1] -= step * ay
        if moved == 0.0:
            break
    out = []
    for idx, p in enumerate(poses):
        if u[idx] == desired[idx]:
            out.append((float(commands[idx][0]), float(commands[idx][1])))
            continue
        c, s = math.cos(p.theta), math.sin(p.theta)
        ux, uy = u[idx]
        out.append((c * ux + s * uy, (-s * ux + c * uy) / look))
    active = sum(1 for x in lam if x > 0.0)
    return SafetyResult(tuple(out), active, min_sep)
