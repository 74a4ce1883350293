"""The fault queryable's logic without Zenoh: exactly one reply for anything that arrives."""

from __future__ import annotations

import msgpack
import pytest

from plant.fault_service import answer
from plant.faults import FaultBook
from plant.scene import DEFAULT_ROBOTS
from protocol import RejectReason, encode, to_wire
from protocol.messages import FaultKind, FaultOp, FaultRequest, FaultSpec

pytestmark = pytest.mark.timeout(30)

LIST = to_wire(FaultRequest(FaultOp.LIST))


def test_set_list_clear_and_refusals() -> None:
    book = FaultBook(DEFAULT_ROBOTS, 0.01)
    spec = FaultSpec(robot="F4", kind=FaultKind.LOE, gamma=0.5)
    got = answer(encode(FaultRequest(FaultOp.SET, spec=spec)), book, 1.0)
    assert got.rejected is None and got.reply.ok and got.reply.t == 1.0
    assert got.reply.fault is not None and got.reply.fault.id == 1
    listed = answer(encode(FaultRequest(FaultOp.LIST)), book, 1.5).reply
    assert listed.ok and listed.faults == (got.reply.fault,)
    refused = answer(
        encode(FaultRequest(FaultOp.SET, spec=FaultSpec(robot="F9", kind=FaultKind.STUCK))),
        book,
        1.5,
    )
    assert refused.rejected is None  # answered, not a bad message
    assert not refused.reply.ok
    assert refused.reply.reason == "unknown robot 'F9' (known: L, F1, F2, F3, F4)"
    cleared = answer(encode(FaultRequest(FaultOp.CLEAR, robot="F4")), book, 2.0).reply
    assert cleared.ok and cleared.faults == (got.reply.fault,)


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", RejectReason.NOT_MSGPACK),
        (b"\xc1", RejectReason.NOT_MSGPACK),
        (msgpack.packb({**LIST, "v": 9}), RejectReason.WRONG_VERSION),
        (msgpack.packb({**LIST, "op": "explode"}), RejectReason.OUT_OF_RANGE),
        (encode(FaultRequest(FaultOp.LIST)).replace(b"fault_request", b"fault_reply\x00\x00"),
         None),
    ],
)  # fmt: skip
def test_undecodable_requests_get_a_refusal_with_the_decoder_reason(
    payload: bytes, reason: RejectReason | None
) -> None:
    got = answer(payload, FaultBook(DEFAULT_ROBOTS, 0.01), 0.0)
    assert not got.reply.ok and got.reply.reason.startswith("bad request: ")
    assert got.rejected is not None
    if reason is not None:
        assert got.rejected is reason
