"""Two real Zenoh sessions on a free loopback port: the wire contract end to end."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest
import zenoh

from protocol import decode, encode
from protocol.errors import ConfigError
from protocol.messages import (
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    Pose,
    RobotState,
    Twist,
)
from protocol.session import Role, ZenohSettings, build_config, open_session
from tests.netutil import endpoint, free_port, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.timeout(30)]


@pytest.fixture
def pair() -> Iterator[tuple[zenoh.Session, zenoh.Session, ZenohSettings]]:
    ep = endpoint(free_port())
    listener = ZenohSettings(listen=(ep,))
    connector = ZenohSettings(connect=(ep,))
    with open_session(listener, Role.LISTENER) as a, open_session(connector, Role.CONNECTOR) as b:
        yield a, b, listener


def test_published_state_arrives_and_decodes_equal(
    pair: tuple[zenoh.Session, zenoh.Session, ZenohSettings],
) -> None:
    plant, controller, settings = pair
    keys = settings.keys
    sent = RobotState("F2", 2**63 + 5, 10, 10, 0.1, Pose(1.5, -2.0, 3.0), Twist(0.4, -0.2), 9, 0)
    sub = controller.declare_subscriber(keys.state("F2"), zenoh.handlers.RingChannel(1))
    pub = plant.declare_publisher(keys.state("F2"), congestion_control=zenoh.CongestionControl.DROP)

    def received() -> RobotState | None:
        pub.put(encode(sent))
        sample = sub.try_recv()
        return None if sample is None else decode(sample.payload.to_bytes(), RobotState)

    assert wait_for(received, 10.0, "the state sample") == sent


def test_fault_request_gets_its_reply(
    pair: tuple[zenoh.Session, zenoh.Session, ZenohSettings],
) -> None:
    plant, operator, settings = pair
    keys = settings.keys
    seen: list[FaultRequest] = []
    done = threading.Event()

    def serve(query: zenoh.Query) -> None:
        request = decode(query.payload.to_bytes() if query.payload else b"", FaultRequest)
        seen.append(request)
        reply = FaultReply(
            ok=False, reason=f"robot {request.spec.robot if request.spec else ''}", t=1.0
        )
        query.reply(keys.plant_fault, encode(reply))
        done.set()

    plant.declare_queryable(keys.plant_fault, serve)
    request = FaultRequest(FaultOp.SET, spec=FaultSpec(robot="F9", kind=FaultKind.LOE, gamma=0.5))

    def ask() -> FaultReply | None:
        for reply in operator.get(keys.plant_fault, payload=encode(request), timeout=1.0):
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), FaultReply)
        return None

    assert wait_for(ask, 10.0, "the fault reply") == FaultReply(ok=False, reason="robot F9", t=1.0)
    assert seen[0] == request


def test_embedded_defaults_are_private_to_loopback() -> None:
    plant = build_config(ZenohSettings(), Role.LISTENER)
    other = build_config(ZenohSettings(), Role.CONNECTOR)
    assert plant.get_json("listen/endpoints") == '["tcp/127.0.0.1:7447"]'
    assert other.get_json("connect/endpoints") == '["tcp/127.0.0.1:7447"]'
    assert other.get_json("listen/endpoints") == '["tcp/127.0.0.1:0"]'
    for conf in (plant, other):
        assert conf.get_json("scouting/multicast/enabled") == "false"
        assert conf.get_json("scouting/gossip/enabled") == "true"
        assert conf.get_json("mode") == '"peer"'


def test_peers_of_one_plant_reach_each_other() -> None:
    """A CLI connected only to the plant reaches the controller's queryable (gossip mesh)."""
    ep = endpoint(free_port())
    with (
        open_session(ZenohSettings(listen=(ep,)), Role.LISTENER),
        open_session(ZenohSettings(connect=(ep,)), Role.CONNECTOR) as controller,
    ):
        controller.declare_queryable("ftc/test/q", lambda q: q.reply("ftc/test/q", b"pong"))

        def ask() -> bytes | None:
            with open_session(ZenohSettings(connect=(ep,)), Role.CONNECTOR) as cli:
                for reply in cli.get("ftc/test/q", timeout=1.0):
                    if reply.ok is not None:
                        return reply.ok.payload.to_bytes()
            return None

        assert wait_for(ask, 10.0, "the controller's reply through the mesh") == b"pong"


def test_cfg_flag_sets_a_key_and_bad_ones_are_config_errors(tmp_path: object) -> None:
    conf = build_config(ZenohSettings(cfg=("transport/link/tx/lease:1000",)), Role.CONNECTOR)
    assert conf.get_json("transport/link/tx/lease") == "1000"
    with pytest.raises(ConfigError, match="no/such/key"):
        build_config(ZenohSettings(cfg=("no/such/key:1",)), Role.CONNECTOR)
    with pytest.raises(ConfigError, match="KEY:JSON5"):
        build_config(ZenohSettings(cfg=("justakey",)), Role.CONNECTOR)


def test_config_file_is_authoritative_and_errors_are_clear(
    tmp_path: pytest.TempPathFactory,
) -> None:
    from pathlib import Path

    folder = Path(str(tmp_path))
    good = folder / "z.json5"
    good.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:9"] } }')
    conf = build_config(ZenohSettings(config_file=good), Role.CONNECTOR)
    assert conf.get_json("mode") == '"client"'
    assert conf.get_json("connect/endpoints") == '["tcp/127.0.0.1:9"]'
    assert conf.get_json("scouting/multicast/enabled") == "false"
    bad = folder / "bad.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(ConfigError, match="invalid Zenoh config"):
        build_config(ZenohSettings(config_file=bad), Role.CONNECTOR)
    with pytest.raises(ConfigError, match="no such file"):
        build_config(ZenohSettings(config_file=folder / "missing.json5"), Role.CONNECTOR)
