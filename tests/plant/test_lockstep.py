"""`ftc-plant run --lockstep`: the plant advances only as commands arrive, and counts timeouts."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import zenoh

from plant.scene import default_scene
from protocol import Keys, decode, encode
from protocol.messages import (
    Command,
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    PlantStatus,
    RobotState,
    Twist,
)
from protocol.query import ask
from protocol.session import Role, ZenohSettings, open_session
from tests.netutil import STOP_ALLOWED_S, wait_for
from tests.plant.plantproc import running_plant

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(120)]

KEYS = Keys()
ROBOTS = default_scene().ids
TIMEOUT_S = 0.3


def test_lockstep_advances_on_commands_and_counts_timeouts(tmp_path: Path) -> None:
    with (
        running_plant(tmp_path, "--lockstep", "--lockstep-timeout", str(TIMEOUT_S)) as plant,
        open_session(ZenohSettings(connect=(plant.endpoint,)), Role.CONNECTOR) as z,
    ):
        rings = {
            r: z.declare_subscriber(KEYS.state(r), zenoh.handlers.RingChannel(8)) for r in ROBOTS
        }
        status = z.declare_subscriber(KEYS.plant_status, zenoh.handlers.RingChannel(1))
        pubs = {r: z.declare_publisher(KEYS.cmd(r)) for r in ROBOTS}

        def last_status() -> PlantStatus:
            sample = wait_for(status.try_recv, 10.0, "a plant status")
            return decode(sample.payload.to_bytes(), PlantStatus)

        def states_of(tick: int) -> dict[str, RobotState]:
            got: dict[str, RobotState] = {}

            def probe() -> bool | None:
                for robot, ring in rings.items():
                    while (sample := ring.try_recv()) is not None:
                        state = decode(sample.payload.to_bytes(), RobotState)
                        assert state.tick == tick, f"{robot}: tick {state.tick}, wanted {tick}"
                        got[robot] = state
                return True if len(got) == len(ROBOTS) else None

            wait_for(probe, 10.0, f"the states of tick {tick}")
            return got

        # Until the controller's token appears, the plant does not even publish tick 0.
        first = last_status()
        assert first.lockstep and first.tick == 0
        time.sleep(0.5)
        assert all(ring.try_recv() is None for ring in rings.values())
        token = z.liveliness().declare_token(KEYS.alive_controller)

        seq = 0
        for tick in range(30):
            states = states_of(tick)
            for robot, state in states.items():
                assert state.cmd_seq == (seq - 1 if tick else -1)
                pubs[robot].put(encode(Command(robot, 4242, seq, tick, Twist(0.2, 0.1))))
            seq += 1
        # 30 answered ticks took far less than one timeout each, and none timed out.
        states_of(30)
        assert last_status().lockstep_timeouts == 0

        # No answer: the plant waits the timeout, then steps anyway, and counts it.
        start = time.monotonic()
        states = states_of(31)
        assert time.monotonic() - start >= TIMEOUT_S * 0.9
        assert all(s.cmd_seq == seq - 1 for s in states.values())  # the last command holds
        # An answer from four robots of five is not enough either.
        start = time.monotonic()
        for robot in ROBOTS[:4]:
            pubs[robot].put(encode(Command(robot, 4242, seq, 31, Twist(0.2, 0.1))))
        states_of(32)
        assert time.monotonic() - start >= TIMEOUT_S * 0.9
        timeouts = wait_for(
            lambda: (s := last_status()).lockstep_timeouts >= 2 and s or None, 10.0, "2 timeouts"
        )
        assert timeouts.lockstep_timeouts == 2 + (timeouts.tick - 32)
        token.undeclare()
        code, took_s = plant.interrupt()
        assert code == 0 and took_s < STOP_ALLOWED_S


def test_a_lockstep_plant_waiting_for_its_controller_stops_on_sigint(tmp_path: Path) -> None:
    with running_plant(tmp_path, "--lockstep") as plant:
        wait_for(
            lambda: True if "waiting for ftc/default/alive/controller" in plant.stderr() else None,
            10.0,
            "the plant waiting for its controller",
        )
        code, took_s = plant.interrupt()
        assert code == 0 and took_s < STOP_ALLOWED_S
        assert "stopped at tick 0" in plant.stderr()


def test_a_fault_set_over_the_wire_acts_from_its_start_tick(tmp_path: Path) -> None:
    """End to end in lockstep: drive L straight, inject loe 0.3 through the queryable, and see
    the measured speed drop to 0.7 v from the step starting at the fault's start_t."""
    with (
        running_plant(tmp_path, "--lockstep") as plant,
        open_session(ZenohSettings(connect=(plant.endpoint,)), Role.CONNECTOR) as z,
    ):
        rings = {
            r: z.declare_subscriber(KEYS.state(r), zenoh.handlers.RingChannel(8)) for r in ROBOTS
        }
        pubs = {r: z.declare_publisher(KEYS.cmd(r)) for r in ROBOTS}
        token = z.liveliness().declare_token(KEYS.alive_controller)

        def states_of(tick: int) -> dict[str, RobotState]:
            got: dict[str, RobotState] = {}

            def probe() -> bool | None:
                for robot, ring in rings.items():
                    while (sample := ring.try_recv()) is not None:
                        state = decode(sample.payload.to_bytes(), RobotState)
                        assert state.tick == tick
                        got[robot] = state
                return True if len(got) == len(ROBOTS) else None

            wait_for(probe, 10.0, f"the states of tick {tick}")
            return got

        speeds: list[float] = []
        start_tick = None
        previous = None
        for tick in range(80):
            states = states_of(tick)
            lead = states["L"]
            if previous is not None:
                dx, dy = lead.pose.x - previous.pose.x, lead.pose.y - previous.pose.y
                speeds.append((dx * dx + dy * dy) ** 0.5 / 0.01)
            previous = lead
            if tick == 60:
                spec = FaultSpec(robot="L", kind=FaultKind.LOE, gamma=0.3)
                reply = ask(
                    z, KEYS.plant_fault, FaultRequest(FaultOp.SET, spec=spec), FaultReply, 5.0
                )
                assert reply is not None and reply.ok and reply.fault is not None
                start_tick = round(reply.fault.start_t / 0.01)
                assert start_tick == 60  # the plant is waiting at tick 60: the next step
            v = min(0.5, 0.02 * (tick + 1))  # within the acceleration limit
            for robot in ROBOTS:
                pubs[robot].put(encode(Command(robot, 77, tick, tick, Twist(v, 0.0))))
        # speeds[k] is the speed during step k -> k+1.
        assert speeds[59] == pytest.approx(0.5, abs=1e-9)
        assert all(s == pytest.approx(0.35, abs=1e-9) for s in speeds[60:])
        token.undeclare()
