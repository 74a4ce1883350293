"""Whatever arrives, the decoder raises DecodeError or returns a valid message: nothing else."""

from __future__ import annotations

import math

import msgpack
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import DecodeError, decode_any, encode, to_wire
from protocol.messages import Message
from tests import strategies as s

scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
    | st.binary(max_size=20)
    | st.sampled_from([math.nan, math.inf, -math.inf, 2**64 - 1, -(2**63)])
)
objects = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.text(max_size=8) | st.integers(-(2**63), 2**63) | st.none(), inner, max_size=4
        )
    ),
    max_leaves=20,
)


def must_only_raise_decode_error(payload: bytes) -> None:
    try:
        decode_any(payload, robots={"L", "F1"})
    except DecodeError:
        pass


@settings(max_examples=300)
@given(st.binary(max_size=256))
def test_arbitrary_bytes(payload: bytes) -> None:
    must_only_raise_decode_error(payload)


@settings(max_examples=300)
@given(objects)
def test_arbitrary_msgpack_objects(obj: object) -> None:
    must_only_raise_decode_error(msgpack.packb(obj, use_bin_type=True))


@settings(max_examples=300)
@given(s.messages, st.data())
def test_valid_messages_with_one_field_corrupted(msg: Message, data: st.DataObject) -> None:
    wire = to_wire(msg)
    key = data.draw(st.sampled_from(sorted(wire)))
    wire[key] = data.draw(objects)
    must_only_raise_decode_error(msgpack.packb(wire, use_bin_type=True))


@given(s.messages, st.integers(0, 200))
def test_truncated_messages(msg: Message, cut: int) -> None:
    payload = encode(msg)
    must_only_raise_decode_error(payload[: min(cut, len(payload) - 1)])
