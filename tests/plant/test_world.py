"""The pymunk world: settings that pymunk would silently accept misspelled, and collisions."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from plant.scene import InitialPose, RobotSpec, Scene
from plant.sim import Simulator
from plant.world import COLLISION_SLOP_M, joint_demand
from tests.plant.helpers import Driver, T, arc, spaced_scene

pytestmark = pytest.mark.timeout(60)


def test_space_and_joint_settings() -> None:
    spec = RobotSpec("R0", traction_force_n=1234.0, traction_torque_nm=56.0, friction=0.3)
    sim = Simulator(Scene((spec,)), seed=0)
    space = sim.world.space
    assert tuple(space.gravity) == (0.0, 0.0)
    assert space.threaded is False
    assert space.collision_slop == COLLISION_SLOP_M == 1e-3
    assert space.damping == 1.0
    parts = sim.world.parts(0)
    assert parts.body.body_type == parts.body.DYNAMIC
    assert parts.control.body_type == parts.control.KINEMATIC
    assert parts.body.mass == 4.0
    assert parts.shape.friction == 0.3
    verts = sorted((round(v.x, 9), round(v.y, 9)) for v in parts.shape.get_vertices())
    assert verts == [(-0.15, -0.125), (-0.15, 0.125), (0.15, -0.125), (0.15, 0.125)]
    pivot, gear = parts.pivot, parts.gear
    assert (pivot.a, pivot.b) == (parts.control, parts.body)
    assert tuple(pivot.anchor_a) == (0.0, 0.0) and tuple(pivot.anchor_b) == (0.0, 0.0)
    assert pivot.max_bias == 0.0 and gear.max_bias == 0.0
    assert pivot.max_force == 1234.0 and gear.max_force == 56.0
    assert (gear.a, gear.b, gear.phase, gear.ratio) == (parts.control, parts.body, 0.0, 1.0)
    # Bodies in scene order, each robot's objects in a fixed order.
    assert list(space.bodies) == [parts.control, parts.body]
    assert list(space.constraints) == [pivot, gear]


def test_default_joint_limits_cover_the_drive_demand() -> None:
    spec = RobotSpec("R")
    demand = joint_demand(spec, 10)
    assert demand.force_n < spec.traction_force_n
    assert demand.torque_nm < spec.traction_torque_nm


def test_braking_stays_on_the_arc_with_joints_just_above_demand() -> None:
    demand = joint_demand(RobotSpec("R"), 10)
    scene = spaced_scene(
        traction_force_n=demand.force_n * 1.01, traction_torque_nm=demand.torque_nm * 1.01
    )
    sim = Simulator(scene, seed=0)
    driver = Driver(sim)
    driver.ramp_to(1.0, 0.0)
    for _ in range(30):  # no command: after the timeout, brake at 0.2 m/s per step
        before = sim.truths()[0].pose
        sim.step()
        m = sim.motions()[0]
        ex, ey, _ = arc(before.x, before.y, before.theta, m.v_mps, m.w_radps, T)
        after = sim.truths()[0].pose
        assert math.hypot(after.x - ex, after.y - ey) < 1e-9


def test_robots_collide_instead_of_passing_through() -> None:
    a = RobotSpec("A", initial_pose=InitialPose(-1.0, 0.0, 0.0))
    b = RobotSpec("B", initial_pose=InitialPose(1.0, 0.0, math.pi))
    sim = Simulator(Scene((a, b)), seed=0)
    driver = Driver(sim)
    for _ in range(300):  # head-on at up to 0.5 m/s for 3 s: they would meet after ~2 s
        driver.send(0.5, 0.0)
        sim.step()
        pa, pb = (t.pose for t in sim.truths())
        assert pb.x - pa.x > 0.30 - 0.01  # two half-lengths, give or take the slop
    assert abs(pa.x + pb.x) < 1e-6  # symmetric shove: they stay balanced
    assert all(abs(s.twist.v) < 0.05 for s in sim.states())  # blocked, and measured so


def test_a_pushed_robot_is_shoved_sideways() -> None:
    a = RobotSpec("A", initial_pose=InitialPose(0.0, -1.0, math.pi / 2))
    b = RobotSpec("B", initial_pose=InitialPose(0.0, 0.0, 0.0))
    weak = replace(b, traction_force_n=5.0)  # B barely holds its ground
    sim = Simulator(Scene((a, weak)), seed=0)
    driver = Driver(sim)
    for _ in range(300):
        driver.send(0.4, 0.0, ["A"])
        driver.send(0.0, 0.0, ["B"])
        sim.step()
    assert sim.truths()[1].pose.y > 0.2
