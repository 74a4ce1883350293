"""The Controller's contract with the service: one command per robot per tick, seq and tick
rules, goal requests and replies, staleness, plant restarts, repeated states, failures."""

from __future__ import annotations

import dataclasses
import math

import pytest

from controller.core.api import TickInput, TickOutput
from controller.core.config import Law
from controller.core.controller import Controller
from controller.core.formation import default_formation
from controller.core.kinematics import Pose2
from controller.core.table import builtin_table
from protocol.errors import ConfigError
from protocol.messages import (
    Event,
    GoalOp,
    GoalRequest,
    Mode,
    Pose,
    RobotState,
    Strategy,
    Twist,
    Waypoint,
)
from tests.controller.sim import TABLE_4_CONFIG, KinematicPlant, loe_at, run_lockstep, solo

F = default_formation()


def _state(
    robot: str,
    seq: int,
    *,
    t: float | None = None,
    x: float = 0.0,
    y: float = 0.0,
    theta: float = 0.0,
    cmd_seq: int = -1,
    session: int = 7,
    tick: int | None = None,
    flags: int = 0,
) -> RobotState:
    tick = seq if tick is None else tick
    return RobotState(
        robot,
        session,
        seq,
        tick,
        tick * 0.01 if t is None else t,
        Pose(x, y, theta),
        Twist(0.0, 0.0),
        cmd_seq,
        flags,
    )


def _ctl(**changes: object) -> Controller:
    return Controller(dataclasses.replace(TABLE_4_CONFIG, **changes), F, builtin_table(), 5)


def _nominal_states(seq: int, t: float | None = None, session: int = 7) -> tuple[RobotState, ...]:
    out = []
    for rid in F.robots:
        p = F.placement(rid)
        out.append(_state(rid, seq, t=t, x=p.x, y=p.y, theta=p.theta, session=session))
    return tuple(out)


def test_one_command_per_robot_in_order_with_seq_and_session() -> None:
    ctl = _ctl()
    assert ctl.robots == F.robots
    out = ctl.step(TickInput(0, 0.0, ()))
    assert [c.robot for c in out.commands] == list(F.robots)
    assert [r.robot for r in out.robots] == list(F.robots)
    assert all(c.session == 5 and c.seq == 0 and c.tick == -1 for c in out.commands)
    assert all(c.twist == Twist(0.0, 0.0) for c in out.commands)  # no state: no motion
    out = ctl.step(TickInput(1, 0.01, _nominal_states(0)))
    assert all(c.seq == 1 and c.tick == 0 for c in out.commands)


def test_command_tick_is_newest_state_tick_of_the_current_plant_session() -> None:
    ctl = _ctl()
    ctl.step(TickInput(0, 0.0, (_state("L", 3, tick=40), _state("F1", 3, tick=38))))
    out = ctl.step(TickInput(1, 0.01, (_state("F2", 1, tick=41),)))
    assert {c.tick for c in out.commands} == {41}
    # a restarted plant starts at tick 0 again: old-session states do not count
    out = ctl.step(TickInput(2, 0.02, (_state("L", 0, tick=0, session=8),)))
    assert {c.tick for c in out.commands} == {0}
    assert ctl.plant_session == 8


def test_goal_requests_are_applied_and_answered_in_order() -> None:
    ctl = _ctl()
    wp = Waypoint(3.0, 1.0, 0.5)
    route = (Waypoint(1.0, 0.0), Waypoint(2.0, 0.0))
    out = ctl.step(
        TickInput(
            7,
            0.0,
            (),
            requests=(
                GoalRequest(GoalOp.GET),
                GoalRequest(GoalOp.GOAL, (wp,)),
                GoalRequest(GoalOp.TARGET, target_settling_s=3.5),
                GoalRequest(GoalOp.ROUTE, route),
            ),
        )
    )
    get, goal, target, rte = out.replies
    assert get.ok and get.waypoints == () and get.target_settling_s == 2.0 and get.tick == 7
    assert goal.ok and goal.waypoints == (wp,)
    assert target.ok and target.target_settling_s == 3.5 and ctl.target_settling_s == 3.5
    assert rte.waypoints == route and ctl.route == route


def test_leader_holds_its_first_pose_without_a_goal() -> None:
    ctl = _ctl()
    ctl.step(TickInput(0, 0.0, (_state("L", 0, x=1.0, y=2.0, theta=0.3),)))
    assert ctl.route == (Waypoint(1.0, 2.0, 0.3),)
    ctl = _ctl(initial_goal=Waypoint(5.0, 0.0))
    assert ctl.route == (Waypoint(5.0, 0.0),)


