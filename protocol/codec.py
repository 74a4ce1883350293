"""The one place where bytes become messages and messages become bytes.

Wire format: a msgpack map per message with `v` (protocol version) and `type`, then the fields of
the message's dataclass under their own names; nested dataclasses are nested maps, tuples are
arrays, enums their string values, absent optionals nil. `decode` validates everything and raises
only `DecodeError`. This module knows nothing of Zenoh or of who sends what.

Cost is bounded before anything is built: a payload over its type's size limit is refused from
its length alone (the robot streams, 100 Hz per robot, are small: `STREAM_MAX_BYTES`), a top
level that is not a map from its first byte, and the envelope (`v`, `type`, and the type the
caller expects) is checked before the fields are decoded.

Two decoders, one verdict: every payload first meets the fast path of `protocol.compiled` (one
generated function per type, near `msgpack.unpackb`'s own speed), which accepts or passes; what
it does not accept goes to the reference decoder here, which accepts it or raises `DecodeError`
with the reason and field. Refusals therefore keep exactly the reference's reasons and counts.
`decoder(expect)` is `decode` for one type as one generated function (fast path, referral and
robot check inside it): what the receive loops of the robot streams call.
Encoding uses the generated encoders (same maps, same bytes as `to_wire`).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Callable, Collection
from typing import Any, TypeVar, cast

import msgpack

from protocol import compiled
from protocol.errors import DecodeError, InvalidMessage, RejectReason
from protocol.messages import MESSAGE_TYPES, Message

PROTOCOL_VERSION = 1
MAX_PAYLOAD_BYTES = 64 * 1024
# RobotState, Command and RobotTruth are ~100-200 bytes; 2 KiB leaves room for optional fields a
# later v1 sender may add, and keeps the decoding of a maximal one near 0.1 ms.
STREAM_MAX_BYTES = 2 * 1024
# First bytes of a msgpack map: fixmap, map 16, map 32. 0xc1 is never used by msgpack.
_MAP_MARKERS = frozenset(range(0x80, 0x90)) | {0xDE, 0xDF}
_NEVER_USED = 0xC1

M = TypeVar("M", bound=Message)
M_co = TypeVar("M_co", bound=Message, covariant=True)
T = TypeVar("T")
_Decoder = Callable[[object, str], object]
_BY_TYPE: dict[str, type[Message]] = {cls.TYPE: cls for cls in MESSAGE_TYPES}
_STREAM_TYPES = frozenset({"robot_state", "command", "robot_truth"})


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _type_name(value: object) -> str:
    return "nil" if value is None else type(value).__name__


def _wrong(path: str, expected: str, value: object) -> DecodeError:
    return DecodeError(
        RejectReason.WRONG_TYPE, f"expected {expected}, got {_type_name(value)}", path
    )


def _decode_bool(value: object, path: str) -> object:
    if not isinstance(value, bool):
        raise _wrong(path, "bool", value)
    return value


def _decode_int(value: object, path: str) -> object:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _wrong(path, "int", value)
    return value


def _decode_float(value: object, path: str) -> object:
    # Integers are accepted for floats: a C driver may well pack 1.0 as 1.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _wrong(path, "float", value)
    result = float(value)
    if not math.isfinite(result):
        raise DecodeError(RejectReason.NON_FINITE, f"must be finite, got {result!r}", path)
    return result


def _decode_str(value: object, path: str) -> object:
    if not isinstance(value, str):
        raise _wrong(path, "str", value)
    return value


def _enum_decoder(cls: type[enum.Enum]) -> _Decoder:
    allowed = ", ".join(str(m.value) for m in cls)

    def decode(value: object, path: str) -> object:
        if not isinstance(value, str):
            raise _wrong(path, "str", value)
        try:
            return cls(value)
        except ValueError:
            raise DecodeError(
                RejectReason.OUT_OF_RANGE, f"{value!r} is not one of {allowed}", path
            ) from None

    return decode


def _optional_decoder(inner: _Decoder) -> _Decoder:
    def decode(value: object, path: str) -> object:
        return None if value is None else inner(value, path)

    return decode


def _tuple_decoder(inner: _Decoder) -> _Decoder:
    def decode(value: object, path: str) -> object:
        if not isinstance(value, list):
            raise _wrong(path, "array", value)
        return tuple(inner(item, f"{path}[{i}]") for i, item in enumerate(value))

    return decode


def _dataclass_decoder(cls: type[Any]) -> _Decoder:
    hints = typing.get_type_hints(cls)
    fields = [
        (f.name, _decoder_for(hints[f.name]), f.default is not dataclasses.MISSING)
        for f in dataclasses.fields(cls)
    ]

    def decode(value: object, path: str) -> object:
        if not isinstance(value, dict):
            raise _wrong(path, "map", value)
        for key in value:
            if not isinstance(key, str):
                raise _wrong(path, "map with string keys", key)
        kwargs: dict[str, object] = {}
        for name, field_decoder, optional in fields:
            if name in value:
                kwargs[name] = field_decoder(value[name], _join(path, name))
            elif not optional:
                raise DecodeError(RejectReason.MISSING_FIELD, "required", _join(path, name))
        try:
            return cls(**kwargs)
        except InvalidMessage as exc:
            raise DecodeError(exc.reason, exc.detail, _join(path, exc.field)) from None

    return decode


_DECODERS: dict[object, _Decoder] = {}


def _decoder_for(hint: object) -> _Decoder:
    cached = _DECODERS.get(hint)
    if cached is not None:
        return cached
    decoder: _Decoder
    args = typing.get_args(hint)
    if hint is bool:
        decoder = _decode_bool
    elif hint is int:
        decoder = _decode_int
    elif hint is float:
        decoder = _decode_float
    elif hint is str:
        decoder = _decode_str
    elif isinstance(hint, type) and issubclass(hint, enum.Enum):
        decoder = _enum_decoder(hint)
    elif isinstance(hint, type) and dataclasses.is_dataclass(hint):
        decoder = _dataclass_decoder(hint)
    elif isinstance(hint, types.UnionType) and len(args) == 2 and type(None) in args:
        decoder = _optional_decoder(_decoder_for(next(a for a in args if a is not type(None))))
    elif typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis:
        decoder = _tuple_decoder(_decoder_for(args[0]))
    else:  # pragma: no cover - a message type using an unsupported annotation is a bug
        raise TypeError(f"codec cannot handle the annotation {hint!r}")
    _DECODERS[hint] = decoder
    return decoder


_Encoder = Callable[[Any], object]
_ENCODERS: dict[type, _Encoder] = {}


def _identity(value: object) -> object:
    return value


def _encoder_for(hint: object) -> _Encoder:
    """A function turning a value of type `hint` into plain msgpack-able values, compiled once
    per type from the dataclass annotations (as the decoders are): encoding is on the loop's
    hot path, one Command per robot per tick."""
    args = typing.get_args(hint)
    if hint in (bool, int, float, str):
        return _identity
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return lambda value: value.value
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _dataclass_encoder(hint)
    if isinstance(hint, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = _encoder_for(next(a for a in args if a is not type(None)))
        return lambda value: None if value is None else inner(value)
    if typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis:
        item = _encoder_for(args[0])
        return lambda value: [item(v) for v in value]
    raise TypeError(f"codec cannot handle the annotation {hint!r}")  # pragma: no cover


def _dataclass_encoder(cls: type) -> _Encoder:
    cached = _ENCODERS.get(cls)
    if cached is not None:
        return cached
    hints = typing.get_type_hints(cls)
    # (name, encoder or None for values that go to msgpack as they are), in field order.
    fields = [
        (f.name, None if (enc := _encoder_for(hints[f.name])) is _identity else enc)
        for f in dataclasses.fields(cls)
    ]

    def encoder(value: Any) -> object:
        out: dict[str, object] = {}
        for name, enc in fields:
            raw = getattr(value, name)
            out[name] = raw if enc is None else enc(raw)
        return out

    _ENCODERS[cls] = encoder
    return encoder


def plain(value: Any) -> object:
    """Any message or part of one as plain msgpack-able values (maps, lists, scalars)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _dataclass_encoder(type(value))(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple):
        return [plain(item) for item in value]
    return value


