"""The adapter's one door for samples from the ROS side: key, type, attachment, payload.

`OdometryIntake.take(key, payload, attachment)` says which robot a sample belongs to and
returns it decoded, or the reason it is dropped (ros2.bridge.Drop). The checks, in order:
the key names a robot of the robots file (`unknown_robot`), the type and hash chunks of an
rmw_zenoh key are Odometry's for `--distro` (`wrong_type`, `wrong_type_hash`), the attachment
is present and in the 33-byte form (`missing_attachment`, `bad_attachment`; ros2dds samples
carry none), the payload parses (`bad_cdr`, `wrong_size`). Value checks and sequence rules are
the robot's own (ros2.bridge). Nothing here raises for remote input.

This module knows nothing of Zenoh sessions, commands or the controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ros2.attachment import Attachment, BadAttachment
from ros2.bridge import Drop
from ros2.cdr import CdrError, OdometrySample, decode_odometry
from ros2.names import Distro, KeyForm, MsgType, type_hash
from ros2.robots import RobotEntry

MAX_PAYLOAD_BYTES = 64 * 1024  # an Odometry is 724 bytes; frame ids never need 64 KiB


@dataclass(frozen=True, slots=True)
class Accepted:
    robot: str
    odometry: OdometrySample
    source: Attachment | None


class OdometryIntake:
    def __init__(
        self, robots: Sequence[RobotEntry], form: KeyForm, domain: int, distro: Distro
    ) -> None:
        self.form = form
        self._hash = type_hash(MsgType.ODOMETRY, distro)
        # the key of each robot's topic without its type chunks (ros2dds: the whole key)
        self._prefixes = {
            r.odom.any_type_key(form, domain).removesuffix("/*/*"): r.id for r in robots
        }

    def robot_of(self, key: str) -> tuple[str | None, str]:
        """(robot, the rest of the key after the topic) for `key`, robot None if no robot's."""
        if self.form is KeyForm.ROS2DDS:
            return self._prefixes.get(key), ""
        parts = key.rsplit("/", 2)
        if len(parts) != 3:
            return None, ""
        return self._prefixes.get(parts[0]), f"{parts[1]}/{parts[2]}"

    def take(self, key: str, payload: bytes, attachment: bytes | None) -> Accepted | Drop:
        robot, rest = self.robot_of(key)
        if robot is None:
            return Drop.UNKNOWN_ROBOT
        source = None
        if self.form is KeyForm.RMW_ZENOH:
            type_name, _, hash_chunk = rest.partition("/")
            if type_name != MsgType.ODOMETRY.dds_name:
                return Drop.WRONG_TYPE
            if hash_chunk != self._hash:
                return Drop.WRONG_TYPE_HASH
            if attachment is None:
                return Drop.MISSING_ATTACHMENT
            try:
                source = Attachment.from_bytes(attachment)
            except BadAttachment:
                return Drop.BAD_ATTACHMENT
        if len(payload) > MAX_PAYLOAD_BYTES:
            return Drop.WRONG_SIZE
        try:
            odometry = decode_odometry(payload)
        except CdrError as exc:
            return Drop.WRONG_SIZE if exc.reason == "wrong_size" else Drop.BAD_CDR
        return Accepted(robot, odometry, source)
