"""Plant and controller on two hosts: two network namespaces joined by a veth pair (10.77.0.1,
10.77.0.2), as docs/DEPLOY.md sets them up. Plain TCP, then mutual TLS with the ACL on. From the
controller's host, a goal is reached and a fault injected with `ftc-plant fault set` is detected;
then the cable is pulled and the plant's loss is noticed in about a second (the short lease).
A partition of 2 s: the plant stops the robots within its command timeout, the controller marks
them stale, and when the cable is back the formation resumes, with no restart and no false fault
alarm. Namespaces and links are removed afterwards, also on failure."""

from __future__ import annotations

import json
import re
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.deploy.netns import TwoHosts, namespaces
from tests.deploy.rig import REPO, JsonLines, Programs, wait_log
from tests.netutil import wait_for

pytestmark = [pytest.mark.zenoh, pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(120)]

PLANT_PORT, CONTROLLER_PORT = 7447, 7448
FLEET = "hosts"


@pytest.fixture
def hosts() -> Iterator[TwoHosts]:
    reason = TwoHosts.skip_reason()
    if reason is not None:
        pytest.skip(reason)
    pair = TwoHosts()
    try:
        pair.__enter__()
    except Exception as exc:  # e.g. a container without CAP_SYS_ADMIN
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        yield pair
    finally:
        pair.remove()
        assert pair.plant_ns not in namespaces() and pair.controller_ns not in namespaces()


def _flags(variant: str, deploy: Path, hosts: TwoHosts) -> dict[str, list[str]]:
    """The command lines of docs/DEPLOY.md: plant, controller and operator tools."""
    proto = "tcp" if variant == "tcp" else "tls"
    plant_ep = f"{proto}/{hosts.plant_addr}:{PLANT_PORT}"
    ctrl_ep = f"{proto}/{hosts.controller_addr}:{CONTROLLER_PORT}"
    fleet = ["--fleet", FLEET]
    if variant == "tcp":
        lease = [
            "--cfg",
            "transport/link/tx/lease:1000",
            "--cfg",
            "transport/unicast/open_timeout:1000",
        ]
        return {
            "plant": ["-l", plant_ep, *lease, *fleet],
            "controller": ["-e", plant_ep, "-l", ctrl_ep, *lease, *fleet],
            "operator": ["-e", plant_ep, *lease, *fleet],
        }
    return {
        "plant": ["--zenoh-config", str(deploy / "plant-acl.json5"), "-l", plant_ep, *fleet],
        "controller": [
            "--zenoh-config",
            str(deploy / "controller-acl.json5"),
            "-e",
            plant_ep,
            "-l",
            ctrl_ep,
            *fleet,
        ],  # fmt: skip
        "operator": ["--zenoh-config", str(deploy / "operator-mtls.json5"), "-e", plant_ep, *fleet],
    }


