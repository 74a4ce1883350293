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
order: deterministic, converged when no sweep moves a multiplier by more than 1e-12 of the
largest, and untouched commands when no constraint binds), started from the multipliers the
caller keeps from its last answer (`warm`), near which this one lies.
A robot that cannot be steered (stopped, stale, failed) keeps its velocity and the whole
constraint falls on the other. The result goes through the robot's limits afterwards, so the
predictor still sees exactly the commands sent.

This module knows nothing of modes, formations or messages.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from controller.core.kinematics import Pose2
from controller.core.pairs import (
    ARRAY_MIN_POINTS,
    closest_distance_m,
    near_pair_arrays,
    near_pairs,
)
from controller.core.statics import hypot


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
    multipliers: Mapping[tuple[int, int], float]

    @property
    def active(self) -> int:
        """Constraints that bound (a robot's command was changed for them)."""
        return len(self.multipliers)


class _Stop(enum.Enum):
    """Why Hildreth's sweeps stopped."""

    BUSY = "its sweeps ran out, still moving"
    STILL = "a sweep moved no multiplier by more than CONVERGED of the largest"
    NAN = "a sweep's only steps were NaN, which counts as moving nothing"


# Up to this many rows they are swept together, as one group: finding the groups costs more.
_GROUP_MIN_ROWS: Final = 4
# Hildreth's sweeps have converged when none moves a multiplier by more than this fraction of
# the largest. Waiting for a sweep that moves nothing at all, as they did, waited on rounding:
# in crowded groups the steps kept flickering at 1e-16 of the multipliers, with every
# constraint met to 1e-14 m/s, and such a group ran all its sweeps (one in three at 500 robots,
# and 1.5 % of the 5-robot steps of lab.core_bench, the slowest of them).
CONVERGED: Final = 1e-12


def _point(p: Pose2, lookahead: float) -> tuple[float, float]:
    return p.x + lookahead * math.cos(p.theta), p.y + lookahead * math.sin(p.theta)