def test_route_advances_through_waypoints() -> None:
    ctl, plant = solo()
    route = (Waypoint(1.0, 0.0), Waypoint(1.0, 1.0), Waypoint(0.0, 1.0, math.pi))
    trace = run_lockstep(ctl, plant, 1500, requests={0: (GoalRequest(GoalOp.ROUTE, route),)})
    assert ctl.route == (route[-1],)
    final = plant.robots["R"].pose
    assert math.hypot(final.x, final.y - 1.0) < 0.03
    assert trace.outputs[-1].robots[0].settled


def test_refuses_a_goal_when_no_robot_can_move() -> None:
    ctl, plant = solo()
    trace = run_lockstep(ctl, plant, 400, schedule=loe_at({100: {"R": 1.0}}))
    assert trace.outputs[-1].robots[0].mode is Mode.FAILED
    out = ctl.step(
        TickInput(400, 4.0, plant.states(), requests=(GoalRequest(GoalOp.GOAL, (Waypoint(1, 1),)),))
    )
    assert not out.replies[0].ok and "FAILED" in out.replies[0].reason
    assert out.replies[0].waypoints == ctl.route != (Waypoint(1, 1),)


def test_missing_states_make_robots_stale_and_stop_them() -> None:
    ctl = _ctl()
    ctl.step(TickInput(0, 0.0, _nominal_states(0)))
    out = ctl.step(TickInput(1, 0.05, (_state("L", 1),)))
    assert _moves(out) == ()
    out = ctl.step(TickInput(2, 0.11, (_state("L", 2, t=0.02),)))
    stale = _moves(out)
    assert [e.robot for e in stale] == ["F1", "F2", "F3", "F4"]
    assert all(e.to_mode is Mode.STALE and e.reason.startswith("lose: ") for e in stale)
    assert out.robots[0].mode is Mode.NOMINAL
    # Fresh data resumes once it has kept coming for twice the stale timeout (hysteresis).
    events = []
    for k in range(3, 30):
        t = 0.12 + 0.01 * (k - 3)
        out = ctl.step(TickInput(k, t, (_state("L", k, t=t), _state("F1", k, t=t))))
        events += [(k, e.robot, e.to_mode) for e in _moves(out)]
    assert events == [(23, "F1", Mode.NOMINAL)]  # 0.12 s + 0.2 s


def test_a_lossy_link_keeps_a_robot_stale_instead_of_flapping() -> None:
    ctl = _ctl()
    seen: list[tuple[str, Mode]] = []
    for k in range(400):
        # F1's states arrive only every 60 ms: more than half the stale timeout apart.
        states = tuple(s for s in _nominal_states(k) if s.robot != "F1" or k % 6 == 0)
        out = ctl.step(TickInput(k, 0.01 * k, states))
        seen += [(e.robot, e.to_mode) for e in _moves(out)]
    assert seen == [] or set(seen) <= {("F1", Mode.STALE)}
    assert len(seen) <= 1


def test_plant_gone_makes_every_robot_stale_at_once() -> None:
    ctl = _ctl()
    ctl.step(TickInput(0, 0.0, _nominal_states(0)))
    out = ctl.step(TickInput(1, 0.01, _nominal_states(1), plant_alive=False))
    assert [e.to_mode for e in _moves(out)] == [Mode.STALE] * 5
    assert all("liveliness" in e.reason for e in _moves(out))
    out = ctl.step(TickInput(2, 0.02, _nominal_states(1), plant_alive=True))
    assert _moves(out) == ()  # seq 1 taken now, but one state is no steady link yet
    for k in range(3, 30):
        out = ctl.step(TickInput(k, 0.01 * k, _nominal_states(k - 1)))
        if _moves(out):
            break
    assert [e.to_mode for e in _moves(out)] == [Mode.NOMINAL] * 5
    assert k == 22 and all(e.reason.startswith("resume: fresh states for 0.2") for e in _moves(out))


def test_stale_robot_brakes_at_the_acceleration_limit() -> None:
    ctl, plant = solo()
    run_lockstep(ctl, plant, 200)
    assert ctl.mode("R") is Mode.NOMINAL
    v = [ctl.step(TickInput(200 + k, 2.0 + 0.01 * k, ())).commands[0].twist.v for k in range(80)]
    assert ctl.mode("R") is Mode.STALE
    assert v[0] > 0.9 and v[-1] == 0.0
    steps = [a - b for a, b in zip(v, v[1:], strict=False)]
    assert max(steps) <= 0.02 + 1e-12  # 2 m/s² at 100 Hz


