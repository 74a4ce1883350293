"""The per-robot bridge without Zenoh: rate pairing (one command per state interval, `cmd_seq`
exact), time mapping, sessions from GIDs, command timeout, faults, bad values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controller.service.setup import make_setup
from plant.actuator import DriveLimits
from plant.faults import FaultBook
from protocol.errors import ConfigError
from protocol.messages import Command, FaultKind, FaultSpec, StateFlag, Twist
from ros2.attachment import Attachment
from ros2.bridge import Drop, Outcome, RobotBridge, Timing, yaw_of
from ros2.cdr import OdometrySample
from ros2.drive import default_limits, load_limits
from ros2.robots import Frame, RobotEntry

pytestmark = pytest.mark.timeout(30)
RATE = 20.0
T_NS = 50_000_000
STAMP0 = 1_734_000_000_000_000_000
GID = bytes(range(16))


def odo(k: int, x: float = 0.0, yaw: float = 0.0, v: float = 0.0, **kw: float) -> OdometrySample:
    fields = dict(
        stamp_ns=STAMP0 + k * T_NS,
        frame_id="odom",
        child_frame_id="base_link",
        x_m=x,
        y_m=0.0,
        z_m=0.0,
        qx=0.0,
        qy=0.0,
        qz=math.sin(yaw / 2),
        qw=math.cos(yaw / 2),
        v_mps=v,
        vy_mps=0.0,
        w_radps=0.0,
    )
    fields.update(kw)
    return OdometrySample(**fields)  # type: ignore[arg-type]


# A drive that never limits, for the tests of everything else than the shaping.
FREE = DriveLimits(0.05, 0.3, 1e6, 1e9, 1e10)


def make(
    frame: Frame | None = None, track: float | None = 0.3, limits: DriveLimits = FREE
) -> tuple[RobotBridge, FaultBook]:
    frame = frame or Frame()
    book = FaultBook(("F1",), 1.0 / RATE)
    entry = RobotEntry("F1", "/tb1", frame, track_m=track)
    rng = np.random.default_rng(0)
    return RobotBridge(entry, 7, Timing.for_rate(RATE), book, rng, limits), book


def step(bridge: RobotBridge, k: int, now_ns: int, gid: bytes | None = GID, **kw: float) -> Outcome:
    source = None if gid is None else Attachment(k + 1, 0, gid)
    out = bridge.odometry(odo(k, **kw), source, now_ns, now_ns / 1e9)
    assert isinstance(out, Outcome), out
    return out


def cmd(seq: int, v: float, session: int = 1) -> Command:
    return Command("F1", session, seq, 0, Twist(v, 0.0))


def test_each_state_names_the_command_sent_at_the_previous_sample() -> None:
    bridge, _ = make()
    first = step(bridge, 0, 10 * T_NS)
    assert first.state is not None and first.state.cmd_seq == -1
    assert first.state.flags == int(StateFlag.CMD_TIMEOUT)  # nothing known before
    assert first.send is not None and first.send.v_mps == 0.0  # no command yet: zeros
    assert bridge.command(cmd(0, 0.2), 10 * T_NS + 1) is None
    assert bridge.command(cmd(1, 0.3), 10 * T_NS + 2) is None  # newer: replaces the held one
    second = step(bridge, 1, 11 * T_NS)
    assert second.send is not None and second.send.v_mps == 0.3  # sent at sample 1
    assert second.state is not None and second.state.cmd_seq == -1  # zeros drove 0 -> 1
    third = step(bridge, 2, 12 * T_NS)  # no new command: the held one again
    assert third.send is not None and third.send.v_mps == 0.3
    assert third.state is not None and (third.state.cmd_seq, third.state.flags) == (1, 0)
    assert [third.state.seq, third.state.tick - second.state.tick] == [2, 1]


def test_time_is_the_stamp_on_the_adapters_tick_grid() -> None:
    bridge, _ = make()
    now = 123 * T_NS + 3_000_000  # 3 ms after tick 123
    first = step(bridge, 0, now)
    assert first.state is not None and first.state.tick == 123
    assert first.state.t == pytest.approx(123 / RATE)
    later = bridge.odometry(odo(7), Attachment(9, 0, GID), now + 7 * T_NS, 0.0)
    assert isinstance(later, Outcome) and later.state is not None
    assert later.state.tick == 130 and later.state.t == pytest.approx(130 / RATE)


def test_faster_odometry_is_decimated_with_no_command_between() -> None:
    bridge, _ = make()
    step(bridge, 0, 0)
    fast = bridge.odometry(
        odo(0, stamp_ns=STAMP0 + T_NS // 2), Attachment(2, 0, GID), T_NS // 2, 0.025
    )
    assert fast == Outcome(None, None)


def test_a_new_gid_is_a_restarted_robot_only_once_the_old_one_is_silent() -> None:
    bridge, _ = make()
    first = step(bridge, 0, 0)
    assert first.state is not None
    other = bytes(16)
    assert bridge.odometry(odo(1), Attachment(1, 0, other), T_NS, 0.05) is Drop.OTHER_PUBLISHER
    assert bridge.restarts == 0
    silence_ns = int(Timing.for_rate(RATE).silence_s * 1e9)
    restarted = bridge.odometry(odo(30), Attachment(1, 0, other), 2 * silence_ns, 1.0)
    assert isinstance(restarted, Outcome) and restarted.state is not None
    # The fleet's plant session and the robot's seq and ticks go on: the controller follows
    # one plant session for the whole fleet. What drove the restarted robot is not known.
    assert bridge.restarts == 1
    assert restarted.state.session == first.state.session and restarted.state.seq == 1
    assert restarted.state.tick > first.state.tick
    assert restarted.state.cmd_seq == -1 and restarted.state.flags & StateFlag.CMD_TIMEOUT


def test_ros2dds_starts_a_new_stream_after_a_silence() -> None:
    bridge, _ = make()
    first = step(bridge, 0, 0, gid=None)
    step(bridge, 1, T_NS, gid=None)
    assert bridge.restarts == 0
    out = step(bridge, 40, 40 * T_NS, gid=None)  # 2 s later: longer than the silence
    assert bridge.restarts == 1 and first.state is not None and out.state is not None
    assert out.state.session == first.state.session and out.state.seq == 2
    assert out.state.flags & StateFlag.CMD_TIMEOUT


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"x_m": math.nan}, Drop.NON_FINITE),
        ({"w_radps": math.inf}, Drop.NON_FINITE),
        ({"qw": 0.9}, Drop.BAD_QUATERNION),
        ({"v_mps": 200.0}, Drop.OUT_OF_RANGE),
        ({"stamp_ns": STAMP0 - 1}, Drop.STAMP_BACKWARDS),
        ({"stamp_ns": STAMP0}, Drop.STAMP_BACKWARDS),
    ],
)
def test_bad_values_are_dropped_with_their_reason(changes: dict[str, float], reason: Drop) -> None:
    bridge, _ = make()
    step(bridge, 0, 0)
    sample = odo(1, **changes)
    assert bridge.odometry(sample, Attachment(2, 0, GID), T_NS, 0.05) is reason
    assert bridge.odometry(odo(1), Attachment(1, 0, GID), T_NS, 0.05) is Drop.OLD_SEQ


def test_odometry_frame_is_moved_into_the_world_and_headings_unwrapped() -> None:
    frame = Frame(1.0, 2.0, math.pi / 2)
    bridge, _ = make(frame)
    out = step(bridge, 0, 0, x=1.0, yaw=3.0)
    assert out.state is not None
    assert (out.state.pose.x, out.state.pose.y) == pytest.approx((1.0, 3.0))
    assert out.state.pose.theta == pytest.approx(math.pi / 2 + 3.0)
    out = step(bridge, 1, T_NS, x=1.0, yaw=-3.0)  # crossed ±π: the heading keeps going
    assert out.state is not None
    assert out.state.pose.theta == pytest.approx(math.pi / 2 + 2 * math.pi - 3.0)
    assert yaw_of(0, 0, math.sin(0.5), math.cos(0.5)) == pytest.approx(1.0)


def test_command_timeout_sends_zeros_and_flags_the_next_state() -> None:
    bridge, _ = make()
    bridge.command(cmd(0, 0.4), 0)
    assert step(bridge, 0, 0).send.v_mps == 0.4  # type: ignore[union-attr]
    late = int(Timing.for_rate(RATE).cmd_timeout_s * 1e9) + 2 * T_NS
    out = step(bridge, 1, late)
    assert out.send is not None and out.send.v_mps == 0.0
    after = step(bridge, 2, late + T_NS)
    assert after.state is not None
    assert (after.state.cmd_seq, after.state.flags) == (-1, int(StateFlag.CMD_TIMEOUT))


def test_old_commands_are_refused() -> None:
    bridge, _ = make()
    assert bridge.command(cmd(5, 0.1), 0) is None
    assert bridge.command(cmd(5, 0.2), 1) is not None
    assert bridge.command(cmd(0, 0.2, session=2), 2) is None  # a restarted controller


def test_actuator_faults_shape_the_command_and_sensor_faults_the_state() -> None:
    bridge, book = make()
    bridge.command(cmd(0, 0.5), 0)
    book.set(FaultSpec("F1", FaultKind.LOE, gamma=0.3), 0.0)
    book.set(FaultSpec("F1", FaultKind.BIAS, bias_x_m=0.25), 0.0)
    out = step(bridge, 0, 0, x=1.0)
    assert out.send is not None and out.send.v_mps == pytest.approx(0.35)
    assert out.state is not None and out.state.pose.x == pytest.approx(1.25)
    book.clear()
    book.set(FaultSpec("F1", FaultKind.DROP, probability=1.0), 0.05)
    dropped = step(bridge, 1, T_NS)
    assert dropped.state is None and dropped.send is not None  # the command still goes
    assert step(bridge, 2, 2 * T_NS).state is None
    book.clear()
    back = step(bridge, 3, 3 * T_NS)
    assert back.state is not None and back.state.seq == 3  # dropped states used their seq


def test_a_command_timeout_stops_even_a_stuck_robot() -> None:
    bridge, book = make()
    bridge.command(cmd(0, 0.5), 0)
    step(bridge, 0, 0)
    book.set(FaultSpec("F1", FaultKind.STUCK), 0.05)
    stuck = step(bridge, 1, T_NS)
    assert stuck.send is not None and stuck.send.v_mps == 0.5
    out = step(bridge, 2, int(2e9))
    assert out.send is not None and out.send.v_mps == 0.0


def test_controller_tolerances_keep_their_periods_below_100_hz() -> None:
    slow = make_setup(session=1, rate_hz=20.0).config
    assert (slow.stale_timeout_s, slow.max_sample_dt_s) == pytest.approx((0.5, 0.25))
    nominal = make_setup(session=1, rate_hz=100.0).config
    assert (nominal.stale_timeout_s, nominal.max_sample_dt_s) == (0.1, 0.05)
    fast = make_setup(session=1, rate_hz=500.0).config
    assert (fast.stale_timeout_s, fast.max_sample_dt_s) == (0.1, 0.05)


def test_commands_are_shaped_as_the_controller_predicts_the_drive() -> None:
    """Two controller commands between two samples: the robot gets the second, limited to one
    period's acceleration from the first, which is what RobotLimits.deliver predicts."""
    from controller.core.kinematics import RobotLimits

    bridge, _ = make(limits=default_limits())
    bridge.command(cmd(0, 0.1), 0)
    assert step(bridge, 0, 0).send.v_mps == pytest.approx(0.1)  # type: ignore[union-attr]
    bridge.command(cmd(1, 0.2), 1)
    bridge.command(cmd(2, 0.3), 2)  # the controller accelerates by 0.1 per tick
    sent = step(bridge, 1, T_NS).send
    assert sent is not None
    predicted = RobotLimits().deliver(0.3, 0.0, 0.1, 0.0, 1.0 / RATE)
    assert (sent.v_mps, sent.w_radps) == pytest.approx(predicted)
    assert predicted == pytest.approx((0.2, 0.0))
    late = int(Timing.for_rate(RATE).cmd_timeout_s * 1e9) + 2 * T_NS
    braking = step(bridge, 2, late).send  # timeout: brakes, at 10x the acceleration limit
    assert braking is not None and braking.v_mps == pytest.approx(0.0)


def test_the_drive_model_is_read_from_the_controllers_core_config(tmp_path: Path) -> None:
    example = Path(__file__).resolve().parents[2] / "ros2" / "examples" / "turtlebot4-core.toml"
    limits = load_limits(example)
    assert (limits.wheel_radius_m, limits.track_m) == (0.036, 0.233)
    assert limits.brake_accel_limit_radps2 == pytest.approx(139.0)
    assert load_limits(None) == default_limits()
    bad = tmp_path / "core.toml"
    bad.write_text("[limits]\ntrack_m = 0\n")
    with pytest.raises(ConfigError, match=r"--core-config .*: \[limits\]: track_m must be"):
        load_limits(bad)
