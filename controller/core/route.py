"""The goal holder's route: the waypoints still to visit, the first being the current goal.

A route advances when the holder comes within the waypoint tolerance of its current waypoint
(the last one is held, with its heading). With no goal set, the holder holds the first pose it
was seen at. This module knows nothing of modes, robots' names or messages other than
`Waypoint`.
"""

from __future__ import annotations

from collections.abc import Sequence

from controller.core.kinematics import Pose2
from controller.core.pursuit import passed
from controller.core.statics import hypot
from protocol.messages import Waypoint


class Route:
    """Mutable; owned by the Controller."""

    __slots__ = ("_tol", "_waypoints", "_from")

    def __init__(self, tolerance_m: float, initial: Waypoint | None = None) -> None:
        self._tol = tolerance_m
        self._waypoints: list[Waypoint] = [] if initial is None else [initial]
        # Where the current leg began (the last waypoint passed, or where the holder was when
        # the route was given): the start of the polyline the holder pursues.
        self._from: tuple[float, float] | None = None

    @property
    def start(self) -> tuple[float, float] | None:
        return self._from

    @property
    def waypoints(self) -> tuple[Waypoint, ...]:
        return tuple(self._waypoints)

    @property
    def last(self) -> Waypoint | None:
        """The final waypoint (None before any goal): where the route ends."""
        return self._waypoints[-1] if self._waypoints else None

    @property
    def goal(self) -> Pose2 | None:
        """The current waypoint as a desired pose; None before any goal or pose is known."""
        if not self._waypoints:
            return None
        w = self._waypoints[0]
        return Pose2(w.x, w.y, w.theta)

    def replace(self, waypoints: Sequence[Waypoint]) -> None:
        self._waypoints = list(waypoints)
        self._from = None

    def advance(self, holder_pose: Pose2 | None, pass_by: bool = False) -> bool:
        """Update for the holder's pose; True when the goal changed to the next waypoint: the
        holder came within the tolerance of it, or (`pass_by`: a holder that pursues the path
        and cuts corners) went past the perpendicular through it."""
        if holder_pose is None:
            return False
        if not self._waypoints:  # no goal yet: hold where the holder is
            self._waypoints = [Waypoint(holder_pose.x, holder_pose.y, holder_pose.theta)]
            return False
        if self._from is None:
            self._from = (holder_pose.x, holder_pose.y)
        if len(self._waypoints) > 1:
            w = self._waypoints[0]
            near = hypot(w.x - holder_pose.x, w.y - holder_pose.y) < self._tol
            here = (holder_pose.x, holder_pose.y)
            if near or (pass_by and passed(here, self._from, w, self._waypoints[1])):
                del self._waypoints[0]
                self._from = (w.x, w.y)
                return True
        return False