def from_plain(cls: type[T], obj: object) -> T:
    """Rebuild a dataclass of message-like fields from `plain` values (recordings, files).

    Raises DecodeError, with the path of the offending field, like `decode`.
    """
    return cast(T, _decoder_for(cls)(obj, ""))


def to_wire(msg: Message) -> dict[str, object]:
    """The msgpack map of `msg`, as plain Python values (also what `--json` outputs print)."""
    body = cast(dict[str, object], plain(msg))
    return {"v": PROTOCOL_VERSION, "type": msg.TYPE, **body}


def _envelope(cls: type[Message]) -> tuple[tuple[str, object], ...]:
    return (("v", PROTOCOL_VERSION), ("type", cls.TYPE))


# Generated once per type (protocol.compiled): the encoder of its whole wire map, envelope first
# as in `to_wire`, and the fast decoder, which checks the envelope too.
_WIRE_ENCODERS = {cls: compiled.encoder(cls, _envelope(cls)) for cls in MESSAGE_TYPES}
_FAST_DECODERS = {cls: compiled.decoder(cls, _envelope(cls)) for cls in MESSAGE_TYPES}
_FAST_BY_NAME = {cls.TYPE: _FAST_DECODERS[cls] for cls in MESSAGE_TYPES}
_packb = msgpack.packb
_unpackb = msgpack.unpackb