def test_repeated_and_old_states_are_not_counted_twice() -> None:
    ctl, plant = solo()
    run_lockstep(ctl, plant, 100)
    est = ctl._robots["R"].ch.est  # noqa: SLF001 - white box: sample count
    n = est.count
    states = plant.states()
    out = ctl.step(TickInput(100, 1.0, states))
    assert est.count == n + 1
    for k in range(3):
        out = ctl.step(TickInput(101 + k, 1.01 + k * 0.01, states))  # the same state again
    assert est.count == n + 1
    older = dataclasses.replace(states[0], seq=states[0].seq - 5)
    ctl.step(TickInput(104, 1.04, (older,)))
    assert est.count == n + 1 and out.robots[0].mode is Mode.NOMINAL


def test_new_plant_session_resets_the_estimator() -> None:
    ctl, plant = solo()
    trace = run_lockstep(ctl, plant, 300, schedule=loe_at({100: {"R": 0.4}}))
    assert trace.outputs[-1].robots[0].mode is Mode.COMPENSATED
    assert ctl._robots["R"].ch.est.gamma > 0.3  # noqa: SLF001
    restarted = KinematicPlant({"R": Pose2(0.0, 0.0, 0.0)}, limits=plant.limits, session=1234)
    out = ctl.step(TickInput(300, 3.0, restarted.states()))
    assert [(e.from_mode, e.to_mode) for e in _moves(out)] == [(Mode.COMPENSATED, Mode.NOMINAL)]
    assert _moves(out)[0].reason.startswith("reset: new plant session")
    assert out.robots[0].gamma_est == 0.0 and out.robots[0].gain == 1.0
    # a late state of the old session is ignored, not a second restart
    late = dataclasses.replace(plant.states()[0], seq=0)
    out = ctl.step(TickInput(301, 3.01, (late,)))
    assert _moves(out) == () and ctl.plant_session == 1234


def test_failed_follower_children_re_reference_to_its_parent() -> None:
    import numpy as np

    rng = np.random.default_rng(0)
    poses = {
        rid: Pose2(p.x + rng.uniform(-0.3, 0.3), p.y, 0.0)
        for rid in F.robots
        for p in [F.placement(rid)]
    }
    plant = KinematicPlant(poses)
    ctl = Controller(TABLE_4_CONFIG, F, builtin_table(), 1)
    trace = run_lockstep(
        ctl,
        plant,
        2000,  # the leader drives at 0.5 m/s: 12 s to the goal, then the V closes up
        schedule=loe_at({50: {"F1": 0.97}}),
        requests={0: (GoalRequest(GoalOp.GOAL, (Waypoint(6.0, 0.0),)),)},
    )
    fail = [e for e in trace.transitions() if e.to_mode is Mode.FAILED]
    assert fail and fail[0].robot == "F1" and fail[0].gain == 0.0
    last = {r.robot: r for r in trace.outputs[-1].robots}
    assert last["F3"].ref == "L" and last["F1"].ref is None and last["F1"].v == 0.0
    # F3 keeps its place in the V relative to L: (−2, +2) in L's frame
    lp, f3 = plant.robots["L"].pose, plant.robots["F3"].pose
    assert math.hypot(f3.x - (lp.x - 2.0), f3.y - (lp.y + 2.0)) < 0.1


def test_failed_leader_hands_the_goal_to_its_first_child() -> None:
    poses = {rid: Pose2(F.placement(rid).x, F.placement(rid).y, 0.0) for rid in F.robots}
    plant = KinematicPlant(poses)
    ctl = Controller(TABLE_4_CONFIG, F, builtin_table(), 1)
    trace = run_lockstep(
        ctl,
        plant,
        1500,
        schedule=loe_at({20: {"L": 0.97}}),
        requests={0: (GoalRequest(GoalOp.GOAL, (Waypoint(5.0, 0.0),)),)},
    )
    last = {r.robot: r for r in trace.outputs[-1].robots}
    assert last["L"].mode is Mode.FAILED
    assert last["F1"].ref is None and last["F2"].ref == "F1"
    f1 = plant.robots["F1"].pose
    assert math.hypot(f1.x - 5.0, f1.y) < 0.05  # F1 took the goal


