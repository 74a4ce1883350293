"""HIL scenario 8: garbage on every key each program listens to; both keep running and count
exactly what was sent, by reason."""

from __future__ import annotations

import math
import time

import msgpack
import pytest
import zenoh

from protocol.codec import decode, encode, to_wire
from protocol.errors import RejectReason
from protocol.messages import Command, FaultReply, GoalReply, Mode, RobotState
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import all_in, start_pair, wait_status
from tests.netutil import wait_for

pytestmark = [pytest.mark.hil, pytest.mark.timeout(90)]
PAUSE_S = 0.03  # slower than one tick of either program: their rings never overflow


def _capture(session: zenoh.Session, key: str, kind: type[RobotState] | type[Command]):  # type: ignore[no-untyped-def]
    got: list[bytes] = []
    sub = session.declare_subscriber(key, lambda s: got.append(s.payload.to_bytes()))
    wait_for(lambda: got or None, 10.0, f"a sample on {key}")
    sub.undeclare()
    return decode(got[0], kind)


def _with(msg: RobotState | Command, **changes: object) -> bytes:
    wire = to_wire(msg)
    wire.update(changes)
    return msgpack.packb(wire, use_bin_type=True)  # type: ignore[no-any-return]


def _send(session: zenoh.Session, batch: dict[RejectReason, list[tuple[str, bytes]]]) -> None:
    for messages in batch.values():
        for key, payload in messages:
            session.put(key, payload)
            time.sleep(PAUSE_S)


def _query(session: zenoh.Session, key: str, reply: type[FaultReply] | type[GoalReply]) -> str:
    answers = list(session.get(key, payload=b"\xc1\xc1", timeout=3.0))
    assert answers and answers[0].ok is not None
    refused = decode(answers[0].ok.payload.to_bytes(), reply)
    assert not refused.ok
    return refused.reason


def test_garbage_on_every_key_is_dropped_and_counted(rig: Rig) -> None:
    start_pair(rig)
    z, keys = rig.observer.session, rig.keys
    state = _capture(z, keys.state("F1"), RobotState)
    command = _capture(z, keys.cmd("F2"), Command)
    nan_twist = {"v": math.nan, "w": 0.0}
    to_plant = {
        RejectReason.NOT_MSGPACK: [(keys.cmd("F1"), b"\xc1 definitely not msgpack")] * 3,
        RejectReason.WRONG_VERSION: [(keys.cmd("F1"), _with(command, v=7))] * 2,
        RejectReason.NON_FINITE: [(keys.cmd("F3"), _with(command, robot="F3", twist=nan_twist))]
        * 2,
        RejectReason.UNKNOWN_ROBOT: [(keys.cmd("F9"), _with(command, robot="F9"))] * 2,
        RejectReason.OLD_SEQ: [(keys.cmd("F2"), encode(command))] * 2,
    }
    nan_pose = {"x": math.nan, "y": 0.0, "theta": 0.0}
    to_controller = {
        RejectReason.NOT_MSGPACK: [(keys.state("F4"), b"\xc1\x00\xff")] * 4,
        RejectReason.WRONG_VERSION: [(keys.state("F1"), _with(state, v=2))] * 2,
        RejectReason.NON_FINITE: [(keys.state("F1"), _with(state, seq=10**9, pose=nan_pose))] * 3,
        RejectReason.UNKNOWN_ROBOT: [(keys.state("F9"), _with(state, robot="F9"))] * 2,
        RejectReason.OLD_SEQ: [(keys.state("F1"), encode(state))] * 3,
    }
    _send(z, to_plant)
    _send(z, to_controller)
    assert "not_msgpack" in _query(z, keys.plant_fault, FaultReply)
    assert "not_msgpack" in _query(z, keys.controller_goal, GoalReply)

    expected_plant = {reason: len(m) for reason, m in to_plant.items()}
    expected_plant[RejectReason.NOT_MSGPACK] += 1
    plant = wait_for(
        lambda: (
            s
            if (s := rig.observer.plant_status()) is not None
            and {r.reason: r.count for r in s.rejected} == expected_plant
            else None
        ),
        10.0,
        f"plant counters {expected_plant} (last: {rig.observer.plant_status()})",
    )
    expected_ctl = {reason: len(m) for reason, m in to_controller.items()}
    expected_ctl[RejectReason.NOT_MSGPACK] += 1
    ctl = wait_status(
        rig,
        lambda s: {r.reason: r.count for r in s.rejected} == expected_ctl,
        10.0,
        f"controller counters {expected_ctl}",
    )
    # Both still at work: the plant steps, the controller ticks, every robot healthy.
    later = wait_status(rig, lambda s: s.tick > ctl.tick + 50 and all_in(s, Mode.NOMINAL), 10.0)
    assert later.plant_session == plant.session
    wait_for(
        lambda: p if (p := rig.observer.plant_status()) and p.tick > plant.tick + 50 else None,
        10.0,
        "the plant still stepping",
    )
    assert_clean_exit(rig.stop_all(), rig.programs)
