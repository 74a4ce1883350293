"""The adapter's node on real Zenoh sessions (in this process, loopback, free ports): bad input
from the ROS side counted by reason and never fatal, refused faults with their reason,
`alive/plant` held while robots are heard, zeros to a robot gone silent."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import replace

import pytest
import zenoh
import zenoh.ext as ze

from protocol import encode
from protocol.codec import decode
from protocol.messages import (
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    RobotState,
    TickDone,
    WheelSide,
)
from protocol.session import Role, ZenohSettings, open_session
from ros2.bridge import Drop
from ros2.node import Ros2Node, Ros2Options
from ros2.robots import parse_robots
from tests.netutil import endpoint, free_port, wait_for
from tests.ros2 import msgdefs

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(60)]
ODOM = (
    "nav_msgs::msg::dds_::Odometry_/"
    "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
)
ROBOTS = parse_robots(
    {
        "robot": [
            {"id": "L", "namespace": "/tb1"},
            {"id": "F1", "namespace": "/tb2", "track_m": 0.3},
        ]
    }
)
encode_odom = msgdefs.encoder("nav_msgs/msg/Odometry")


class Harness:
    """A node running in a thread, and a peer session playing robots and tools."""

    def __init__(self, options: Ros2Options) -> None:
        ep = endpoint(free_port())
        self.node_session = open_session(ZenohSettings(listen=(ep,), fleet="t"), Role.LISTENER)
        self.peer = open_session(ZenohSettings(connect=(ep,), fleet="t"), Role.CONNECTOR)
        self.node = Ros2Node(self.node_session, ZenohSettings(fleet="t").keys, ROBOTS, options)
        self.keys = self.node.keys
        self._stop = threading.Event()
        self.states: list[RobotState] = []
        self.cmd_vel: list[bytes] = []
        self.peer.declare_subscriber(self.keys.all_states, self._on_state)
        self.peer.declare_subscriber("0/tb2/cmd_vel/**", lambda s: self.cmd_vel.append(b""))
        self.seq = 0
        # and the other way: the node's state publishers must see the peer's subscriber
        for robot in self.node._robots.values():
            wait_for(
                lambda pub=robot.state_pub: True if _matching(pub) else None, 10, "state subscriber"
            )
        self.thread = threading.Thread(target=self.node.run, args=(self._stop.is_set,))
        self.thread.start()

    def _on_state(self, sample: zenoh.Sample) -> None:
        self.states.append(decode(sample.payload.to_bytes(), RobotState))

    def odom(
        self,
        key: str,
        payload: bytes,
        attachment: bytes | None | str = "auto",
    ) -> None:
        if attachment == "auto":
            self.seq += 1
            attachment = ze.z_serialize(
                (ze.Int64(self.seq), ze.Int64(0), bytes(range(16)))
            ).to_bytes()
        self.peer.put(key, payload, attachment=attachment)

    def wait_matched(self, *keys: str) -> None:
        """Until the node's subscribers have reached the peer, a sample finds nobody and is
        lost: wait until a publisher on each key sees a subscriber."""
        for key in keys:
            pub = self.peer.declare_publisher(key)
            try:
                wait_for(
                    lambda pub=pub: True if _matching(pub) else None, 10, f"a subscriber of {key}"
                )
            finally:
                pub.undeclare()

    def close(self) -> None:
        self._stop.set()
        self.thread.join(10)
        self.node.close()
        self.peer.close()
        self.node_session.close()

    def ask(self, request: FaultRequest) -> FaultReply:
        # Until the node's queryable has reached the peer, a query finds nobody and ends at
        # once with no reply: ask again (a query that found the node has exactly one reply).
        def once() -> FaultReply | None:
            replies = list(self.peer.get(self.keys.plant_fault, payload=encode(request), timeout=5))
            if not replies or replies[0].ok is None:
                return None
            return decode(replies[0].ok.payload.to_bytes(), FaultReply)

        return wait_for(once, 10, "the node's fault queryable", every_s=0.05)


def _matching(publisher: zenoh.Publisher) -> bool:
    # zenoh 1.10 returns a MatchingStatus object (always truthy) where its stub says bool.
    status: object = publisher.matching_status
    return bool(getattr(status, "matching", status))


@pytest.fixture
def harness() -> Iterator[Harness]:
    # Rounds wait up to 1 s for a late robot, not half a period: two samples sent together
    # must land in one round even when this machine is loaded.
    h = Harness(Ros2Options(rate_hz=20.0, round_wait=20.0))
    try:
        yield h
    finally:
        h.close()


def good(k: int, yaw: float = 0.0) -> bytes:
    return encode_odom(msgdefs.odometry(1_000_000_000 + k * 50_000_000, 0.01 * k, 0, yaw, 0, 0))


def test_every_kind_of_bad_odometry_is_counted_and_good_ones_still_flow(harness: Harness) -> None:
    f1 = f"0/tb2/odom/{ODOM}"
    harness.wait_matched(f1, f"0/tb9/odom/{ODOM}")
    harness.odom(f1, good(0))
    wait_for(lambda: True if harness.states else None, 10, "a first state")
    bad_quaternion = msgdefs.odometry(1_060_000_000, 0, 0, 0, 0, 0)
    bad_quaternion["pose"]["pose"]["orientation"]["w"] = 0.5
    nan = msgdefs.odometry(1_070_000_000, math.nan, 0, 0, 0, 0)
    cases = [
        (f"0/tb9/odom/{ODOM}", good(1), "auto", Drop.UNKNOWN_ROBOT),
        ("0/tb2/odom/geometry_msgs::msg::dds_::Twist_/RIHS01_x", good(1), "auto", Drop.WRONG_TYPE),
        (f1.replace("RIHS01_3cc9", "RIHS01_0000"), good(1), "auto", Drop.WRONG_TYPE_HASH),
        (f1, good(1), None, Drop.MISSING_ATTACHMENT),
        (f1, good(1), b"sequence_number=1", Drop.BAD_ATTACHMENT),
        (f1, b"\x07\x07" + good(1)[2:], "auto", Drop.BAD_CDR),
        (f1, good(1)[:-10], "auto", Drop.WRONG_SIZE),
        (f1, encode_odom(bad_quaternion), "auto", Drop.BAD_QUATERNION),
        (f1, encode_odom(nan), "auto", Drop.NON_FINITE),
        (f1, good(0), "auto", Drop.STAMP_BACKWARDS),
    ]
    for key, payload, attachment, _ in cases:
        harness.odom(key, payload, attachment)
    harness.odom(f1, good(2))
    expected = {reason: 1 for *_, reason in cases}
    wait_for(
        lambda: True if dict(harness.node.drops) == expected else None,
        10,
        f"drops {expected}, have {dict(harness.node.drops)}",
    )
    wait_for(lambda: True if len(harness.states) == 2 else None, 10, "the good sample's state")
    assert [s.seq for s in harness.states] == [0, 1]
    assert harness.thread.is_alive()


def test_alive_plant_while_heard_and_zeros_to_a_silent_robot(harness: Harness) -> None:
    def alive() -> bool:
        replies = harness.peer.liveliness().get(harness.keys.alive_plant, timeout=1.0)
        return any(r.ok is not None for r in replies)

    assert not alive()  # nobody heard yet
    harness.wait_matched(f"0/tb2/odom/{ODOM}")
    harness.odom(f"0/tb2/odom/{ODOM}", good(0))
    wait_for(lambda: True if alive() else None, 10, "alive/plant declared")
    wait_for(lambda: True if harness.cmd_vel else None, 10, "the command answering the sample")
    sent = len(harness.cmd_vel)
    wait_for(lambda: None if alive() else True, 10, "alive/plant undeclared after silence")
    assert len(harness.cmd_vel) > sent  # zeros at the rate while F1 is silent


def test_fault_requests_are_answered_and_refused_with_reasons(harness: Harness) -> None:
    loe = harness.ask(FaultRequest(FaultOp.SET, spec=FaultSpec("F1", FaultKind.LOE, gamma=0.3)))
    assert loe.ok and loe.fault is not None and loe.fault.id == 1
    wheel = FaultSpec("L", FaultKind.WHEEL, gamma=0.3, side=WheelSide.LEFT)
    refused = harness.ask(FaultRequest(FaultOp.SET, spec=wheel))
    assert not refused.ok and "track_m" in refused.reason
    assert harness.ask(FaultRequest(FaultOp.SET, spec=replace(wheel, robot="F1"))).ok
    unknown = harness.ask(FaultRequest(FaultOp.SET, spec=FaultSpec("F9", FaultKind.LOE, gamma=0.1)))
    assert not unknown.ok and "unknown robot" in unknown.reason
    listed = harness.ask(FaultRequest(FaultOp.LIST))
    assert [f.spec.kind for f in listed.faults] == [FaultKind.LOE, FaultKind.WHEEL]


def test_fault_injection_can_be_switched_off() -> None:
    h = Harness(Ros2Options(rate_hz=20.0, faults=False))
    try:
        reply = h.ask(FaultRequest(FaultOp.SET, spec=FaultSpec("F1", FaultKind.LOE, gamma=0.3)))
        assert not reply.ok and "--no-faults" in reply.reason
        assert h.ask(FaultRequest(FaultOp.LIST)).ok
    finally:
        h.close()


def test_each_odometry_round_is_announced_for_a_lockstep_controller(harness: Harness) -> None:
    done: list[TickDone] = []
    harness.peer.declare_subscriber(
        harness.keys.plant_tick, lambda s: done.append(decode(s.payload.to_bytes(), TickDone))
    )
    l_key, f1_key = f"0/tb1/odom/{ODOM}", f"0/tb2/odom/{ODOM}"
    harness.wait_matched(l_key, f1_key)
    tick_pub = harness.node._tick_pub
    assert tick_pub is not None
    wait_for(lambda: True if _matching(tick_pub) else None, 10, "the TickDone subscriber")

    def states_of(k: int) -> dict[str, RobotState] | None:
        of_k = {s.robot: s for s in harness.states if s.seq == k}
        return of_k if len(of_k) == 2 else None

    for k in (0, 1):  # first both robots are heard, then a round can wait for both
        harness.odom(l_key, good(k))
        harness.odom(f1_key, good(k))
        states = wait_for(lambda k=k: states_of(k), 10, f"both states of sample {k}")
    tick = states["L"].tick
    rounds = wait_for(lambda: [d for d in done if d.tick == tick] or None, 10, "the round")
    # Each robot's first sample set its tick grid, so F1's samples may sit one tick off L's:
    # the round lists whichever states of this tick went out.
    assert set(rounds[0].robots) == {s.robot for s in harness.states if s.tick == tick}
    assert rounds[0].t == pytest.approx(states["L"].t)
    harness.odom(l_key, good(2))  # F1 late: the round goes out at its deadline without it
    late = wait_for(lambda: [d for d in done if d.tick == tick + 1] or None, 10, "round 2")
    assert "L" in late[0].robots
    assert set(late[0].robots) == {s.robot for s in harness.states if s.tick == tick + 1}
