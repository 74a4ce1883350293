"""Where each robot should be: the formation's references (re-referenced around FAILED robots),
the goal holder's route, and every robot's desired pose this tick.

A follower's desired pose is its reference's *frame* composed with its offset; a reference's
frame is its measured position with the heading it is meant to have (its own desired heading),
not the one it has: a follower turns by tens of degrees to remove a few centimetres of lateral
error, and in its measured frame a child 1.4 m away would be thrown by metres. The goal
holder's frame is its measured pose, and its desired pose is the route's current goal.
This module knows nothing of modes, gains or messages other than `Waypoint`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from controller.core.formation import Formation
from controller.core.kinematics import Pose2, compose
from controller.core.reference import Reference
from controller.core.route import Route
from controller.core.statics import hypot
from protocol.messages import Waypoint

PoseOf = Callable[[str], Pose2 | None]


class Placement:
    """The formation's references and route, and the desired poses derived from them."""

    __slots__ = (
        "formation",
        "_route",
        "_failed",
        "_refs",
        "_holder",
        "_order",
        "_memo",
        "_finals",
        "_finals_to",
        "_pose_of",
        "reach_m",
    )

    def __init__(
        self, *, formation: Formation, waypoint_tol_m: float, initial_goal: Waypoint | None
    ) -> None:
        self.formation = formation
        self._route = Route(waypoint_tol_m, initial_goal)
        self._failed: frozenset[str] = frozenset()
        self._refs: dict[str, Reference] = formation.references(self._failed)
        self._holder = _holder_of(self._refs)
        self._order = _reference_order(self._refs)
        self._memo: dict[str, Pose2 | None] = {}
        self._finals: dict[str, Pose2 | None] = {}
        self._finals_to: Waypoint | None = None  # the last waypoint `_finals` were made for
        self._pose_of: PoseOf = lambda _rid: None
        # The farthest any place is from the root's: how fast a turn of the root moves it.
        places = formation.placements().values()
        self.reach_m = max((hypot(p.x, p.y) for p in places), default=0.0)

    @property
    def route_start(self) -> tuple[float, float] | None:
        """Where the holder's current leg began (None before the route was first advanced)."""
        return self._route.start

    @property
    def route(self) -> tuple[Waypoint, ...]:
        """The goal holder's remaining waypoints (the first is the current goal)."""
        return self._route.waypoints

    @property
    def order(self) -> tuple[str, ...]:
        """The robots with a reference, each after the robot it references."""
        return self._order

    @property
    def anyone_left(self) -> bool:
        """Some robot can still take the goal (not every robot has FAILED)."""
        return bool(self._refs)

    def ref(self, rid: str) -> Reference | None:
        return self._refs.get(rid)

    def holder(self) -> str | None:
        """The robot that drives to the goal itself (None when every robot has FAILED)."""
        return self._holder

    def is_holder(self, rid: str) -> bool:
        ref = self._refs.get(rid)
        return ref is not None and ref.ref is None

    def replace_route(self, waypoints: Sequence[Waypoint]) -> None:
        self._route.replace(waypoints)
        self._finals.clear()

    def set_failed(self, failed: Iterable[str]) -> list[str]:
        """Re-reference around the FAILED robots; the robots whose reference changed."""
        frozen = frozenset(failed)
        if frozen == self._failed:
            return []
        old = self._refs
        self._failed = frozen
        self._refs = self.formation.references(frozen)
        self._holder = _holder_of(self._refs)
        self._order = _reference_order(self._refs)
        self._finals.clear()
        return [rid for rid, ref in self._refs.items() if old.get(rid) != ref]

    def advance_route(self, pose_of: PoseOf, pass_by: bool = False) -> bool:
        """Advance the route when its holder has reached (or, `pass_by`, passed) the current
        waypoint; True if it did."""
        holder = self.holder()
        return holder is not None and self._route.advance(pose_of(holder), pass_by)

    def begin_tick(self, pose_of: PoseOf) -> None:
        """Desired poses are computed afresh each tick from these measured poses, each robot's
        after its reference's (so a chain of any depth costs no recursion)."""
        self._memo.clear()
        self._pose_of = pose_of
        for rid in self._order:
            self.desired(rid)

    def desired(self, rid: str) -> Pose2 | None:
        """`rid`'s desired pose this tick (None: no reference, or its reference has no pose).
        Memoised within a tick: a deep tree asks for each ancestor's desired pose again."""
        if rid in self._memo:
            return self._memo[rid]
        ref = self._refs.get(rid)
        desired: Pose2 | None
        if ref is None:
            desired = None
        elif ref.ref is None:
            desired = self._route.goal
        else:
            anchor = self._frame(ref.ref)
            desired = None if anchor is None else compose(anchor, ref.offset)
        self._memo[rid] = desired
        return desired

    def final(self, rid: str) -> Pose2 | None:
        """Where `rid` ends when the route is driven: the last waypoint, carried through the
        references' offsets (None without a route or a reference). What settling is measured
        to: a follower that keeps up with its moving place has not arrived. Memoised until the
        route's end or the references change (not per tick: the route advancing leaves its end
        where it is), and walked up the chain without recursion (a chain may be a thousand
        robots deep)."""
        last = self._route.last
        memo = self._finals
        if last is not self._finals_to:  # the route's end moved (a new route, or a hold set)
            memo.clear()
            self._finals_to = last
        path: list[str] = []
        cur = rid
        while cur not in memo:
            ref = self._refs.get(cur)
            if ref is None or last is None:
                memo[cur] = None
            elif ref.ref is None:
                memo[cur] = Pose2(last.x, last.y, last.theta)
            else:
                path.append(cur)
                cur = ref.ref
        for node in reversed(path):
            ref = self._refs[node]
            assert ref.ref is not None
            anchor = memo[ref.ref]
            memo[node] = None if anchor is None else compose(anchor, ref.offset)
        return memo[rid]

    def placed_in(self, rid: str) -> tuple[str, Pose2, Pose2] | None:
        """(reference robot, the frame `rid`'s place is in, the offset) this tick; None for the
        goal holder, and for a robot without a reference or whose reference has no pose."""
        ref = self._refs.get(rid)
        if ref is None or ref.ref is None:
            return None
        frame = self._frame(ref.ref)
        return None if frame is None else (ref.ref, frame, ref.offset)

    def _frame(self, rid: str) -> Pose2 | None:
        """The frame `rid`'s children are placed in (see the module docs)."""
        pose = self._pose_of(rid)
        ref = self._refs.get(rid)
        if pose is None or ref is None or ref.ref is None:
            return pose
        desired = self.desired(rid)
        return pose if desired is None else Pose2(pose.x, pose.y, desired.theta)


def _reference_order(refs: dict[str, Reference]) -> tuple[str, ...]:
    """The robots with a reference, each after the robot it references (linear)."""
    order: list[str] = []
    placed: set[str] = set()
    for rid in refs:
        path: list[str] = []
        cur: str | None = rid
        while cur is not None and cur not in placed and cur in refs:
            path.append(cur)
            placed.add(cur)
            cur = refs[cur].ref
        order.extend(reversed(path))
    return tuple(order)


def _holder_of(refs: dict[str, Reference]) -> str | None:
    """The robot that references no other (the goal holder), None when every robot FAILED."""
    return next((rid for rid, ref in refs.items() if ref.ref is None), None)
