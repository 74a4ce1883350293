"""HIL: faults told apart at runtime. One plant and one controller for the whole module; the
formation drives a long straight while each fault in turn is injected on a follower with
`ftc-plant fault set`, its class, parameters and mode are checked in `Status`, no other robot
gets a fault mode, and it is cleared before the next one."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from protocol.messages import FaultClass, Mode, RobotStatus, Status
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import ROBOTS, fault_events, goal, inject, start_pair, wait_status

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
    assert not others, others


def _is(cls: FaultClass) -> Callable[[RobotStatus], bool]:
    return lambda r: r.fault is not None and r.fault.fault_class is cls


def test_a_weak_wheel_is_named_sized_and_compensated(moving: Rig) -> None:
    fault = inject(moving, "F2", "wheel", "--gamma", "0.3", "--side", "left")
    row = _row(moving, "F2", _is(FaultClass.WHEEL_LEFT), "F2 isolated as wheel_left")
    row = _row(moving, "F2", lambda r: r.mode is Mode.COMPENSATED, "F2 compensated")
    assert row.fault is not None and row.fault.gamma_left is not None
    assert row.fault.gamma_left == pytest.approx(0.3, abs=0.03)
    assert row.fault.gamma_right == pytest.approx(0.0, abs=0.03)
    assert row.gain == 1.0  # the command is inverted through the wheel, not the gain raised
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
    assert not [e for e in fault_events(moving) if e.t >= fault.start_t]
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
    assert not [e for e in fault_events(moving) if e.t >= fault.start_t]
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
