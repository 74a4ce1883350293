"""The loopback rig of the ROS 2 tests: the stand-in fleet (tests/ros2/standin.py), `ftc-ros2`
and the real `ftc-controller`, three OS processes on free loopback ports, plus the HIL
observer. The adapter listens on the rig's endpoint (the plant's place) and connects to the
fleet's. With `via_router`, the topology docs/ROS2.md recommends for rmw_zenoh: the fleet is a
peer of its own router (deploy/router.py standing in for rmw_zenohd, gossip off so that nobody
learns the fleet's own address) and ftc-ros2 runs in router mode, connected to that router:
every sample between robots and adapter then crosses two routers.

Started with subprocess in their own process groups and always reaped (tests.hil.harness).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

from lab.fleet import BIN, Program
from protocol.messages import Mode, Status
from tests.hil.harness import Rig
from tests.hil.scenario import ROBOTS, STARTUP_S, all_in, wait_status
from tests.netutil import endpoint, free_port, wait_for

ROOT = Path(__file__).resolve().parents[2]
CONTROL_KEY = "standin/control"


class Ros2Rig(Rig):
    def __init__(
        self,
        workdir: Path,
        form: str,
        rate_hz: float,
        via_router: bool = False,
        lockstep: bool = True,
    ) -> None:
        super().__init__(workdir, fleet=f"ros2-{form}")
        self.form = form
        self.rate_hz = rate_hz
        self.via_router = via_router
        self.lockstep = lockstep
        self.faulted: set[str] = set()  # robots the test injected a fault into
        self.fleet_endpoint = endpoint(free_port())
        self.robots_file = workdir / "robots.toml"
        self.report_file = workdir / "standin-report.json"

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    def _spawn(self, name: str, argv: list[str]) -> Program:
        log = self.workdir / f"{name}.log"
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with log.open("wb") as out:
            proc = subprocess.Popen(
                argv,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=ROOT,
                start_new_session=True,
            )
        prog = Program(name, argv, log, proc)
        self.programs.append(prog)
        return prog

    def start_router(self) -> Program:
        """The robots' router (rmw_zenohd's place), listening on the fleet's endpoint."""
        return self._spawn(
            "router",
            [
                str(BIN / "python"),
                str(ROOT / "deploy" / "router.py"),
                "-l",
                self.fleet_endpoint,
                "--cfg",
                "scouting/gossip/enabled:false",
            ],
        )

    def start_standin(self) -> Program:
        link = ["--connect" if self.via_router else "--listen", self.fleet_endpoint]
        return self._spawn(
            "standin",
            [
                str(BIN / "python"),
                "-m",
                "tests.ros2.standin",
                *link,
                "--keys",
                self.form,
                "--rate",
                repr(self.rate_hz),
                "--write-robots",
                str(self.robots_file),
                "--report",
                str(self.report_file),
            ],
        )

    def start_adapter(self, *args: str) -> Program:
        return self.start(
            "ros2",
            "ftc-ros2",
            [
                "run",
                "--robots",
                str(self.robots_file),
                "--keys",
                self.form,
                "--rate",
                repr(self.rate_hz),
                "--connect",
                self.fleet_endpoint,
                *(("--mode", "router") if self.via_router else ()),
                *args,
            ],
            listen=True,
        )

    def start_all(self) -> Status:
        """Fleet, adapter and controller up, every robot seen and NOMINAL."""
        if self.via_router:
            self.start_router()
        self.start_standin()
        wait_for(lambda: True if self.robots_file.exists() else None, STARTUP_S, "robots file")
        self.start_adapter()
        self.wait_alive("plant", STARTUP_S)
        self.start_controller(
            "--rate", repr(self.rate_hz), *(("--lockstep",) if self.lockstep else ())
        )
        self.wait_alive("controller", STARTUP_S)
        return wait_status(
            self, lambda s: len(s.robots) == 5 and all_in(s, Mode.NOMINAL, ROBOTS), STARTUP_S
        )

    def control(self, op: str, robot: str | None = None) -> dict[str, Any]:
        """Ask the stand-in fleet to silence or resume a robot, or for its report."""
        request = json.dumps({"op": op, "robot": robot}).encode()
        for reply in self.observer.session.get(CONTROL_KEY, payload=request, timeout=5.0):
            if reply.ok is not None:
                answer: dict[str, Any] = json.loads(reply.ok.payload.to_bytes())
                return answer
        raise AssertionError(f"the stand-in fleet did not answer {op}")
