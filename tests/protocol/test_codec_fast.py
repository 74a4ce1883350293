"""The codec's fast path (protocol.compiled) against its reference decoder.

The fast decoders only accept; whatever they do not accept, the reference decides. So they are
right when they accept nothing the reference refuses, and return what the reference returns.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Iterator

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import (
    DecodeError,
    InvalidMessage,
    RejectReason,
    build,
    codec,
    compiled,
    decode,
    decode_any,
    encode,
    ids,
)
from protocol.codec import to_wire
from protocol.messages import Command, Message, Pose, RobotState, RobotTruth, TickDone, Twist
from protocol.messages import _checks as checks
from tests import strategies as s
from tests.protocol.test_decoder_fuzz import objects


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)  # type: ignore[no-any-return]


def reference(payload: bytes) -> tuple[object, ...]:
    try:
        return ("ok", repr(codec._reference(payload, None)))
    except DecodeError as exc:
        return ("refused", exc.reason, exc.field)


def fast(payload: bytes) -> str | None:
    """repr of what the fast decoder returns for `payload`, or None if it does not accept it."""
    try:
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=False, use_list=False)
        return repr(codec._FAST_BY_NAME[obj["type"]](obj))
    except Exception:
        return None


@contextlib.contextmanager
def referred() -> Iterator[list[bytes]]:
    """The payloads `decode` refers to the reference decoder while the block runs: its
    generated decoders reach `codec._reference` through the module, so a stand-in sees them."""
    seen: list[bytes] = []
    real = codec._reference

    def counted(data: bytes, expect: type[Message] | None) -> Message:
        seen.append(bytes(data))
        return real(data, expect)

    codec._reference = counted  # type: ignore[assignment]
    try:
        yield seen
    finally:
        codec._reference = real  # type: ignore[assignment]


def verdict_of(decoder: Callable[[], Message]) -> tuple[object, ...]:
    try:
        return ("ok", repr(decoder()))
    except DecodeError as exc:
        return ("refused", exc.reason, exc.field)


def agree(payload: bytes, expect: type[Message] | None = None) -> None:
    """The fast path accepts only what the reference accepts, with the same result (repr also
    tells 1 from 1.0); and decode_any gives the reference's verdict either way. With `expect`,
    so does `decode`, whose fast decoders unpack the bytes themselves (with lists or tuples by
    type)."""
    expected = reference(payload)
    got = fast(payload)
    if got is not None:
        assert expected == ("ok", got)
    assert verdict_of(lambda: decode_any(payload)) == expected
    if expect is not None:
        expected = verdict_of(lambda: codec._reference(payload, expect))
        assert verdict_of(lambda: decode(payload, expect)) == expected


@settings(max_examples=150)
@given(s.messages)
def test_fast_path_accepts_every_valid_message_as_the_reference(msg: Message) -> None:
    payload = encode(msg)
    assert fast(payload) == repr(msg)
    with referred() as detours:
        assert repr(codec.decoder(type(msg))(payload)) == repr(msg)
    assert detours == []  # the fast path took it
    agree(payload, type(msg))


@settings(max_examples=300)
@given(s.messages, st.data())
def test_fast_path_and_reference_agree_on_corrupted_messages(
    msg: Message, data: st.DataObject
) -> None:
    wire = to_wire(msg)
    key = data.draw(st.sampled_from(sorted(wire)))
    wire[key] = data.draw(objects)
    agree(pack(wire), type(msg))


@settings(max_examples=200)
@given(st.sampled_from([s.robot_states, s.commands, s.truths]).flatmap(lambda x: x), st.data())
def test_fast_path_and_reference_agree_on_corrupted_nested_fields(
    msg: RobotState | Command | RobotTruth, data: st.DataObject
) -> None:
    wire = to_wire(msg)
    twist = dict(wire["twist"])  # type: ignore[call-overload]
    twist[data.draw(st.sampled_from(["v", "w", 7, "extra"]))] = data.draw(objects)
    wire["twist"] = twist
    agree(pack(wire), type(msg))


@settings(max_examples=100)
@given(s.messages, st.integers(0, 200))
def test_fast_path_and_reference_agree_on_truncated_messages(msg: Message, cut: int) -> None:
    payload = encode(msg)
    agree(payload[: min(cut, len(payload) - 1)], type(msg))


@settings(max_examples=100)
@given(s.messages)
def test_generated_encoder_writes_the_bytes_of_to_wire(msg: Message) -> None:
    assert encode(msg) == pack(to_wire(msg))


STATE = RobotState("F1", 7, 3, 3, 0.03, Pose(1.0, 2.0, 0.5), Twist(0.2, 0.1), 2, 1)
COMMAND = Command("F1", 7, 3, 2, Twist(0.2, 0.1))
TRUTH = RobotTruth("F1", 7, 3, 0.03, Pose(1.0, 2.0, 0.5), Twist(0.2, 0.1))
TICK = TickDone(7, 3, 0.03, ("L", "F1"))


def wire_with(msg: Message, path: str, value: object) -> bytes:
    wire = to_wire(msg)
    *parents, last = path.split(".")
    node = wire
    for name in parents:
        node[name] = dict(node[name])  # type: ignore[call-overload]
        node = node[name]  # type: ignore[assignment]
    node[last] = value
    return pack(wire)


# Every rule of the robot streams' inlined checks (protocol/messages/robot.py), one at a time:
# the value just outside the range is refused, naming the field; the bound itself is accepted.
OUT_OF_RANGE = [
    (STATE, "robot", "a/b", "F1"),
    (STATE, "session", -1, 0),
    (STATE, "seq", -1, 0),
    (STATE, "tick", -1, 0),
    (STATE, "t", -1e-9, 0.0),
    (STATE, "t", 1.0000001e9, 1e9),
    (STATE, "cmd_seq", -2, -1),
    (STATE, "flags", -1, 0),
    (STATE, "pose.x", 1.0000001e6, -1e6),
    (STATE, "pose.y", -1.0000001e6, 1e6),
    (STATE, "pose.theta", 1.0000001e6, 1e6),
    (STATE, "twist.v", 100.1, -100.0),
    (STATE, "twist.w", -1000.1, 1000.0),
    (COMMAND, "robot", "", "L"),
    (COMMAND, "seq", -1, 0),
    (COMMAND, "tick", -2, -1),
    (TRUTH, "robot", ".", "x.y"),
    (TRUTH, "tick", -1, 0),
    (TRUTH, "t", -1.0, 0),
    (TICK, "session", -1, 2**64 - 1),
    (TICK, "tick", -1, 0),
    (TICK, "t", 2e9, 1e9),
    (TICK, "robots", ["L", "L"], ["L"]),
    (TICK, "robots", ["L", "a b"], []),
]


@pytest.mark.parametrize(("msg", "path", "bad", "ok"), OUT_OF_RANGE)
def test_each_rule_refuses_out_of_range_and_accepts_its_bound(
    msg: Message, path: str, bad: object, ok: object
) -> None:
    with pytest.raises(DecodeError) as info:
        decode(wire_with(msg, path, bad), type(msg))
    assert (info.value.reason, info.value.field) == (RejectReason.OUT_OF_RANGE, path)
    payload = wire_with(msg, path, ok)
    assert fast(payload) is not None
    assert decode(payload, type(msg)) == codec._reference(payload, type(msg))


@pytest.mark.parametrize(
    ("payload", "reason", "field"),
    [
        (wire_with(STATE, "seq", 3.0), RejectReason.WRONG_TYPE, "seq"),
        (wire_with(STATE, "flags", None), RejectReason.WRONG_TYPE, "flags"),
        (wire_with(STATE, "pose", [1.0, 2.0, 3.0]), RejectReason.WRONG_TYPE, "pose"),
        (wire_with(STATE, "pose.x", math.nan), RejectReason.NON_FINITE, "pose.x"),
        (wire_with(STATE, "twist.w", -math.inf), RejectReason.NON_FINITE, "twist.w"),
        (wire_with(STATE, "v", True), RejectReason.MISSING_FIELD, "v"),
        (wire_with(STATE, "type", b"robot_state"), RejectReason.MISSING_FIELD, "type"),
        (wire_with(STATE, "robot", b"F1"), RejectReason.WRONG_TYPE, "robot"),
        (
            wire_with(STATE, "pose", {"x": 1, "y": 2, "theta": 3, 7: 1}),
            RejectReason.WRONG_TYPE,
            "pose",
        ),
        (pack({**to_wire(STATE), b"k": 1}), RejectReason.WRONG_TYPE, ""),
        (pack({**to_wire(STATE), 5: 1}), RejectReason.WRONG_TYPE, ""),
        (encode(STATE) + b"\x00", RejectReason.NOT_MSGPACK, ""),
        (encode(STATE)[:-1], RejectReason.NOT_MSGPACK, ""),
        (b"", RejectReason.NOT_MSGPACK, ""),
        (encode(COMMAND), RejectReason.UNEXPECTED_TYPE, "type"),
        (pack({**to_wire(STATE), "pad": "x" * 2048}), RejectReason.OVERSIZE, ""),
    ],
)
def test_refusals_the_fast_path_leaves_to_the_reference(
    payload: bytes, reason: RejectReason, field: str
) -> None:
    if reason not in (RejectReason.UNEXPECTED_TYPE, RejectReason.OVERSIZE):  # decode's own checks
        assert fast(payload) is None
    with pytest.raises(DecodeError) as info:
        decode(payload, RobotState)
    assert (info.value.reason, info.value.field) == (reason, field)


@pytest.mark.parametrize(
    ("robots", "field"), [("L", "robots"), (["L", 3], "robots[1]"), ([None], "robots[0]")]
)
def test_array_refusals(robots: object, field: str) -> None:
    payload = wire_with(TICK, "robots", robots)
    assert fast(payload) is None
    with pytest.raises(DecodeError) as info:
        decode(payload, TickDone)
    assert (info.value.reason, info.value.field) == (RejectReason.WRONG_TYPE, field)


def test_what_the_fast_path_accepts_beyond_the_plain_case() -> None:
    no_flags = to_wire(STATE)
    del no_flags["flags"]
    assert decode(pack(no_flags), RobotState).flags == 0
    extra = decode(pack({**to_wire(STATE), "later_field": {"x": [1]}}), RobotState)
    assert extra == STATE
    # msgpack's strict_map_key in the stream decoders: an int key, at any depth, is the
    # reference's to judge, which here ignores the unknown field that holds it.
    deep = pack({**to_wire(STATE), "later_field": {7: [1]}})
    with referred() as detours:
        assert decode(deep, RobotState) == STATE
    assert detours == [deep]
    as_int = decode(wire_with(STATE, "t", 3), RobotState)
    assert as_int.t == 3.0 and type(as_int.t) is float
    assert decode(memoryview(encode(STATE)), RobotState) == STATE
    assert decode(bytearray(encode(TICK)), TickDone).robots == ("L", "F1")
    with pytest.raises(DecodeError) as info:
        decode(encode(STATE), RobotState, robots={"L"})
    assert info.value.reason is RejectReason.UNKNOWN_ROBOT


def test_decoded_messages_are_ordinary_frozen_instances() -> None:
    got = decode(encode(STATE), RobotState)
    assert type(got) is RobotState and type(got.pose) is Pose and type(got.twist) is Twist
    assert got == STATE and hash(got) == hash(STATE) and repr(got) == repr(STATE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.seq = 4  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        got.pose.x = 0.0  # type: ignore[misc]
    assert dataclasses.replace(got, seq=4).seq == 4
    assert dataclasses.asdict(got) == dataclasses.asdict(STATE)


def test_generated_source_is_readable_python() -> None:
    source = compiled.source()
    assert "def _decode" in source and "def _encode" in source
    compile(source, "<generated>", "exec")


def test_constructor_builds_and_validates_as_the_class_does() -> None:
    make_state, make_pose = build.constructor(RobotState), build.constructor(Pose)
    built = make_state("F1", 7, 3, 3, 0.03, make_pose(1.0, 2.0, 0.5), Twist(0.2, 0.1), 2, 1)
    assert built == STATE and type(built) is RobotState and type(built.pose) is Pose
    assert make_state("F1", 7, 3, 3, 0.03, STATE.pose, STATE.twist, 2).flags == 0  # the default
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.tick = 0  # type: ignore[misc]
    for bad, field in [((math.nan, 0.0, 0.0), "x"), ((0.0, 2e6, 0.0), "y")]:
        with pytest.raises(InvalidMessage) as info:
            make_pose(*bad)
        with pytest.raises(InvalidMessage) as same:
            Pose(*bad)
        assert (info.value.field, info.value.reason) == (same.value.field, same.value.reason)
        assert info.value.field == field


VALID = {
    Pose: STATE.pose,
    Twist: STATE.twist,
    RobotState: STATE,
    Command: COMMAND,
    RobotTruth: TRUTH,
}


def broken(rule: checks.Rule) -> list[tuple[object, RejectReason]]:
    """Values that break `rule`, with the reason each is refused for."""
    if isinstance(rule, checks.Name):
        return [("a/b", RejectReason.OUT_OF_RANGE), ("", RejectReason.OUT_OF_RANGE)]
    if isinstance(rule, checks.Finite):
        return [
            (math.nan, RejectReason.NON_FINITE),
            (math.inf, RejectReason.NON_FINITE),
            (rule.hi * 2 + 1, RejectReason.OUT_OF_RANGE),
        ]
    return [(rule.lo - 1, RejectReason.OUT_OF_RANGE), (rule.hi + 1, RejectReason.OUT_OF_RANGE)]


@pytest.mark.parametrize("cls", list(VALID), ids=lambda c: c.__name__)
def test_rules_as_data_refuse_from_code_with_field_and_reason(cls: type) -> None:
    rules = cls.RULES  # type: ignore[attr-defined]
    assert {r.field for r in rules} <= {f.name for f in dataclasses.fields(cls)}
    for rule in rules:
        for value, reason in broken(rule):
            with pytest.raises(InvalidMessage) as info:
                dataclasses.replace(VALID[cls], **{rule.field: value})
            assert (info.value.field, info.value.reason) == (rule.field, reason)


def test_the_cache_of_valid_names_is_bounded() -> None:
    for i in range(5000):
        assert ids.str_name_problem(f"robot-{i}") is None
    assert len(ids.VALID_NAMES) <= 4096
    assert ids.str_name_problem("a b") is not None and "a b" not in ids.VALID_NAMES


@pytest.mark.parametrize(
    "top",
    [[1, 2], (), "robot_state", b"\x01", 7, -1, 2.5, None, True,
     msgpack.ExtType(3, b"x"), msgpack.Timestamp(1, 0)],
    ids=repr,
)  # fmt: skip
def test_a_stream_decoder_unpacks_a_top_level_that_is_not_a_map_and_leaves_it(
    top: object,
) -> None:
    """A robot stream's gate tests the size only: what is not a map fails the envelope's first
    subscript, and the reference names it, as when the gate tested the first byte."""
    payload = pack(top)
    with referred() as detours, pytest.raises(DecodeError) as refused:
        decode(payload, RobotState)
    assert detours == [payload]
    assert refused.value.reason is RejectReason.WRONG_TYPE


def test_a_larger_type_is_gated_on_the_first_byte_too() -> None:
    """Beyond a robot stream's size, a top level that is not a map is not even unpacked (as in
    the reference); a robot stream's gate is its size alone."""
    text = compiled.source()
    gated = {}
    for cls in codec.MESSAGE_TYPES:
        head = f"def {codec.decoder(cls).__name__}(data, known=None):\n    try:\n"
        gated[cls] = text[text.index(head) + len(head) :].splitlines()[0]
        assert gated[cls].startswith(f"        if len(data) > ({codec.max_bytes(cls)})"), cls
    large = {cls for cls in gated if codec.max_bytes(cls) > codec.STREAM_MAX_BYTES}
    assert large and RobotState not in large and Command not in large
    assert {cls for cls, line in gated.items() if " or data[0] not in " in line} == large
    with pytest.raises(DecodeError) as refused:
        decode(pack(list(range(20_000))), next(iter(large)))
    assert refused.value.reason is RejectReason.WRONG_TYPE
