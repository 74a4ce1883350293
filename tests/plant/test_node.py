"""`ftc-plant run` over Zenoh: what it publishes, what it survives, how it stops."""

from __future__ import annotations

import math
import random
import signal
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import msgpack
import pytest
import zenoh

from plant.scene import default_scene
from protocol import DecodeError, Keys, RejectReason, decode, encode, to_wire
from protocol.messages import (
    Command,
    FaultOp,
    FaultReply,
    FaultRequest,
    PlantStatus,
    Pose,
    RobotState,
    RobotTruth,
    Twist,
)
from protocol.session import Role, ZenohSettings, open_session
from tests.netutil import STOP_ALLOWED_S, wait_for
from tests.plant.plantproc import PlantProcess, cli, running_plant

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(120)]

KEYS = Keys()
ROBOTS = default_scene().ids


@contextmanager
def peer(plant: PlantProcess) -> Iterator[zenoh.Session]:
    with open_session(ZenohSettings(connect=(plant.endpoint,)), Role.CONNECTOR) as session:
        yield session


def matched(entity: zenoh.Publisher | zenoh.Querier) -> bool:
    status: object = entity.matching_status
    return bool(getattr(status, "matching", status))


class StatusWatch:
    def __init__(self, session: zenoh.Session) -> None:
        self.sub = session.declare_subscriber(KEYS.plant_status, zenoh.handlers.RingChannel(1))
        self.last: PlantStatus | None = None

    def poll(self) -> PlantStatus | None:
        sample = self.sub.try_recv()
        if sample is not None:
            self.last = decode(sample.payload.to_bytes(), PlantStatus)
        return self.last

    def until(
        self, what: str, check: Callable[[PlantStatus], bool], timeout_s: float = 10.0
    ) -> PlantStatus:
        def probe() -> PlantStatus | None:
            status = self.poll()
            return status if status is not None and check(status) else None

        return wait_for(probe, timeout_s, what)


def test_states_truths_status_and_liveliness(tmp_path: Path) -> None:
    with running_plant(tmp_path, "--seed", "3") as plant, peer(plant) as z:
        states = z.declare_subscriber(KEYS.all_states, zenoh.handlers.RingChannel(64))
        truths = z.declare_subscriber(KEYS.all_truths, zenoh.handlers.RingChannel(64))
        alive = z.liveliness().declare_subscriber(
            KEYS.alive_plant, zenoh.handlers.RingChannel(8), history=True
        )
        token = wait_for(alive.try_recv, 10.0, "the plant's liveliness token")
        assert str(token.key_expr) == KEYS.alive_plant and token.kind == zenoh.SampleKind.PUT
        watch = StatusWatch(z)
        status = watch.until("a status", lambda s: s.tick > 0)
        assert status.lockstep is False and status.active_faults == 0 and status.rejected == ()
        seen: list[RobotState] = []
        wait_for(
            lambda: (seen.extend(_drain(states, RobotState)) or None) if len(seen) < 50 else True,
            10.0,
            "50 states",
        )
        assert {s.robot for s in seen} == set(ROBOTS)
        assert len({s.session for s in seen}) == 1 and seen[0].session == status.session
        for s in seen:
            assert s.seq == s.tick and s.t == pytest.approx(s.tick * 0.01)
            assert s.cmd_seq == -1 and s.flags == 1  # no controller: braking, flagged
        truth = wait_for(lambda: next(iter(_drain(truths, RobotTruth)), None), 10.0, "a truth")
        assert truth.session == status.session
        # The stepping thread (the main one) sleeps with 1 ns of timer slack (ftccli.timerslack).
        assert Path(f"/proc/{plant.proc.pid}/timerslack_ns").read_text().strip() == "1"
        # Truths are put only while someone subscribes (matching listeners): a subscriber
        # declared after the last one went gets them again.
        truths.undeclare()
        time.sleep(0.2)
        again = z.declare_subscriber(KEYS.truth("F2"), zenoh.handlers.RingChannel(64))
        truth = wait_for(lambda: next(iter(_drain(again, RobotTruth)), None), 10.0, "truth again")
        assert truth.robot == "F2" and truth.tick > status.tick
        code, took_s = plant.interrupt(signal.SIGTERM)
        assert code == 0 and took_s < STOP_ALLOWED_S
        gone = wait_for(alive.try_recv, 10.0, "the token's deletion")
        assert gone.kind == zenoh.SampleKind.DELETE


