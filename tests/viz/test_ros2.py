"""`export --profile ros2`: a rosbag2-style MCAP whose CDR bytes decode with ROS 2's own message
definitions (rosbags' Jazzy typestore, no ROS install) to the recording's values."""

from __future__ import annotations

import math
from pathlib import Path

import msgpack
import pytest
from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from controller.cli import app
from tests.hil.scenario import ROBOTS
from tests.viz.conftest import Runs

pytestmark = [pytest.mark.hil, pytest.mark.timeout(180)]


def test_odometry_twist_and_tf_decode_to_the_recording(runs: Runs, tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    result = CliRunner().invoke(
        app, ["export", str(runs.a), "--out", str(out), "--profile", "ros2"]
    )
    assert result.exit_code == 0, result.output
    with runs.a.open("rb") as f:
        ticks = [
            r
            for r in msgpack.Unpacker(f, raw=False, strict_map_key=False)
            if r.get("kind") == "tick" and r["in"]["states"]
        ]
    store = get_typestore(Stores.ROS2_JAZZY)
    by_topic: dict[str, list[object]] = {}
    with out.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == "ros2"
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            by_topic.setdefault(channel.topic, []).append(
                store.deserialize_cdr(message.data, schema.name)
            )
    for rid in ROBOTS:
        assert len(by_topic[f"/robots/{rid}/odom"]) == len(ticks)
        assert len(by_topic[f"/robots/{rid}/cmd_vel"]) == len(ticks)
    assert len(by_topic["/tf"]) == len(ticks)
    for k in (0, len(ticks) // 2, len(ticks) - 1, *range(0, len(ticks), 53)):
        states = {s["robot"]: s for s in ticks[k]["in"]["states"]}
        commands = {c["robot"]: c for c in ticks[k]["out"]["commands"]}
        for rid in ROBOTS:
            odom = by_topic[f"/robots/{rid}/odom"][k]
            state = states[rid]
            assert odom.__msgtype__ == "nav_msgs/msg/Odometry"  # type: ignore[attr-defined]
            assert odom.header.frame_id == "world" and odom.child_frame_id == rid  # type: ignore[attr-defined]
            stamp = odom.header.stamp  # type: ignore[attr-defined]
            assert stamp.sec * 10**9 + stamp.nanosec == round(state["t"] * 1e9)
            pose = odom.pose.pose  # type: ignore[attr-defined]
            assert (pose.position.x, pose.position.y) == (state["pose"]["x"], state["pose"]["y"])
            theta = 2.0 * math.atan2(pose.orientation.z, pose.orientation.w)
            assert math.remainder(theta - state["pose"]["theta"], math.tau) == pytest.approx(
                0.0, abs=1e-12
            )
            assert odom.twist.twist.linear.x == state["twist"]["v"]  # type: ignore[attr-defined]
            assert odom.twist.twist.angular.z == state["twist"]["w"]  # type: ignore[attr-defined]
            twist = by_topic[f"/robots/{rid}/cmd_vel"][k]
            assert twist.linear.x == commands[rid]["twist"]["v"]  # type: ignore[attr-defined]
            assert twist.angular.z == commands[rid]["twist"]["w"]  # type: ignore[attr-defined]
        children = {t.child_frame_id for t in by_topic["/tf"][k].transforms}  # type: ignore[attr-defined]
        assert set(ROBOTS) <= children


def test_two_lockstep_runs_give_identical_ros2_files(runs: Runs, tmp_path: Path) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for recording, out in ((runs.a, a), (runs.b, b)):
        result = CliRunner().invoke(
            app, ["export", str(recording), "--out", str(out), "--profile", "ros2"]
        )
        assert result.exit_code == 0, result.output
    assert a.read_bytes() == b.read_bytes()