def test_events_are_numbered_and_carry_the_gain_after() -> None:
    ctl, plant = solo()
    trace = run_lockstep(ctl, plant, 400, schedule=loe_at({100: {"R": 0.3}, 250: {"R": 0.0}}))
    events = trace.transitions()
    assert [e.seq for e in events] == list(range(len(events)))
    assert [e.to_mode for e in events] == [
        Mode.DETECTED,
        Mode.COMPENSATED,
        Mode.NOMINAL,
    ]
    detected, compensated, cleared = events
    assert detected.gain == 1.0 and compensated.gain > 1.0 and cleared.gain == 1.0
    assert all(e.session == 99 for e in events)
    assert detected.t == pytest.approx(detected.tick * 0.01)


def test_target_change_re_resolves_and_can_saturate() -> None:
    ctl, plant = solo()
    trace = run_lockstep(
        ctl,
        plant,
        300,
        schedule=loe_at({100: {"R": 0.4}}),
        requests={
            # below c at γ = 0.4 (1.70 s), above the lowest floor (1.51 s): saturates
            200: (GoalRequest(GoalOp.TARGET, target_settling_s=1.6),),
            # below every floor: no level can meet it, refused and nothing changes
            210: (GoalRequest(GoalOp.TARGET, target_settling_s=1.0),),
            250: (GoalRequest(GoalOp.TARGET, target_settling_s=3.0),),
        },
    )
    modes = [e.to_mode for e in trace.transitions()]
    assert modes == [Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.COMPENSATED]
    assert trace.outputs[220].robots[0].gain == 5.0
    assert trace.outputs[-1].robots[0].gain == ctl.resolution("R").x  # type: ignore[union-attr]
    refused = trace.outputs[210].replies[0]
    assert not refused.ok and "no level of the coefficient table can meet it" in refused.reason
    assert refused.target_settling_s == 1.6
    assert trace.outputs[200].replies[0].ok


def test_a_table_of_another_law_or_an_unmeetable_target_is_refused_at_start() -> None:
    tracking_table = dataclasses.replace(builtin_table(), law=Law.TRACKING)
    with pytest.raises(ConfigError, match="calibrated with the tracking law, not paper"):
        Controller(dataclasses.replace(TABLE_4_CONFIG, law=Law.PAPER), F, tracking_table, 1)
    # Without the table strategy the table is not used: nothing to refuse.
    off = dataclasses.replace(TABLE_4_CONFIG, law=Law.PAPER, strategy=Strategy.OFF)
    Controller(off, F, tracking_table, 1)
    with pytest.raises(ConfigError, match="y_target 1.5 s: no level"):
        Controller(
            dataclasses.replace(TABLE_4_CONFIG, target_settling_s=1.5), F, builtin_table(), 1
        )


def test_off_strategy_never_compensates() -> None:
    ctl, plant = solo(strategy=Strategy.OFF)
    trace = run_lockstep(ctl, plant, 300, schedule=loe_at({100: {"R": 0.4}}))
    assert [e.to_mode for e in trace.transitions()] == [Mode.DETECTED]
    assert {r.gain for o in trace.outputs for r in o.robots} == {1.0}


def test_healthy_robot_in_the_kinematic_plant_gives_no_residual_and_no_clipping() -> None:
    import numpy as np

    rng = np.random.default_rng(5)
    plant = KinematicPlant(
        {rid: Pose2(*rng.uniform(-3, 3, 2), rng.uniform(-3, 3)) for rid in F.robots}
    )
    ctl = Controller(TABLE_4_CONFIG, F, builtin_table(), 1)
    trace = run_lockstep(
        ctl, plant, 800, requests={0: (GoalRequest(GoalOp.GOAL, (Waypoint(4, 4),)),)}
    )
    assert all(r.accel_clipped == 0 for r in plant.robots.values())
    assert max(r.residual for o in trace.outputs for r in o.robots) < 1e-9
    assert trace.transitions() == []


@pytest.mark.parametrize("matched", [True, False])
def test_actuation_delay_is_predicted_when_configured(matched: bool) -> None:
    import numpy as np

    rng = np.random.default_rng(2)
    plant = KinematicPlant(
        {rid: Pose2(*(float(u) for u in rng.uniform(-3, 3, 3))) for rid in F.robots},
        actuation_delay_s=0.005,
    )
    cfg = dataclasses.replace(TABLE_4_CONFIG, actuation_delay_s=0.005 if matched else 0.0)
    ctl = Controller(cfg, F, builtin_table(), 1)
    trace = run_lockstep(
        ctl, plant, 600, requests={0: (GoalRequest(GoalOp.GOAL, (Waypoint(4, 4),)),)}
    )
    worst = max(r.residual for o in trace.outputs for r in o.robots)
    if matched:
        assert worst < 1e-9 and trace.transitions() == []
    else:
        assert worst > 0.05  # accelerating robots look faulty to a predictor without the delay