def encode(msg: Message) -> bytes:
    """Serialise one message. Never fails for a constructed message (they are valid by type)."""
    return cast(bytes, _packb(_WIRE_ENCODERS[type(msg)](msg), use_bin_type=True))


def max_bytes(cls: type[Message] | None) -> int:
    """The largest payload a receiver expecting `cls` accepts (None: any type)."""
    return STREAM_MAX_BYTES if cls is not None and cls.TYPE in _STREAM_TYPES else MAX_PAYLOAD_BYTES


def _unpack(data: bytes | bytearray | memoryview, limit: int) -> dict[str, object]:
    if len(data) > limit:
        raise DecodeError(RejectReason.OVERSIZE, f"{len(data)} bytes is over the {limit} limit")
    if not data or data[0] == _NEVER_USED:
        raise DecodeError(RejectReason.NOT_MSGPACK, "not a msgpack object")
    if data[0] not in _MAP_MARKERS and len(data) > STREAM_MAX_BYTES:
        # Without unpacking a large payload: it is something, but not one message.
        raise DecodeError(RejectReason.WRONG_TYPE, "top level is not a map")
    try:
        obj = msgpack.unpackb(bytes(data), raw=False, strict_map_key=False, use_list=True)
    except Exception as exc:  # msgpack raises a zoo of types; every one means "not msgpack"
        raise DecodeError(RejectReason.NOT_MSGPACK, f"{type(exc).__name__}: {exc}") from None
    if not isinstance(obj, dict):
        raise DecodeError(RejectReason.WRONG_TYPE, f"top level is {_type_name(obj)}, not a map")
    version = obj.get("v")
    if isinstance(version, bool) or not isinstance(version, int):
        raise DecodeError(RejectReason.MISSING_FIELD, "protocol version missing", "v")
    if version != PROTOCOL_VERSION:
        raise DecodeError(
            RejectReason.WRONG_VERSION, f"got {version}, this side speaks {PROTOCOL_VERSION}", "v"
        )
    return cast(dict[str, object], obj)


def _check_robot(msg: Message, robots: Collection[str]) -> None:
    robot = getattr(msg, "robot", None)
    if isinstance(robot, str) and robot not in robots:
        raise DecodeError(RejectReason.UNKNOWN_ROBOT, f"{robot!r} is not known here", "robot")


