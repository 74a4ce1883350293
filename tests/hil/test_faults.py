"""HIL scenarios 1-5 and 10: the formation, and faults injected at runtime through the CLI."""

from __future__ import annotations

import pytest

from protocol.messages import Mode
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import (
    ROBOTS,
    detection_latency_s,
    events,
    fault_events,
    first_event,
    gains_cli,
    goal,
    inject,
    inject_reply,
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
    assert not fault_events(rig)
    assert_clean_exit(rig.stop_all(), rig.programs)


def test_loe_on_a_follower_is_detected_estimated_and_compensated(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 4.0, 0.0)
    # Cruising, not the first bump: F1 reaches 0.27 m/s at t ≈ 1.8 s, slows to 0.06 m/s (and
    # on some runs reverses) while it swings into its place, then drives at 0.5 m/s and more
    # from t ≈ 2.7 s to the end; a loaded machine's CLI may inject a second later.
    wait_status(rig, lambda s: s.robot("F1").v > 0.5, 10.0, "F1 cruising")
    fault = inject(rig, "F1", "loe", "--gamma", "0.3")
    detected = first_event(rig, "F1", Mode.DETECTED, fault.start_t, 5.0)
    assert detection_latency_s(rig, "F1", fault.start_t, detected) <= 0.1, events(rig)
    compensated = first_event(rig, "F1", Mode.COMPENSATED, fault.start_t, 5.0)
    assert abs(compensated.gamma_est - 0.3) <= 0.05
    # F1 is tier 1: its gain and promise come from its tier's curve (a flat one under the
    # tracking law: with its place's speed given back it arrives with the leader)
    gain, promise = gains_cli(rig, compensated.gamma_est, tier=1)
    assert compensated.gain == pytest.approx(gain, rel=1e-9)
    status = wait_status(rig, lambda s: s.robot("F1").mode is Mode.COMPENSATED, 5.0)
    assert status.robot("F1").predicted_settling_s == pytest.approx(promise, rel=1e-9)
    wait_status(rig, settled, 45.0, "the formation settled again")
    others = fault_events(rig, ("L", "F2", "F3", "F4"))
    assert not others, others
    assert_clean_exit(rig.stop_all(), rig.programs)


def test_several_faults_at_different_times_including_the_leader(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 5.0, 0.0)
    wait_status(rig, lambda s: s.robot("L").v > 0.3, 10.0, "the leader moving")
    now = rig.observer.status()
    assert now is not None
    # Absolute plant times, one second apart, all sent now: the plant schedules them itself.
    t0 = _plant_time(rig)
    plan = {"L": (0.3, t0 + 1.5), "F2": (0.2, t0 + 2.5), "F4": (0.4, t0 + 3.5)}
    replies = {
        r: inject_reply(rig, r, "loe", "--gamma", str(g), "--at", f"{at:.3f}")
        for r, (g, at) in plan.items()
    }
    for robot, (fault, handled_t) in replies.items():
        # A future --at is kept to the tick; one that a loaded machine delivered after its
        # time starts when the plant handled it (docs/PLANT.md: a past --at means now).
        assert fault.start_t == pytest.approx(max(plan[robot][1], handled_t), abs=0.011)
    faults = {r: fault for r, (fault, _) in replies.items()}
    for robot, fault in faults.items():
        detected = first_event(rig, robot, Mode.DETECTED, fault.start_t, 10.0)
        latency_s = detection_latency_s(rig, robot, fault.start_t, detected)
        assert latency_s <= 0.1, (robot, events(rig))
        done = rig.observer.wait_event(
            lambda e, r=robot, t=fault.start_t: (
                e.robot == r and e.t >= t and e.to_mode in (Mode.COMPENSATED, Mode.SATURATED)
            ),
            10.0,
            f"{robot} compensated",
        )
        assert abs(done.gamma_est - plan[robot][0]) <= 0.05, (robot, done)
    healthy = fault_events(rig, tuple(r for r in ROBOTS if r not in plan))
    assert not healthy, healthy
    wait_status(rig, settled, 50.0, "the formation settled with three faulty robots")
    assert_clean_exit(rig.stop_all(), rig.programs)


def test_fault_clear_returns_the_robot_to_nominal_and_x_nom(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 6.0, 0.0)
    wait_status(rig, lambda s: s.robot("L").v > 0.3, 10.0, "the leader moving")
    # A loss the leader's curve asks more than x_nom for at the default target
    fault = inject(rig, "L", "loe", "--gamma", "0.7")
    first_event(rig, "L", Mode.COMPENSATED, fault.start_t, 5.0)
    status = wait_status(rig, lambda s: s.robot("L").mode is Mode.COMPENSATED, 5.0)
    assert status.robot("L").gain > 1.0 and status.robot("L").predicted_settling_s is not None
    proc = rig.plant_cli("fault", "clear", "--robot", "L")
    assert proc.returncode == 0, proc.stderr
    back = first_event(rig, "L", Mode.NOMINAL, fault.start_t, 10.0)
    assert back.gain == 1.0 and back.gamma_est < 0.025
    status = wait_status(rig, lambda s: s.robot("L").mode is Mode.NOMINAL, 5.0)
    assert status.robot("L").gain == 1.0 and status.robot("L").predicted_settling_s is None
    assert_clean_exit(rig.stop_all(), rig.programs)


def test_severe_fault_fails_the_robot_and_its_child_re_references(rig: Rig) -> None:
    start_pair(rig)
    goal(rig, 4.0, 0.0)
    wait_status(rig, lambda s: s.robot("F1").v > 0.3, 10.0, "F1 moving")
    fault = inject(rig, "F1", "loe", "--gamma", "0.95")
    failed = first_event(rig, "F1", Mode.FAILED, fault.start_t, 5.0)
    assert failed.gain == 0.0 and failed.gamma_est >= 0.9
    status = wait_status(rig, lambda s: s.robot("F3").ref == "L", 5.0, "F3 re-referenced to L")
    assert status.robot("F1").ref is None
    rest = ("L", "F2", "F3", "F4")
    final = wait_status(rig, lambda s: settled(s, rest), 50.0, "the rest of the formation settled")
    assert final.robot("F1").mode is Mode.FAILED and final.robot("F1").v == 0.0
    assert_clean_exit(rig.stop_all(), rig.programs)


def _plant_time(rig: Rig) -> float:
    import json

    proc = rig.plant_cli("fault", "list", "--json")
    assert proc.returncode == 0, proc.stderr
    return float(json.loads(proc.stdout)["t"])


def test_a_weak_wheel_outside_the_papers_model_is_seen_as_about_half_its_loss(rig: Rig) -> None:
    """A wheel delivering (1 - γ) of its speed is not the paper's fault: it takes γ/2 of the
    translation when driving straight, and it turns the robot toward the weak side. The
    translation residual sees the deficit, so γ̂ reads about γ/2; the heading residual tells the
    wheel apart, and the command is inverted through it (tests/hil/test_isolation.py checks the
    class and γ_L). See docs/HIL.md."""
    start_pair(rig)
    goal(rig, 4.0, 0.0)
    wait_status(rig, lambda s: s.robot("F2").v > 0.3, 10.0, "F2 moving")
    fault = inject(rig, "F2", "wheel", "--gamma", "0.4", "--side", "left")
    detected = first_event(rig, "F2", Mode.DETECTED, fault.start_t, 5.0)
    latency_s = detection_latency_s(rig, "F2", fault.start_t, detected)
    assert latency_s <= 0.25, events(rig)  # 0.03 s measured; margin for a loaded machine
    compensated = first_event(rig, "F2", Mode.COMPENSATED, fault.start_t, 5.0)
    # γ/2 = 0.2 driving straight; less while turning toward the strong side, more the other way
    assert 0.08 <= compensated.gamma_est <= 0.32, compensated
    final = wait_status(rig, settled, 45.0, "the formation settled with a weak wheel")
    assert final.robot("F2").mode is Mode.COMPENSATED
    assert not fault_events(rig, ("L", "F1", "F3", "F4"))
    assert_clean_exit(rig.stop_all(), rig.programs)
