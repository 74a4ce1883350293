"""Spec conformance without a ROS runtime: the bytes and names ftc-ros2 puts on the wire,
checked against an independent serializer (mcap-ros2-support), rosbags' type hashes, zenoh's
own serializer and the examples of rmw_zenoh's design document (docs/design.md)."""

from __future__ import annotations

import math

import pytest
import zenoh
import zenoh.ext as ze
from rosbags.typesys import Stores, get_typestore

from ros2 import cdr
from ros2.attachment import ATTACHMENT_LEN, Attachment, BadAttachment, gid_of
from ros2.names import (
    HUMBLE_HASH,
    RIHS01,
    Distro,
    KeyForm,
    MsgType,
    Node,
    Qos,
    Topic,
    data_key,
    type_hash,
)
from tests.ros2 import msgdefs

pytestmark = pytest.mark.timeout(60)
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
STAMP_NS = 1_734_000_123_456_789_012


@pytest.mark.parametrize("msg", list(MsgType))
@pytest.mark.parametrize("store", [Stores.ROS2_JAZZY, Stores.ROS2_KILTED])
def test_type_hashes_are_reps(msg: MsgType, store: Stores) -> None:
    assert get_typestore(store).hash_rihs01(msg.value) == RIHS01[msg]


def test_the_hashes_of_the_issue_and_humbles_literal() -> None:
    assert RIHS01[MsgType.TWIST].endswith(
        "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    )
    assert RIHS01[MsgType.ODOMETRY].startswith("RIHS01_3cc97dc7")
    assert type_hash(MsgType.TWIST, Distro.HUMBLE) == HUMBLE_HASH == "TypeHashNotSupported"


@pytest.mark.parametrize(("v", "w"), [(0.0, 0.0), (0.1, -0.3), (-1.0, 6.5), (1e-9, math.pi)])
def test_twist_bytes_equal_the_independent_serializer(v: float, w: float) -> None:
    ours = cdr.encode_twist(v, w)
    assert ours == msgdefs.encoder(MsgType.TWIST.value)(msgdefs.twist(v, w))
    assert len(ours) == cdr.TWIST_BYTES and ours[:4] == b"\x00\x01\x00\x00"
    back = msgdefs.decoder(MsgType.TWIST.value)(ours)
    assert (back.linear.x, back.angular.z) == (v, w)


@pytest.mark.parametrize("frame", ["base_link", "", "tb1/base_footprint"])
def test_twist_stamped_bytes_equal_the_independent_serializer(frame: str) -> None:
    ours = cdr.encode_twist_stamped(0.25, -0.5, STAMP_NS, frame)
    theirs = msgdefs.encoder(MsgType.TWIST_STAMPED.value)(
        {"header": msgdefs.header(STAMP_NS, frame), "twist": msgdefs.twist(0.25, -0.5)}
    )
    assert ours == theirs
    back = cdr.decode_command(theirs, MsgType.TWIST_STAMPED)
    assert back == cdr.CommandSample(0.25, -0.5, STAMP_NS, frame)


def test_odometry_both_ways() -> None:
    theirs = msgdefs.encoder(MsgType.ODOMETRY.value)(
        msgdefs.odometry(STAMP_NS, 1.5, -2.25, 0.7, 0.2, -0.1)
    )
    assert len(theirs) == 724 and theirs[:4] == b"\x00\x01\x00\x00"
    ours = cdr.decode_odometry(theirs)
    assert ours.stamp_ns == STAMP_NS
    assert (ours.frame_id, ours.child_frame_id) == ("odom", "base_link")
    assert (ours.x_m, ours.y_m, ours.v_mps, ours.w_radps) == (1.5, -2.25, 0.2, -0.1)
    assert ours.qz == pytest.approx(math.sin(0.35)) and ours.qw == pytest.approx(math.cos(0.35))
    assert cdr.encode_odometry(ours) == theirs
    back = msgdefs.decoder(MsgType.ODOMETRY.value)(cdr.encode_odometry(ours))
    assert back.header.stamp.nanosec == STAMP_NS % 1_000_000_000
    assert back.pose.pose.position.y == -2.25


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "bad_cdr"),
        (b"\x07\x07\x00\x00" + bytes(720), "bad_cdr"),
        (None, "wrong_size"),  # truncated
        ("long", "wrong_size"),  # 8 bytes too many
    ],
)
def test_bad_odometry_payloads_raise_one_error(payload: bytes | str | None, reason: str) -> None:
    good = msgdefs.encoder(MsgType.ODOMETRY.value)(msgdefs.odometry(STAMP_NS, 0, 0, 0, 0, 0))
    data = good[:-9] if payload is None else good + bytes(8) if payload == "long" else payload
    assert isinstance(data, bytes)
    with pytest.raises(cdr.CdrError) as info:
        cdr.decode_odometry(data)
    assert info.value.reason == reason


