"""Running least-squares sums over the points of one segment of consecutive residual samples,
and the records of the estimator's window: its samples, the current segment's points, and the
least of those points (`LeastPoints`, on a `fifo.Fifo`).

A segment of m samples has m + 1 points (Q, P): the running sums of |chord| and of the motion
missing, from the segment's start. The estimator pools segments (one intercept each); a segment
ends at any skipped tick. This module knows nothing but the sums and the points.

The records are classes, not tuples: compiled (controller.native), their numbers stay C doubles
and integers, where a tuple boxes each one into an object of its own (four to five objects a
sample, allocated and freed on every tick).
"""

from __future__ import annotations

from controller.core.fifo import Fifo


class Segment:
    """Running sums over the points (Q, P) of one segment inside the window.

    A segment of m samples in the window has m + 1 points: the running sums before its first
    sample in the window, then after each sample. Q = Σ|chord|, P = Σ(missing motion)."""

    __slots__ = (
        *("n", "sq", "sp", "sqq", "sqp", "spp", "q0", "p0", "q1", "p1", "samples"),
        *("cqq", "cqp", "cpp"),
    )

    def __init__(self, q: float = 0.0, p: float = 0.0) -> None:
        self.n = 1
        self.sq, self.sp = q, p
        self.sqq, self.sqp, self.spp = q * q, q * p, p * p
        self.q0, self.p0 = q, p  # first point
        self.q1, self.p1 = q, p  # last point
        self.samples = 0
        self._centre()

    def _centre(self) -> None:
        # The centred sums (cqq, cqp, cpp), kept as attributes: the estimator reads them before
        # and after every push and pop (its totals are their sum over the segments). Three
        # floats, not a tuple: the compiled core keeps them unboxed.
        n = self.n
        self.cqq = self.sqq - self.sq * self.sq / n
        self.cqp = self.sqp - self.sq * self.sp / n
        self.cpp = self.spp - self.sp * self.sp / n

    def push(self, d: float, y: float) -> None:
        q, p = self.q1 + d, self.p1 + y
        self.q1, self.p1 = q, p
        self.n += 1
        self.sq += q
        self.sp += p
        self.sqq += q * q
        self.sqp += q * p
        self.spp += p * p
        self.samples += 1
        self._centre()

    def pop(self, d: float, y: float) -> None:
        q, p = self.q0, self.p0
        self.n -= 1
        self.sq -= q
        self.sp -= p
        self.sqq -= q * q
        self.sqp -= q * p
        self.spp -= p * p
        self.q0, self.p0 = q + d, p + y
        self.samples -= 1
        self._centre()


class Sample:
    """One excited sample of the window: |chord| `d`, the motion missing `y`, the segment it
    belongs to and its index among the estimator's samples."""

    __slots__ = ("d", "y", "seg", "idx")

    def __init__(self, d: float, y: float, seg: int, idx: int) -> None:
        self.d = d
        self.y = y
        self.seg = seg
        self.idx = idx


class Point:
    """A point of the current segment: its running sums P (`cy`, the motion missing) and Q
    (`ca`, |chord|) before sample `idx`."""

    __slots__ = ("cy", "ca", "idx")

    def __init__(self, cy: float, ca: float, idx: int) -> None:
        self.cy = cy
        self.ca = ca
        self.idx = idx


class LeastPoints:
    """Points by increasing P, each newer than the one before: the least P of the points from
    a given index on is the first (a monotone queue, on a `fifo.Fifo`)."""

    __slots__ = ("_points",)

    def __init__(self) -> None:
        self._points: Fifo[Point] = Fifo()

    def clear(self) -> None:
        self._points.clear()

    def push(self, point: Point) -> None:
        """The newest point: every point whose P is not below its own can no longer be least."""
        points = self._points
        while points and points.last().cy >= point.cy:
            points.pop()
        points.append(point)

    def least(self, since_idx: int) -> Point | None:
        """The point of least P among those from index `since_idx` on (None: none); older
        points are gone for good."""
        points = self._points
        while points and points.first().idx < since_idx:
            points.popleft()
        return points.first() if points else None
