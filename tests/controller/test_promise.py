"""The promise (controller.core.promise) and what settling is measured to (Placement.final):
a follower's promise is its own curve, later by its chain's delay; its settling is to where the
route ends for it."""

from __future__ import annotations

import math

import pytest

from controller.core.formation import default_formation
from controller.core.kinematics import Pose2, compose
from controller.core.placement import Placement
from controller.core.promise import healthy_settling_s, promises
from controller.core.table import CoefficientTable, Level, OutOfRangePolicy
from protocol.messages import Waypoint

F = default_formation()  # L; F1, F2 under L; F3 under F1, F4 under F2


def _anchor(rid: str) -> str | None:
    return F.node(rid).parent


HEALTHY = {"L": 4.0, "F1": 4.1, "F2": 4.1, "F3": 4.2, "F4": 4.2}


def test_a_robot_faulty_alone_is_promised_its_own_curve() -> None:
    out = promises(F.robots, _anchor, {"F3": 6.5}, HEALTHY)
    assert out == {"F3": 6.5}  # its parents healthy: the curve was measured so


def test_a_parents_delay_passes_down_the_chain_to_a_compensated_child() -> None:
    # The leader promised 7 s against 4 s healthy: 3 s late, and F3 two tiers below hears it
    # through F1, which is healthy and passes the delay on.
    out = promises(F.robots, _anchor, {"L": 7.0, "F3": 4.5}, HEALTHY)
    assert out == {"L": 7.0, "F3": pytest.approx(7.5)}
    # A child's own fault adds to it; a parent early (faster than healthy) takes nothing off.
    out = promises(F.robots, _anchor, {"L": 3.0, "F1": 5.0, "F3": 6.0}, HEALTHY)
    assert out == {"L": 3.0, "F1": 5.0, "F3": pytest.approx(6.0 + (5.0 - 4.1))}
    assert promises(F.robots, _anchor, {}, HEALTHY) == {}


def test_healthy_time_is_the_tiers_curve_at_its_smallest_loss() -> None:
    table = CoefficientTable(
        (
            Level(0.0, 1e-6, 1.0, 4.1, tier=0),
            Level(0.4, 12.0, 1.0, 2.5, tier=0),
            Level(0.4, 1e-6, 1.0, 4.7, tier=1),
        )
    )
    clamp = OutOfRangePolicy.CLAMP
    assert healthy_settling_s(table, 0, 1.0, clamp) == pytest.approx(4.1)
    assert healthy_settling_s(table, 1, 1.0, clamp) == pytest.approx(4.7)  # no γ = 0: its lowest


def test_settling_is_measured_to_where_the_route_ends_for_each_robot() -> None:
    place = Placement(formation=F, waypoint_tol_m=0.05, initial_goal=None)
    assert place.final("F3") is None  # no route yet
    place.replace_route((Waypoint(1.0, 0.0, 0.0), Waypoint(3.0, 1.0, math.pi / 2)))
    end = Pose2(3.0, 1.0, math.pi / 2)
    assert place.final("L") == end
    for rid in F.robots[1:]:
        want = compose(end, F.relative(F.root, rid))
        got = place.final(rid)
        assert got is not None
        assert (got.x, got.y, got.theta) == pytest.approx((want.x, want.y, want.theta))
    place.set_failed(["F1"])  # F3 re-references to L: its place, and so its end, is the same
    got = place.final("F3")
    assert got is not None and got.x == pytest.approx(compose(end, F.relative("L", "F3")).x)


def test_where_the_route_ends_follows_a_hold_an_advance_and_a_new_route() -> None:
    """`final` is kept from tick to tick: it must still move with the route's end."""
    place = Placement(formation=F, waypoint_tol_m=0.05, initial_goal=None)
    assert place.final("L") is None
    # No goal: the holder holds where it is, and that is where the route ends.
    place.advance_route(lambda rid: Pose2(0.5, -0.5, 0.25) if rid == "L" else None)
    assert place.final("L") == Pose2(0.5, -0.5, 0.25)
    place.replace_route((Waypoint(1.0, 0.0, 0.0), Waypoint(3.0, 1.0, 0.5)))
    before = {rid: place.final(rid) for rid in F.robots}
    assert before["L"] == Pose2(3.0, 1.0, 0.5)
    assert place.advance_route(lambda rid: Pose2(1.0, 0.0, 0.0) if rid == "L" else None)
    assert place.route == (Waypoint(3.0, 1.0, 0.5),)  # advanced; its end stays where it was
    assert {rid: place.final(rid) for rid in F.robots} == before
    place.replace_route((Waypoint(-2.0, 4.0, 1.0),))
    assert place.final("L") == Pose2(-2.0, 4.0, 1.0)
    want = compose(Pose2(-2.0, 4.0, 1.0), F.relative(F.root, "F3"))
    got = place.final("F3")
    assert got is not None and (got.x, got.y) == pytest.approx((want.x, want.y))
