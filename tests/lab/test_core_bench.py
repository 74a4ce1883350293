"""The core benchmark's closed loop (lab.core_bench) gives its inputs for replay: what
`bench.instructions` counts is the steps the loop took, replayed into a fresh controller."""

from __future__ import annotations

import gc
import time

import pytest

from bench.scale import FAULTY, FAULTY_GAMMA, tree
from controller.core.api import TickInput, TickOutput
from lab import core_bench
from lab.core_bench import DT, WARMUP_TICKS, make_controller, step_samples
from protocol.messages import Mode

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize(
    "losses", [{}, dict.fromkeys(FAULTY, FAULTY_GAMMA)], ids=["nominal", "faulty"]
)
def test_the_recorded_inputs_replay_to_the_loops_outputs(losses: dict[str, float]) -> None:
    inputs: list[TickInput] = []
    outputs: list[TickOutput] = []
    ticks = WARMUP_TICKS + 60
    samples = step_samples(tree(5), ticks, losses=losses, inputs=inputs, outputs=outputs)
    assert len(inputs) == ticks and len(outputs) == len(samples) == ticks - WARMUP_TICKS
    ctl = make_controller(tree(5))
    replayed = [ctl.step(inp) for inp in inputs][WARMUP_TICKS:]
    assert replayed == outputs
    if losses:  # the faulty case reaches the fault modes within the ticks measured
        modes = {r.robot: r.mode for r in outputs[-1].robots}
        assert all(modes[rid] is not Mode.NOMINAL for rid in FAULTY), modes


def test_the_steps_run_under_the_services_collector_policy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """As `ftc-controller run` ticks: the collector frozen and off during every step, young
    collections only between steps, and automatic collection back on afterwards."""
    seen: list[bool] = []
    slacks: list[int] = []

    class Recording(core_bench.GcPolicy):
        def collect_in_slack(self, slack_ns: int) -> None:
            seen.append(gc.isenabled())
            slacks.append(slack_ns)
            super().collect_in_slack(slack_ns)

    monkeypatch.setattr(core_bench, "GcPolicy", Recording)
    ticks = WARMUP_TICKS + 5
    samples = step_samples(tree(5), ticks)
    assert seen == [False] * ticks  # automatic collection was off around every step
    # The slack handed over is what a 100 Hz tick leaves after the step just timed (negative
    # for a step preempted past the period, on a loaded machine: then nothing is collected).
    assert all(s < round(DT * 1e9) for s in slacks)
    gone = [DT * 1e9 - s for s in slacks[WARMUP_TICKS:]]
    assert all(abs(ns - us * 1e3) <= 1.0 for ns, us in zip(gone, samples, strict=True))
    assert gc.isenabled()


def test_a_replay_keeps_each_ticks_fastest_under_the_same_policy(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """`replayed_best` times the recorded ticks again in fresh controllers: one time per tick
    after the warm-up, each the fastest of its replays, with the collector off around every
    step and back on afterwards."""
    inputs: list[TickInput] = []
    ticks = WARMUP_TICKS + 20
    step_samples(tree(5), ticks, inputs=inputs)
    seen: list[bool] = []
    times: list[int] = []

    class Recording(core_bench.GcPolicy):
        def collect_in_slack(self, slack_ns: int) -> None:
            seen.append(gc.isenabled())
            times.append(round(DT * 1e9) - slack_ns)
            super().collect_in_slack(slack_ns)

    monkeypatch.setattr(core_bench, "GcPolicy", Recording)
    best = core_bench.replayed_best(tree(5), inputs, repeats=3)
    assert len(best) == ticks - WARMUP_TICKS and all(us > 0.0 for us in best)
    assert seen == [False] * (3 * ticks)
    # Each tick's figure is the smallest of its three replays' step times.
    per_replay = [times[r * ticks : (r + 1) * ticks][WARMUP_TICKS:] for r in range(3)]
    fastest = [min(ns) / 1e3 for ns in zip(*per_replay, strict=True)]
    assert all(abs(b - f) <= 1e-3 for b, f in zip(best, fastest, strict=True))
    assert gc.isenabled()


def test_an_idle_spun_holds_the_cpu_and_changes_nothing_of_the_loop() -> None:
    """`bench.scale`'s `spun` rows: the idle time between steps spent on this CPU (its thread
    runs the whole time), not asleep; the loop's steps and outputs are the same either way."""
    wall_s = 0.05
    for spin in (True, False):
        before = time.thread_time()
        core_bench.idle(wall_s, spin)
        cpu_s = time.thread_time() - before
        # A spinning thread runs unless preempted (a loaded CPU still gives it a share); a
        # sleeping one hardly runs at all.
        assert (cpu_s >= 0.2 * wall_s) if spin else (cpu_s < 0.2 * wall_s), (spin, cpu_s)
    ticks = WARMUP_TICKS + 3
    runs: list[list[TickOutput]] = [[], []]
    for spin, outputs in zip((False, True), runs, strict=True):
        step_samples(tree(5), ticks, pause_s=0.0005, spin=spin, outputs=outputs)
    assert runs[0] == runs[1] and len(runs[0]) == ticks - WARMUP_TICKS
