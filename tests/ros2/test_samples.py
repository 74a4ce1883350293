"""Replay samples captured on real ROS 2 machines (tests/ros2/samples/README.md), when any."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from protocol.session import Role, ZenohSettings, open_session
from ros2 import cdr
from ros2.attachment import Attachment
from ros2.intake import Accepted, OdometryIntake
from ros2.names import HUMBLE_HASH, RIHS01, Distro, KeyForm, MsgType
from ros2.robots import RobotEntry
from tests.netutil import endpoint, free_port
from tests.ros2 import msgdefs

pytestmark = pytest.mark.timeout(60)
FOLDER = Path(__file__).parent / "samples"
FILES = sorted(FOLDER.glob("*.json"))
BIN = Path(sys.executable).parent


def _load(path: Path) -> dict[str, Any]:
    record: dict[str, Any] = json.loads(path.read_text())
    return record


if FILES:  # captured on real machines (samples/README.md); the capture test below runs always

    @pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
    def test_a_real_sample_is_what_the_adapter_expects(path: Path) -> None:
        check(path)


@pytest.mark.zenoh
def test_capture_writes_files_the_replay_reads(tmp_path: Path) -> None:
    """`ftc-ros2 capture` on a publisher playing a robot, then the same checks as above."""
    port = free_port()
    key = f"0/tb1/odom/{MsgType.ODOMETRY.dds_name}/{RIHS01[MsgType.ODOMETRY]}"
    odom = msgdefs.encoder(MsgType.ODOMETRY.value)(msgdefs.odometry(10**18, 1, 2, 0.5, 0.1, 0))
    settings = ZenohSettings(listen=(endpoint(port),))
    with open_session(settings, Role.LISTENER) as session:
        proc = subprocess.Popen(
            [
                str(BIN / "ftc-ros2"),
                "capture",
                "0/tb1/odom/**",
                "--out",
                str(tmp_path),
                "--count",
                "2",
                "-e",
                endpoint(port),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            seq = 0
            while proc.poll() is None and seq < 500:
                seq += 1
                gid = bytes(range(16))
                attachment = Attachment(seq, 0, gid).to_bytes()
                session.put(key, odom, attachment=attachment)
                time.sleep(0.02)
            out, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    assert proc.returncode == 0, out
    files = sorted(tmp_path.glob("*.json"))
    assert len(files) == 2, out
    for path in files:
        check(path)


def check(path: Path) -> None:
    record = _load(path)
    key, payload = record["key"], bytes.fromhex(record["payload"])
    msg = MsgType(record["type"])
    attachment = None if record["attachment"] is None else bytes.fromhex(record["attachment"])
    chunks = key.split("/")
    rmw_zenoh = chunks[-1].startswith("RIHS01_") or chunks[-1] == HUMBLE_HASH
    if rmw_zenoh:
        assert chunks[-2] == msg.dds_name
        assert chunks[-1] in (RIHS01[msg], HUMBLE_HASH)
        assert attachment is not None
        Attachment.from_bytes(attachment)
    if msg is MsgType.ODOMETRY:
        ours = cdr.decode_odometry(payload)
        theirs = msgdefs.decoder(msg.value)(payload)
        assert ours.stamp_ns == theirs.header.stamp.sec * 10**9 + theirs.header.stamp.nanosec
        assert ours.x_m == theirs.pose.pose.position.x
        assert ours.w_radps == theirs.twist.twist.angular.z
        if rmw_zenoh:
            topic = "/".join(chunks[1:-2])
            namespace, _, name = ("/" + topic).rpartition("/")
            distro = Distro.HUMBLE if chunks[-1] == HUMBLE_HASH else Distro.JAZZY
            entry = RobotEntry("R", namespace or "/", odom_topic=name)
            intake = OdometryIntake([entry], KeyForm.RMW_ZENOH, int(chunks[0]), distro)
            assert isinstance(intake.take(key, payload, attachment), Accepted)
    else:
        command = cdr.decode_command(payload, msg)
        again = cdr.encode_command(
            msg, command.v_mps, command.w_radps, command.stamp_ns or 0, command.frame_id or ""
        )
        decoded = msgdefs.decoder(msg.value)(payload)
        twist = decoded.twist if msg is MsgType.TWIST_STAMPED else decoded
        if (twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y) == (0, 0, 0, 0):
            assert again == payload
