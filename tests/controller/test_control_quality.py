"""Control quality on the kinematic model: the safety layer, the tracking law and its
feedforward, the `inverse` strategy, and the formation's pace set by its weakest robot."""

from __future__ import annotations

import dataclasses
import math

import pytest

from controller.core.config import CoreConfig, Law
from controller.core.kinematics import Pose2, arc_step, wrap
from controller.core.safety import SafetySettings, safe_commands
from controller.core.tracking_law import TrackingGains, reference_twist, track
from protocol.messages import Mode, Strategy, Trigger, Waypoint
from tests.controller.sim import KinematicPlant, loe_at, run_lockstep, solo

SAFE = SafetySettings(
    clearance_m=0.5, lookahead_m=0.15, gain_per_s=3.0, sensing_m=2.0, iterations=50
)


def test_the_safety_layer_never_binds_for_robots_far_apart() -> None:
    poses = [Pose2(0.0, 0.0, 0.0), Pose2(5.0, 0.0, math.pi), Pose2(0.0, 4.0, 1.0)]
    commands = [(0.31, 0.12), (0.5, -0.7), (0.2, 0.0)]
    out = safe_commands(poses, commands, [True, True, True], SAFE)
    assert out.commands == tuple(commands) and out.active == 0  # bit for bit


def test_the_safety_layer_keeps_a_head_on_pair_apart() -> None:
    poses = [Pose2(0.0, 0.0, 0.0), Pose2(2.0, 0.02, math.pi)]
    closest = math.inf
    for _ in range(600):
        out = safe_commands(poses, [(0.5, 0.0), (0.5, 0.0)], [True, True], SAFE)
        poses = [arc_step(p, v, w, 0.01) for p, (v, w) in zip(poses, out.commands, strict=True)]
        closest = min(closest, math.hypot(poses[0].x - poses[1].x, poses[0].y - poses[1].y))
    assert closest >= SAFE.clearance_m
    assert poses[0].x > poses[1].x + 1.0  # and they did get past each other


def test_the_change_is_minimal_along_the_constraint() -> None:
    """One binding pair: each robot's steered point moves by a multiple of the pair's normal,
    the least change (in the point velocities) that meets the barrier with equality."""
    poses = [Pose2(0.0, 0.0, 0.0), Pose2(0.9, 0.0, math.pi)]
    wanted = [(0.5, 0.0), (0.5, 0.0)]
    out = safe_commands(poses, wanted, [True, True], SAFE)
    assert out.active == 1
    look = SAFE.lookahead_m

    def point_velocity(p: Pose2, v: float, w: float) -> tuple[float, float]:
        c, s = math.cos(p.theta), math.sin(p.theta)
        return c * v - look * s * w, s * v + look * c * w

    for p, want, got in zip(poses, wanted, out.commands, strict=True):
        du = [a - b for a, b in zip(point_velocity(p, *got), point_velocity(p, *want), strict=True)]
        assert abs(du[1]) < 1e-12  # the normal is along x here: no sideways change at all
    # the barrier holds with equality: the pair closes exactly as fast as allowed
    pi = (0.0 + look, 0.0)
    pj = (0.9 - look, 0.0)
    ui = point_velocity(poses[0], *out.commands[0])
    uj = point_velocity(poses[1], *out.commands[1])
    a = (2.0 * (pi[0] - pj[0]), 2.0 * (pi[1] - pj[1]))
    h = (pi[0] - pj[0]) ** 2 - (SAFE.clearance_m + 2 * look) ** 2
    assert a[0] * (uj[0] - ui[0]) + a[1] * (uj[1] - ui[1]) == pytest.approx(SAFE.gain_per_s * h)


def test_a_robot_that_cannot_be_steered_makes_the_other_give_way() -> None:
    poses = [Pose2(0.0, 0.0, 0.0), Pose2(0.8, 0.0, 0.0)]
    out = safe_commands(poses, [(0.5, 0.0), (0.0, 0.0)], [True, False], SAFE)
    assert out.commands[1] == (0.0, 0.0) and out.commands[0][0] < 0.5


