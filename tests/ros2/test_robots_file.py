"""The robots file is checked whole at start: every mistake refused with the file and the entry
at fault, by `ftc-ros2 run` (exit 2, before any Zenoh) as by the loader."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from protocol.errors import ConfigError
from ros2.names import MsgType
from ros2.robots import Frame, load_robots, parse_robots

pytestmark = pytest.mark.timeout(60)
BIN = Path(sys.executable).parent
EXAMPLE = Path(__file__).resolve().parents[2] / "ros2" / "examples" / "turtlebot4.toml"


def test_the_example_file_is_valid() -> None:
    robots = load_robots(EXAMPLE)
    assert [r.id for r in robots] == ["L", "F1", "F2", "F3", "F4"]
    assert robots[1].namespace == "/tb2" and robots[1].odom_frame == Frame(-1.0, 1.0, 0.0)
    assert robots[0].cmd_type is MsgType.TWIST and robots[0].track_m == 0.233


def test_defaults_and_overrides() -> None:
    (robot,) = parse_robots(
        {
            "defaults": {"cmd_type": "TwistStamped", "odom_topic": "diff/odom"},
            "robot": [{"id": "F1", "namespace": "/", "cmd_topic": "base/cmd_vel"}],
        }
    )
    assert robot.cmd_type is MsgType.TWIST_STAMPED and robot.odom.fully_qualified == "/diff/odom"
    assert robot.cmd.fully_qualified == "/base/cmd_vel" and robot.track_m is None


@pytest.mark.parametrize(
    ("robots", "message"),
    [
        (
            [{"id": "F1", "namespace": "/a"}, {"id": "F1", "namespace": "/b"}],
            "robot 'F1': listed twice",
        ),
        ([{"id": "F1", "namespace": "tb1"}], "robot 'F1': namespace 'tb1' must start with '/'"),
        ([{"id": "F1", "namespace": "/tb 1"}], "robot 'F1': namespace '/tb 1': 'tb 1' is not"),
        ([{"id": "F1", "namespace": "/1tb"}], "is not a ROS name token"),
        ([{"id": "F1", "namespace": "/a/"}], "must not end with '/'"),
        ([{"id": "F1"}], "robot 'F1': namespace is required"),
        ([{"id": "F1", "namespace": "/a", "cmd_type": "Twist3"}], "robot 'F1': cmd_type must be"),
        ([{"id": "F/1", "namespace": "/a"}], "robot #1: id"),
        ([{"id": "F1", "namespace": "/a", "speed": 1}], "robot 'F1': unknown key 'speed'"),
        ([{"id": "F1", "namespace": "/a", "odom_frame": {"x_m": "1"}}], "x_m must be a number"),
        ([{"id": "F1", "namespace": "/a", "track_m": 0}], "track_m must be > 0"),
        ([{"id": "F1", "namespace": "/a"}, {"id": "F2", "namespace": "/a"}], "already robot 'F1'"),
        ([], "needs at least one [[robot]]"),
    ],
)
def test_mistakes_name_the_entry(robots: list[dict[str, object]], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_robots({"robot": robots}, "--robots fleet.toml")
    assert str(info.value).startswith("--robots fleet.toml: ")
    assert message in str(info.value)


def test_run_refuses_a_bad_file_before_zenoh(tmp_path: Path) -> None:
    bad = tmp_path / "fleet.toml"
    bad.write_text('[[robot]]\nid = "L"\nnamespace = "/tb1"\ncmd_type = "Pose"\n')
    proc = subprocess.run(
        [str(BIN / "ftc-ros2"), "run", "--robots", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert f"--robots {bad}: robot 'L': cmd_type must be one of Twist, TwistStamped" in proc.stderr


def test_keys_prints_every_key_and_token() -> None:
    proc = subprocess.run(
        [str(BIN / "ftc-ros2"), "keys", "--robots", str(EXAMPLE), "--domain", "7"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert "node token   @ros2_lv/7/<zid>/0/0/NN/%/%/ftc_ros2" in proc.stdout
    assert (
        "0/tb1/odom" not in proc.stdout
        and "7/tb1/odom/nav_msgs::msg::dds_::Odometry_/" in proc.stdout
    )
    dds = subprocess.run(
        [str(BIN / "ftc-ros2"), "keys", "--robots", str(EXAMPLE), "--keys", "ros2dds"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    assert "cmd_vel    tb5/cmd_vel (geometry_msgs/msg/Twist)" in dds and "token" not in dds


CORE_EXAMPLE = EXAMPLE.with_name("turtlebot4-core.toml")


def test_the_controllers_core_config_for_a_turtlebot(tmp_path: Path) -> None:
    from controller.service.setup import load_core_config, make_setup

    config = load_core_config(CORE_EXAMPLE)
    assert config.limits.v_max_mps == pytest.approx(0.306)
    assert config.leader_speed_max_mps == 0.15 and config.x_max == 5.0  # the rest: defaults
    setup = make_setup(session=1, rate_hz=20.0, base=config)
    assert setup.config.period_s == 0.05 and setup.config.limits == config.limits
    for text, message in [
        ("period_s = 0.05", "period_s is set by --rate"),
        ("x_maxx = 3", "unknown key 'x_maxx'"),
        ("[limits]\nwheel = 1", "[limits]: unknown key 'wheel'"),
        ("[limits]\ntrack_m = -1", "limits.track_m must be a finite number > 0"),
        ('strategy = "sometimes"', "strategy"),
    ]:
        bad = tmp_path / "core.toml"
        bad.write_text(text + "\n")
        with pytest.raises(ConfigError) as info:
            load_core_config(bad)
        assert str(info.value).startswith(f"--core-config {bad}: "), info.value
        assert message in str(info.value)


def test_run_without_rosbags_says_how_to_install_it(tmp_path: Path) -> None:
    script = (
        "import sys; sys.modules['rosbags'] = None; sys.modules['rosbags.typesys'] = None\n"
        "from ros2.cli import main\n"
        f"sys.argv = ['ftc-ros2', 'run', '--robots', {str(EXAMPLE)!r}]\n"
        "main()\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2, proc.stderr
    assert "ftc-ros2 needs rosbags: pip install 'ftc-formation[ros2]'" in proc.stderr