def test_children_are_placed_in_their_parents_desired_frame_not_its_measured_one() -> None:
    """F1 sits on its place but is turned 0.5 rad while it removes a small error: F3's place
    (1.4 m from F1) must not swing by 0.68 m with it. The goal holder's own heading still
    orients its children (F1 follows L when L turns)."""
    ctl = _ctl()
    states = (
        _state("L", 0, theta=0.0),
        _state("F1", 0, x=-1.0, y=1.0, theta=0.5),
        _state("F2", 0, x=-1.0, y=-1.0),
        _state("F3", 0, x=-2.0, y=2.0),
        _state("F4", 0, x=-2.0, y=-2.0),
    )
    rows = {r.robot: r for r in ctl.step(TickInput(0, 0.0, states)).robots}
    assert rows["F3"].error_m == pytest.approx(0.0, abs=1e-12)
    assert rows["F1"].error_m == pytest.approx(0.0, abs=1e-12)
    turned = (
        _state("L", 1, theta=math.pi / 2),
        *(_state(s.robot, 1, x=s.pose.x, y=s.pose.y) for s in states[1:]),
    )
    rows = {r.robot: r for r in ctl.step(TickInput(1, 0.01, turned)).robots}
    # In L's turned frame F1's place is (-1, -1) in the world: 2 m from where F1 is.
    assert rows["F1"].error_m == pytest.approx(2.0, abs=1e-9)


def test_the_goal_holder_drives_slower_than_the_followers_can() -> None:
    """The leader is held to leader_speed_max_mps (keeping curvature); followers may go faster."""
    ctl = _ctl(leader_speed_max_mps=0.3)
    goal = (GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(50.0, 0.0),)),)
    far = {
        "L": (0.0, 0.0),
        "F1": (-9.0, 1.0),
        "F2": (-9.0, -1.0),
        "F3": (-19.0, 2.0),
        "F4": (-19.0, -2.0),
    }
    top: dict[str, float] = {}
    for k in range(60):  # 0.6 s: up to speed (2 m/s²), before the static poses read as faults
        states = tuple(_state(r, k, x=x, y=y) for r, (x, y) in far.items())
        out = ctl.step(TickInput(k, k * 0.01, states, requests=goal if k == 0 else ()))
        for c in out.commands:
            top[c.robot] = max(top.get(c.robot, 0.0), abs(c.twist.v))
    assert top["L"] == pytest.approx(0.3)
    assert all(top[r] > 0.9 for r in ("F1", "F2", "F3", "F4"))


def test_a_compensated_leader_may_command_more_to_deliver_its_cap() -> None:
    """With γ̂ = 0.4 compensated, the leader commands up to 0.5 / 0.6 m/s, delivering 0.5."""
    ctl, plant = solo(leader_speed_max_mps=0.5)
    trace = run_lockstep(ctl, plant, 400, schedule=loe_at({100: {"R": 0.4}}))
    assert trace.outputs[-1].robots[0].mode is Mode.COMPENSATED
    gamma = trace.outputs[-1].robots[0].gamma_est
    top = max(abs(o.commands[0].twist.v) for o in trace.outputs[-50:])
    assert top == pytest.approx(0.5 / (1.0 - gamma), rel=1e-6)
    assert max(abs(o.commands[0].twist.v) for o in trace.outputs[50:100]) == pytest.approx(0.5)


def _moves(out: TickOutput) -> tuple[Event, ...]:
    """The tick's mode transitions (synthetic states put robots on top of each other, so
    contact notices come and go)."""
    return tuple(e for e in out.events if e.from_mode is not e.to_mode)


def test_every_event_carries_plant_time_also_a_timeout() -> None:
    ctl = _ctl()
    offset = 50.0  # the plant started long before the controller: its clock is far ahead
    for k in range(5):
        ctl.step(TickInput(k, 0.01 * k, _nominal_states(k, t=offset + 0.01 * k)))
    out = ctl.step(TickInput(20, 0.2, ()))  # 0.16 s without a state: every robot STALE
    assert [e.to_mode for e in _moves(out)] == [Mode.STALE] * 5
    assert all(e.t == pytest.approx(offset + 0.04 + 0.16) for e in _moves(out))
    events = list(out.events)
    for k in range(21, 60):
        t = 0.01 * k
        events += ctl.step(TickInput(k, t, _nominal_states(k, t=offset + t))).events
    times = [e.t for e in events]
    assert times == sorted(times) and times[-1] > offset  # one clock: in order
