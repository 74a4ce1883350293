"""HIL: faults told apart at runtime. One plant and one controller for the whole module; the
formation drives a long straight while each fault in turn is injected on a follower with
`ftc-plant fault set`, its class, parameters and mode are checked in `Status`, no other robot
gets a fault mode, and it is cleared before the next one."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from protocol.messages import FaultClass, Mode, RobotStatus, Status
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import (
    ROBOTS,
    events,
    fault_events,
    gains_cli,
    goal,
    inject,
    start_pair,
    wait_status,
)

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]


@pytest.fixture(scope="module")
def moving(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    with Rig(tmp_path_factory.mktemp("isolation")) as rig:
        start_pair(rig)
        goal(rig, 30.0, 0.0)  # a long straight: every robot moves for the whole module
        wait_status(rig, lambda s: all(s.robot(r).v > 0.2 for r in ROBOTS), 15.0, "all moving")
        yield rig
        assert_clean_exit(rig.stop_all(), rig.programs)


def _row(rig: Rig, robot: str, match: Callable[[RobotStatus], bool], what: str) -> RobotStatus:
    status: Status = wait_status(rig, lambda s: match(s.robot(robot)), 5.0, what)
    return status.robot(robot)


def _clear(rig: Rig, robot: str) -> None:
    proc = rig.plant_cli("fault", "clear", "--robot", robot)
    assert proc.returncode == 0, proc.stderr
    _row(rig, robot, lambda r: r.fault is None and r.mode is Mode.NOMINAL, f"{robot} healthy")


def _only(rig: Rig, robot: str, since_t: float) -> None:
    others = fault_events(rig, tuple(r for r in ROBOTS if r != robot))
    others = [e for e in others if e.t >= since_t]
    assert not others, events(rig)


def _is(cls: FaultClass) -> Callable[[RobotStatus], bool]:
    return lambda r: r.fault is not None and r.fault.fault_class is cls


@pytest.mark.parametrize(
    ("robot", "side", "cls"),
    [("F2", "left", FaultClass.WHEEL_LEFT), ("F4", "right", FaultClass.WHEEL_RIGHT)],
    ids=["left", "right"],
)
def test_a_weak_wheel_is_named_sized_and_compensated(
    moving: Rig, robot: str, side: str, cls: FaultClass
) -> None:
    fault = inject(moving, robot, "wheel", "--gamma", "0.3", "--side", side)
    row = _row(moving, robot, _is(cls), f"{robot} isolated as {cls.value}")
    row = _row(moving, robot, lambda r: r.mode is Mode.COMPENSATED, f"{robot} compensated")
    assert row.fault is not None and row.fault.fault_class is cls
    weak, strong = (
        (row.fault.gamma_left, row.fault.gamma_right)
        if side == "left"
        else (row.fault.gamma_right, row.fault.gamma_left)
    )
    assert weak == pytest.approx(0.3, abs=0.03)
    assert strong == pytest.approx(0.0, abs=0.03)
    assert row.gain == 1.0  # the command is inverted through the wheel, not the gain raised
    _only(moving, robot, fault.start_t)
    _clear(moving, robot)


def test_a_loss_on_translation_is_named_sized_and_given_the_papers_gain(moving: Rig) -> None:
    fault = inject(moving, "F2", "loe", "--gamma", "0.3")
    row = _row(moving, "F2", _is(FaultClass.LOE), "F2 isolated as loe")
    row = _row(moving, "F2", lambda r: r.mode is Mode.COMPENSATED, "F2 compensated")
    assert row.fault is not None and row.fault.gamma_v is not None
    assert row.fault.gamma_v == pytest.approx(0.3, abs=0.03)
    # the paper's accommodation: the gain the table gives its tier for γ̂ (a follower's
    # curve under the tracking law is flat at γ = 0.3, so that gain is x_nom: docs/CALIBRATION.md)
    gain, _ = gains_cli(moving, row.gamma_est, tier=1)
    assert row.gain == pytest.approx(gain, abs=1e-6)
    _only(moving, "F2", fault.start_t)
    _clear(moving, "F2")


def test_a_sensor_bias_is_named_measured_and_changes_no_gain(moving: Rig) -> None:
    fault = inject(moving, "F1", "bias", "--bias-x-m", "0.1", "--bias-y-m", "-0.05")
    row = _row(moving, "F1", _is(FaultClass.SENSOR_BIAS), "F1 isolated as sensor_bias")
    assert row.mode is Mode.DETECTED and row.gain == 1.0
    assert row.fault is not None
    assert (row.fault.bias_x_m, row.fault.bias_y_m) == pytest.approx((0.1, -0.05), abs=0.01)
    _only(moving, "F1", fault.start_t)
    _clear(moving, "F1")  # the step back cancels the bias held


def test_lost_states_are_named_link_and_never_an_actuator_fault(moving: Rig) -> None:
    fault = inject(moving, "F3", "drop", "--probability", "0.4")
    _row(moving, "F3", _is(FaultClass.LINK), "F3 isolated as link")
    row = _row(
        moving,
        "F3",
        lambda r: r.fault is not None and (r.fault.drop_rate or 0.0) >= 0.25,
        "F3's drop rate measured",
    )
    assert row.fault is not None and row.fault.fault_class is FaultClass.LINK
    assert row.mode is Mode.NOMINAL
    assert not [e for e in fault_events(moving) if e.t >= fault.start_t], events(moving)
    proc = moving.plant_cli("fault", "clear", "--robot", "F3")
    assert proc.returncode == 0, proc.stderr
    _row(moving, "F3", lambda r: r.fault is None, "F3's link healthy again")


def test_sensor_noise_is_named_with_its_sigma_and_changes_nothing(moving: Rig) -> None:
    fault = inject(moving, "F4", "noise", "--sigma-pos-m", "0.005")
    row = _row(moving, "F4", _is(FaultClass.SENSOR_NOISE), "F4 isolated as sensor_noise")
    row = _row(
        moving,
        "F4",
        lambda r: r.fault is not None and (r.fault.sigma_m or 0.0) >= 0.004,
        "F4's noise measured",
    )
    assert row.mode is Mode.NOMINAL and row.gain == 1.0
    assert row.fault is not None and row.fault.sigma_m is not None
    assert row.fault.sigma_m == pytest.approx(0.005, rel=0.3)
    assert not [e for e in fault_events(moving) if e.t >= fault.start_t], events(moving)
    _clear(moving, "F4")


def test_a_loss_on_rotation_is_named_when_the_formation_turns(moving: Rig) -> None:
    fault = inject(moving, "F1", "loe", "--gamma", "0.3", "--axis", "w")
    status = moving.observer.fresh_status()
    here = status.robot("F1")
    assert here.fault is None  # driving straight: a loss on rotation shows nothing yet
    leader = moving.observer.truths()["L"].pose
    goal(moving, leader.x + 2.0, leader.y + 6.0)  # a turn to the left, driving on
    row = _row(moving, "F1", _is(FaultClass.LOE_ROTATION), "F1 isolated as loe_rotation")
    row = _row(moving, "F1", lambda r: r.mode is Mode.COMPENSATED, "F1 compensated")
    assert row.fault is not None and row.fault.gamma_w is not None
    assert row.fault.gamma_w == pytest.approx(0.3, abs=0.03)
    _only(moving, "F1", fault.start_t)


def test_a_stuck_drive_is_named_when_the_formation_changes_its_motion_and_fails(
    moving: Rig,
) -> None:
    """Frozen while the formation cruises, F3 does what it is told until the formation slows
    for a goal just ahead: then its twist does not follow. Named stuck, FAILED, not commanded."""
    fault = inject(moving, "F3", "stuck")
    leader = moving.observer.truths()["L"].pose
    goal(moving, leader.x + 0.5, leader.y)  # the formation stops just ahead: every command moves
    row = _row(moving, "F3", _is(FaultClass.STUCK), "F3 isolated as stuck")
    _row(moving, "F3", lambda r: r.mode is Mode.FAILED, "F3 failed")
    # stopped as fast as the wheels allow (0.25 s from cruise), and left so until a probe
    row = _row(moving, "F3", lambda r: (r.v, r.w) == (0.0, 0.0), "F3 stopped")
    assert row.mode is Mode.FAILED and row.gain == 0.0
    _only(moving, "F3", fault.start_t)
    proc = moving.plant_cli("fault", "clear", "--robot", "F3")
    assert proc.returncode == 0, proc.stderr
    proc = moving.controller_cli("reset", "--robot", "F3")  # the operator's way back
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _row(moving, "F3", lambda r: r.fault is None and r.mode is Mode.NOMINAL, "F3 healthy")