def _rows(status: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {row["robot"]: row for row in status["robots"]}


@pytest.mark.parametrize("variant", ["tcp", "mtls+acl"])
def test_two_hosts_control_detect_and_notice_a_cut(
    variant: str, hosts: TwoHosts, deploy: Path, tmp_path: Path
) -> None:
    flags = _flags(variant, deploy, hosts)
    on_plant, on_controller = hosts.exec(hosts.plant_ns), hosts.exec(hosts.controller_ns)
    with Programs(tmp_path) as programs:
        plant = programs.start("plant", ["ftc-plant", "run", *flags["plant"]], on_plant)
        assert f"listen=['{flags['plant'][flags['plant'].index('-l') + 1]}']" in wait_log(
            plant, "zenoh mode="
        )
        controller = programs.start(
            "controller", ["ftc-controller", "run", *flags["controller"]], on_controller
        )
        line = wait_log(controller, "zenoh mode=")
        assert ("acl=on" in line) is (variant != "tcp"), line
        status = JsonLines(
            programs.start(
                "status",
                ["ftc-controller", "status", "--watch", "--json", *flags["operator"]],
                on_controller,
            )
        )
        settled = status.wait(
            lambda s: len(s["robots"]) == 5 and all(r["error_m"] < 0.1 for r in s["robots"]),
            30.0,
            "the formation settled at start",
        )
        assert settled["plant_session"] is not None
        # From the controller's host: a goal for the leader, then a fault while they drive.
        goal = programs.run(
            ["ftc-controller", "goal", "2.5", "0", *flags["operator"]], on_controller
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
            ]
            + flags["operator"],
            on_controller,
        )
        assert fault.returncode == 0, fault.stderr
        start_t = json.loads(fault.stdout)["fault"]["start_t"]
        status.wait(lambda s: _rows(s)["L"]["error_m"] > 0.5, 10.0, "the leader driving")

        def after_the_fault(line: str) -> bool:
            found = re.search(r" t=([0-9.]+) ", line)
            return found is not None and float(found.group(1)) >= start_t

        wait_log(controller, "F1: nominal -> detected", 20.0, after_the_fault)  # its Event
        status.wait(
            lambda s: _rows(s)["F1"]["gamma_est"] > 0.3 and _rows(s)["F1"]["mode"] != "nominal",
            10.0,
            "F1 compensated for its estimated loss",
        )
        status.wait(
            lambda s: (
                _rows(s)["L"]["error_m"] < 0.05 and all(r["error_m"] < 0.1 for r in s["robots"])
            ),
            40.0,
            "the formation at the goal",
        )

        # Pull the cable: no FIN, no RST; only the lease tells the controller's host.
        assert programs.programs[2].interrupt()[0] == 0  # the status watch: seen enough
        watcher = programs.start(
            "alive",
            ["python", str(REPO / "tests" / "deploy" / "alive_watch.py"), *flags["operator"]],
            on_controller,
        )
        wait_for(
            lambda: "PUT" in watcher.tail() and "alive/plant" in watcher.tail() or None,
            20.0,
            "tokens",
        )
        cut_at = time.monotonic()
        hosts.cut()
        gone = wait_for(
            lambda: next(
                (
                    ln
                    for ln in watcher.tail().splitlines()
                    if "DELETE" in ln and "alive/plant" in ln
                ),
                None,
            ),
            10.0,
            "the plant's token to go",
        )
        noticed_s = float(gone.split()[0]) - cut_at
        assert 0.5 < noticed_s < 2.5, f"noticed after {noticed_s:.2f} s (lease 1 s)"
        # Stopping while a program still holds a link to the vanished host (inside that link's
        # lease: 1 s for the programs, but a peer that joined the mesh with Zenoh's default
        # holds 10 s) stalls Zenoh's close until the lease ends (eclipse-zenoh/zenoh#2675), and
        # once the plant's close had not returned 15 s after its loop stopped: the programs
        # wait at most 3 s for it, then exit 0 without it (protocol.session.closing). Let the
        # short leases run out.
        time.sleep(max(0.0, cut_at + 3.0 - time.monotonic()))
        codes = programs.stop_all(bound_s=12.0)
    assert codes == {"controller": 0, "plant": 0, "alive": 0}, codes


CMD_TIMEOUT_S = 0.2  # ftc-plant run's default
BRAKE_S = 0.05  # from 1 m/s at the brake limit (docs/PLANT.md); the leader drives at 0.5 m/s
PERIOD_S = 0.01


def _motion(watcher: Any) -> list[tuple[float, float, float, int]]:
    """(monotonic s, plant t, fastest |v|, robots flagging cmd_timeout) per plant tick."""
    rows = []
    for line in watcher.tail(100_000).splitlines():
        parts = line.split()
        if len(parts) == 4:
            rows.append((float(parts[0]), float(parts[1]), float(parts[2]), int(parts[3])))
    return rows


