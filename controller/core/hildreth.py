"""Hildreth's method for the safety layer's quadratic program (controller.core.safety): dual
coordinate ascent over its constraint rows, on records whose numbers the compiled core keeps
unboxed.

The program: minimise Σ ‖u_i − û_i‖² over the velocities u of the robots' steered points,
subject to one row per constrained pair, a·(u_j − u_i) ≤ b. Each row k has a multiplier
λ_k ≥ 0, and u = û − Σ λ_k ∂g_k with g_k(u) = a·(u_j − u_i) − b. A sweep visits the rows in
their order and moves each λ_k to the value that zeroes its g_k (or to 0), moving the u of
its two robots at once (Gauss–Seidel: the next row reads them): deterministic, the same floats
for the same rows. A robot that cannot be steered keeps its u; the whole row falls on the
other.

Why records: the sweeps are the hottest loop of the core at large fleets (500 robots: some
2 000 rows, a dozen sweeps a tick). On lists of Python floats every read unboxed a float and
every write boxed a new one; a `Row` and a `Velocity` hold theirs as C doubles in the compiled
core, and the sweep reads and writes them in place, with the same IEEE operations in the same
order as the lists had them: the closed loops' outputs kept their bits when the records came
in, and tests/controller/test_native.py holds the compiled build to the source.

This module knows nothing of poses, robots' geometry, modes or messages: rows and velocities.
"""

from __future__ import annotations

import enum
from typing import Final

# Up to this many rows they are swept together, as one group: finding the groups costs more.
GROUP_MIN_ROWS: Final = 4
# Hildreth's sweeps have converged when none moves a multiplier by more than this fraction of
# the largest. Waiting for a sweep that moves nothing at all, as they did, waited on rounding:
# in crowded groups the steps kept flickering at 1e-16 of the multipliers, with every
# constraint met to 1e-14 m/s, and such a group ran all its sweeps (one in three at 500 robots,
# and 1.5 % of the 5-robot steps of lab.core_bench, the slowest of them).
CONVERGED: Final = 1e-12


class Stop(enum.Enum):
    """Why Hildreth's sweeps stopped."""

    BUSY = "its sweeps ran out, still moving"
    STILL = "a sweep moved no multiplier by more than CONVERGED of the largest"
    NAN = "a sweep's only steps were NaN, which counts as moving nothing"


class Velocity:
    """One robot's u = (x, y) as the sweeps move it, and the û it started from. `moved`: a
    sweep or a warm start changed it (else it is û exactly, NaN included); `bound`: one of its
    rows' multipliers is positive at the end; `parent`: its link in the forest that groups
    the rows (`_groups`)."""

    __slots__ = ("x", "y", "desired_x", "desired_y", "movable", "moved", "bound", "parent")

    def __init__(self, x: float, y: float, movable: bool) -> None:
        self.x = self.desired_x = x
        self.y = self.desired_y = y
        self.movable = movable
        self.moved = False
        self.bound = False
        self.parent: Velocity | None = None  # a root (a link to itself would be a cycle)

    def reset(self) -> None:
        """Back to û, as if no row had moved it."""
        self.x, self.y = self.desired_x, self.desired_y
        self.moved = False

    def unchanged(self) -> bool:
        """u is û: never moved, or moved back to its very values (a NaN never is)."""
        return not self.moved or (self.x == self.desired_x and self.y == self.desired_y)


class Row:
    """One constraint a·(u_j − u_i) ≤ b between robots i < j, with its multiplier λ and its
    norm: ‖a‖² times the number of the two robots that can be steered."""

    __slots__ = ("i", "j", "ax", "ay", "b", "norm", "lam", "ui", "uj")

    def __init__(
        self, i: int, j: int, ax: float, ay: float, b: float, ui: Velocity, uj: Velocity
    ) -> None:
        self.i, self.j = i, j
        self.ax, self.ay, self.b = ax, ay, b
        self.ui, self.uj = ui, uj
        weight = (1.0 if ui.movable else 0.0) + (1.0 if uj.movable else 0.0)
        self.norm = weight * (ax * ax + ay * ay)
        self.lam = 0.0


