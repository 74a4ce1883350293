"""Scenes: the default fleet, TOML files with every parameter, and clear errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plant.scene import (
    DEFAULT_ROBOTS,
    InitialPose,
    RobotSpec,
    Scene,
    SpawnArea,
    default_scene,
    load_scene,
    numbered_scene,
    parse_scene,
    place_robots,
)
from plant.scenes import DEFAULT_SCENE_FILE
from protocol.errors import ConfigError

pytestmark = pytest.mark.timeout(30)

SHIPPED = DEFAULT_SCENE_FILE


def test_default_scene_is_the_leader_and_four_followers() -> None:
    scene = default_scene()
    assert scene.ids == ("L", "F1", "F2", "F3", "F4") == DEFAULT_ROBOTS
    spec = scene.robots[0]
    assert (spec.length_m, spec.width_m, spec.mass_kg) == (0.30, 0.25, 4.0)
    assert (spec.wheel_radius_m, spec.track_m, spec.wheel_speed_limit_radps) == (0.05, 0.30, 20.0)
    assert all(s.initial_pose is None for s in scene.robots)


def test_shipped_default_toml_is_the_default_scene() -> None:
    assert load_scene(SHIPPED) == default_scene()


def test_placement_is_seeded_inside_the_area_and_without_overlap() -> None:
    scene = default_scene()
    a = place_robots(scene, np.random.default_rng(3))
    assert a == place_robots(scene, np.random.default_rng(3))
    assert a != place_robots(scene, np.random.default_rng(4))
    spawn = scene.spawn
    for i, (p, spec) in enumerate(zip(a, scene.robots, strict=True)):
        assert abs(p.x_m - spec.spawn_x_m) <= spawn.half_size_m
        assert abs(p.y_m - spec.spawn_y_m) <= spawn.half_size_m
        assert abs(p.theta_rad - spawn.heading_rad) <= spawn.heading_spread_rad
        for q in a[i + 1 :]:
            assert math.hypot(p.x_m - q.x_m, p.y_m - q.y_m) >= 2 * RobotSpec("R").radius_m + 0.1


def test_default_robots_spawn_staggered_behind_the_leader() -> None:
    """Each default robot starts near its place in the paper's V, facing roughly +x, so the
    formation converges without robots crossing each other's paths."""
    for seed in range(20):
        poses = dict(
            zip(
                DEFAULT_ROBOTS,
                place_robots(default_scene(), np.random.default_rng(seed)),
                strict=True,
            )
        )
        assert poses["L"].x_m > poses["F1"].x_m > poses["F3"].x_m
        assert poses["L"].x_m > poses["F2"].x_m > poses["F4"].x_m
        assert (
            poses["F3"].y_m > poses["F1"].y_m > poses["L"].y_m > poses["F2"].y_m > poses["F4"].y_m
        )
        assert all(abs(p.theta_rad) <= math.pi / 6 for p in poses.values())


def test_many_robots_fit_a_numbered_scene() -> None:
    poses = place_robots(numbered_scene(50), np.random.default_rng(0))
    assert len(poses) == 50


def test_an_impossible_spawn_area_is_a_config_error() -> None:
    scene = Scene(tuple(RobotSpec(f"R{i}") for i in range(30)), SpawnArea(half_size_m=0.5))
    with pytest.raises(ConfigError, match="cannot place robot"):
        place_robots(scene, np.random.default_rng(0))


def test_toml_with_poses_defaults_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        """
[spawn]
half_size_m = 3
[defaults]
mass_kg = 5.0
[[robot]]
id = "A"
x_m = 1.0
y_m = -1
theta_rad = 0.5
[[robot]]
id = "B"
wheel_speed_limit_radps = 10
"""
    )
    scene = load_scene(path)
    assert scene.ids == ("A", "B")
    assert scene.spawn.half_size_m == 3.0
    assert scene.robots[0].initial_pose == InitialPose(1.0, -1.0, 0.5)
    assert scene.robots[0].mass_kg == 5.0 and scene.robots[1].mass_kg == 5.0
    assert scene.robots[1].max_speed_mps == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[robot]]\nid = 'A'\nmas_kg = 3", "unknown key 'mas_kg'"),
        ("[[robot]]\nid = 'A'\nmass_kg = -3", "mass_kg must be a finite number > 0"),
        ("[[robot]]\nid = 'A'\nmass_kg = 'x'", "mass_kg must be a number"),
        ("[[robot]]\nid = 'A'\nx_m = 1", "give all of x_m, y_m, theta_rad"),
        ("[[robot]]\nid = 'A'\n[[robot]]\nid = 'A'", "appears twice"),
        ("[[robot]]\nid = 'a/b'", "robot id"),
        ("[[robot]]\nmass_kg = 3", "id (a string) is required"),
        ("robots = 3", "unknown key 'robots'"),
        ("[spawn]\nhalf_size_m = 0", "half_size_m must be a finite number > 0"),
        ("[[robot]\nid=", "invalid TOML"),
    ],
)
def test_bad_scene_files_say_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_scene(path)


def test_missing_scene_file() -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_scene(Path("/nonexistent/scene.toml"))


def test_parse_scene_without_robots_gives_the_default_fleet() -> None:
    assert parse_scene({}).ids == DEFAULT_ROBOTS