def test_a_2_s_partition_stops_the_robots_and_the_formation_resumes_without_a_restart(
    hosts: TwoHosts, deploy: Path, tmp_path: Path
) -> None:
    flags = _flags("tcp", deploy, hosts)
    on_plant, on_controller = hosts.exec(hosts.plant_ns), hosts.exec(hosts.controller_ns)
    local_plant = ["-e", f"tcp/{hosts.plant_addr}:{PLANT_PORT}", *flags["operator"][2:]]
    with Programs(tmp_path) as programs:
        plant = programs.start("plant", ["ftc-plant", "run", *flags["plant"]], on_plant)
        wait_log(plant, "zenoh mode=")
        controller = programs.start(
            "controller", ["ftc-controller", "run", *flags["controller"]], on_controller
        )
        wait_log(controller, "zenoh mode=")
        motion = programs.start(
            "motion",
            ["python", str(REPO / "tests" / "deploy" / "motion_watch.py"), *local_plant],
            on_plant,
        )
        status = JsonLines(
            programs.start(
                "status",
                ["ftc-controller", "status", "--watch", "--json", *flags["operator"]],
                on_controller,
            )
        )
        status.wait(
            lambda s: len(s["robots"]) == 5 and all(r["mode"] == "nominal" for r in s["robots"]),
            30.0,
            "every robot nominal",
        )
        goal = programs.run(["ftc-controller", "goal", "6", "0", *flags["operator"]], on_controller)
        assert goal.returncode == 0, goal.stderr
        wait_for(
            lambda: (rows := _motion(motion)) and rows[-1][2] > 0.3 or None,
            20.0,
            "the robots driving",
        )
        cut_at = time.monotonic()
        hosts.cut()
        # The plant brakes every robot on its own once commands stop (its command timeout).
        stopped = wait_for(
            lambda: next((r for r in _motion(motion) if r[0] > cut_at and r[2] < 1e-3), None),
            5.0,
            "every robot stopped by the plant",
        )
        t_cut = max(r[1] for r in _motion(motion) if r[0] <= cut_at)  # plant time at the cut
        # The timeout, the tick that notices it, the brake, the last command up to a tick
        # before the cut; and a margin of two ticks.
        bound_s = CMD_TIMEOUT_S + BRAKE_S + 5 * PERIOD_S
        assert stopped[1] - t_cut <= bound_s, (stopped, t_cut)
        assert stopped[3] == 5  # and every robot says why: cmd_timeout
        # The controller, cut off, marks every robot stale.
        status.wait(
            lambda s: all(r["mode"] == "stale" for r in s["robots"]), 5.0, "every robot stale"
        )
        for robot in ("L", "F1", "F2", "F3", "F4"):
            wait_log(controller, f"{robot}: nominal -> stale", 5.0)
        time.sleep(max(0.0, cut_at + 2.0 - time.monotonic()))
        restored_at = time.monotonic()
        hosts.restore()
        # Back: the same plant session, every robot resumes, no restart, no false fault alarm.
        resumed = status.wait(
            lambda s: (
                all(r["mode"] == "nominal" for r in s["robots"])
                and all(
                    r["link"]["age_s"] is not None and r["link"]["age_s"] < 0.1 for r in s["robots"]
                )
            ),
            20.0,
            "every robot nominal again",
        )
        recovery_s = time.monotonic() - restored_at
        assert resumed["plant_session"] is not None
        assert plant.alive() and controller.alive()
        wait_for(
            lambda: (rows := _motion(motion)) and rows[-1][2] > 0.2 and rows[-1][3] == 0 or None,
            20.0,
            "the formation driving again",
        )
        status.wait(
            lambda s: (
                _rows(s)["L"]["error_m"] < 0.05 and all(r["error_m"] < 0.1 for r in s["robots"])
            ),
            60.0,
            "the formation at the goal",
        )
        log = controller.tail(100_000)
        assert "-> detected" not in log and "-> failed" not in log, log
        sys.stderr.write(
            f"partition: robots stopped {stopped[1] - t_cut:.3f} s (plant time) "
            f"after the cut; every robot nominal {recovery_s:.2f} s after restore\n"
        )
        codes = programs.stop_all(bound_s=12.0)
    assert codes == {"controller": 0, "plant": 0, "motion": 0, "status": 0}, codes
