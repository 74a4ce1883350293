"""Commands: newest wins, one controller session obeyed, seq filtering, the timeout brake."""

from __future__ import annotations

import math

import pytest

from plant.actuator import Motion
from plant.scene import default_scene
from plant.sim import Simulator
from protocol.errors import ConfigError, RejectReason
from protocol.messages import Command, StateFlag, Twist
from protocol.receive import RESYNC_S, SESSIONS_REMEMBERED, Held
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


def test_old_and_repeated_seq_are_refused_and_counted() -> None:
    sim = Simulator(spaced_scene(2), seed=0)
    assert sim.command(cmd(5)) is None
    assert sim.command(cmd(5)) is RejectReason.OLD_SEQ
    assert sim.command(cmd(4)) is RejectReason.OLD_SEQ
    assert sim.command(cmd(0, robot="R1")) is None  # per robot
    assert sim.command(cmd(6)) is None
    assert sim.command(cmd(1, robot="X")) is RejectReason.UNKNOWN_ROBOT
    sim.step()
    assert sim.states()[0].cmd_seq == 6
    assert {r.reason: r.count for r in sim.rejected.snapshot()} == {
        RejectReason.OLD_SEQ: 2,
        RejectReason.UNKNOWN_ROBOT: 1,
    }


def test_a_second_controller_is_refused_while_the_first_is_in_charge() -> None:
    sim = Simulator(spaced_scene(2), seed=0)
    assert sim.command(cmd(0, session=1)) is None
    assert sim.command(cmd(0, session=2)) is RejectReason.SESSION_CONFLICT
    assert sim.command(cmd(1, session=2, robot="R1")) is RejectReason.SESSION_CONFLICT
    assert (sim.controller_session, sim.other_controller_session) == (1, 2)
    assert sim.command(cmd(1, session=1)) is None  # the first one goes on
    sim.step()
    assert sim.states()[0].cmd_seq == 1


def test_a_new_controller_is_obeyed_once_the_old_one_is_gone_and_the_new_one_confirmed() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    assert sim.command(cmd(7, session=1)) is None
    sim.controller_lost()  # its liveliness token went
    assert sim.command(cmd(0, session=2)) is Held.HELD  # one message alone takes nothing over
    assert sim.command(cmd(1, session=2)) is None
    assert sim.controller_session == 2
    assert sim.command(cmd(8, session=1)) is RejectReason.SESSION_CONFLICT
    assert sim.command(cmd(7, session=1)) is RejectReason.OLD_SEQ  # superseded: remembered


def test_a_silent_controller_is_replaced_after_the_resync_time() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    assert sim.command(cmd(0, session=1)) is None
    while sim.t < RESYNC_S - 0.05:
        sim.step()
    assert sim.command(cmd(0, session=2)) is RejectReason.SESSION_CONFLICT
    while sim.t < RESYNC_S + 1e-9:
        sim.step()
    assert sim.command(cmd(0, session=2)) is Held.HELD
    assert sim.command(cmd(1, session=2)) is None


def test_one_forged_seq_cannot_make_the_real_commands_old() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    assert sim.command(cmd(10)) is None
    assert sim.command(cmd(2**63 - 1, v=0.9)) is Held.HELD  # beyond the window: held
    assert sim.command(cmd(11)) is None  # the real stream goes on, and refutes it
    assert sim.rejected.get(RejectReason.SEQ_JUMP) == 1
    assert sim.command(cmd(200)) is Held.HELD  # a real jump (lost commands) ...
    assert sim.command(cmd(201, v=0.3)) is None  # ... is taken when the stream goes on from it
    sim.step()
    assert sim.states()[0].cmd_seq == 201


def test_forgotten_sessions_are_bounded() -> None:
    sim = Simulator(spaced_scene(), seed=0)
    for session in range(SESSIONS_REMEMBERED + 5):
        sim.controller_lost()
        sim.command(cmd(10, session=session))
        sim.command(cmd(11, session=session))
        assert sim.controller_session == session
    assert len(sim._gate._superseded) == SESSIONS_REMEMBERED  # noqa: SLF001 - white box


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
