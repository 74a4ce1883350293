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
program, solved by Hildreth's method (controller.core.hildreth: dual coordinate ascent over the
constraints, in a fixed order: deterministic, converged when no sweep moves a multiplier by more
than 1e-12 of the largest, and untouched commands when no constraint binds), started from the
multipliers the caller keeps from its last answer (`warm`), near which this one lies.
A robot that cannot be steered (stopped, stale, failed) keeps its velocity and the whole
constraint falls on the other. The result goes through the robot's limits afterwards, so the
predictor still sees exactly the commands sent.

This module knows nothing of modes, formations or messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.core.hildreth import Row, Velocity, solve
from controller.core.kinematics import Pose2
from controller.core.pairs import (
    ARRAY_MIN_POINTS,
    closest_distance_m,
    least_hypot,
    near_pair_arrays,
    near_pairs,
)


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
    min_separation_m: float  # closest pair of centres this tick (inf for fewer than 2 robots)
    # The multiplier of every constraint that bound, by pair (i, j), i < j: the next tick's
    # start (`safe_commands`' `warm`).
    multipliers: dict[tuple[int, int], float]

    @property
    def active(self) -> int:
        """Constraints that bound (a robot's command was changed for them)."""
        return len(self.multipliers)


def safe_commands(
    poses: list[Pose2],
    commands: list[tuple[float, float]],
    movable: list[bool],
    settings: SafetySettings,
    warm: dict[tuple[int, int], float] | None = None,
) -> SafetyResult:
    """The commands closest to `commands` that keep every pair apart (see the module docs).
    `warm`: multipliers to start from, by pair (i, j), i < j (the last tick's answer for the
    same robots: the constraints move little from one tick to the next, and neither does
    their solution, so the sweeps start near it and converge in a few)."""
    look = settings.lookahead_m
    px: list[float] = []  # the steered points
    py: list[float] = []
    us: list[Velocity] = []
    turns: list[tuple[float, float]] = []  # cos θ, sin θ of each robot, for its way back
    if not len(poses) == len(commands) == len(movable):
        raise ValueError("safe_commands needs one command and one movable flag per pose")
    for k in range(len(poses)):  # by index: a zip, and the tuples it makes, are Python's
        p = poses[k]
        v, w = commands[k]
        c, s = math.cos(p.theta), math.sin(p.theta)
        px.append(p.x + look * c)
        py.append(p.y + look * s)
        us.append(Velocity(c * v - look * s * w, s * v + look * c * w, movable[k]))
        turns.append((c, s))
    reach = settings.clearance_m + 2.0 * look
    # constraints: (i, j, a = 2 (p_i − p_j), b = γ h): a·u_j − a·u_i ≤ b, i.e. a·(u_j − u_i) ≤ b
    rows: list[Row] = []
    # Only the pairs a grid of the centres finds near (controller.core.pairs), in the double
    # loop's order: two points within sensing_m have centres within sensing_m + 2l, so the rows,
    # and Hildreth's sweeps over them, are the ones all pairs gave, at a cost linear in the
    # fleet. The same pairs give the closest two centres.
    cx, cy = [p.x for p in poses], [p.y for p in poses]
    within = settings.sensing_m + 2.0 * look
    on_arrays = (
        _rows_on_arrays(cx, cy, px, py, movable, us, settings, within, reach)
        if len(poses) >= ARRAY_MIN_POINTS
        else None
    )
    if on_arrays is not None:
        rows, near_best, near_count = on_arrays
        min_sep = closest_distance_m(cx, cy, within, near_best_m=near_best, near_count=near_count)
    else:
        near = near_pairs(cx, cy, within)
        for i, j in near:
            dx = px[i] - px[j]
            dy = py[i] - py[j]
            dist2 = dx * dx + dy * dy
            if dist2 > settings.sensing_m * settings.sensing_m:
                continue
            if not (movable[i] or movable[j]):
                continue
            h = dist2 - reach * reach
            rows.append(Row(i, j, 2.0 * dx, 2.0 * dy, settings.gain_per_s * h, us[i], us[j]))
        min_sep = closest_distance_m(cx, cy, within, near, least_hypot(cx, cy, near))
    if not rows:
        return SafetyResult(tuple((float(v), float(w)) for v, w in commands), min_sep, {})
    solve(rows, us, settings.iterations, warm)
    out = []
    for k in range(len(us)):
        u = us[k]
        if u.unchanged():
            v, w = commands[k]
            out.append((float(v), float(w)))
        else:
            c, s = turns[k]
            out.append((c * u.x + s * u.y, (-s * u.x + c * u.y) / look))
    multipliers = {(r.i, r.j): r.lam for r in rows if r.lam > 0.0}
    return SafetyResult(tuple(out), min_sep, multipliers)


def _rows_on_arrays(
    cx: list[float],
    cy: list[float],
    px: list[float],
    py: list[float],
    movable: list[bool],
    us: list[Velocity],
    settings: SafetySettings,
    within: float,
    reach: float,
) -> tuple[list[Row], float, int] | None:
    """The constraint rows, the closest two centres among the near pairs and how many near
    pairs there were, as the loop over `near_pairs` makes them, from numpy arrays: the same
    pairs in the same order (pairs.near_pair_arrays), each through the same IEEE operations
    elementwise. None where the grid is not trusted (then the loop runs).

    The closest two centres are `math.hypot`'s, as the loop's: numpy's hypot rounds otherwise
    in rare cases, so it is taken only over the pairs whose squared distance is within 1e-9 of
    the smallest (hypot's rounding is ~1e-16: the pair it finds closest is among them)."""
    xs, ys = np.array(cx), np.array(cy)
    found = near_pair_arrays(xs, ys, within)
    if found is None:
        return None
    i, j = found
    if len(i) == 0:
        return [], math.inf, 0
    dcx, dcy = xs[i] - xs[j], ys[i] - ys[j]
    centre2 = dcx * dcx + dcy * dcy
    closest = np.flatnonzero(centre2 <= centre2.min() * (1.0 + 1e-9))
    near_best = min(map(math.hypot, dcx[closest].tolist(), dcy[closest].tolist()))
    pxs, pys = np.array(px), np.array(py)
    dx = pxs[i] - pxs[j]
    dy = pys[i] - pys[j]
    dist2 = dx * dx + dy * dy
    steerable = np.array(movable, dtype=bool)
    keep = ~(dist2 > settings.sensing_m * settings.sensing_m) & (steerable[i] | steerable[j])
    dx, dy, dist2 = dx[keep], dy[keep], dist2[keep]
    h = dist2 - reach * reach
    rows = [
        Row(a, b, ax, ay, gh, us[a], us[b])
        for a, b, ax, ay, gh in zip(
            i[keep].tolist(),
            j[keep].tolist(),
            (2.0 * dx).tolist(),
            (2.0 * dy).tolist(),
            (settings.gain_per_s * h).tolist(),
            strict=True,
        )
    ]
    return rows, near_best, len(i)
