"""Round trips and the decoder's refusals, one rule at a time."""

from __future__ import annotations

import math
from typing import cast

import msgpack
import pytest
from hypothesis import given

from protocol import DecodeError, RejectReason, decode, decode_any, encode, to_wire
from protocol.codec import MAX_PAYLOAD_BYTES, STREAM_MAX_BYTES, max_bytes, plain
from protocol.messages import (
    MESSAGE_TYPES,
    Command,
    FaultKind,
    FaultRequest,
    FaultSpec,
    LossAxis,
    Message,
    Pose,
    RobotState,
    StateFlag,
    Twist,
)
from tests import strategies as s


def state(**overrides: object) -> dict[str, object]:
    msg = RobotState("F1", 7, 3, 3, 0.03, Pose(1.0, 2.0, 0.5), Twist(0.2, 0.1), 2, 1)
    wire = to_wire(msg)
    wire.update(overrides)
    return wire


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)  # type: ignore[no-any-return]


@given(s.messages)
def test_every_message_round_trips(msg: Message) -> None:
    assert decode_any(encode(msg)) == msg
    assert decode(encode(msg), type(msg)) == msg


def test_strategies_cover_every_type() -> None:
    assert {cls.TYPE for cls in MESSAGE_TYPES} == {
        "robot_state",
        "command",
        "robot_truth",
        "fault_request",
        "fault_reply",
        "goal_request",
        "goal_reply",
        "status",
        "event",
        "plant_status",
        "tick_done",
        "takeover_request",
        "takeover_reply",
    }


def test_wire_carries_version_and_type() -> None:
    raw = msgpack.unpackb(encode(Command("L", 1, 0, -1, Twist(0.1, 0.0))))
    assert raw["v"] == 1 and raw["type"] == "command"


@pytest.mark.parametrize(
    ("payload", "reason", "field"),
    [
        (b"\xc1", RejectReason.NOT_MSGPACK, ""),
        (pack([1, 2]), RejectReason.WRONG_TYPE, ""),
        (pack({"type": "command"}), RejectReason.MISSING_FIELD, "v"),
        (pack(state(v=2)), RejectReason.WRONG_VERSION, "v"),
        (pack(state(type="teleport")), RejectReason.UNKNOWN_TYPE, "type"),
        (pack({k: v for k, v in state().items() if k != "seq"}), RejectReason.MISSING_FIELD, "seq"),
        (pack(state(seq="3")), RejectReason.WRONG_TYPE, "seq"),
        (pack(state(seq=True)), RejectReason.WRONG_TYPE, "seq"),
        (pack(state(t=math.nan)), RejectReason.NON_FINITE, "t"),
        (pack(state(pose={"x": math.inf, "y": 0, "theta": 0})), RejectReason.NON_FINITE, "pose.x"),
        (pack(state(pose={"x": 0.0, "y": 0.0})), RejectReason.MISSING_FIELD, "pose.theta"),
        (pack(state(seq=-1)), RejectReason.OUT_OF_RANGE, "seq"),
        (pack(state(robot="a/b")), RejectReason.OUT_OF_RANGE, "robot"),
        (pack(state(twist={"v": 1e9, "w": 0.0})), RejectReason.OUT_OF_RANGE, "twist.v"),
        (b"\x00" * (MAX_PAYLOAD_BYTES + 1), RejectReason.OVERSIZE, ""),
    ],
)
def test_decoder_refusals_name_reason_and_field(
    payload: bytes, reason: RejectReason, field: str
) -> None:
    with pytest.raises(DecodeError) as info:
        decode(payload, RobotState)
    assert info.value.reason is reason
    assert info.value.field == field
    assert reason.value in str(info.value)


def test_unknown_robot_refused_only_when_caller_gives_the_set() -> None:
    payload = pack(state(robot="F9"))
    assert decode(payload, RobotState).robot == "F9"
    with pytest.raises(DecodeError) as info:
        decode(payload, RobotState, robots={"L", "F1"})
    assert info.value.reason is RejectReason.UNKNOWN_ROBOT


def test_unexpected_type_is_refused() -> None:
    with pytest.raises(DecodeError) as info:
        decode(encode(Command("L", 1, 0, -1, Twist(0.1, 0.0))), RobotState)
    assert info.value.reason is RejectReason.UNEXPECTED_TYPE


def test_unknown_keys_are_ignored_for_forward_compatibility() -> None:
    assert decode(pack(state(extra_field=[1, 2])), RobotState).seq == 3


def test_a_fault_spec_without_an_axis_is_a_translation_loss() -> None:
    spec = cast(dict[str, object], plain(FaultSpec(robot="F1", kind=FaultKind.LOE, gamma=0.5)))
    del spec["axis"]  # what a sender older than the field sends
    wire = {"v": 1, "type": "fault_request", "op": "set", "spec": spec}
    got = decode(pack(wire), FaultRequest)
    assert got.spec is not None and got.spec.axis is LossAxis.V


def test_integers_are_accepted_for_floats() -> None:
    assert decode(pack(state(t=1)), RobotState).t == 1.0


def test_enum_value_outside_its_set_is_out_of_range() -> None:
    spec = plain(FaultSpec(robot="F1", kind=FaultKind.LOE, gamma=0.5))
    wire = {
        "v": 1,
        "type": "fault_request",
        "op": "set",
        "spec": {**cast(dict[str, object], spec), "kind": "melt"},
    }
    with pytest.raises(DecodeError) as info:
        decode_any(pack(wire))
    assert info.value.reason is RejectReason.OUT_OF_RANGE
    assert info.value.field == "spec.kind"


def test_cross_field_rule_is_reported_from_the_wire() -> None:
    spec = plain(FaultSpec(robot="F1", kind=FaultKind.LOE, gamma=0.5))
    wire = {
        "v": 1,
        "type": "fault_request",
        "op": "set",
        "spec": {**cast(dict[str, object], spec), "gamma": 1.5},
    }
    with pytest.raises(DecodeError, match="gamma") as info:
        decode_any(pack(wire))
    assert info.value.reason is RejectReason.OUT_OF_RANGE


def test_reserved_flag_bits_are_ignored() -> None:
    msg = decode(pack(state(flags=0b101)), RobotState)
    assert msg.state_flags is StateFlag.CMD_TIMEOUT


def test_robot_streams_have_a_small_size_limit_checked_before_unpacking() -> None:
    padded = pack(state(pad="x" * (STREAM_MAX_BYTES + 100)))  # valid, with an unknown key
    assert decode_any(padded).TYPE == "robot_state"  # any type: the general limit
    with pytest.raises(DecodeError) as info:
        decode(padded, RobotState)
    assert info.value.reason is RejectReason.OVERSIZE
    assert max_bytes(RobotState) == max_bytes(Command) == STREAM_MAX_BYTES
    assert max_bytes(FaultRequest) == MAX_PAYLOAD_BYTES


def test_the_envelope_is_checked_before_any_field() -> None:
    # A query on a command key: refused for its type, although its own fields are bad too.
    with pytest.raises(DecodeError) as info:
        decode(pack({"v": 1, "type": "fault_request", "op": "bogus"}), Command)
    assert info.value.reason is RejectReason.UNEXPECTED_TYPE
    big_array = pack(list(range(20_000)))  # not a map: refused from its first byte
    with pytest.raises(DecodeError) as info:
        decode(big_array, FaultRequest)
    assert info.value.reason is RejectReason.WRONG_TYPE
