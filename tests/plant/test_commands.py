"""Commands: newest wins, seq filtering per robot and controller session, the timeout brake."""

from __future__ import annotations

import math

import pytest

from plant.actuator import Motion
from plant.scene import default_scene
from plant.sim import SESSIONS_REMEMBERED, Simulator
from protocol.errors import ConfigError, RejectReason
from protocol.messages import Command, StateFlag, Twist
from tests.plant.helpers import Driver, T, spaced_scene

pytestmark = pytest.mark.timeout(60)


def cmd(seq: int, v: float = 0.1, session: int = 1, robot: str = "R0") -> Command:
    return Command(robot, session, seq, 0, Twist(v, 0.0))


def test_before_any_command_robots_hold_still_and_say_so() -> None:
    sim = Simulator(default_scene(), seed=0)
    poses = [s.pose for s in sim.states()]
    for state in sim.states():
        assert state.cmd_seq == -1 and state.state_flags is StateFlag.CMD_TIMEOUT
        assert (state.seq, state.tick, state.t) == (0, 0, 0.0)
    sim.step()
    assert [s.pose for s in sim.states()] == poses
    assert all(s.cmd_seq == -1 and s.flags == 1 for s in sim.states())


def test_the_newest_command_is_applied_from_the_next_step_and_reported() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    assert sim.command(cmd(3, 0.01)) is None
    assert sim.command(cmd(4, 0.02)) is None
    sim.step()
    state = sim.states()[0]
    assert state.cmd_seq == 4 and state.flags == 0
    assert sim.motions()[0] == Motion(0.02, 0.0)


def test_old_and_repeated_seq_are_refused_per_session() -> None:
    sim = Simulator(spaced_scene(2), seed=0)
    assert sim.command(cmd(5)) is None
    assert sim.command(cmd(5)) is RejectReason.OLD_SEQ
    assert sim.command(cmd(4)) is RejectReason.OLD_SEQ
    assert sim.command(cmd(0, robot="R1")) is None  # per robot
    assert sim.command(cmd(0, session=2)) is None  # a new controller session starts afresh
    assert sim.command(cmd(6)) is None  # the first session still counts on its own
    assert sim.command(cmd(1, robot="X")) is RejectReason.UNKNOWN_ROBOT
    sim.step()
    assert sim.states()[0].cmd_seq == 6


def test_forgotten_sessions_are_bounded() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    for session in range(SESSIONS_REMEMBERED + 5):
        assert sim.command(cmd(10, session=session)) is None
    assert len(sim._sessions[0]) == SESSIONS_REMEMBERED


def test_command_timeout_brakes_to_a_stop_within_timeout_plus_100_ms() -> None:
    sim = Simulator(spaced_scene(), seed=0, cmd_timeout_s=0.2)
    driver = Driver(sim)
    driver.ramp_to(1.0, 0.0)  # full speed
    last_cmd_t = sim.t - T  # the last command arrived one tick ago; none from now on
    stopped_at = None
    timeout_flag_at = None
    for _ in range(100):
        before = sim.truths()[0].pose
        sim.step()
        state = sim.states()[0]
        if state.flags & StateFlag.CMD_TIMEOUT and timeout_flag_at is None:
            timeout_flag_at = sim.t
            assert state.cmd_seq == -1
        moved = math.hypot(state.pose.x - before.x, state.pose.y - before.y)
        if stopped_at is None and moved == 0.0:
            stopped_at = sim.t - T  # the pose stopped changing during the last step
    assert timeout_flag_at is not None and stopped_at is not None
    assert timeout_flag_at - last_cmd_t == pytest.approx(0.2 + 2 * T)  # ticks after > 0.2 s
    assert stopped_at - last_cmd_t <= 0.2 + 0.1
    assert sim.states()[0].twist.v == 0.0
    # Commands resume: the flag clears on the next state.
    driver.run(0.1, 0.0, 1)
    assert sim.states()[0].flags == 0 and sim.states()[0].cmd_seq == driver.seq - 1


def test_bad_timing_options_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="whole number"):
        Simulator(default_scene(), physics_dt_s=0.003)
    with pytest.raises(ConfigError, match="whole number"):
        Simulator(default_scene(), physics_dt_s=0.01)  # one step per period is not enough
    with pytest.raises(ConfigError, match="command timeout"):
        Simulator(default_scene(), cmd_timeout_s=0.0)
    with pytest.raises(ConfigError, match="seed"):
        Simulator(default_scene(), seed=-1)