def solve(
    rows: list[Row],
    us: list[Velocity],
    iterations: int,
    warm: dict[tuple[int, int], float] | None,
) -> None:
    """Run up to `iterations` sweeps over `rows` (robots `us`, by index), started from the
    multipliers `warm` holds by pair (i, j); leave the answer in each row's `lam` and each
    robot's u. A robot none of whose rows bound ends at its û exactly (a multiplier that rose
    and fell back to zero leaves rounding behind, and so does a warm start that no longer
    binds): its command goes out untouched, bit for bit."""
    every = [r for r in rows if not r.norm <= 0.0]  # a row of norm 0 (or NaN) is skipped
    if warm:
        _start(every, warm)
    # The first sweep over all rows; mostly it moves nothing (no pair near its boundary) and
    # that is the answer.
    first = min(1, iterations)
    rest = iterations - first
    if _sweep(every, first) is not Stop.BUSY:
        pass
    elif len(every) <= GROUP_MIN_ROWS:
        _sweep(every, rest)
    # The sweeps of one group of robots linked by rows (through robots that can be steered: a
    # robot that cannot keeps its u) never read another group's u: each group is swept on its
    # own, in the rows' order, until its own sweeps have converged. That is what the sweeps
    # over all rows do to it, to within the convergence test (a group that moves nothing stays
    # as it is, sweep after sweep), only a converged group is not swept again while another
    # still moves.
    elif any(_sweep(group, rest) is Stop.NAN for group in _groups(rows)):
        # A sweep that changed u only by NaN steps counts as still, which the sweeps over all
        # rows might not have seen (another group moving): for such inputs, sweep all rows.
        for u in us:
            u.reset()
        for r in rows:
            r.lam = 0.0
        _sweep(every, iterations)
    for r in every:
        if r.lam > 0.0:
            r.ui.bound = r.uj.bound = True
    for u in us:
        if not u.bound:
            u.reset()


def _start(rows: list[Row], warm: dict[tuple[int, int], float]) -> None:
    """Start the rows from the multipliers `warm` holds for their pairs: λ_k, and u moved by
    each as a sweep's step of λ_k would have moved it."""
    for r in rows:
        start = warm.get((r.i, r.j), 0.0)
        if not start > 0.0:  # none, or not a multiplier (NaN)
            continue
        r.lam = start
        ui, uj = r.ui, r.uj
        if ui.movable:
            ui.x += start * r.ax
            ui.y += start * r.ay
            ui.moved = True
        if uj.movable:
            uj.x -= start * r.ax
            uj.y -= start * r.ay
            uj.moved = True


def _groups(rows: list[Row]) -> list[list[Row]]:
    """The rows grouped by the robots they link, each group in the rows' order: two rows are in
    one group when a robot that can be steered links them, directly or not (through any row,
    swept or not). Rows the sweeps skip (norm ≤ 0) are in none."""
    for r in rows:  # a union-find forest over the robots, through their `parent`
        if r.ui.movable and r.uj.movable:
            a, b = _root(r.ui), _root(r.uj)
            if a is not b:
                a.parent = b
    out: dict[Velocity, list[Row]] = {}
    for r in rows:
        if r.norm <= 0.0:
            continue
        out.setdefault(_root(r.ui if r.ui.movable else r.uj), []).append(r)
    return list(out.values())


def _root(u: Velocity) -> Velocity:
    """The root of `u`'s tree in the forest of `parent` links, halving the path there."""
    while True:
        up = u.parent
        if up is None:
            return u
        grand = up.parent
        if grand is None:
            return up
        u.parent = grand
        u = grand


def _sweep(rows: list[Row], iterations: int) -> Stop:
    """Hildreth's sweeps over `rows`, in order, moving their multipliers and their robots' u in
    place, until one moves no multiplier by more than `CONVERGED` of the largest, or
    `iterations` are done; why it stopped.

    The hottest loop of the core: `max(0.0, t)` and `max(moved, abs(step))` are spelled as the
    comparisons `max` makes (the first argument unless the second is greater), which give the
    same floats, NaN included, without a call."""
    for _ in range(iterations):
        moved = 0.0
        largest = 0.0
        changed = False
        for r in rows:
            ui, uj = r.ui, r.uj
            ax, ay = r.ax, r.ay
            g = ax * (uj.x - ui.x) + ay * (uj.y - ui.y) - r.b
            lam_k = r.lam
            t = lam_k + g / r.norm
            new = t if t > 0.0 else 0.0
            if new > largest:
                largest = new
            step = new - lam_k
            if step == 0.0:
                continue
            r.lam = new
            changed = True
            size = abs(step)
            if size > moved:
                moved = size
            if ui.movable:
                ui.x += step * ax
                ui.y += step * ay
                ui.moved = True
            if uj.movable:
                uj.x -= step * ax
                uj.y -= step * ay
                uj.moved = True
        if moved == 0.0:
            return Stop.NAN if changed else Stop.STILL
        if moved <= CONVERGED * largest:
            return Stop.STILL
    return Stop.BUSY


__all__ = ["CONVERGED", "GROUP_MIN_ROWS", "Row", "Stop", "Velocity", "solve"]
