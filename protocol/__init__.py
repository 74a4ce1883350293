"""The ftc wire contract: Zenoh keys, message types, the codec and the session setup.

This is the only package that both `plant` and `controller` import, and the only one a robot
driver needs. See docs/PROTOCOL.md.
"""

from protocol.codec import MAX_PAYLOAD_BYTES, PROTOCOL_VERSION, decode, decode_any, encode, to_wire
from protocol.errors import ConfigError, DecodeError, FtcError, InvalidMessage, RejectReason
from protocol.keys import Keys

__all__ = [
    "MAX_PAYLOAD_BYTES",
    "PROTOCOL_VERSION",
    "ConfigError",
    "DecodeError",
    "FtcError",
    "InvalidMessage",
    "Keys",
    "RejectReason",
    "decode",
    "decode_any",
    "encode",
    "to_wire",
]
