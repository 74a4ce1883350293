"""The loop driver's deadline arithmetic, overrun skip-ahead and statistics, on a fake clock;
and the timer slack of the thread that sleeps to the deadlines."""

from __future__ import annotations

import sys
import threading

import numpy as np
import pytest

from controller.service.pacing import Pacer, SlackJob
from controller.service.stats import LoopStatistics
from ftccli.timerslack import PRECISE_NS, precise_sleeps, timer_slack_ns

MS = 1_000_000


class FakeClock:
    """Time moves only when the code under test sleeps, or when the test says so."""

    def __init__(self, start_ns: int = 10**12) -> None:
        self.t = start_ns
        self.sleeps: list[int] = []
        self.reads = 0

    def now_ns(self) -> int:
        self.reads += 1
        self.t += 1_000  # every read costs 1 µs, so spinning terminates
        return self.t

    def sleep_ns(self, duration_ns: int) -> None:
        self.sleeps.append(duration_ns)
        self.t += max(0, duration_ns)

    def work(self, duration_ns: int) -> None:
        self.t += duration_ns


def test_ticks_start_on_absolute_deadlines() -> None:
    clock = FakeClock()
    pacer = Pacer(10 * MS, clock, spin_ns=200_000)
    slots = []
    for _ in range(5):
        slot = pacer.wait()
        slots.append(slot)
        clock.work(3 * MS)
    assert [s.tick for s in slots] == [0, 1, 2, 3, 4]
    assert [s.deadline_ns - pacer.start_ns for s in slots] == [
        0,
        10 * MS,
        20 * MS,
        30 * MS,
        40 * MS,
    ]
    for s in slots[1:]:
        assert 0 <= s.lateness_ns <= 2_000  # spun to the deadline, within two clock reads
    # The sleep stops short of the deadline by the spin margin; the spin does the rest.
    assert all(d < 7 * MS for d in clock.sleeps)
    assert pacer.overruns == 0


def test_deadlines_do_not_drift_with_work_time() -> None:
    clock = FakeClock()
    pacer = Pacer(MS, clock)
    for work in [100_000, 900_000, 300_000] * 100:
        pacer.wait()
        clock.work(work)
    slot = pacer.wait()
    assert slot.tick == 300
    assert slot.deadline_ns == pacer.start_ns + 300 * MS


def test_late_tick_within_its_period_runs_at_once() -> None:
    clock = FakeClock()
    pacer = Pacer(10 * MS, clock)
    pacer.wait()
    clock.work(14 * MS)  # overshoots deadline 1 by 4 ms, but not deadline 2
    slot = pacer.wait()
    assert slot.tick == 1 and slot.skipped == 0
    assert 4 * MS <= slot.lateness_ns < 5 * MS
    assert pacer.overruns == 0


def test_overrun_skips_ahead_instead_of_bursting() -> None:
    clock = FakeClock()
    pacer = Pacer(10 * MS, clock)
    pacer.wait()
    clock.work(35 * MS)  # deadlines 1, 2 and 3 have all passed
    slot = pacer.wait()
    assert slot.skipped == 2  # ticks 1 and 2 skipped, tick 3 runs late by 5 ms
    assert slot.tick == 3
    assert slot.deadline_ns == pacer.start_ns + 30 * MS
    assert pacer.overruns == 2
    nxt = pacer.wait()
    assert nxt.tick == 4 and nxt.skipped == 0  # back on schedule, no catch-up burst


def test_period_must_be_positive() -> None:
    with pytest.raises(ValueError):
        Pacer(0, FakeClock())


def test_statistics_percentiles_and_overruns() -> None:
    stats = LoopStatistics(rate_hz=100.0, window=1000)
    for i in range(1000):
        stats.record(lateness_ns=(i % 100) * 1_000, compute_ns=50_000, skipped=0)
    stats.record(lateness_ns=-5_000_000, compute_ns=2_000_000, skipped=3)
    snap = stats.snapshot()
    assert snap.ticks == 1001 and snap.overruns == 3
    assert snap.period_err_max_us == pytest.approx(5000.0)  # |early| counts like late
    assert 40 <= snap.period_err_p50_us <= 60
    assert snap.period_err_p99_us == pytest.approx(99.0, abs=1.0)
    assert snap.compute_p50_us == pytest.approx(50.0)
    assert snap.compute_max_us == pytest.approx(2000.0)


def test_statistics_empty_window_is_zero() -> None:
    snap = LoopStatistics(rate_hz=100.0).snapshot()
    assert snap.ticks == 0 and snap.compute_p99_us == 0.0


@pytest.mark.parametrize("n", [1, 2, 3, 7, 100, 999, 10_000])
def test_statistics_percentiles_are_numpy_s(n: int) -> None:
    stats = LoopStatistics(rate_hz=1000.0, window=10_000)
    rng = np.random.default_rng(n)
    late_ns = rng.integers(-100_000, 2_000_000, n)
    compute_ns = rng.integers(50_000, 3_000_000, n)
    for late, compute in zip(late_ns.tolist(), compute_ns.tolist(), strict=True):
        stats.record(late, compute)
    snap = stats.snapshot()
    period_us, compute_us = np.abs(late_ns) / 1e3, compute_ns / 1e3
    for got, x in (
        ((snap.period_err_p50_us, snap.period_err_p99_us, snap.period_err_max_us), period_us),
        ((snap.compute_p50_us, snap.compute_p99_us, snap.compute_max_us), compute_us),
    ):
        np.testing.assert_allclose(got, (*np.percentile(x, [50, 99]), x.max()), rtol=1e-12)


def test_a_slack_job_waits_for_slack_but_never_a_whole_period() -> None:
    job = SlackJob(100 * MS)
    assert job.due(0, slack_ns=0)  # never ran: at once
    job.ran(0, 300_000)  # it took 0.3 ms
    assert not job.due(50 * MS, slack_ns=900_000)  # not due yet
    assert not job.due(100 * MS, slack_ns=200_000)  # due, but the slack is shorter than a run
    assert job.due(100 * MS, slack_ns=400_000)
    assert job.due(200 * MS, slack_ns=0)  # a whole period overdue: whatever the slack
    assert job.due(100 * MS, slack_ns=None)  # no deadline to keep (lockstep)
    job.ran(150 * MS, 150 * MS + 100_000)
    # It remembers its longest recent run (0.3 ms), not only the last (0.1 ms).
    assert not job.due(250 * MS, slack_ns=200_000)
    assert job.due(250 * MS, slack_ns=350_000)


def test_a_slack_job_needs_a_period() -> None:
    with pytest.raises(ValueError):
        SlackJob(0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="timer slack is Linux's")
def test_precise_sleeps_sets_the_calling_thread_s_slack_and_its_later_threads_only() -> None:
    """1 ns for the thread that asks and the threads it starts afterwards; every other thread
    (this one, and so Zenoh's, started before the loop asks) keeps its own."""
    before = timer_slack_ns()
    seen: dict[str, object] = {}

    def loop() -> None:
        seen["own_before"] = timer_slack_ns()
        seen["set"] = precise_sleeps()
        seen["own"] = timer_slack_ns()
        helper = threading.Thread(target=lambda: seen.setdefault("helper", timer_slack_ns()))
        helper.start()
        helper.join(10.0)

    thread = threading.Thread(target=loop)
    thread.start()
    thread.join(10.0)
    assert seen == {"own_before": before, "set": True, "own": PRECISE_NS, "helper": PRECISE_NS}
    assert before is not None and before > PRECISE_NS  # Linux's default is 50 µs
    assert timer_slack_ns() == before
