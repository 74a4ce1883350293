"""Plant and controller over mutual TLS with the shipped configs: the pair works, and a peer
without a certificate (or without TLS at all) receives nothing and never drives a robot."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from protocol import Keys
from protocol.session import Role, ZenohSettings, open_session
from tests.deploy.rig import (
    ROGUE_SEQ,
    Counting,
    Programs,
    StateWatch,
    attack,
    formation_reaches,
    leader_position,
    wait_log,
)
from tests.hil.harness import Observer
from tests.netutil import free_port, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(90)]

FLEET = "mtls"
KEYS = Keys(FLEET)


def test_mtls_pair_works_and_a_peer_without_a_certificate_gets_nothing(
    deploy: Path, tmp_path: Path
) -> None:
    port = free_port()
    ep = f"tls/127.0.0.1:{port}"
    fleet = ("--fleet", FLEET)
    operator = ("--zenoh-config", str(deploy / "operator-mtls.json5"), "-e", ep, *fleet)
    no_cert = tmp_path / "no-cert.json5"  # trusts the CA, shows no certificate of its own
    no_cert.write_text(
        '{ listen: { endpoints: [] }, transport: { link: { tls: { root_ca_certificate: "'
        + str(deploy / "certs" / "ca.pem")
        + '" } } } }'
    )
    with Programs(tmp_path) as programs:
        plant = programs.start(
            "plant",
            [
                "ftc-plant",
                "run",
                "--zenoh-config",
                str(deploy / "plant-mtls.json5"),
                "-l",
                ep,
                *fleet,
            ],
        )
        line = wait_log(plant, "zenoh mode=")
        assert "tls=on (mutual)" in line and "acl=off" in line, line
        ours = ZenohSettings(config_file=deploy / "operator-mtls.json5", connect=(ep,), fleet=FLEET)
        tls_no_cert = ZenohSettings(config_file=no_cert, connect=(ep,), fleet=FLEET)
        plain = ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",), fleet=FLEET)
        with (
            open_session(ours, Role.CONNECTOR) as z,
            open_session(tls_no_cert, Role.CONNECTOR) as intruder,
            open_session(plain, Role.CONNECTOR) as plain_intruder,
        ):
            observer = Observer(z, KEYS)
            watch = StateWatch(z, KEYS, "F2")
            wait_for(lambda: observer.alive(KEYS.alive_plant) or None, 20.0, "the plant")
            watched = [KEYS.all_states, KEYS.all_truths, KEYS.plant_status, KEYS.controller_status]
            listening = [Counting(intruder, watched), Counting(plain_intruder, watched)]

            # With no controller yet, every command that reached F2 would show: valid ones in
            # its states' cmd_seq, garbage in the plant's rejected counts.
            for session in (intruder, plain_intruder):
                assert attack(session, KEYS, "F2", 0.75) > 20
            assert watch.states > 50 and watch.max_cmd_seq < ROGUE_SEQ  # none drove F2
            assert watch.rejected() == {}  # not even garbage arrived
            # The same garbage from a certified peer arrives and is counted, every one: mTLS
            # admits every certificate of the CA (what each may do is the ACL's business).
            for _ in range(10):
                z.put(KEYS.cmd("F2"), b"\xc1 not msgpack")
                time.sleep(0.03)
            wait_for(lambda: watch.rejected() == {"not_msgpack": 10} or None, 10.0, "10 counted")

            controller = programs.start(
                "controller",
                [
                    "ftc-controller",
                    "run",
                    "--zenoh-config",
                    str(deploy / "controller-mtls.json5"),
                    "-e",
                    ep,
                    *fleet,
                ],
            )
            line = wait_log(controller, "zenoh mode=")
            assert "tls=on (mutual)" in line and "acl=off" in line, line
            wait_for(lambda: observer.alive(KEYS.alive_controller) or None, 20.0, "controller")
            x0, y0 = leader_position(observer)
            goal = programs.run(
                ["ftc-controller", "goal", f"{x0 + 1.2:.3f}", f"{y0:.3f}", *operator]
            )
            assert goal.returncode == 0, goal.stderr
            formation_reaches(observer, x0 + 1.2, y0, timeout_s=40.0)

            assert [c.count for c in listening] == [0, 0]  # not one sample in all that time
            for session in (intruder, plain_intruder):
                assert not list(session.liveliness().get(f"ftc/{FLEET}/alive/*", timeout=0.5))
        assert programs.stop_all() == {"controller": 0, "plant": 0}
