"""The goal holder's path along its route: pure pursuit of a point a lookahead ahead on the
polyline of waypoints, at a speed the whole formation can follow.

With the paper's point law the leader drives to each waypoint, stops turning on the spot at
every corner, and the V swings round it: a follower 2.8 m away would need several m/s to keep its
place. Pure pursuit (Coulter 1992) drives a smooth curve instead, κ = 2·sin α / d to the pursued
point (α its bearing, d its distance), and the speed is chosen so that the farthest place of the
formation moves no faster than `margin` of the robots' top speed in the turn:

    v ≤ margin · v_max / (1 + |κ| · r_max),     ω = v · κ

(a place at distance r from the leader moves at v + ω·r in a turn). Once the last waypoint is
the only one left and within the lookahead, the point law brings the leader to rest on it. This
module knows nothing of robots' names, modes or messages other than `Waypoint`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from controller.core.kinematics import Pose2, wrap
from controller.core.statics import atan2, hypot
from protocol.messages import Waypoint


def pursued_point(
    position: tuple[float, float],
    start: tuple[float, float],
    waypoints: Sequence[Waypoint],
    lookahead_m: float,
) -> tuple[tuple[float, float], float]:
    """The point `lookahead_m` ahead along the polyline start → waypoints, from the projection
    of `position` on its first segment, and the path length left beyond that point (0 when
    the pursued point is the last waypoint)."""
    pts = [start, *((w.x, w.y) for w in waypoints)]
    ax, ay = pts[0]
    bx, by = pts[1]
    sx, sy = bx - ax, by - ay
    seg2 = sx * sx + sy * sy
    s = 0.0 if seg2 <= 0.0 else ((position[0] - ax) * sx + (position[1] - ay) * sy) / seg2
    s = min(max(s, 0.0), 1.0)
    px, py = ax + s * sx, ay + s * sy
    left = lookahead_m
    for i in range(1, len(pts)):
        qx, qy = pts[i]
        d = hypot(qx - px, qy - py)
        if d >= left:
            f = left / d
            rest = (
                d
                - left
                + sum(
                    hypot(pts[j + 1][0] - pts[j][0], pts[j + 1][1] - pts[j][1])
                    for j in range(i, len(pts) - 1)
                )
            )
            return (px + f * (qx - px), py + f * (qy - py)), rest
        left -= d
        px, py = qx, qy
    return pts[-1], 0.0


def _to_segment(p: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    sx, sy = b[0] - a[0], b[1] - a[1]
    seg2 = sx * sx + sy * sy
    s = 0.0 if seg2 <= 0.0 else ((p[0] - a[0]) * sx + (p[1] - a[1]) * sy) / seg2
    s = min(max(s, 0.0), 1.0)
    return hypot(p[0] - a[0] - s * sx, p[1] - a[1] - s * sy)


def passed(
    position: tuple[float, float],
    start: tuple[float, float],
    goal: Waypoint,
    after: Waypoint | None = None,
) -> bool:
    """The waypoint `goal` (end of the leg from `start`) is passed: `position` is beyond the
    perpendicular through it, or (a pursuit that cuts the corner) nearer the next leg, to
    `after`, than to this one."""
    sx, sy = goal.x - start[0], goal.y - start[1]
    if (position[0] - goal.x) * sx + (position[1] - goal.y) * sy >= 0.0:
        return True
    if after is None:
        return False
    here = _to_segment(position, start, (goal.x, goal.y))
    return _to_segment(position, (goal.x, goal.y), (after.x, after.y)) < here


def pursue(
    pose: Pose2,
    target: tuple[float, float],
    v_cap_mps: float,
    v_max_mps: float,
    reach_m: float,
    margin: float,
    turn_gain: float,
) -> tuple[float, float]:
    """(v, ω) toward the pursued point: a turn on the spot (ω = turn_gain·α, no faster than the
    farthest place can follow: |ω|·r_max ≤ margin·v_max) while it is behind the robot, else
    the pure-pursuit arc at the formation's feasible speed."""
    dx, dy = target[0] - pose.x, target[1] - pose.y
    d = hypot(dx, dy)
    if d <= 1e-9:
        return 0.0, 0.0
    alpha = wrap(atan2(dy, dx) - pose.theta)
    if abs(alpha) > math.pi / 2:
        w_max = margin * v_max_mps / reach_m if reach_m > 0.0 else math.inf
        return 0.0, max(-w_max, min(w_max, turn_gain * alpha))
    kappa = 2.0 * math.sin(alpha) / d
    v = v_cap_mps
    if reach_m > 0.0:  # a robot alone has no place to keep
        v = min(v, margin * v_max_mps / (1.0 + abs(kappa) * reach_m))
    return v, v * kappa