GAINS = TrackingGains(k_x=3.0, k_y=15.0, k_theta=8.0, v_track_min_mps=0.05, capture_m=1.0)


def _follow(
    start: Pose2, steps: int, v_r: float, w_r: float, loss: float = 0.0, ff: float = 1.0
) -> list[float]:
    """A robot tracking a reference unicycle (v_r, w_r) from the origin heading +x, its drive
    delivering (1 − loss) of the commanded speed; the distance to the reference at every step."""
    ref = Pose2(0.0, 0.0, 0.0)
    pose = start
    errors = []
    for _ in range(steps):
        out = track(pose, ref, v_r, w_r, 1.0, GAINS, 1.0, 3.0, 0.02, ff)
        pose = arc_step(pose, (1.0 - loss) * out.v_mps, out.w_radps, 0.01)
        ref = arc_step(ref, v_r, w_r, 0.01)
        errors.append(math.hypot(ref.x - pose.x, ref.y - pose.y))
    return errors


def test_a_robot_on_its_moving_reference_stays_on_it() -> None:
    errors = _follow(Pose2(0.0, 0.0, 0.0), 500, 0.5, 0.2)
    assert max(errors) < 1e-3  # the feedforward alone keeps it there (arc vs Euler: O(dt²))


def test_a_loss_leaves_a_lag_that_the_restored_feedforward_removes() -> None:
    """A loss scales the feedforward too: at the nominal gain the robot settles behind its
    moving place; with the feedforward divided by 1 − γ (the table strategy) it is on it."""
    lagging = _follow(Pose2(0.0, 0.0, 0.0), 1000, 0.5, 0.0, loss=0.4)
    restored = _follow(Pose2(0.0, 0.0, 0.0), 1000, 0.5, 0.0, loss=0.4, ff=1.0 / 0.6)
    assert lagging[-1] > 0.02  # v_r·γ / ((1 − γ)·k_x) behind, for good
    assert max(restored) < 1e-3


def test_a_straight_line_reference_is_tracked_with_no_steady_error() -> None:
    errors = _follow(Pose2(-0.3, 0.25, 0.2), 1500, 0.5, 0.0)
    assert errors[0] > 0.3 and errors[-1] < 1e-4


def test_the_place_in_a_moving_frame_moves_as_the_frame_carries_it() -> None:
    frame = Pose2(1.0, 2.0, 0.5)
    offset = Pose2(-1.0, 1.0, 0.0)
    v, w, heading = reference_twist(frame, 0.4, 0.0, offset, frame.theta)
    assert (v, w) == pytest.approx((0.4, 0.0)) and heading == pytest.approx(0.5)
    # a turn on the spot carries a place 1.41 m away at ω·r, along its circle
    v, w, heading = reference_twist(frame, 0.0, 0.3, offset, frame.theta)
    assert abs(v) == pytest.approx(0.3 * math.hypot(-1.0, 1.0)) and w == 0.3
    world = (math.cos(0.5) * -1.0 - math.sin(0.5) * 1.0, math.sin(0.5) * -1.0 + math.cos(0.5))
    radial = math.atan2(world[1], world[0])
    assert abs(wrap(heading - radial)) == pytest.approx(math.pi / 2)  # tangent to the circle


def _delivered(strategy: Strategy, gamma: float) -> float:
    """A robot alone cruising at its cap (0.5 m/s) with a loe from tick 100: its delivered speed
    3 s later."""
    ctl, plant = solo(
        v_max_mps=1.0,
        leader_speed_max_mps=0.5,
        strategy=strategy,
        goal=Waypoint(1.0e4, 0.0),
    )
    trace = run_lockstep(ctl, plant, 400, schedule=loe_at({100: {"R": gamma}}))
    if strategy is not Strategy.OFF:
        assert trace.outputs[-1].robots[0].mode is Mode.COMPENSATED
    v_cmd = trace.outputs[-1].commands[0].twist.v
    return v_cmd * (1.0 - gamma)


