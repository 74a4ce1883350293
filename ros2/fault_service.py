"""`plant/fault` on a real fleet: the simulated plant's answers, with the adapter's refusals.

Every kind of docs/PROTOCOL.md can be honoured on a ROS robot by transforming what the adapter
forwards (ros2.bridge): the actuator kinds (`loe`, `wheel`, `stuck`, `ramp`, `intermittent`)
the commands, the sensor and link kinds (`noise`, `bias`, `drop`) the odometry. Refused, with
the reason, are: any `set` while fault injection is off (`ftc-ros2 run --no-faults`), and a
`wheel` fault on a robot whose wheel separation (`track_m`) the robots file does not give.
Everything else (clear, list, the fault book's own refusals, a payload that does not decode)
is the plant's `plant.fault_service.answer`, so both plants reply alike.

This module does not know Zenoh: the node hands it the payload and sends what it returns.
"""

from __future__ import annotations

from collections.abc import Mapping

from plant.fault_service import Answer, answer
from plant.faults import FaultBook
from protocol import DecodeError, decode
from protocol.messages import FaultKind, FaultOp, FaultReply, FaultRequest

SUPPORTED_KINDS = frozenset(FaultKind)


def refusal(request: FaultRequest, enabled: bool, tracks: Mapping[str, float | None]) -> str | None:
    """Why the adapter will not carry out `request` although the fault book would, or None."""
    if request.op is not FaultOp.SET or request.spec is None:
        return None
    spec = request.spec
    if not enabled:
        return "fault injection is off on this fleet (ftc-ros2 run was started with --no-faults)"
    if spec.kind not in SUPPORTED_KINDS:
        return f"ftc-ros2 cannot inject {spec.kind.value} faults"
    if spec.kind is FaultKind.WHEEL and spec.robot in tracks and tracks[spec.robot] is None:
        return (
            f"a wheel fault needs robot {spec.robot!r}'s wheel separation: give track_m for it "
            "in the robots file"
        )
    return None


def answer_fault(
    payload: bytes,
    book: FaultBook,
    now_s: float,
    enabled: bool,
    tracks: Mapping[str, float | None],
) -> Answer:
    """Carry out one fault request at adapter time `now_s`. Never raises."""
    try:
        request = decode(payload, FaultRequest)
    except DecodeError:
        return answer(payload, book, now_s)  # the plant's reply and count for a bad request
    reason = refusal(request, enabled, tracks)
    if reason is not None:
        return Answer(FaultReply(False, reason, now_s), None)
    return answer(payload, book, now_s)