def test_attachment_is_zenohs_own_serialization() -> None:
    gid = bytes(range(16))
    ours = Attachment(7, STAMP_NS, gid).to_bytes()
    theirs = ze.z_serialize((ze.Int64(7), ze.Int64(STAMP_NS), gid)).to_bytes()
    assert ours == theirs and len(ours) == ATTACHMENT_LEN
    assert ze.z_deserialize(tuple[ze.Int64, ze.Int64, bytes], zenoh.ZBytes(ours)) == (
        7,
        STAMP_NS,
        gid,
    )
    assert Attachment.from_bytes(theirs) == Attachment(7, STAMP_NS, gid)


@pytest.mark.parametrize(
    "data",
    [b"", bytes(32), bytes(34), b"\x01" + bytes(15) + b"\x0f" + bytes(16), b"source_gid=abc"],
)
def test_other_attachments_are_refused(data: bytes) -> None:
    with pytest.raises(BadAttachment):
        Attachment.from_bytes(data)


def test_data_keys_match_the_design_document() -> None:
    string = "std_msgs::msg::dds_::String_"
    assert data_key(0, "/chatter", string, STRING_HASH) == f"0/chatter/{string}/{STRING_HASH}"
    assert data_key(0, "/robot1/chatter", string, STRING_HASH).startswith("0/robot1/chatter/")
    cmd = Topic("/F1", "cmd_vel", MsgType.TWIST)
    assert cmd.key(KeyForm.RMW_ZENOH, 0, Distro.JAZZY) == (
        "0/F1/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    )
    assert cmd.key(KeyForm.RMW_ZENOH, 3, Distro.HUMBLE).endswith("Twist_/TypeHashNotSupported")
    assert cmd.key(KeyForm.ROS2DDS, 0, Distro.JAZZY) == "F1/cmd_vel"
    root = Topic("/", "odom", MsgType.ODOMETRY)
    assert root.key(KeyForm.ROS2DDS, 0, Distro.JAZZY) == "odom"
    assert root.key(KeyForm.RMW_ZENOH, 0, Distro.KILTED).startswith(
        "0/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc97dc7"
    )


def test_tokens_match_the_design_document() -> None:
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    listener = Node(2, zid, name="listener")
    assert listener.token() == f"@ros2_lv/2/{zid}/0/0/NN/%/%/listener"
    string = "std_msgs::msg::dds_::String_"
    assert listener.raw_entity_token(
        10, "MS", "/chatter", string, STRING_HASH, Qos(10).token()
    ) == (f"@ros2_lv/2/{zid}/0/10/MS/%/%/listener/%chatter/{string}/{STRING_HASH}/::,10:,:,:,,")
    talker = Node(2, "8b20917502ee955ac4476e0266340d5c", name="talker")
    assert talker.raw_entity_token(10, "MP", "/chatter", string, STRING_HASH, Qos(7).token()) == (
        f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/{string}/"
        f"{STRING_HASH}/::,7:,:,:,,"
    )
    assert Qos(42).token() == "::,:,:,:,," and Qos(1, best_effort=True).token() == "2::,1:,:,:,,"


def test_the_adapters_own_tokens() -> None:
    node = Node(0, "0123456789abcdef0123456789abcdef")
    cmd = Topic("/tb1", "cmd_vel", MsgType.TWIST_STAMPED)
    token = node.entity_token(2, True, cmd, Distro.JAZZY, Qos())
    assert token == (
        "@ros2_lv/0/0123456789abcdef0123456789abcdef/0/2/MP/%/%/ftc_ros2/%tb1%cmd_vel/"
        "geometry_msgs::msg::dds_::TwistStamped_/"
        "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64/::,1:,:,:,,"
    )
    assert len(gid_of(token)) == 16 and gid_of(token) != gid_of(token + "x")
