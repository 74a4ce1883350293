"""Absolute deadlines with a fake clock: sleep to the deadline, count late starts, never spin."""

from __future__ import annotations

import pytest

from plant.pacing import SLICE_S, Deadlines

pytestmark = pytest.mark.timeout(30)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s + 0.0001  # the OS wakes us a little late


def test_sleeps_until_the_absolute_deadline() -> None:
    clock = FakeClock()
    d = Deadlines(0.01, 0.001, clock, clock.sleep)
    clock.now += 0.003  # the step took 3 ms
    assert d.wait(1, lambda: False) is False
    assert clock.sleeps == [pytest.approx(0.007)]
    assert clock.now == pytest.approx(100.0101)


def test_a_tick_started_after_its_deadline_is_late_and_not_slept() -> None:
    clock = FakeClock()
    d = Deadlines(0.01, 0.001, clock, clock.sleep)
    clock.now += 0.025  # overran two deadlines
    assert d.wait(1, lambda: False) is True
    assert d.wait(2, lambda: False) is True
    assert d.wait(3, lambda: False) is False  # caught up: tick 3 is due at +0.03
    assert len(clock.sleeps) == 1


def test_long_waits_are_sliced_so_a_stop_is_seen() -> None:
    clock = FakeClock()
    d = Deadlines(1.0, 0.1, clock, clock.sleep)
    stops = iter([False, False, True])
    d.wait(1, lambda: next(stops))
    assert clock.sleeps == [SLICE_S, SLICE_S]