def _drain(sub: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], cls: type[Any]) -> list[Any]:
    out = []
    while (sample := sub.try_recv()) is not None:
        out.append(decode(sample.payload.to_bytes(), cls))
    return out


def _reason(payload: bytes, robot: str) -> RejectReason:
    try:
        decode(payload, Command, robots={robot})
    except DecodeError as exc:
        return exc.reason
    raise AssertionError("this payload decodes")


def test_garbage_on_command_keys_is_counted_exactly_and_stops_nothing(tmp_path: Path) -> None:
    with running_plant(tmp_path) as plant, peer(plant) as z:
        watch = StatusWatch(z)
        first = watch.until("a status", lambda s: True)
        f1_states = z.declare_subscriber(KEYS.state("F1"), zenoh.handlers.RingChannel(8))
        pub = z.declare_publisher(KEYS.cmd("F1"))
        wait_for(lambda: matched(pub) or None, 10.0, "the plant's F1 command subscriber")
        good = Command("F1", 1234, 5, 0, Twist(0.1, 0.0))
        wire = to_wire(good)
        nan = msgpack.packb({**wire, "twist": {"v": math.nan, "w": 0.0}})
        junk = random.Random(7).randbytes(40)
        f9 = encode(Command("F9", 1234, 1, 0, Twist(0.1, 0.0)))
        cases: list[tuple[zenoh.Publisher, bytes, RejectReason | None]] = [
            (pub, b"\xc1 not msgpack", RejectReason.NOT_MSGPACK),
            (pub, junk, _reason(junk, "F1")),
            (pub, msgpack.packb({**wire, "v": 2}), RejectReason.WRONG_VERSION),
            (pub, nan, RejectReason.NON_FINITE),
            (pub, encode(Command("F2", 1234, 1, 0, Twist(0.1, 0.0))), RejectReason.UNKNOWN_ROBOT),
            (pub, f9, RejectReason.UNKNOWN_ROBOT),
            (pub, b"\x00" * 70_000, RejectReason.OVERSIZE),
            (pub, encode(RobotState("F1", 1, 0, 0, 0.0, Pose(0, 0, 0), Twist(0, 0), -1)),
             RejectReason.UNEXPECTED_TYPE),
            (pub, encode(good), None),  # accepted
            (pub, encode(good), RejectReason.OLD_SEQ),  # replayed
            (pub, encode(Command("F1", 1234, 4, 0, Twist(0.1, 0.0))), RejectReason.OLD_SEQ),
            # another controller session while 1234 is in charge (it sent less than 1 s ago)
            (pub, encode(Command("F1", 1234, 6, 0, Twist(0.1, 0.0))), None),
            (pub, encode(Command("F1", 999, 0, 0, Twist(0.1, 0.0))), RejectReason.SESSION_CONFLICT),
            # a forged jump is held, then refuted by the stream going on where it was
            (pub, encode(Command("F1", 1234, 10**6, 0, Twist(0.9, 0.0))), None),
            (pub, encode(Command("F1", 1234, 7, 0, Twist(0.1, 0.0))), RejectReason.SEQ_JUMP),
        ]  # fmt: skip
        expected: Counter[RejectReason] = Counter()
        for publisher, payload, reason in cases:
            before = watch.poll()
            assert before is not None
            publisher.put(payload)
            if reason is None and decode(payload, Command).seq == 10**6:
                continue  # held: nothing to see until the next command
            if reason is None:
                # Accepted: wait until a state reports it in effect, so that the next case
                # cannot overwrite it before it is read.
                seq = decode(payload, Command).seq
                wait_for(
                    lambda seq=seq: (
                        any(s.cmd_seq == seq for s in _drain(f1_states, RobotState)) or None
                    ),
                    10.0,
                    f"command {seq} in effect",
                )
                continue
            expected[reason] += 1
            watch.until(
                f"{reason} counted",
                lambda s: {r.reason: r.count for r in s.rejected} == dict(expected),
            )
        # A garbled fault query is answered ok = false with the decoder's reason, and counted.
        replies = list(z.get(KEYS.plant_fault, payload=b"\xc1", timeout=5.0))
        assert len(replies) == 1 and replies[0].ok is not None
        reply = decode(replies[0].ok.payload.to_bytes(), FaultReply)
        assert reply.ok is False and reply.reason.startswith("bad request: not_msgpack")
        expected[RejectReason.NOT_MSGPACK] += 1
        last = watch.until(
            "the query counted", lambda s: {r.reason: r.count for r in s.rejected} == dict(expected)
        )
        assert last.tick > first.tick and plant.proc.poll() is None
        code, _ = plant.interrupt()
        assert code == 0


