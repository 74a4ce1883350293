"""Loopback HIL of ftc-ros2 (spec conformance, docs/ROS2.md): a stand-in ROS fleet, ftc-ros2 and
the real ftc-controller as three processes; one rig per key form, shared by the tests of its
class, in order. rmw_zenoh at 20 Hz (TurtleBot 4's odometry rate), ros2dds at 50 Hz."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from controller.core.config import CoreConfig
from protocol.codec import from_plain
from protocol.messages import ActiveFault, Mode
from ros2.names import RIHS01, MsgType
from tests.hil.harness import assert_clean_exit
from tests.hil.scenario import ROBOTS, fault_events, first_event, goal, settled, wait_status
from tests.netutil import LOADED_MARGIN_S, wait_for
from tests.ros2.rig import Ros2Rig

pytestmark = [pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(150)]
GAMMA_TOL = 0.05  # the simulated plant's HIL tolerance on γ̂
NOISE_WARMUP = CoreConfig().noise_warmup_ticks


@pytest.fixture(scope="class")
def fleet(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Ros2Rig]:
    form, rate, *options = request.param
    workdir = Path(tmp_path_factory.mktemp(f"ros2-{form}"))
    rig_ = Ros2Rig(
        workdir,
        form,
        rate,
        via_router="via_router" in options,
        lockstep="real_time" not in options,
    )
    with rig_ as rig:
        rig.start_all()
        yield rig
        # A fault mode is a claim about a robot: only the robots given a fault may have one.
        wrong = [e for e in fault_events(rig) if e.robot not in rig.faulted]
        assert not wrong, wrong
        report = rig.control("report")
        codes = rig.stop_all()
        assert report["violation_count"] == 0, report["violations"]
        assert_clean_exit(codes, rig.programs)


def _inject(rig: Ros2Rig, robot: str, gamma: float) -> ActiveFault:
    """`ftc-plant fault set` pointed at ftc-ros2's queryable, as a user would."""
    proc = rig.plant_cli(
        "fault", "set", "--robot", robot, "--kind", "loe", "--gamma", str(gamma), "--json"
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return from_plain(ActiveFault, json.loads(proc.stdout)["fault"])


def _converge(rig: Ros2Rig, x: float, y: float) -> None:
    goal(rig, x, y)
    wait_status(rig, settled, 60.0, f"the formation settled on ({x}, {y})")
    assert not fault_events(rig), fault_events(rig)


def _loe(rig: Ros2Rig, robot: str, x: float, y: float) -> None:
    """Inject a loe while the formation drives to (x, y): pick a goal ahead of it (it faces +x),
    since a goal behind it drives the leader through its followers, and to the controller a
    collision is a robot not moving as commanded: a fault."""
    goal(rig, x, y)
    moving = wait_status(rig, lambda s: s.robot(robot).v > 0.3, 20.0, f"{robot} moving")
    # The detector arms after NOISE_WARMUP excited samples of each robot (1.25 s at 20 Hz): a
    # fault before that is found later and its onset less precisely. Inject it once armed.
    armed_t = moving.t + (NOISE_WARMUP + 5) * rig.period_s
    wait_status(rig, lambda s: s.t >= armed_t, 20.0, f"{robot}'s detector armed")
    rig.faulted.add(robot)
    fault = _inject(rig, robot, 0.3)
    # Detection needs 3 excited samples after the onset; the robot may be slowing down by the
    # time the CLI's request lands, and then its slow ticks do not count: 20 periods.
    detected = first_event(rig, robot, Mode.DETECTED, fault.start_t, 10.0)
    assert detected.t - fault.start_t <= 20 * rig.period_s, (detected.t, fault.start_t)
    compensated = first_event(rig, robot, Mode.COMPENSATED, fault.start_t, 10.0)
    assert abs(compensated.gamma_est - 0.3) <= GAMMA_TOL, compensated
    # compensated with a promise (a follower's gain stays x_nom: its tier's curve is flat)
    status = wait_status(rig, lambda s: s.robot(robot).mode is Mode.COMPENSATED, 5.0, "promise")
    assert compensated.gain >= 1.0 and status.robot(robot).predicted_settling_s is not None
    others = tuple(r for r in ROBOTS if r != robot)
    assert not fault_events(rig, others), fault_events(rig, others)
    proc = rig.plant_cli("fault", "clear", "--robot", robot)
    assert proc.returncode == 0, proc.stderr


def _silence(rig: Ros2Rig, robot: str) -> None:
    rig.control("silence", robot)
    # The controller's stale timeout is 10 periods of controller time.
    wait_status(
        rig,
        lambda s: s.robot(robot).mode is Mode.STALE,
        10 * rig.period_s + LOADED_MARGIN_S,
        f"{robot} STALE",
    )
    status = rig.observer.status()
    assert status is not None
    assert [r.robot for r in status.robots if r.mode is Mode.STALE] == [robot]
    assert rig.observer.alive(rig.keys.alive_plant)  # the others are still heard
    rig.control("resume", robot)
    wait_status(rig, lambda s: s.robot(robot).mode is not Mode.STALE, 10.0, f"{robot} back")


@pytest.mark.parametrize("fleet", [("rmw_zenoh", 20.0)], indirect=True)
class TestRmwZenoh:
    def test_the_adapter_appears_in_the_ros_graph(self, fleet: Ros2Rig) -> None:
        tokens = [
            str(r.ok.key_expr)
            for r in fleet.observer.session.liveliness().get("@ros2_lv/0/**", timeout=2.0)
            if r.ok is not None
        ]
        node = [t for t in tokens if t.endswith("/NN/%/%/ftc_ros2")]
        assert len(node) == 1, tokens
        zid = node[0].split("/")[2]
        assert re.fullmatch(r"[0-9a-f]{1,32}", zid), zid
        twist = f"geometry_msgs::msg::dds_::Twist_/{RIHS01[MsgType.TWIST]}"
        assert f"@ros2_lv/0/{zid}/0/4/MP/%/%/ftc_ros2/%tb2%cmd_vel/{twist}/::,1:,:,:,," in tokens
        odom = f"nav_msgs::msg::dds_::Odometry_/{RIHS01[MsgType.ODOMETRY]}"
        assert f"@ros2_lv/0/{zid}/0/1/MS/%/%/ftc_ros2/%tb1%odom/{odom}/2::,1:,:,:,," in tokens
        report = fleet.control("report")
        assert report["violation_count"] == 0, report["violations"]
        assert set(report["received"]) == set(ROBOTS)

    def test_the_formation_converges_with_no_detection(self, fleet: Ros2Rig) -> None:
        _converge(fleet, 3.0, 0.0)

    def test_loe_through_the_fault_queryable_is_detected_and_compensated(
        self, fleet: Ros2Rig
    ) -> None:
        _loe(fleet, "F1", 6.0, 0.5)

    def test_a_silenced_robot_goes_stale(self, fleet: Ros2Rig) -> None:
        _silence(fleet, "F3")


@pytest.mark.parametrize("fleet", [("ros2dds", 50.0, "real_time")], indirect=True)
class TestRos2Dds:
    def test_converges_detects_a_loe_and_marks_a_silent_robot_stale(self, fleet: Ros2Rig) -> None:
        _converge(fleet, 2.0, 0.0)
        _loe(fleet, "F2", 5.0, 0.5)
        _silence(fleet, "F4")
        wait_for(
            lambda: True if fleet.control("report")["received"].get("F4", 0) > 0 else None,
            5.0,
            "F4 commanded again",
        )


@pytest.mark.parametrize("fleet", [("rmw_zenoh", 20.0, "via_router")], indirect=True)
class TestThroughRouters:
    """docs/ROS2.md's rmw_zenoh topology: ftc-ros2 a router, the fleet behind its own."""

    def test_a_loe_is_compensated_and_a_silent_robot_goes_stale(self, fleet: Ros2Rig) -> None:
        tokens = [
            str(r.ok.key_expr)
            for r in fleet.observer.session.liveliness().get("@ros2_lv/0/**", timeout=2.0)
            if r.ok is not None
        ]
        assert any(t.endswith("/NN/%/%/ftc_ros2") for t in tokens), tokens
        _loe(fleet, "F4", 2.0, 0.0)
        _silence(fleet, "L")
