"""The plant side's publishers, declared with the QoS docs/PROTOCOL.md gives their keys, so that
the simulator and a robot driver (ftc-ros2, or one written against the protocol) cannot drift
apart: the lockstep barrier only works if `tick` has the states' priority and is never dropped.

This module knows nothing of what is published, nor of who publishes it.
"""

from __future__ import annotations

import zenoh

from protocol.keys import Keys
from protocol.query import ENCODING


def state_publisher(session: zenoh.Session, keys: Keys, robot: str) -> zenoh.Publisher:
    """`robot/{id}/state`: dropped under congestion (a newer one follows), real-time priority."""
    return session.declare_publisher(
        keys.state(robot),
        encoding=ENCODING,
        congestion_control=zenoh.CongestionControl.DROP,
        priority=zenoh.Priority.REAL_TIME,
    )


def tick_publisher(session: zenoh.Session, keys: Keys) -> zenoh.Publisher:
    """`plant/tick` (lockstep): the states' priority, so it reaches the controller after them;
    BLOCK, so the controller never waits for a barrier that congestion dropped."""
    return session.declare_publisher(
        keys.plant_tick,
        encoding=ENCODING,
        congestion_control=zenoh.CongestionControl.BLOCK,
        priority=zenoh.Priority.REAL_TIME,
    )


def plant_status_publisher(session: zenoh.Session, keys: Keys) -> zenoh.Publisher:
    """`plant/status`: dropped under congestion, default priority."""
    return session.declare_publisher(
        keys.plant_status, encoding=ENCODING, congestion_control=zenoh.CongestionControl.DROP
    )
