"""HIL scenarios 1-5 and 10: the formation, and faults injected at runtime through the CLI."""

from __future__ import annotations

import pytest

from protocol.messages import Mode
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import (
    first_event,
    gains_cli,
    goal,
    inject,
    settled,
    start_pair,
    wait_status,
)

pytestmark = [pytest.mark.hil, pytest.mark.timeout(90)]


def test_nominal_formation_converges_without_any_detection(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 3.0, 0.0)
    final = wait_status(rig, settled, 40.0, "the formation settled on the goal")
    assert final.robot("L").error_m < 0.05
    assert not [e for e in rig.observer.event_log() if e.to_mode is Mode.DETECTED]
    assert_clean_exit(rig.stop_all(), rig.programs)


def test_loe_on_a_follower_is_detected_estimated_and_compensated(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 4.0, 0.0)
    wait_status(rig, lambda s: s.robot("F1").v > 0.3, 10.0, "F1 moving")
    fault = inject(rig, "F1", "loe", "--gamma", "0.3")
    detected = first_event(rig, "F1", Mode.DETECTED, fault.start_t, 5.0)
    assert detected.t - fault.start_t <= 0.1, (detected.t, fault.start_t)
    compensated = first_event(rig, "F1", Mode.COMPENSATED, fault.start_t, 5.0)
    assert abs(compensated.gamma_est - 0.3) <= 0.05
    assert compensated.gain == pytest.approx(gains_cli(rig, compensated.gamma_est), rel=1e-9)
    assert compensated.gain > 1.0
    wait_status(rig, settled, 45.0, "the formation settled again")
    others = [e for e in rig.observer.event_log() if e.robot != "F1"]
    assert not others, others
    assert_clean_exit(rig.stop_all(), rig.programs)
