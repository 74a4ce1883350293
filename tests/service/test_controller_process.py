"""ftc-controller run as a real process over real Zenoh, against a protocol-level fake plant:
status, goal and target commands, bad input counted exactly, and a clean stop."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path

import msgpack
import pytest
import zenoh
from typer.testing import CliRunner

from controller.cli import app
from protocol.codec import decode, encode, to_wire
from protocol.errors import RejectReason
from protocol.messages import Command, GoalReply, Mode, Pose, RobotState, Status, TickDone, Twist
from protocol.session import Role, ZenohSettings, open_session
from tests.fakeplant import FakePlant
from tests.hil.harness import Rig
from tests.netutil import STOP_ALLOWED_S, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(90)]
runner = CliRunner()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    with Rig(tmp_path, fleet="svc") as rig:
        yield rig


def _plant_session(rig: Rig) -> zenoh.Session:
    return open_session(ZenohSettings(listen=(rig.endpoint,), fleet=rig.fleet), Role.LISTENER)


def _status(rig: Rig, predicate: object = None, timeout_s: float = 15.0) -> Status:
    def probe() -> Status | None:
        status = rig.observer.status()
        if status is None:
            return None
        return status if predicate is None or predicate(status) else None  # type: ignore[operator]

    return wait_for(probe, timeout_s, "a matching controller status")


def test_status_goal_target_and_clean_stop(rig: Rig) -> None:
    controller = rig.start_controller()  # before any Zenoh session exists in this process
    with _plant_session(rig) as z, FakePlant(z, rig.keys) as plant:
        rig.wait_alive("controller")
        first = _status(rig, lambda s: all(r.mode is Mode.NOMINAL for r in s.robots) and s.robots)
        assert first.target_settling_s == 7.5  # CoreConfig's default, before the request
        # The loop's thread (the main one) sleeps with 1 ns of timer slack (ftccli.timerslack).
        slack = Path(f"/proc/{controller.pid}/timerslack_ns").read_text().strip()
        assert slack == "1"

        proc = rig.controller_cli("status", "--json", "--once")
        assert proc.returncode == 0, proc.stderr
        wire = json.loads(proc.stdout)
        assert wire["type"] == "status" and [r["robot"] for r in wire["robots"]] == list(
            ("L", "F1", "F2", "F3", "F4")
        )

        flags = ["--connect", rig.endpoint, "--fleet", rig.fleet]
        result = runner.invoke(app, ["goal", "3", "-1.5", "0.5", "--json", *flags])
        assert result.exit_code == 0, result.output
        reply = json.loads(result.stdout)
        assert reply["ok"] is True and reply["waypoints"] == [{"x": 3.0, "y": -1.5, "theta": 0.5}]

        result = runner.invoke(app, ["target", "3.5", *flags])
        assert result.exit_code == 0 and "target settling time 3.5 s" in result.stdout
        # The request reaches the core: the published status says so (or this times out).
        _status(rig, lambda s: s.target_settling_s == 3.5)

        result = runner.invoke(app, ["status", "--once", *flags])
        assert result.exit_code == 0 and "F4" in result.stdout

        code, took = controller.interrupt()
        assert code == 0 and took < STOP_ALLOWED_S
        last = plant.last_commands()
        assert set(last) == {"L", "F1", "F2", "F3", "F4"}
        assert all(c.twist.v == 0.0 and c.twist.w == 0.0 for c in last.values())


def test_commands_exit_3_when_no_controller_runs(rig: Rig) -> None:
    with _plant_session(rig):
        flags = ["--connect", rig.endpoint, "--fleet", rig.fleet]
        for args in (["goal", "1", "1"], ["target", "2"], ["status", "--once"]):
            result = runner.invoke(app, [*args, *flags])
            assert result.exit_code == 3, (args, result.output)
            assert "running" in result.output


def _state_wire(robot: str, seq: int, **pose: float) -> dict[str, object]:
    state = RobotState(robot, 4242, seq, seq, seq * 0.01, Pose(0.0, 0.0, 0.0), Twist(0.0, 0.0), -1)
    wire = to_wire(state)
    if pose:
        wire["pose"] = {"x": 0.0, "y": 0.0, "theta": 0.0, **pose}
    return wire


def test_garbage_is_counted_exactly_and_the_loop_keeps_ticking(rig: Rig) -> None:
    rig.start_controller()
    with _plant_session(rig) as z, FakePlant(z, rig.keys) as plant:
        rig.wait_alive("controller")
        before = _status(rig, lambda s: s.robots and s.robots[0].mode is Mode.NOMINAL)
        assert not before.rejected
        keys = rig.keys
        pack = msgpack.packb
        sent = {
            RejectReason.NOT_MSGPACK: [(keys.state("F1"), b"\xc1 not msgpack")] * 4,
            RejectReason.WRONG_VERSION: [(keys.state("F2"), pack({**_state_wire("F2", 9), "v": 2}))]
            * 3,
            RejectReason.NON_FINITE: [
                (keys.state("F3"), pack(_state_wire("F3", 10**6, x=math.nan)))
            ]
            * 5,
            RejectReason.UNKNOWN_ROBOT: [(keys.state("F9"), pack(_state_wire("F9", 1)))] * 2,
            RejectReason.WRONG_TYPE: [
                (keys.state("L"), pack({**_state_wire("L", 10**6), "seq": "x"}))
            ]
            * 3,
        }
        wait_for(lambda: plant.sent or None, 5.0, "the fake plant's tick 5")
        sent[RejectReason.OLD_SEQ] = [(keys.state(s.robot), encode(s)) for s in plant.sent] * 2
        for messages in sent.values():
            for key, payload in messages:
                plant.put_raw(key, payload)
                time.sleep(0.02)  # slower than one tick: the state ring never overflows
        # One undecodable goal request too: answered ok=false with the reason, and counted.
        replies = list(z.get(keys.controller_goal, payload=b"\xc1", timeout=2.0))
        assert replies and replies[0].ok is not None
        refusal = decode(replies[0].ok.payload.to_bytes(), GoalReply)
        assert not refusal.ok and "not_msgpack" in refusal.reason
        expected = {reason: len(messages) for reason, messages in sent.items()}
        expected[RejectReason.NOT_MSGPACK] += 1
        after = _status(
            rig, lambda s: {r.reason: r.count for r in s.rejected} == expected, timeout_s=10.0
        )
        assert {r.reason: r.count for r in after.rejected} == expected
        later = _status(rig, lambda s: s.tick > after.tick + 50)
        assert all(r.mode is Mode.NOMINAL for r in later.robots)


def test_lockstep_runs_a_tick_on_its_states_or_else_on_its_tick_done(rig: Rig) -> None:
    """Once every robot's state of a tick is in, nothing the plant's TickDone could add is
    missing: the tick runs without it, and the TickDone that comes after is of a tick already
    answered (no second answer). A robot whose state the plant did not send (a `drop` fault)
    leaves the states incomplete: then the tick waits for the TickDone, which lists who was
    sent."""
    rig.start_controller("--lockstep")
    robots = ("L", "F1", "F2", "F3", "F4")
    with _plant_session(rig) as z:
        pubs = {r: z.declare_publisher(rig.keys.state(r)) for r in robots}
        tick_pub = z.declare_publisher(rig.keys.plant_tick)
        cmds = z.declare_subscriber(rig.keys.all_cmds, zenoh.handlers.FifoChannel(256))
        rig.wait_alive("controller")
        answers: list[Command] = []

        def publish(tick: int, senders: tuple[str, ...]) -> None:
            for r in senders:
                state = RobotState(
                    r, 4242, tick, tick, tick * 0.01, Pose(0.0, 0.0, 0.0), Twist(0.0, 0.0), -1
                )
                pubs[r].put(encode(state))

        def answered(tick: int) -> bool | None:
            while (sample := cmds.try_recv()) is not None:
                answers.append(decode(sample.payload.to_bytes(), Command))
            return {c.robot for c in answers if c.tick == tick} == set(robots) or None

        publish(0, robots)
        wait_for(lambda: answered(0), 10.0, "the commands of tick 0, answered on its states")
        tick_pub.put(encode(TickDone(4242, 0, 0.0, robots)))  # late, as a plant's may be
        publish(1, robots[:-1])
        time.sleep(0.5)
        assert answered(1) is None, "tick 1 ran before its TickDone, without F4's state"
        tick_pub.put(encode(TickDone(4242, 1, 0.01, robots[:-1])))
        wait_for(lambda: answered(1), 10.0, "the commands of tick 1, after its TickDone")
        # One answer per robot and tick: the late TickDone of tick 0 ran nothing.
        assert sorted((c.tick, c.robot) for c in answers) == sorted(
            (tick, r) for tick in (0, 1) for r in robots
        )
