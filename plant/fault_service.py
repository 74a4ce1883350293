"""The plant's side of the `plant/fault` queryable: request bytes in, exactly one reply out.

Whatever arrives, `answer` returns a `FaultReply`: a request that does not decode is answered
`ok = false` with the decoder's reason (and that reason is returned for counting), a refused
request `ok = false` with the fault book's reason, anything else `ok = true` with the fault set,
the faults cleared or the faults held.

This module does not know Zenoh: the node hands it the payload and sends what it returns.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.faults import FaultBook, FaultRefused
from protocol import DecodeError, RejectReason, decode
from protocol.messages import FaultOp, FaultReply, FaultRequest
from protocol.messages._checks import TEXT_MAX_LEN


@dataclass(frozen=True, slots=True)
class Answer:
    reply: FaultReply
    rejected: RejectReason | None  # why the request was dropped as a bad message, if it was


def _text(reason: str) -> str:
    return reason if len(reason) <= TEXT_MAX_LEN else reason[: TEXT_MAX_LEN - 3] + "..."


def answer(payload: bytes, book: FaultBook, now_s: float) -> Answer:
    """Carry out one fault request against `book` at plant time `now_s`. Never raises."""
    try:
        request = decode(payload, FaultRequest)
    except DecodeError as exc:
        return Answer(FaultReply(False, _text(f"bad request: {exc}"), now_s), exc.reason)
    try:
        if request.op is FaultOp.SET:
            assert request.spec is not None  # FaultRequest guarantees it for set
            return Answer(FaultReply(True, "", now_s, fault=book.set(request.spec, now_s)), None)
        if request.op is FaultOp.CLEAR:
            cleared = book.clear(robot=request.robot, fault_id=request.fault_id)
            return Answer(FaultReply(True, "", now_s, faults=cleared), None)
        return Answer(FaultReply(True, "", now_s, faults=book.list()), None)
    except FaultRefused as exc:
        return Answer(FaultReply(False, _text(exc.reason), now_s), None)
