"""Measure the controller core: step time for the default formation, and the detector's
latency, accuracy and false alarms on synthetic kinematic data (the numbers in CONTROLLER.md).

    python -m lab.core_bench            # step time (µs) for 5 robots, closed loop
    python -m lab.core_bench --detector # detection latency, γ̂ error, false alarms (slow)
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Mapping

import numpy as np

from controller.core.api import TickInput, TickOutput
from controller.core.channel import make_estimator
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.estimator import LossEstimator
from controller.core.formation import Formation, default_formation
from controller.core.kinematics import Pose2, arc_step
from controller.core.residual import residual
from controller.core.table import builtin_table
from controller.service.realtime import GcPolicy
from protocol.messages import GoalOp, GoalRequest, Pose, RobotState, Twist, Waypoint

CFG = CoreConfig()
DT = CFG.period_s
WARMUP_TICKS = 100  # step_samples times only the steps after these


def make_controller(formation: Formation) -> Controller:
    """The controller `step_samples` drives: default settings, the built-in table."""
    return Controller(CFG, formation, builtin_table(), session=1)


def step_samples(
    formation: Formation,
    ticks: int,
    seed: int = 1,
    pause_s: float = 0.0,
    losses: Mapping[str, float] | None = None,
    outputs: list[TickOutput] | None = None,
    inputs: list[TickInput] | None = None,
    spin: bool = False,
) -> list[float]:
    """Closed loop with a minimal kinematic plant (noisy poses); the time of each
    Controller.step in µs (only the step is timed), after 100 warm-up ticks. `pause_s`: idle
    that long before each step, untimed, as a fixed-rate loop idles between its ticks: asleep,
    or with `spin` reading the clock the whole time, so that between two steps this thread
    neither sleeps nor wakes up, and keeps its CPU unless preempted (what a step then finds
    gone from the caches, other work on the same cores took).
    `losses`: robots whose plant delivers only 1 − γ of every command, from the first tick
    (a loss of effectiveness, which the controller detects and compensates). `outputs`, when
    given, receives the TickOutput of every timed step; `inputs` the TickInput of every step,
    warm-up included (fed to a fresh `make_controller`, they give the same outputs).

    The steps run under the service's collector policy (controller.service.realtime.GcPolicy):
    what exists is frozen and automatic collection is off, and after each step, untimed, a
    young collection runs when a 100 Hz loop would have had the slack for it. A collection in
    the middle of a step, which `ftc-controller run` never makes, is not timed either. On return
    automatic collection is on, as the policy's `restore` leaves it."""
    keep = {rid: 1.0 - g for rid, g in (losses or {}).items()}
    rng = np.random.default_rng(seed)
    spread = 3.0 + math.sqrt(len(formation.robots))
    poses = {
        rid: Pose2(*(float(u) for u in rng.uniform(-spread, spread, 3))) for rid in formation.robots
    }
    twists = {rid: (0.0, 0.0) for rid in formation.robots}
    ctl = make_controller(formation)
    goal = (GoalRequest(GoalOp.GOAL, (Waypoint(40.0, 5.0),)),)
    cmd_seq = {rid: -1 for rid in formation.robots}
    samples = []
    gc_policy = GcPolicy()
    gc_policy.freeze()
    try:
        for k in range(ticks):
            states = tuple(
                RobotState(
                    rid,
                    7,
                    k,
                    k,
                    k * DT,
                    Pose(
                        float(p.x + rng.normal(0, 1e-3)),
                        float(p.y + rng.normal(0, 1e-3)),
                        float(p.theta + rng.normal(0, 3.5e-3)),
                    ),
                    Twist(*twists[rid]),
                    cmd_seq[rid],
                )
                for rid, p in poses.items()
            )
            inp = TickInput(k, k * DT, states, requests=goal if k == 0 else ())
            if inputs is not None:
                inputs.append(inp)
            if pause_s > 0.0:
                idle(pause_s, spin)
            t0 = time.perf_counter_ns()
            out = ctl.step(inp)
            samples.append((time.perf_counter_ns() - t0) / 1e3)
            if outputs is not None and k >= WARMUP_TICKS:
                outputs.append(out)
            for c in out.commands:
                f = keep.get(c.robot, 1.0)
                v, w = f * c.twist.v, f * c.twist.w
                poses[c.robot] = arc_step(poses[c.robot], v, w, DT)
                twists[c.robot] = (v, w)
                cmd_seq[c.robot] = c.seq
            # Untimed, as the service does between ticks when they leave it the time.
            gc_policy.collect_in_slack(round((DT * 1e6 - samples[-1]) * 1e3))
    finally:
        gc_policy.restore()
    return samples[WARMUP_TICKS:]