def safe_commands(
    poses: Sequence[Pose2],
    commands: Sequence[tuple[float, float]],
    movable: Sequence[bool],
    settings: SafetySettings,
    warm: Mapping[tuple[int, int], float] | None = None,
) -> SafetyResult:
    """The commands closest to `commands` that keep every pair apart (see the module docs).
    `warm`: multipliers to start from, by pair (i, j), i < j (the last tick's answer for the
    same robots: the constraints move little from one tick to the next, and neither does
    their solution, so the sweeps start near it and converge in a few)."""
    look = settings.lookahead_m
    points = [_point(p, look) for p in poses]
    u = []
    for p, (v, w) in zip(poses, commands, strict=True):
        c, s = math.cos(p.theta), math.sin(p.theta)
        u.append([c * v - look * s * w, s * v + look * c * w])
    desired = [list(ui) for ui in u]
    reach = settings.clearance_m + 2.0 * look
    # constraints: (i, j, a = 2 (p_i − p_j), b = γ h): a·u_j − a·u_i ≤ b, i.e. a·(u_j − u_i) ≤ b
    rows: list[tuple[int, int, float, float, float]] = []
    # Only the pairs a grid of the centres finds near (controller.core.pairs), in the double
    # loop's order: two points within sensing_m have centres within sensing_m + 2l, so the rows,
    # and Hildreth's sweeps over them, are the ones all pairs gave, at a cost linear in the
    # fleet. The same pairs give the closest two centres.
    cx, cy = [p.x for p in poses], [p.y for p in poses]
    within = settings.sensing_m + 2.0 * look
    on_arrays = (
        _rows_on_arrays(cx, cy, points, movable, settings, within, reach)
        if len(poses) >= ARRAY_MIN_POINTS
        else None
    )
    if on_arrays is not None:
        rows, near_best, near_count = on_arrays
        min_sep = closest_distance_m(cx, cy, within, near_best_m=near_best, near_count=near_count)
    else:
        near = near_pairs(cx, cy, within)
        near_best = math.inf
        for i, j in near:
            near_best = min(near_best, hypot(cx[i] - cx[j], cy[i] - cy[j]))
            dx = points[i][0] - points[j][0]
            dy = points[i][1] - points[j][1]
            dist2 = dx * dx + dy * dy
            if dist2 > settings.sensing_m * settings.sensing_m:
                continue
            if not (movable[i] or movable[j]):
                continue
            h = dist2 - reach * reach
            rows.append((i, j, 2.0 * dx, 2.0 * dy, settings.gain_per_s * h))
        min_sep = closest_distance_m(cx, cy, within, near, near_best)
    if not rows:
        return SafetyResult(tuple((float(v), float(w)) for v, w in commands), min_sep, {})
    # Hildreth: λ_k ≥ 0 per row; u = û − Σ λ_k ∂g_k, g_k(u) = a·(u_j − u_i) − b ≤ 0.
    lam = [0.0] * len(rows)
    norms = []
    for i, j, ax, ay, _ in rows:
        weight = (1.0 if movable[i] else 0.0) + (1.0 if movable[j] else 0.0)
        norms.append(weight * (ax * ax + ay * ay))
    every = [k for k in range(len(rows)) if not norms[k] <= 0.0]
    # u as two flat lists of the same float objects (a robot no row moved compares equal to
    # its desired u by identity, as the lists of pairs did, NaN included).
    ux, uy = [q[0] for q in u], [q[1] for q in u]
    if warm:
        _start(rows, every, lam, warm, ux, uy, movable)
    # The first sweep over all rows; mostly it moves nothing (no pair near its boundary) and
    # that is the answer.
    first = min(1, settings.iterations)
    rest = settings.iterations - first
    if _sweep(rows, every, lam, norms, ux, uy, movable, first) is not _Stop.BUSY:
        pass
    elif len(every) <= _GROUP_MIN_ROWS:
        _sweep(rows, every, lam, norms, ux, uy, movable, rest)
    # The sweeps of one group of robots linked by rows (through robots that can be steered: a
    # robot that cannot keeps its u) never read another group's u: each group is swept on its
    # own, in the rows' order, until its own sweeps have converged. That is what the sweeps
    # over all rows do to it, to within the convergence test (a group that moves nothing stays
    # as it is, sweep after sweep), only a converged group is not swept again while another
    # still moves.
    elif any(
        _sweep(rows, ks, lam, norms, ux, uy, movable, rest) is _Stop.NAN
        for ks in _groups([(i, j) for i, j, *_ in rows], movable, norms)
    ):
        # A sweep that changed u only by NaN steps counts as still, which the sweeps over all
        # rows might not have seen (another group moving): for such inputs, sweep all rows.
        ux, uy = [q[0] for q in desired], [q[1] for q in desired]
        lam = [0.0] * len(rows)
        _sweep(rows, every, lam, norms, ux, uy, movable, settings.iterations)
    # A robot none of whose rows bound keeps its desired u exactly (a multiplier that rose
    # and fell back to zero leaves rounding behind, and so does a warm start that no longer
    # binds): its command goes out untouched, bit for bit.
    bound = set()
    for k in every:
        if lam[k] > 0.0:
            bound.add(rows[k][0])
            bound.add(rows[k][1])
    for idx in range(len(poses)):
        if idx not in bound:
            ux[idx], uy[idx] = desired[idx]
    out = []
    for idx, p in enumerate(poses):
        if [ux[idx], uy[idx]] == desired[idx]:
            out.append((float(commands[idx][0]), float(commands[idx][1])))
            continue
        c, s = math.cos(p.theta), math.sin(p.theta)
        out.append((c * ux[idx] + s * uy[idx], (-s * ux[idx] + c * uy[idx]) / look))
    multipliers = {(i, j): x for (i, j, *_), x in zip(rows, lam, strict=True) if x > 0.0}
    return SafetyResult(tuple(out), min_sep, multipliers)


