"""Where a robot's desired pose comes from right now: the record the formation's references
are made of (controller.core.formation) and the placement reads every tick.

It lives apart from the formation, which is Python (it validates what users write), so that
the compiled core builds and reads it in C: the placement and the steering read a reference's
two fields a few dozen times a tick, each a Python attribute lookup (~120 instructions) while
the class was the formation's.

This module knows nothing but poses.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.core.kinematics import Pose2


@dataclass(frozen=True, slots=True)
class Reference:
    """Where a robot's desired pose comes from right now.

    `ref` None: the robot holds the goal (drives to the leader's waypoint); otherwise its desired
    pose is compose(pose of `ref`, `offset`).
    """

    ref: str | None
    offset: Pose2
