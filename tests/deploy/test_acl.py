"""Plant and controller under the shipped ACL configs (mutual TLS, identities by certificate
common name, everything not allowed denied): an identity the CA signed but the ACL does not name
is refused everything — its commands never reach a robot, its fault and goal requests go
unanswered and the CLI says so and exits 3 — and even the operator may not command a robot;
the operator's own requests work, and the controller detects the fault it injects. A second
controller is refused, and `--takeover` hands the fleet over, under the same rules."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from protocol import Keys
from protocol.messages import Mode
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

pytestmark = [pytest.mark.zenoh, pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(120)]

FLEET = "acl"
KEYS = Keys(FLEET)


def _identity(name: str, certs: Path) -> tuple[str, ...]:
    """--cfg values that swap the operator config's certificate for another identity's."""
    return (
        f'transport/link/tls/connect_certificate:"{certs / name}.pem"',
        f'transport/link/tls/connect_private_key:"{certs / name}-key.pem"',
    )


def test_acl_refuses_an_unnamed_identity_and_serves_the_operator(
    deploy: Path, tmp_path: Path
) -> None:
    ep = f"tls/127.0.0.1:{free_port()}"
    fleet = ("--fleet", FLEET)
    operator = ("--zenoh-config", str(deploy / "operator-mtls.json5"), "-e", ep, *fleet)
    as_guest = _identity("guest", deploy / "certs")
    guest = (*operator, *(flag for cfg in as_guest for flag in ("--cfg", cfg)))
    with Programs(tmp_path) as programs:
        plant = programs.start(
            "plant",
            [
                "ftc-plant",
                "run",
                "--zenoh-config",
                str(deploy / "plant-acl.json5"),
                "-l",
                ep,
                *fleet,
            ],
        )
        line = wait_log(plant, "zenoh mode=")
        assert "tls=on (mutual)" in line and "acl=on (default deny)" in line, line

        def settings(*cfg: str) -> ZenohSettings:
            return ZenohSettings(
                config_file=deploy / "operator-mtls.json5", connect=(ep,), cfg=cfg, fleet=FLEET
            )

        with (
            open_session(settings(), Role.CONNECTOR) as z,
            open_session(settings(*as_guest), Role.CONNECTOR) as g,
            open_session(
                settings(*_identity("controller", deploy / "certs")), Role.CONNECTOR
            ) as as_controller,
        ):
            observer = Observer(z, KEYS)
            watch = StateWatch(z, KEYS, "F2")
            wait_for(lambda: observer.alive(KEYS.alive_plant) or None, 20.0, "the plant")
            listening = Counting(g, [KEYS.all_states, KEYS.plant_status, KEYS.controller_status])

            # With no controller yet, every command that reached F2 would show: valid ones in
            # its states' cmd_seq, garbage in the plant's rejected counts. Neither the guest nor
            # the operator may drive a robot.
            assert attack(g, KEYS, "F2", 0.75) > 20
            assert attack(z, KEYS, "F2", 0.75) > 20
            assert watch.states > 50 and watch.max_cmd_seq < ROGUE_SEQ
            assert watch.rejected() == {}  # refused by the ACL: the plant never saw them
            # The same garbage from the controller's identity arrives, and is counted.
            for _ in range(10):
                as_controller.put(KEYS.cmd("F2"), b"\xc1 not msgpack")
                time.sleep(0.03)
            wait_for(lambda: watch.rejected() == {"not_msgpack": 10} or None, 10.0, "10 counted")

            controller = programs.start(
                "controller",
                [
                    "ftc-controller",
                    "run",
                    "--zenoh-config",
                    str(deploy / "controller-acl.json5"),
                    "-e",
                    ep,
                    *fleet,
                ],
            )
            line = wait_log(controller, "zenoh mode=")
            assert "tls=on (mutual)" in line and "acl=on (default deny)" in line, line
            wait_for(lambda: observer.alive(KEYS.alive_controller) or None, 20.0, "controller")
            # The guest's requests: unanswered, and the CLI says why that may be and exits 3.
            refused = [
                ["ftc-plant", "fault", "set", "--robot", "F1", "--kind", "loe", "--gamma", "0.5"]
                + ["--timeout", "1"],
                ["ftc-controller", "goal", "9", "9"],
                ["ftc-controller", "status", "--once"],
            ]
            for argv in refused:
                out = programs.run([*argv, *guest])
                assert out.returncode == 3, (argv, out.stdout, out.stderr)
                assert "access denied" in out.stderr, out.stderr
            assert listening.count == 0  # the guest heard nothing, from either program
            listed = programs.run(["ftc-plant", "fault", "list", *operator])
            assert listed.returncode == 0 and "no faults held" in listed.stdout, listed.stderr

            # The operator's requests work: a goal, then a fault while the formation drives.
            x0, y0 = leader_position(observer)
            goal = programs.run(
                ["ftc-controller", "goal", f"{x0 + 1.5:.3f}", f"{y0:.3f}", *operator]
            )
            assert goal.returncode == 0, goal.stderr
            fault = programs.run(
                [
                    "ftc-plant",
                    "fault",
                    "set",
                    "--robot",
                    "F1",
                    "--kind",
                    "loe",
                    "--gamma",
                    "0.5",
                    "--json",
                    *operator,
                ]
            )
            assert fault.returncode == 0, fault.stderr
            start_t = json.loads(fault.stdout)["fault"]["start_t"]
            observer.wait_event(
                lambda e: e.robot == "F1" and e.to_mode is Mode.DETECTED and e.t >= start_t,
                20.0,
                "F1 detected",
            )
            formation_reaches(observer, x0 + 1.5, y0, timeout_s=40.0)
            rows = {r.robot: r for r in observer.fresh_status().robots}
            assert rows["F1"].gamma_est > 0.3 and rows["F1"].mode is not Mode.NOMINAL

            # One controller per fleet, under the ACL too: a second one is refused, and
            # --takeover makes the first stand down.
            as_ctl = ["--zenoh-config", str(deploy / "controller-acl.json5"), "-e", ep, *fleet]
            second = programs.run(["ftc-controller", "run", *as_ctl], timeout_s=30)
            assert second.returncode == 2, second.stderr
            assert "another controller is running" in second.stderr
            before = observer.fresh_status().session
            successor = programs.start(
                "successor", ["ftc-controller", "run", "--takeover", *as_ctl]
            )
            assert controller.proc.wait(timeout=20) == 0
            controller.stopped = True
            wait_log(successor, "took over from")
            wait_for(
                lambda: observer.fresh_status().session != before or None,
                20.0,
                "the successor's status",
            )
        assert programs.stop_all() == {"successor": 0, "plant": 0}
