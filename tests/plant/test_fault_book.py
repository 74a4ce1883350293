"""The fault book: ids, scheduling in plant time, clearing, refusals."""

from __future__ import annotations

import pytest

from plant.faults import MAX_FAULTS, FaultBook, FaultRefused
from plant.scene import DEFAULT_ROBOTS
from protocol.messages import FaultKind, FaultSpec

pytestmark = pytest.mark.timeout(30)


def loe(robot: str = "F1", **kw: float | None) -> FaultSpec:
    return FaultSpec(robot=robot, kind=FaultKind.LOE, gamma=0.5, **kw)  # type: ignore[arg-type]


@pytest.fixture
def book() -> FaultBook:
    return FaultBook(DEFAULT_ROBOTS, 0.01)


def test_ids_count_up_and_start_now_by_default(book: FaultBook) -> None:
    a = book.set(loe(), now_s=1.0)
    b = book.set(loe("F2"), now_s=1.0)
    assert (a.id, b.id) == (1, 2)
    assert a.start_t == 1.0 and a.end_t is None
    assert book.list() == (a, b)
    assert len(book) == 2


def test_at_after_and_duration_snap_to_control_steps(book: FaultBook) -> None:
    at = book.set(loe(at_s=2.5), now_s=1.0)
    assert at.start_t == pytest.approx(2.5)
    past = book.set(loe(at_s=0.5), now_s=1.0)
    assert past.start_t == pytest.approx(1.0)  # a past time means now
    after = book.set(loe(after_s=0.3, duration_s=0.2), now_s=1.0)
    assert after.start_t == pytest.approx(1.3) and after.end_t == pytest.approx(1.5)
    between = book.set(loe(at_s=2.0049), now_s=1.0)
    assert between.start_t == pytest.approx(2.01)  # the first step starting at or after it
    held = {h.id: h for h in book.held("F1")}
    assert (held[after.id].start_tick, held[after.id].end_tick) == (130, 150)
    assert held[after.id].active_at(130) and held[after.id].active_at(149)
    assert not held[after.id].active_at(129) and not held[after.id].active_at(150)


def test_expire_removes_ended_faults(book: FaultBook) -> None:
    f = book.set(loe(duration_s=0.05), now_s=0.0)
    keep = book.set(loe(), now_s=0.0)
    assert book.expire(4) == ()
    assert book.expire(5) == (f,)
    assert book.list() == (keep,)


def test_clear_all_one_robot_or_one_id(book: FaultBook) -> None:
    a, b, c = (book.set(loe(r), 0.0) for r in ("F1", "F2", "F1"))
    assert book.clear(fault_id=b.id) == (b,)
    assert book.clear(robot="F3") == ()
    assert book.clear(robot="F1") == (a, c)
    d = book.set(loe("L"), 0.0)
    assert d.id == 4  # ids are never reused within a session
    assert book.clear() == (d,)
    assert book.list() == ()


@pytest.mark.parametrize(
    ("call", "reason"),
    [
        (lambda b: b.set(loe("F9"), 0.0), "unknown robot 'F9' (known: L, F1, F2, F3, F4)"),
        (lambda b: b.clear(robot="F9"), "unknown robot 'F9' (known: L, F1, F2, F3, F4)"),
        (lambda b: b.clear(fault_id=7), "no fault with id 7 (held: 1)"),
        (lambda b: b.clear(robot="F2", fault_id=1), "fault 1 is on robot 'F1', not 'F2'"),
    ],
)
def test_refusals_say_why(book: FaultBook, call: object, reason: str) -> None:
    book.set(loe(), 0.0)
    with pytest.raises(FaultRefused) as info:
        call(book)  # type: ignore[operator]
    assert info.value.reason == reason
    assert len(book) == 1  # a refusal changes nothing


def test_the_book_is_bounded(book: FaultBook) -> None:
    for _ in range(MAX_FAULTS):
        book.set(loe(), 0.0)
    with pytest.raises(FaultRefused, match="already holds 256 faults"):
        book.set(loe(), 0.0)