def idle(seconds: float, spin: bool) -> None:
    """Let `seconds` pass: asleep, or (`spin`) reading the clock the whole time."""
    if not spin:
        time.sleep(seconds)
        return
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def replayed_best(formation: Formation, inputs: list[TickInput], repeats: int) -> list[float]:
    """The steps of a recorded loop (`step_samples`' `inputs`), replayed `repeats` times into
    fresh controllers, each tick's fastest time in µs, after the warm-up ticks. The core is
    deterministic, so every replay does the same work tick by tick: what the machine adds to
    a step (an interrupt, another process on the core, the host's own load) is in some of
    them and, for all but the rarest, not in the fastest. Their spread is the work's own;
    a loop on this machine sees the single run's (`step_samples`). Under the same collector
    policy as `step_samples`."""
    best = [math.inf] * len(inputs)
    gc_policy = GcPolicy()
    gc_policy.freeze()
    try:
        for _ in range(repeats):
            ctl = make_controller(formation)
            for k, inp in enumerate(inputs):
                t0 = time.perf_counter_ns()
                ctl.step(inp)
                took = (time.perf_counter_ns() - t0) / 1e3
                best[k] = min(best[k], took)
                gc_policy.collect_in_slack(round((DT * 1e6 - took) * 1e3))
    finally:
        gc_policy.restore()
    return best[WARMUP_TICKS:]


def step_time(ticks: int = 3000) -> None:
    s = sorted(step_samples(default_formation(), ticks))
    print(
        f"Controller.step, 5 robots, {len(s)} ticks: median {statistics.median(s):.0f} µs, "
        f"p99 {s[int(0.99 * len(s))]:.0f} µs, max {s[-1]:.0f} µs"
    )


SIGMA_POS_M = 1.0e-3  # the pose noise: 1 mm and 0.2 degrees
SIGMA_THETA_RAD = math.radians(0.2)


def drive_slalom(
    est: LossEstimator,
    ticks: int,
    v: float,
    *,
    gamma: float = 0.0,
    onset: int = 10**9,
    noise: bool = False,
    seed: int = 0,
) -> tuple[int | None, dict[int, float]]:
    """Feed `est` the residuals of a robot driving a slalom (w = 2 sin(0.3 t)) at command v,
    with a loss γ from sample `onset`. Returns the sample at which a fault was declared (the
    controller's rule) and γ̂ per sample. Shared by the detector benchmark and its tests."""
    rng = np.random.default_rng(seed)

    def measure(q: Pose2) -> Pose2:
        if not noise:
            return q
        n = rng.normal(0.0, [SIGMA_POS_M, SIGMA_POS_M, SIGMA_THETA_RAD])
        return Pose2(q.x + n[0], q.y + n[1], q.theta + n[2])

    q = Pose2(0.0, 0.0, 0.0)
    prev = measure(q)
    declared: int | None = None
    gammas: dict[int, float] = {}
    for k in range(ticks):
        w = 2.0 * math.sin(0.3 * k * DT)
        q = arc_step(q, (1.0 - (gamma if k >= onset else 0.0)) * v, w, DT)
        cur = measure(q)
        r = residual(prev, cur, v, w, DT)
        prev = cur
        est.add(r.chord_m, r.along_m, r.lateral_m)
        if declared is None and est.evidence_held(CFG.detect_ticks):
            declared = k
            est.restart(est.locate_onset())
        gammas[k] = est.gamma
    return declared, gammas


def _run(v: float, gamma: float, onset: int, ticks: int, noise: bool, seed: int):  # type: ignore[no-untyped-def]
    est = make_estimator(CFG)
    declared, gammas = drive_slalom(est, ticks, v, gamma=gamma, onset=onset, noise=noise, seed=seed)
    return declared, gammas.get(onset + 49, math.nan)


def detector(seeds: int = 100) -> None:
    for noise in (False, True):
        for v in (0.2, 1.0):
            for gamma in (0.1, 0.2, 0.5):
                lat, err = [], []
                n = seeds if noise else 1
                for seed in range(n):
                    declared, at50 = _run(v, gamma, 200, 260, noise, seed)
                    if declared is not None and declared >= 200:
                        lat.append(declared - 200 + 1)
                    err.append(abs(at50 - gamma))
                print(
                    f"{'noisy' if noise else 'clean'} v={v} γ={gamma}: latency (faulty samples) "
                    f"median {statistics.median(lat) if lat else 'none'} max "
                    f"{max(lat) if lat else '-'}; |γ̂−γ| after 50: mean {np.mean(err):.4f} "
                    f"max {np.max(err):.4f} ({n} runs, {n - len(lat)} undetected/early)"
                )
    for noise in (False, True):
        alarms = 0
        runs = 0
        for v in (0.1, 0.2, 0.5, 1.0):
            for seed in range(5 if noise else 1):
                declared, _ = _run(v, 0.0, 10**9, 10_000, noise, 1000 + seed)
                alarms += declared is not None
                runs += 1
        print(
            f"{'noisy' if noise else 'clean'}: false alarms {alarms} in {runs} runs of 10 000 ticks"
        )


if __name__ == "__main__":
    if "--detector" in sys.argv:
        detector()
    else:
        step_time()
