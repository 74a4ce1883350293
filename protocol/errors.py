"""The one error tree of ftc, and the reasons a message from the wire is refused.

This module knows nothing of Zenoh, msgpack or any program: it is imported by all of them.
"""

from __future__ import annotations

import enum


class FtcError(Exception):
    """Base of every error ftc raises on purpose."""


class ConfigError(FtcError):
    """A configuration file or option is unreadable or invalid; the message says which and why."""


class PeerRefused(FtcError):
    """A running peer refused what was asked (another controller already commands the fleet, a
    request was refused); the message says why."""


class NoPeer(FtcError):
    """Nobody answered: not running, unreachable, or access denied; the message says where."""


class RejectReason(enum.StrEnum):
    """Why a message from the wire was dropped. Counted per reason by every receiver."""

    NOT_MSGPACK = "not_msgpack"
    OVERSIZE = "oversize"
    WRONG_VERSION = "wrong_version"
    UNKNOWN_TYPE = "unknown_type"
    UNEXPECTED_TYPE = "unexpected_type"
    MISSING_FIELD = "missing_field"
    WRONG_TYPE = "wrong_type"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"
    UNKNOWN_ROBOT = "unknown_robot"
    # Raised by receivers after decoding, never by the decoder itself:
    OLD_SEQ = "old_seq"
    SEQ_JUMP = "seq_jump"
    SESSION_CONFLICT = "session_conflict"
    # Raised by a receiver's front door (protocol.intake), before decoding:
    OVERFLOW = "overflow"


class InvalidMessage(FtcError, ValueError):
    """A message was constructed with a value outside its documented range.

    Raised by the message dataclasses themselves, so that no invalid message can exist in memory,
    whether it came from the wire or from code.
    """

    def __init__(self, field: str, reason: RejectReason, detail: str) -> None:
        super().__init__(f"{field}: {detail}")
        self.field = field
        self.reason = reason
        self.detail = detail


class DecodeError(FtcError):
    """Bytes from the wire could not be turned into a valid message.

    The only exception `protocol.codec.decode` raises. `reason` says which rule was broken and
    `field` which field broke it (empty when the payload as a whole is at fault).
    """

    def __init__(self, reason: RejectReason, detail: str, field: str = "") -> None:
        where = f"{field}: " if field else ""
        super().__init__(f"{reason.value}: {where}{detail}")
        self.reason = reason
        self.field = field
        self.detail = detail
