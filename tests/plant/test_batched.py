"""The two paths of the plant's numbers, robot by robot on floats and on arrays across robots,
give the same bits; and the world's batch records say what pymunk's own properties say."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

import plant.sim
import plant.world
from plant.actuator import STOP, DriveLimiter, DriveLimiters, DriveLimits, Motion
from plant.chord import ON_ARRAYS, ON_FLOATS, Period, plan
from plant.scene import RobotSpec, numbered_scene
from plant.sim import Simulator
from protocol.messages import Command, Twist
from tests.plant.helpers import crowd_digest

pytestmark = pytest.mark.timeout(60)


def _bits(values: object) -> list[str]:
    return [float.hex(float(v)) for v in np.asarray(values).ravel()]


def test_numpy_sin_and_cos_are_libm_s_on_this_build() -> None:
    # The array path's premise (plant.chord): if this fails, the two paths differ in the last
    # bit and the fleet size would choose between two results.
    x = np.random.default_rng(1).uniform(-4.0, 4.0, 20_000)
    assert _bits(np.sin(x)) == _bits([math.sin(v) for v in x])
    assert _bits(np.cos(x)) == _bits([math.cos(v) for v in x])


def test_the_chord_formulas_agree_on_floats_and_arrays() -> None:
    rng = np.random.default_rng(2)
    n = 500
    v, w = rng.uniform(-1.0, 1.0, n), rng.uniform(-6.0, 6.0, n)
    w[::7] = 0.0  # sinc(0): the other branch
    theta, vx, vy, wb = (rng.uniform(-3.0, 3.0, n) for _ in range(4))
    for period in (Period.of(0.001, 10), Period.of(0.0005, 7)):
        floats, arrays = plan(ON_FLOATS, period), plan(ON_ARRAYS, period)
        starts = [
            floats.start_controls(*robot)
            for robot in zip(*(a.tolist() for a in (v, w, theta, vx, vy, wb)), strict=True)
        ]
        batch = arrays.start_controls(v, w, theta, vx, vy, wb)
        for column, got in enumerate(batch):
            assert _bits(got) == _bits([s[column] for s in starts])
        half, speed = batch[0], batch[1]
        ends = [
            floats.end_controls(*robot)
            for robot in zip(*(a.tolist() for a in (theta, wb, half, speed)), strict=True)
        ]
        for column, got in enumerate(arrays.end_controls(theta, wb, half, speed)):
            assert _bits(got) == _bits([e[column] for e in ends])
        speeds = [
            floats.forward_speed(*robot)
            for robot in zip(*(a.tolist() for a in (theta, vx, vy, w)), strict=True)
        ]
        assert _bits(arrays.forward_speed(theta, vx, vy, w)) == _bits(speeds)


def test_the_batched_limits_agree_with_one_limiter_per_robot() -> None:
    rng = np.random.default_rng(3)
    specs = [
        RobotSpec(f"R{i}", wheel_radius_m=0.03 + 0.01 * (i % 3), track_m=0.2 + 0.05 * (i % 2))
        for i in range(40)
    ]
    limits = [DriveLimits.of(spec) for spec in specs]
    batched = DriveLimiters(limits, 0.01, batch_min=1)
    each = [DriveLimiter(lim, 0.01) for lim in limits]
    for step in range(300):
        # Targets inside and far outside the limits; some robots brake, some steps none.
        v = rng.uniform(-2.0, 2.0, len(specs)).tolist()
        w = rng.uniform(-15.0, 15.0, len(specs)).tolist()
        braking = None if step % 3 else (rng.random(len(specs)) < 0.3).tolist()
        got_v, got_w = batched.limit(v, w, braking)
        want = [
            lim.limit(STOP, braking=True)
            if braking is not None and braking[i]
            else lim.limit(Motion(v[i], w[i]), braking=False)
            for i, lim in enumerate(each)
        ]
        assert _bits(got_v) == _bits([m.v_mps for m in want])
        assert _bits(got_w) == _bits([m.w_radps for m in want])


def test_a_run_is_the_same_on_either_path(monkeypatch: pytest.MonkeyPatch) -> None:
    # 8 robots crowded into 2 m x 2 m, driven to the origin: they collide; faults of every
    # actuator kind, measurement faults with draws, a command timeout.
    for name in ("BATCH_MIN_ROBOTS", "LIMITS_BATCH_MIN_ROBOTS"):
        monkeypatch.setattr(plant.sim, name, 1000)
    monkeypatch.setattr(plant.world, "BATCH_MIN_ROBOTS", 1000)
    on_floats = crowd_digest(8, 80)
    for name in ("BATCH_MIN_ROBOTS", "LIMITS_BATCH_MIN_ROBOTS"):
        monkeypatch.setattr(plant.sim, name, 1)
    monkeypatch.setattr(plant.world, "BATCH_MIN_ROBOTS", 1)
    assert crowd_digest(8, 80) == on_floats


@pytest.mark.parametrize("count", [3, 20])
def test_the_world_s_arrays_are_pymunk_s_bodies(count: int) -> None:
    sim = Simulator(numbered_scene(count, half_size_m=2.0), seed=5)
    for robot in sim.robots:
        sim.command(Command(robot, 1, 0, 0, Twist(0.5, 1.0)))
    for _ in range(20):
        sim.step()
    world = sim.world
    for i in range(count):
        body = world.parts(i).body
        assert world.pose(i) == (body.position.x, body.position.y, body.angle)
        assert (world.vx_mps[i], world.vy_mps[i]) == tuple(body.velocity)
        assert world.w_radps[i] == body.angular_velocity


def test_a_body_added_behind_the_world_s_back_is_refused_not_overrun() -> None:
    sim = Simulator(numbered_scene(3, half_size_m=2.0), seed=6)
    sim.world.space.add(pymunk.Body(1.0, 1.0))
    with pytest.raises(RuntimeError, match="bodies were added"):
        sim.step()