def test_a_fault_request_out_of_range_on_the_wire_is_refused_with_the_reason(
    tmp_path: Path,
) -> None:
    with running_plant(tmp_path) as plant, peer(plant) as z:
        request = to_wire(FaultRequest(FaultOp.LIST))
        bad = msgpack.packb(
            {**request, "op": "set", "spec": {"robot": "F4", "kind": "loe", "gamma": 1.5}}
        )
        querier = z.declare_querier(KEYS.plant_fault, timeout=5.0)
        wait_for(lambda: matched(querier) or None, 10.0, "the fault queryable")
        replies = list(querier.get(payload=bad))
        assert len(replies) == 1 and replies[0].ok is not None
        reply = decode(replies[0].ok.payload.to_bytes(), FaultReply)
        assert not reply.ok
        assert reply.reason == "bad request: out_of_range: spec.gamma: must be in [0, 1], got 1.5"


def test_duration_stops_the_plant_by_itself(tmp_path: Path) -> None:
    with running_plant(tmp_path, "--duration", "0.5") as plant:
        assert plant.proc.wait(timeout=20) == 0
        assert "stopped at tick 50 (t=0.500 s)" in plant.stderr()


def test_fault_schedule_is_applied_at_start(tmp_path: Path) -> None:
    schedule = tmp_path / "faults.toml"
    schedule.write_text(
        '[[fault]]\nrobot = "L"\nkind = "loe"\ngamma = 0.5\nat_s = 1.0\n\n'
        '[[fault]]\nrobot = "F2"\nkind = "noise"\nsigma_pos_m = 0.01\nduration_s = 100\n'
    )
    with running_plant(tmp_path, "--fault-schedule", str(schedule)) as plant:
        out = cli("fault", "list", "--connect", plant.endpoint)
        assert out.returncode == 0, out.stderr
        lines = out.stdout.splitlines()
        assert lines[0] == "fault 1: loe on L (gamma=0.5), from t=1.000 s until cleared"
        assert lines[1].startswith("fault 2: noise on F2 (sigma_pos_m=0.01), from t=0.000 s")
        assert "2 scheduled faults" in plant.stderr()


@pytest.mark.parametrize(
    ("args", "files", "message"),
    [
        (["--scene", "{tmp}/missing.toml"], {}, "no such file"),
        (["--physics-dt", "0.003"], {}, "whole number"),
        (["--rate", "0"], {}, "--rate must be a number in [1, 1000] Hz"),
        (["--fault-schedule", "{tmp}/f.toml"], {"f.toml": '[[fault]]\nrobot="F9"\nkind="stuck"'},
         "fault #1: unknown robot 'F9' (known: L, F1, F2, F3, F4)"),
        (["--fault-schedule", "{tmp}/f.toml"],
         {"f.toml": '[[fault]]\nrobot="L"\nkind="loe"\ngamma=2'}, "fault #1: gamma: must be in"),
        (["--fault-schedule", "{tmp}/f.toml"], {"f.toml": '[[fault]]\nrobot="L"\nkind="lo"'},
         "fault #1: unknown kind 'lo'"),
        (["--scene", "{tmp}/s.toml"], {"s.toml": "[[robot]]\nid='A'\nmas_kg=1"}, "unknown key"),
    ],
)  # fmt: skip
def test_bad_run_options_exit_2_with_the_reason(
    tmp_path: Path, args: list[str], files: dict[str, str], message: str
) -> None:
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    out = cli(
        "run", *(a.replace("{tmp}", str(tmp_path)) for a in args), "--listen", "tcp/127.0.0.1:9"
    )
    assert out.returncode == 2, out.stderr
    assert message in out.stderr
