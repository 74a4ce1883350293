"""CDR payloads of the three ROS messages the adapter speaks, through rosbags (pure Python).

`Twist` and `TwistStamped` out (52 and 44 + frame id bytes), `Odometry` in (724 bytes with the
frame ids `odom` and `base_link`), each with the 4-byte encapsulation header `00 01 00 00`
(little-endian CDR) that ROS 2 puts in front of every payload. tests/ros2/test_golden.py checks
the bytes against an independent serializer (mcap-ros2-support), both ways.

Decoding turns every way a payload can be wrong into one `CdrError` with a reason: a payload
that does not parse (`bad_cdr`), one whose length disagrees with its content (`wrong_size`).
Range checks (NaN, the quaternion) are not made here: see ros2.intake.

rosbags is an optional dependency (`pip install 'ftc-formation[ros2]'`): it is imported on first
use and its absence raised as a ConfigError saying how to install it. This module knows nothing
of Zenoh, robots or the protocol.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

from protocol.errors import ConfigError
from ros2.names import MsgType

INSTALL_HINT = "ftc-ros2 needs rosbags: pip install 'ftc-formation[ros2]' (or `make test`)"
TWIST_BYTES = 52


class CdrError(ValueError):
    """A payload that is not the message it should be. `reason` is `bad_cdr` or `wrong_size`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True, slots=True)
class OdometrySample:
    """What the adapter reads of a `nav_msgs/msg/Odometry` (the covariances are dropped)."""

    stamp_ns: int  # header.stamp, ns (sec * 1e9 + nanosec)
    frame_id: str
    child_frame_id: str
    x_m: float  # pose.pose.position, in the odometry frame
    y_m: float
    z_m: float
    qx: float  # pose.pose.orientation
    qy: float
    qz: float
    qw: float
    v_mps: float  # twist.twist.linear.x: forward speed in the child (body) frame
    vy_mps: float  # twist.twist.linear.y: sideways speed (0 for a differential drive)
    w_radps: float  # twist.twist.angular.z


@functools.cache
def _store() -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # tests/ros2/test_robots_file.py runs without rosbags
        raise ConfigError(INSTALL_HINT) from None
    # The three types have the same layout in every ROS 2 distribution since Foxy.
    return get_typestore(Stores.ROS2_JAZZY)


def available() -> None:
    """Raise ConfigError with the install hint when rosbags is missing."""
    _store()


def _types() -> Any:
    return _store().types


def _stamp(types: Any, stamp_ns: int) -> Any:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _twist(types: Any, v_mps: float, w_radps: float) -> Any:
    vector = types["geometry_msgs/msg/Vector3"]
    return types["geometry_msgs/msg/Twist"](
        linear=vector(x=float(v_mps), y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=float(w_radps))
    )


def encode_twist(v_mps: float, w_radps: float) -> bytes:
    types = _types()
    return bytes(_store().serialize_cdr(_twist(types, v_mps, w_radps), MsgType.TWIST.value))


def encode_twist_stamped(v_mps: float, w_radps: float, stamp_ns: int, frame_id: str) -> bytes:
    types = _types()
    header = types["std_msgs/msg/Header"](stamp=_stamp(types, stamp_ns), frame_id=frame_id)
    msg = types["geometry_msgs/msg/TwistStamped"](
        header=header, twist=_twist(types, v_mps, w_radps)
    )
    return bytes(_store().serialize_cdr(msg, MsgType.TWIST_STAMPED.value))


def encode_command(
    msg: MsgType, v_mps: float, w_radps: float, stamp_ns: int, frame_id: str
) -> bytes:
    """The payload of one `cmd_vel` sample of type `msg` (Twist or TwistStamped)."""
    if msg is MsgType.TWIST_STAMPED:
        return encode_twist_stamped(v_mps, w_radps, stamp_ns, frame_id)
    return encode_twist(v_mps, w_radps)


def encode_odometry(sample: OdometrySample) -> bytes:
    """An Odometry payload (zero covariances): for replaying samples and for tests."""
    import numpy as np

    t = _types()
    vector = t["geometry_msgs/msg/Vector3"]
    msg = t["nav_msgs/msg/Odometry"](
        header=t["std_msgs/msg/Header"](stamp=_stamp(t, sample.stamp_ns), frame_id=sample.frame_id),
        child_frame_id=sample.child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=sample.x_m, y=sample.y_m, z=sample.z_m),
                orientation=t["geometry_msgs/msg/Quaternion"](
                    x=sample.qx, y=sample.qy, z=sample.qz, w=sample.qw
                ),
            ),
            covariance=np.zeros(36),
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=vector(x=sample.v_mps, y=sample.vy_mps, z=0.0),
                angular=vector(x=0.0, y=0.0, z=sample.w_radps),
            ),
            covariance=np.zeros(36),
        ),
    )
    return bytes(_store().serialize_cdr(msg, MsgType.ODOMETRY.value))


def _decode(payload: bytes, msg: MsgType) -> Any:
    if len(payload) < 4 or payload[:2] not in (b"\x00\x00", b"\x00\x01"):
        raise CdrError("bad_cdr", "no CDR encapsulation header (00 00 or 00 01)")
    try:
        return _store().deserialize_cdr(payload, msg.value)
    except Exception as exc:  # rosbags raises SerdeError, numpy and struct their own
        text = str(exc)
        reason = "wrong_size" if "size" in text or "buffer" in text else "bad_cdr"
        raise CdrError(reason, f"not a {msg.value}: {text}") from None


def decode_odometry(payload: bytes) -> OdometrySample:
    """Raises CdrError (`bad_cdr`, `wrong_size`) for anything that is not one Odometry."""
    m = _decode(payload, MsgType.ODOMETRY)
    stamp = m.header.stamp
    pose = m.pose.pose
    twist = m.twist.twist
    return OdometrySample(
        stamp_ns=int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec),
        frame_id=str(m.header.frame_id),
        child_frame_id=str(m.child_frame_id),
        x_m=float(pose.position.x),
        y_m=float(pose.position.y),
        z_m=float(pose.position.z),
        qx=float(pose.orientation.x),
        qy=float(pose.orientation.y),
        qz=float(pose.orientation.z),
        qw=float(pose.orientation.w),
        v_mps=float(twist.linear.x),
        vy_mps=float(twist.linear.y),
        w_radps=float(twist.angular.z),
    )


@dataclass(frozen=True, slots=True)
class CommandSample:
    """A decoded `cmd_vel` payload (Twist: no stamp)."""

    v_mps: float
    w_radps: float
    stamp_ns: int | None = None
    frame_id: str | None = None


def decode_command(payload: bytes, msg: MsgType) -> CommandSample:
    """A Twist or TwistStamped payload back (tests, and replays of captured samples)."""
    m = _decode(payload, msg)
    if msg is MsgType.TWIST_STAMPED:
        stamp = m.header.stamp
        t = m.twist
        return CommandSample(
            float(t.linear.x),
            float(t.angular.z),
            int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec),
            str(m.header.frame_id),
        )
    return CommandSample(float(m.linear.x), float(m.angular.z))
