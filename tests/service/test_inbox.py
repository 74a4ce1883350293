"""The controller's state inbox on real Zenoh sessions: every state reaches the core once."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import zenoh

from controller.service.inbox import StateInbox
from protocol import encode
from protocol.errors import RejectReason
from protocol.messages import Pose, RobotState, Twist
from protocol.receive import RejectCounters
from protocol.session import Role, ZenohSettings, open_session
from tests.netutil import endpoint, free_port, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(30)]
SESSION = 2**63 + 5


def _state(robot: str, seq: int) -> RobotState:
    return RobotState(
        robot, SESSION, seq, seq, seq * 0.01, Pose(0.0, 0.0, 0.0), Twist(0.0, 0.0), -1, 0
    )


@pytest.fixture
def wire() -> Iterator[tuple[zenoh.Session, StateInbox, ZenohSettings]]:
    ep = endpoint(free_port())
    listener = ZenohSettings(listen=(ep,))
    with (
        open_session(listener, Role.LISTENER) as plant,
        open_session(ZenohSettings(connect=(ep,)), Role.CONNECTOR) as controller,
    ):
        inbox = StateInbox(controller, listener.keys, ("L", "F1"), RejectCounters())
        yield plant, inbox, listener


def test_states_that_arrive_within_one_tick_all_reach_the_core_oldest_first(
    wire: tuple[zenoh.Session, StateInbox, ZenohSettings],
) -> None:
    """Two states of a robot between two ticks are two residual samples: neither is dropped.
    A tick with nothing new hands the newest again (the core ignores repeats)."""
    plant, inbox, settings = wire
    pub = plant.declare_publisher(settings.keys.state("F1"))
    wait_for(lambda: (pub.put(encode(_state("F1", 0))), inbox.drain())[1] or None, 10.0, "F1")
    for seq in (1, 2, 3):
        pub.put(encode(_state("F1", seq)))
    # Collecting is what a tick does first; the states may come in over several collects.
    wait_for(lambda: inbox.collect().get("F1") == 3 or None, 10.0, "states 1-3")
    assert [s.seq for s in inbox.take()] == [1, 2, 3]
    assert [s.seq for s in inbox.drain()] == [3]


def test_a_state_on_another_robot_s_key_is_refused_and_counted(
    wire: tuple[zenoh.Session, StateInbox, ZenohSettings],
) -> None:
    """A state's robot must be the one its key names: F1's state on L's key never reaches the
    core, and is counted out of range; on its own key it is taken."""
    plant, inbox, settings = wire
    counters: RejectCounters = inbox._counters
    wrong = plant.declare_publisher(settings.keys.state("L"))
    right = plant.declare_publisher(settings.keys.state("F1"))

    def refused() -> int:
        counts = {r.reason: r.count for r in counters.snapshot()}
        return counts.get(RejectReason.OUT_OF_RANGE, 0)

    def put_and_collect(pub: zenoh.Publisher, seq: int) -> dict[str, int]:
        pub.put(encode(_state("F1", seq)))
        return inbox.collect()

    wait_for(lambda: put_and_collect(wrong, 0) and None or refused() or None, 10.0, "refused")
    assert "F1" not in inbox.collect()
    wait_for(lambda: put_and_collect(right, 1).get("F1") == 1 or None, 10.0, "F1's own key")
