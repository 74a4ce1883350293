"""The estimator's monotone queue (segment.LeastPoints) against the least of every point."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.core.segment import LeastPoints, Point

# One event per draw: a point's P (its index is the next), a query reaching back this many
# points, or a clear (a new segment).
events = st.lists(
    st.one_of(
        st.tuples(st.just("push"), st.sampled_from([0.0, 1.0, -1.0, 0.5]) | st.floats(-5, 5)),
        st.tuples(st.just("least"), st.integers(0, 150)),
        st.tuples(st.just("clear"), st.just(0)),
    ),
    max_size=600,
)


@settings(max_examples=200, deadline=None)
@given(events)
def test_least_is_the_newest_of_the_least_points_since(script: list[tuple[str, float]]) -> None:
    """Long runs too: the points before the head are dropped from the list now and then."""
    queue = LeastPoints()
    pushed: list[Point] = []
    gone = 0  # points older than this index were asked past (or cleared): never least again
    for op, arg in script:
        if op == "push":
            point = Point(float(arg), 0.0, len(pushed))
            pushed.append(point)
            queue.push(point)
        elif op == "clear":
            queue.clear()
            gone = len(pushed)
        else:
            since = max(gone, len(pushed) - int(arg))
            gone = since
            alive = pushed[since:]
            want = min(alive, key=lambda p: (p.cy, -p.idx), default=None)
            got = queue.least(since)
            assert got is want


def test_a_long_segment_keeps_only_the_points_that_may_be_least() -> None:
    queue = LeastPoints()
    for i in range(10_000):
        queue.push(Point(float(i), 0.0, i))  # increasing P: every point stays a candidate
        least = queue.least(i - 10)
        assert least is not None and least.idx == max(0, i - 10)
    assert len(queue._points) == 11