def _reference(data: bytes | bytearray | memoryview, expect: type[Message] | None) -> Message:
    """The reference decoder: the message, or DecodeError with the reason and field."""
    obj = _unpack(data, max_bytes(expect))
    type_name = obj.get("type")
    if not isinstance(type_name, str):
        raise DecodeError(RejectReason.MISSING_FIELD, "message type missing", "type")
    cls = _BY_TYPE.get(type_name)
    if cls is None:
        raise DecodeError(RejectReason.UNKNOWN_TYPE, f"{type_name!r} is not a v1 type", "type")
    if expect is not None and cls is not expect:  # before decoding a single field
        raise DecodeError(
            RejectReason.UNEXPECTED_TYPE, f"expected {expect.TYPE}, got {type_name}", "type"
        )
    return cast(Message, _decoder_for(cls)(obj, ""))


def decode_any(
    data: bytes | bytearray | memoryview, *, robots: Collection[str] | None = None
) -> Message:
    """Decode a message of any type. Raises `DecodeError` and nothing else.

    `robots`, when given, is the set of known robot ids: a message whose `robot` field names
    another robot is refused with `RejectReason.UNKNOWN_ROBOT`.
    """
    msg: Message | None = None
    if data and data[0] in _MAP_MARKERS and len(data) <= MAX_PAYLOAD_BYTES:
        try:  # the fast path (see the module docstring); arrays as tuples, for protocol.compiled
            obj = _unpackb(data, strict_map_key=False, use_list=False)
            msg = _FAST_BY_NAME[obj["type"]](obj)
        except Exception:  # any doubt at all: the reference decoder names the reason
            msg = None
    if msg is None:
        msg = _reference(data, None)
    if robots is not None:
        _check_robot(msg, robots)
    return msg


class Decoder(typing.Protocol[M_co]):
    """`decode(data, expect, robots=robots)` for one `expect`, in one call (`decoder`)."""

    def __call__(
        self, data: bytes | bytearray | memoryview, robots: Collection[str] | None = None, /
    ) -> M_co: ...


def _referee(cls: type[Message]) -> Callable[[bytes | bytearray | memoryview], Message]:
    # `_reference` looked up when called, not bound here (the tests count what reaches it).
    return lambda data: _reference(data, cls)


# Per expected type, the whole of `decode` in one generated function (protocol.compiled): the
# type's size limit and, for types larger than a robot stream's, the first byte of a map (a top
# level that is not a map is unpacked only as far as the reference would, `_unpack`); then the
# fast path, and on any doubt the reference decoder, which accepts or names the reason; then the
# robot check. One Python call per message: a wrapper around the fast decoder cost ~0.14 µs of
# a RobotState's ~4 µs.
_DECODE: dict[type[Any], Decoder[Any]] = {
    cls: compiled.decoder(
        cls,
        _envelope(cls),
        compiled.Gate(max_bytes(cls), None if max_bytes(cls) <= STREAM_MAX_BYTES else _MAP_MARKERS),
        compiled.Refer(_referee(cls), _check_robot),
    )
    for cls in MESSAGE_TYPES
}


def decoder(expect: type[M]) -> Decoder[M]:
    """The decoder of messages that must be of type `expect`: `f(data, robots=None)` is
    `decode(data, expect, robots=robots)` in one call, for a receive loop's hot path."""
    return cast(Decoder[M], _DECODE[expect])


def decode(
    data: bytes | bytearray | memoryview,
    expect: type[M],
    *,
    robots: Collection[str] | None = None,
) -> M:
    """Decode a message that must be of type `expect`. Raises `DecodeError` and nothing else.

    A payload over `max_bytes(expect)` is refused unread, and one of another type before its
    fields are decoded. `robots`, as in `decode_any`."""
    return cast(M, _DECODE[expect](data, robots))
