"""User/password authentication over TLS with the shipped configs (a wrong or missing password
gets nothing), and a fleet through a router (`deploy/router.py`, every program a client)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from protocol import Keys
from protocol.session import Role, ZenohSettings, open_session
from tests.deploy.rig import REPO, Counting, Programs, wait_log
from tests.netutil import free_port, wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(90)]


def test_usrpwd_admits_the_dictionary_and_nobody_else(deploy: Path, tmp_path: Path) -> None:
    keys = Keys("pwd")
    ep = f"tls/127.0.0.1:{free_port()}"
    fleet = ("--fleet", keys.fleet)
    operator = ("--zenoh-config", str(deploy / "operator-usrpwd.json5"), "-e", ep, *fleet)
    with Programs(tmp_path) as programs:
        plant = programs.start(
            "plant",
            [
                "ftc-plant",
                "run",
                "--zenoh-config",
                str(deploy / "plant-usrpwd.json5"),
                "-l",
                ep,
                *fleet,
            ],
        )
        controller = programs.start(
            "controller",
            [
                "ftc-controller",
                "run",
                "--zenoh-config",
                str(deploy / "controller-usrpwd.json5"),
                "-e",
                ep,
                *fleet,
            ],
        )
        assert "tls=on auth=usrpwd (user plant) acl=off" in wait_log(plant, "zenoh mode=")
        assert "auth=usrpwd (user controller)" in wait_log(controller, "zenoh mode=")
        # Both programs, reached with the operator's password (the controller through the mesh).
        for argv in (["ftc-plant", "fault", "list"], ["ftc-controller", "status", "--once"]):
            out = programs.run([*argv, *operator])
            assert out.returncode == 0, (argv, out.stderr)
        wrong = ("--cfg", 'transport/auth/usrpwd/password:"guess"')
        out = programs.run(["ftc-plant", "fault", "list", "--timeout", "1", *operator, *wrong])
        assert out.returncode == 3 and "access denied" in out.stderr, out.stderr
        watched = [keys.all_states, keys.plant_status, keys.controller_status]
        guessing = ZenohSettings(
            config_file=deploy / "operator-usrpwd.json5",
            connect=(ep,),
            cfg=(wrong[1],),
            fleet=keys.fleet,
        )
        anonymous = ZenohSettings(
            config_file=deploy / "operator-usrpwd.json5",
            connect=(ep,),
            cfg=("transport/auth/usrpwd:{}",),
            fleet=keys.fleet,
        )
        with (
            open_session(guessing, Role.CONNECTOR) as g,
            open_session(anonymous, Role.CONNECTOR) as a,
        ):
            counts = [Counting(g, watched), Counting(a, watched)]
            time.sleep(2.0)  # states at 500 Hz, status at 12 Hz: thousands, had they been let in
            assert [c.count for c in counts] == [0, 0]
        assert programs.stop_all() == {"controller": 0, "plant": 0}


def test_a_fleet_of_clients_through_the_router(tmp_path: Path) -> None:
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    flags = ("--mode", "client", "-e", router_ep, "--fleet", "routed")
    with Programs(tmp_path) as programs:
        router = programs.start(
            "router", ["python", str(REPO / "deploy" / "router.py"), "-l", router_ep]
        )
        assert f"mode=router listen=['{router_ep}']" in wait_log(router, "ftc router: zenoh")
        plant = programs.start("plant", ["ftc-plant", "run", *flags])
        controller = programs.start("controller", ["ftc-controller", "run", *flags])
        for prog in (plant, controller):
            line = wait_log(prog, "zenoh mode=")
            assert f"mode=client listen=none (client mode) connect=['{router_ep}']" in line, line

        # Both programs reach each other through the router once the controller reports states.
        def controlling() -> bool | None:
            out = programs.run(["ftc-controller", "status", "--once", "--json", *flags])
            return (
                True if out.returncode == 0 and '"plant_session": null' not in out.stdout else None
            )

        wait_for(controlling, 30.0, "the controller driving the plant through the router")
        for argv in (
            ["ftc-controller", "goal", "1", "0"],
            ["ftc-plant", "fault", "list"],
            ["ftc-controller", "status", "--once"],
        ):
            out = programs.run([*argv, *flags])
            assert out.returncode == 0, (argv, out.stderr)
        assert programs.stop_all() == {"controller": 0, "plant": 0, "router": 0}
