"""Fixtures of the view's tests: two lockstep runs with one seed, recorded, made once per session
(each is a real plant and controller over Zenoh; every export test reads them)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from protocol.codec import to_wire
from protocol.messages import ActiveFault, FaultKind, FaultReply, FaultSpec
from tests.hil.harness import Rig

SEED = "5"
PLANT_S = "3"  # plant time of each run, s: a fault, its detection and compensation fit
SCHEDULE = """
[[fault]]
robot = "F1"
kind = "loe"
gamma = 0.3
at_s = 1.0
"""


@dataclass(frozen=True)
class Runs:
    a: Path  # recording of the first run
    b: Path  # of the second
    faults: Path  # the plant's listing of the run's fault, as `fault list --json` prints it


def _lockstep_run(workdir: Path, schedule: Path) -> Path:
    workdir.mkdir()
    record = workdir / "run.ftcrec"
    with Rig(workdir, fleet="vizls") as rig:
        plant = rig.start_plant(
            "--lockstep", "--seed", SEED, "--duration", PLANT_S, "--fault-schedule", str(schedule)
        )
        rig.wait_alive("plant")
        controller = rig.start_controller("--lockstep", "--goal", "3,0", "--record", str(record))
        assert plant.proc.wait(timeout=90) == 0, plant.tail()  # it stops at plant time 3 s
        plant.stopped = True
        # The controller answers the last states within milliseconds, then sees the plant go.
        rig.wait_gone("plant")
        time.sleep(0.3)
        code, _ = controller.interrupt()
        assert code == 0, controller.tail()
    return record


@pytest.fixture(scope="session")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Runs:
    root = tmp_path_factory.mktemp("lockstep")
    schedule = root / "faults.toml"
    schedule.write_text(SCHEDULE)
    a = _lockstep_run(root / "a", schedule)
    b = _lockstep_run(root / "b", schedule)
    # What `ftc-plant fault list --json` answers for this schedule (the plant has stopped by
    # the time the recording is complete, so the listing is written from the schedule).
    spec = FaultSpec(robot="F1", kind=FaultKind.LOE, gamma=0.3, at_s=1.0)
    listing = FaultReply(
        ok=True, reason="", t=0.0, faults=(ActiveFault(id=1, spec=spec, start_t=1.0, end_t=None),)
    )
    faults = root / "faults.json"
    faults.write_text(json.dumps(to_wire(listing)))
    return Runs(a, b, faults)
