"""HIL: no false alarm in ordinary driving (reversals, either program stalled), and the ways back
from FAILED (the probe move, and `ftc-controller reset`)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from protocol.messages import Mode, Status, Trigger
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import (
    fault_events,
    first_event,
    goal,
    inject,
    settled,
    start_pair,
    wait_status,
)
from tests.netutil import LOADED_MARGIN_S

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
STALL_S = 1.0
PROBE_INTERVAL_S = 5.0  # CoreConfig.probe_interval_s
PROBE_DURATION_S = 0.4  # CoreConfig.probe_duration_s


def _route(rig: Rig, path: Path, points: list[tuple[float, float]]) -> None:
    path.write_text("".join(f"[[waypoint]]\nx = {x}\ny = {y}\n\n" for x, y in points))
    proc = rig.controller_cli("route", str(path))
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _stall(rig: Rig, name: str, seconds: float) -> None:
    """SIGSTOP the program's whole process group, wait, SIGCONT: a machine that starved it."""
    prog = next(p for p in rig.programs if p.name == name and p.alive())
    os.killpg(prog.pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.killpg(prog.pid, signal.SIGCONT)


def _plant_t(rig: Rig) -> float:
    return max(t.t for t in rig.observer.truths().values())


def test_reversals_and_stalls_of_either_program_raise_no_fault(rig: Rig, tmp_path: Path) -> None:
    start_pair(rig)
    # Back and forth: the followers swing round at each reversal, where they used to touch
    # and be flagged (docs/CONTROLLER.md, exclusion rules).
    _route(rig, tmp_path / "route.toml", [(3.0, 0.0), (0.0, 0.0), (3.0, 0.0)])
    wait_status(rig, lambda s: s.robot("L").v > 0.3, 10.0, "the leader driving")
    _stall(rig, "controller", STALL_S)
    # Moving again on the controller's word: every robot commanded, none stale.
    wait_status(
        rig,
        lambda s: s.robot("L").v > 0.2 and all(r.mode is not Mode.STALE for r in s.robots),
        10.0 + LOADED_MARGIN_S,
        "the formation moving again after the controller's stall",
    )
    t0 = _plant_t(rig)
    wait_for_plant_time(rig, t0 + 1.0)
    _stall(rig, "plant", STALL_S)
    wait_status(
        rig,
        lambda s: s.robot("L").v > 0.1 and all(r.mode is not Mode.STALE for r in s.robots),
        10.0 + LOADED_MARGIN_S,
        "the formation moving again after the plant's stall",
    )
    final = wait_status(rig, _route_done, 60.0, "the route driven and the formation settled")
    assert all(r.mode is Mode.NOMINAL for r in final.robots), final.robots
    assert not fault_events(rig), fault_events(rig)
    # Both stalls were seen for what they are: the robots went STALE and came back.
    lost = [e for e in rig.observer.event_log() if e.trigger is Trigger.LOSE]
    assert lost, "a 1 s stall of the plant must make the robots stale"
    assert_clean_exit(rig.stop_all(), rig.programs)


def _route_done(status: Status) -> bool:
    leader = status.robot("L")
    return settled(status) and leader.error_m < 0.05


def wait_for_plant_time(rig: Rig, t: float) -> None:
    deadline = time.monotonic() + 30.0
    while _plant_t(rig) < t:
        assert time.monotonic() < deadline, f"plant time never reached {t:.2f} s"
        time.sleep(0.02)


def test_failed_robot_comes_back_by_operator_reset_and_by_probe(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 4.0, 0.0)
    wait_status(rig, lambda s: s.robot("F1").v > 0.3, 10.0, "F1 moving")
    fault = inject(rig, "F1", "loe", "--gamma", "0.97")
    failed = first_event(rig, "F1", Mode.FAILED, fault.start_t, 5.0)
    assert failed.trigger is Trigger.FAIL and failed.gain == 0.0
    wait_status(rig, lambda s: s.robot("F3").ref == "L", 5.0, "F3 re-referenced to L")

    # The operator's way back: the fault is gone, a reset re-tests F1 at once.
    assert rig.plant_cli("fault", "clear", "--robot", "F1").returncode == 0
    proc = rig.controller_cli("reset", "--robot", "F1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    back = first_event(rig, "F1", Mode.NOMINAL, failed.t, 5.0)
    assert back.trigger is Trigger.OPERATOR and back.from_mode is Mode.FAILED
    wait_status(rig, lambda s: s.robot("F3").ref == "F1", 5.0, "F3 following F1 again")
    goal(rig, 6.0, 0.0)
    wait_status(rig, settled, 45.0, "the whole formation settled with F1 back")

    # The probe's way back: F1 fails again; once the fault is cleared, the next probe move
    # (one probe interval after the failure) shows it healthy and it recovers by itself.
    goal(rig, 9.0, 0.0)
    wait_status(rig, lambda s: s.robot("F1").v > 0.3, 10.0, "F1 moving")
    fault = inject(rig, "F1", "loe", "--gamma", "0.97")
    failed = first_event(rig, "F1", Mode.FAILED, fault.start_t, 10.0)
    assert rig.plant_cli("fault", "clear", "--robot", "F1").returncode == 0
    recovered = rig.observer.wait_event(
        lambda e: e.robot == "F1" and e.trigger is Trigger.RECOVER and e.t >= failed.t,
        PROBE_INTERVAL_S * 2 + PROBE_DURATION_S + 10.0 + LOADED_MARGIN_S,
        "F1 recovered by a probe move",
    )
    assert recovered.to_mode is Mode.NOMINAL
    # The probe is the only thing that moved it: at most one interval (doubling once when a
    # robot nearby delayed it) after the failure, on the plant's clock.
    assert recovered.t - failed.t <= 3 * PROBE_INTERVAL_S + PROBE_DURATION_S + 0.5

    # A reset is refused with the reason when the robot does not exist.
    proc = rig.controller_cli("reset", "--robot", "F9")
    assert proc.returncode == 2 and "unknown robot" in proc.stdout + proc.stderr
    assert_clean_exit(rig.stop_all(), rig.programs)
