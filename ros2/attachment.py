"""The attachment rmw_zenoh puts on every sample, and the GID that names its publisher.

33 bytes (rmw_zenoh docs/design.md, "Publishers"): the sequence number as int64 little-endian
(1 for the first sample of a publisher), the source time as int64 little-endian nanoseconds
since the Unix epoch, then the GID as zenoh-ext serializes a 16-byte array: its length as a
LEB128 byte (0x10) and the 16 bytes. That is what rmw_zenoh_cpp from 0.2.4 on Jazzy, and every
Kilted and Rolling release, sends and requires; older Jazzy packages (0.2.3 and before) used
a labelled key/value attachment, which this module refuses (docs/ROS2.md says so).

rmw_zenoh derives a GID from the XXH3-128 hash of the entity's liveliness token; no receiver
checks that derivation (it only compares GIDs with each other), so the adapter derives its own
from its token with BLAKE2b, which the standard library has.

This module knows nothing of Zenoh sessions or of messages.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

ATTACHMENT_LEN = 33
GID_LEN = 16
_HEAD = struct.Struct("<qqB")


class BadAttachment(ValueError):
    """An attachment that is not rmw_zenoh's 33-byte form; the message says why."""


@dataclass(frozen=True, slots=True)
class Attachment:
    seq: int  # publisher's sequence number, 1 for its first sample
    source_time_ns: int  # ns since the Unix epoch when the sample was published
    gid: bytes  # 16 bytes naming the publisher

    def __post_init__(self) -> None:
        if len(self.gid) != GID_LEN:
            raise BadAttachment(f"the GID must be {GID_LEN} bytes, got {len(self.gid)}")

    def to_bytes(self) -> bytes:
        return _HEAD.pack(self.seq, self.source_time_ns, GID_LEN) + self.gid

    @classmethod
    def from_bytes(cls, data: bytes) -> Attachment:
        """Raises BadAttachment for any other length or layout."""
        if len(data) != ATTACHMENT_LEN:
            raise BadAttachment(f"{len(data)} bytes, not {ATTACHMENT_LEN}")
        seq, t_ns, gid_len = _HEAD.unpack_from(data)
        if gid_len != GID_LEN:
            raise BadAttachment(f"GID length byte {gid_len}, not {GID_LEN}")
        if seq < 1:
            raise BadAttachment(f"sequence number {seq} < 1")
        return cls(seq, t_ns, bytes(data[_HEAD.size :]))


def gid_of(token: str) -> bytes:
    """A stable 16-byte GID for the entity whose liveliness token is `token`."""
    return hashlib.blake2b(token.encode(), digest_size=GID_LEN).digest()
