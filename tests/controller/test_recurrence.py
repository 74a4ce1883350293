"""Recurrence (controller.core.recurrence): a fault that comes back soon after it cleared needs
a longer clean run to clear again, doubling per recurrence, up to a most."""

from __future__ import annotations

from controller.core.recurrence import Recurrence
from protocol.messages import FaultClass

WINDOW_S = 10.0


def test_a_first_fault_clears_after_the_usual_run() -> None:
    r = Recurrence()
    r.detected(4.0, WINDOW_S)
    assert r.count == 0 and r.clear_ticks(20, 400) == 20


def test_each_recurrence_within_the_window_doubles_the_run_up_to_the_most() -> None:
    r = Recurrence()
    r.detected(4.0, WINDOW_S)
    runs = []
    for k in range(6):
        r.cleared(5.0 + 2 * k, FaultClass.LOE)
        r.detected(6.0 + 2 * k, WINDOW_S)
        runs.append(r.clear_ticks(20, 400))
    assert r.count == 6
    assert runs == [40, 80, 160, 320, 400, 400]


def test_a_fault_long_after_the_last_clear_starts_the_count_afresh() -> None:
    r = Recurrence()
    r.detected(4.0, WINDOW_S)
    r.cleared(5.0, FaultClass.LOE)
    r.detected(6.0, WINDOW_S)
    assert r.count == 1
    r.cleared(7.0, FaultClass.LOE)
    r.detected(7.0 + WINDOW_S + 0.01, WINDOW_S)
    assert r.count == 0 and r.clear_ticks(20, 400) == 20


def test_many_recurrences_never_overflow_the_run() -> None:
    r = Recurrence()
    for k in range(200):
        r.cleared(float(k), FaultClass.LOE)
        r.detected(k + 0.5, WINDOW_S)
    assert r.clear_ticks(20, 400) == 400


def test_a_fault_of_another_class_is_another_fault() -> None:
    r = Recurrence()
    r.cleared(5.0, FaultClass.WHEEL_LEFT)
    r.detected(6.0, WINDOW_S)
    assert r.count == 1  # not told apart yet: the longer run holds meanwhile
    r.named(FaultClass.UNKNOWN)
    assert r.count == 1
    r.named(FaultClass.LOE)
    assert r.count == 0 and r.clear_ticks(20, 400) == 20


def test_the_same_class_again_is_a_recurrence() -> None:
    r = Recurrence()
    r.cleared(5.0, FaultClass.LOE)
    r.detected(6.0, WINDOW_S)
    r.named(FaultClass.LOE)
    assert r.count == 1
