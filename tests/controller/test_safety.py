"""The safety layer's quadratic program on crowded clusters: Hildreth's sweeps stop once they
have converged, and what they stop at is the program's answer (controller.core.safety)."""

from __future__ import annotations

import dataclasses
import gc
import math

import numpy as np
import pytest

from controller.core import safety
from controller.core.kinematics import Pose2
from controller.core.safety import SafetyResult, SafetySettings, safe_commands
from tests.controller.source import from_source

SAFE = SafetySettings(
    clearance_m=0.5, lookahead_m=0.15, gain_per_s=3.0, sensing_m=2.0, iterations=50
)


def crowd(seed: int, n: int = 14) -> tuple[list[Pose2], list[tuple[float, float]], list[bool]]:
    """Robots 0.6–1 m apart on a jittered grid, all driving toward its centre: every robot
    has near neighbours and most barrier constraints bind, through one coupled group."""
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(n))
    poses, commands = [], []
    for i in range(n):
        x, y = (i % side) * 0.8 + rng.uniform(-0.1, 0.1), (i // side) * 0.8 + rng.uniform(-0.1, 0.1)
        toward = math.atan2(1.2 - y, 1.2 - x) + rng.uniform(-0.3, 0.3)
        poses.append(Pose2(x, y, toward))
        commands.append((float(rng.uniform(0.3, 1.0)), float(rng.uniform(-1.0, 1.0))))
    movable = [True] * n
    movable[int(rng.integers(n))] = False  # one robot that cannot be steered
    return poses, commands, movable


def _violations(
    poses: list[Pose2], out: tuple[tuple[float, float], ...], movable: list[bool]
) -> list[float]:
    """Each constrained pair's barrier −2 (p_i − p_j)ᵀ(u_i − u_j) − γ h, positive if broken
    (a pair of which neither robot can be steered is not constrained)."""
    look, reach = SAFE.lookahead_m, SAFE.clearance_m + 2 * SAFE.lookahead_m
    pts = [(p.x + look * math.cos(p.theta), p.y + look * math.sin(p.theta)) for p in poses]
    us = [
        (math.cos(p.theta) * v - look * math.sin(p.theta) * w,
         math.sin(p.theta) * v + look * math.cos(p.theta) * w)
        for p, (v, w) in zip(poses, out, strict=True)
    ]  # fmt: skip
    found = []
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            dx, dy = pts[i][0] - pts[j][0], pts[i][1] - pts[j][1]
            if dx * dx + dy * dy > SAFE.sensing_m**2 or not (movable[i] or movable[j]):
                continue
            h = dx * dx + dy * dy - reach * reach
            du = (us[i][0] - us[j][0], us[i][1] - us[j][1])
            found.append(-2 * (dx * du[0] + dy * du[1]) - SAFE.gain_per_s * h)
    return found


def _answer(result: object) -> tuple[object, ...]:
    """A SafetyResult's fields, comparable across the process's module and `from_source`'s
    (two classes, whose instances never compare equal)."""
    return tuple(getattr(result, f.name) for f in dataclasses.fields(SafetyResult))


@pytest.mark.parametrize("seed", range(8))
def test_crowded_sweeps_stop_once_converged_at_the_programs_answer(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Given sweeps enough, a crowd's sweeps stop because they converged, not because their
    budget ran out: waiting for a sweep that moved nothing at all, 7 of these 8 crowds ran all
    5000 sweeps on rounding. Where they stop, every constraint holds."""
    poses, commands, movable = crowd(seed)
    stops: list[object] = []
    # Sources, whose globals can be replaced, compiled core or not: the solver's _sweep, and
    # the layer's `solve`, made the source solver's.
    solver, source = from_source("hildreth"), from_source("safety")
    sweep = solver._sweep

    def counted(*args: object) -> object:
        stop = sweep(*args)
        stops.append(stop)
        return stop

    monkeypatch.setattr(solver, "_sweep", counted)
    monkeypatch.setattr(source, "solve", solver.solve)
    many = dataclasses.replace(SAFE, iterations=5000)
    got = source.safe_commands(poses, commands, movable, many)
    assert _answer(got) == _answer(safe_commands(poses, commands, movable, many))
    assert got.active > 0  # the constraints bind: there is a program to solve
    # The first sweep over all rows is one sweep: it "runs out" whenever a row binds.
    assert len(stops) >= 2 and solver.Stop.BUSY not in stops[1:], stops
    assert max(_violations(poses, got.commands, movable)) <= 1e-9
    more = safe_commands(poses, commands, movable, dataclasses.replace(SAFE, iterations=20000))
    assert more.commands == got.commands  # converged: more sweeps change nothing


@pytest.mark.parametrize("seed", range(8))
def test_a_crowd_that_stays_converges_from_the_last_ticks_answer(seed: int) -> None:
    """Within the 50 sweeps of a tick a crowd of 14 does not converge; started from the last
    tick's multipliers (as the core does, tick after tick), its answer does within a few."""
    poses, commands, movable = crowd(seed)
    cold = safe_commands(poses, commands, movable, SAFE)
    worst = max(_violations(poses, cold.commands, movable))
    warm = cold.multipliers
    for _ in range(8):
        out = safe_commands(poses, commands, movable, SAFE, warm)
        now = max(_violations(poses, out.commands, movable))
        assert now <= worst
        worst, warm = now, out.multipliers
    assert worst <= 1e-7


def test_a_start_that_no_longer_binds_leaves_the_commands_untouched() -> None:
    """Two robots within sensing range, driving apart: no constraint binds. Started from a
    multiplier the last tick had, the sweeps take it back to zero, and both commands go out
    bit for bit as they came in."""
    poses = [Pose2(0.0, 0.0, math.pi), Pose2(1.0, 0.0, 0.0)]
    commands = [(0.37, 0.11), (0.41, -0.23)]
    out = safe_commands(poses, commands, [True, True], SAFE, {(0, 1): 0.7})
    assert out.commands == tuple(commands) and out.active == 0 and not out.multipliers


@pytest.mark.parametrize("seed", range(10))
def test_large_fleets_find_the_same_rows_on_arrays(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """From ARRAY_MIN_POINTS robots the pairs and rows are found with numpy: the answer is
    the loop's, bit for bit (commands, multipliers and the closest two centres), for fleets
    spread out, crowded, and with robots on top of each other."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(safety.ARRAY_MIN_POINTS, 160))
    spread = float(rng.choice([3.0, 8.0, 40.0]))
    xs, ys = rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n)
    if seed % 3 == 0:
        xs[1], ys[1] = xs[0], ys[0]  # two robots in one place
    poses = [
        Pose2(float(x), float(y), float(t))
        for x, y, t in zip(xs, ys, rng.uniform(-math.pi, math.pi, n), strict=True)
    ]
    commands = [(float(v), float(w)) for v, w in rng.uniform(-1.0, 1.0, (n, 2))]
    movable = [bool(m) for m in rng.random(n) > 0.1]
    warm = {(0, 1): 0.3, (2, 5): 1.0}
    on_arrays = safe_commands(poses, commands, movable, SAFE, warm)
    source = from_source("safety")  # its threshold can be raised, compiled core or not
    monkeypatch.setattr(source, "ARRAY_MIN_POINTS", 10**9)
    in_loop = source.safe_commands(poses, commands, movable, SAFE, warm)
    assert _answer(on_arrays) == _answer(in_loop)
    assert math.isfinite(on_arrays.min_separation_m)


def test_the_layer_leaves_nothing_for_the_collector() -> None:
    """The solver's records link robots to robots (the groups' forest) and rows to robots,
    never in a cycle: everything one answer made is freed as it goes out of use, so that the
    loop's collector policy (no collection inside a step) has nothing to pile up. A crowd of
    80 robots on arrays, with a warm start, its groups swept apart."""
    poses, commands, movable = crowd(3, n=80)
    warm = safe_commands(poses, commands, movable, SAFE).multipliers
    assert warm  # constraints bind: the groups, starts and sweeps all run
    was = gc.isenabled()
    gc.disable()
    try:
        gc.collect()
        safe_commands(poses, commands, movable, SAFE, warm)
        assert gc.collect() == 0
    finally:
        if was:
            gc.enable()