def test_inverse_cancels_a_loss_of_effectiveness_exactly_while_unsaturated() -> None:
    assert _delivered(Strategy.OFF, 0.3) == pytest.approx(0.35)  # the fault takes 30 %
    assert _delivered(Strategy.INVERSE, 0.3) == pytest.approx(0.5, abs=1e-9)  # given back


def test_the_formation_slows_to_its_weakest_robot_and_speeds_up_again() -> None:
    from controller.core.formation import default_formation

    formation = default_formation()
    poses = {rid: formation.placement(rid) for rid in formation.robots}
    plant = KinematicPlant(poses)
    from controller.core.controller import Controller
    from controller.core.table import builtin_table

    cfg = dataclasses.replace(CoreConfig(), initial_goal=Waypoint(40.0, 0.0), law=Law.TRACKING)
    ctl = Controller(cfg, formation, builtin_table(), 5)
    trace = run_lockstep(ctl, plant, 900, schedule=loe_at({200: {"F2": 0.5}, 600: {"F2": 0.0}}))
    paces = [o.pace_mps for o in trace.outputs]
    assert paces[150] is None  # all healthy: the leader's usual cap
    engaged = [i for i, p in enumerate(paces) if p is not None]
    assert engaged and 200 < engaged[0] < 260  # once F2 is compensated
    assert paces[engaged[0]] == pytest.approx(cfg.pace_margin * 1.0 * 0.5, rel=0.05)
    assert paces[-1] is None  # the fault cleared: the usual pace again
    notices = [e for e in trace.events() if e.trigger is Trigger.PACE]
    assert {e.robot for e in notices} == {"L"} and len(notices) >= 2
    assert all(e.from_mode is e.to_mode for e in notices)
    assert "slows" in notices[0].reason and "usual pace" in notices[-1].reason
    lead = [o.robots[0].v for o in trace.outputs]
    # the leader's speed follows the pace (within the acceleration limit of a change of it)
    held = range(engaged[0] + 50, engaged[-1])
    assert all(lead[i] <= paces[i] + 0.05 for i in held if paces[i] is not None)


def test_a_corner_near_the_routes_end_is_pursued_and_the_places_never_swing() -> None:
    """The last waypoint within the lookahead while another is still to pass: the goal holder
    pursues it, not the next waypoint with the point law (which made an S through the corner
    at up to 1.8 rad/s, moved places 2 m out backwards at 2 m/s, and every follower hooked)."""
    from controller.core.controller import Controller
    from controller.core.formation import default_formation
    from controller.core.table import builtin_table
    from protocol.messages import GoalOp, GoalRequest

    formation = default_formation()
    poses = {rid: formation.placement(rid) for rid in formation.robots}
    plant = KinematicPlant(poses)
    cfg = dataclasses.replace(CoreConfig(), law=Law.TRACKING)
    ctl = Controller(cfg, formation, builtin_table(), 5)
    route = (Waypoint(2.5, 0.0), Waypoint(4.0, 1.0), Waypoint(5.5, 1.0))
    trace = run_lockstep(ctl, plant, 2000, requests={1: (GoalRequest(GoalOp.ROUTE, route),)})
    final = trace.outputs[-1]
    assert all(r.settled for r in final.robots), final.robots  # the V came to rest whole
    followers = range(1, len(formation.robots))
    worst = max(out.robots[i].error_m for out in trace.outputs[100:] for i in followers)
    assert worst < 0.25, worst  # every follower kept near its place through the corner
    lead_w = max(abs(out.commands[0].twist.w) for out in trace.outputs[100:])
    assert lead_w < 1.0, lead_w