def _start(
    rows: Sequence[tuple[int, int, float, float, float]],
    ks: Sequence[int],
    lam: list[float],
    warm: Mapping[tuple[int, int], float],
    ux: list[float],
    uy: list[float],
    movable: Sequence[bool],
) -> None:
    """Start rows `ks` from the multipliers `warm` holds for their pairs: λ_k, and u moved by
    each as a sweep's step of λ_k would have moved it."""
    for k in ks:
        i, j, ax, ay, _ = rows[k]
        start = warm.get((i, j), 0.0)
        if not start > 0.0:  # none, or not a multiplier (NaN)
            continue
        lam[k] = start
        if movable[i]:
            ux[i] += start * ax
            uy[i] += start * ay
        if movable[j]:
            ux[j] -= start * ax
            uy[j] -= start * ay


def _rows_on_arrays(
    cx: list[float],
    cy: list[float],
    points: Sequence[tuple[float, float]],
    movable: Sequence[bool],
    settings: SafetySettings,
    within: float,
    reach: float,
) -> tuple[list[tuple[int, int, float, float, float]], float, int] | None:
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
    pts = np.array(points)
    dx = pts[i, 0] - pts[j, 0]
    dy = pts[i, 1] - pts[j, 1]
    dist2 = dx * dx + dy * dy
    steerable = np.array(movable, dtype=bool)
    keep = ~(dist2 > settings.sensing_m * settings.sensing_m) & (steerable[i] | steerable[j])
    dx, dy, dist2 = dx[keep], dy[keep], dist2[keep]
    h = dist2 - reach * reach
    rows = list(
        zip(
            i[keep].tolist(),
            j[keep].tolist(),
            (2.0 * dx).tolist(),
            (2.0 * dy).tolist(),
            (settings.gain_per_s * h).tolist(),
            strict=True,
        )
    )
    return rows, near_best, len(i)


def _groups(
    pairs: Sequence[tuple[int, int]], movable: Sequence[bool], norms: Sequence[float]
) -> list[list[int]]:
    """The rows (indices into `pairs`, ascending in each group) grouped by the robots they link:
    two rows are in one group when a robot that can be steered links them, directly or not.
    Rows Hildreth skips (norm ≤ 0) are in none."""
    parent = list(range(len(movable)))

    def root(r: int) -> int:
        while parent[r] != r:
            parent[r] = parent[parent[r]]
            r = parent[r]
        return r

    for i, j in pairs:
        if movable[i] and movable[j]:
            parent[root(i)] = root(j)
    out: dict[int, list[int]] = {}
    for k, (i, j) in enumerate(pairs):
        if norms[k] <= 0.0:
            continue
        out.setdefault(root(i if movable[i] else j), []).append(k)
    return list(out.values())


def _sweep(
    rows: Sequence[tuple[int, int, float, float, float]],
    ks: Sequence[int],
    lam: list[float],
    norms: Sequence[float],
    ux: list[float],
    uy: list[float],
    movable: Sequence[bool],
    iterations: int,
) -> _Stop:
    """Hildreth's sweeps over rows `ks`, in order, updating `lam`, `ux` and `uy` in place, until
    one moves no multiplier by more than `CONVERGED` of the largest, or `iterations` are done;
    why it stopped.

    The hottest loop of the core: `max(0.0, t)` and `max(moved, abs(step))` are spelled as the
    comparisons `max` makes (the first argument unless the second is greater), which give the
    same floats, NaN included, without a call."""
    work = [(k, *rows[k], norms[k], movable[rows[k][0]], movable[rows[k][1]]) for k in ks]
    for _ in range(iterations):
        moved = 0.0
        largest = 0.0
        changed = False
        for k, i, j, ax, ay, b, norm, move_i, move_j in work:
            g = ax * (ux[j] - ux[i]) + ay * (uy[j] - uy[i]) - b
            lam_k = lam[k]
            t = lam_k + g / norm
            new = t if t > 0.0 else 0.0
            if new > largest:
                largest = new
            step = new - lam_k
            if step == 0.0:
                continue
            lam[k] = new
            changed = True
            size = abs(step)
            if size > moved:
                moved = size
            if move_i:
                ux[i] += step * ax
                uy[i] += step * ay
            if move_j:
                ux[j] -= step * ax
                uy[j] -= step * ay
        if moved == 0.0:
            return _Stop.NAN if changed else _Stop.STILL
        if moved <= CONVERGED * largest:
            return _Stop.STILL
    return _Stop.BUSY
