"""What is simulated: the robots, their bodies, drive limits and starting poses.

A `Scene` is pure data, validated on construction (`ConfigError` for anything a scene file could
get wrong). `load_scene` reads one from TOML (the format is documented, every key with its
default, in `plant/scenes/default.toml` and docs/PLANT.md); `default_scene` is the paper's leader
and four followers. `place_robots` draws the missing initial poses from the simulator's generator.

This module does not know pymunk, Zenoh, the clock, faults, or any formation law: it does not know
which robot follows which.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from protocol.errors import ConfigError
from protocol.ids import name_problem
from protocol.tomlfile import read_toml

DEFAULT_ROBOTS = ("L", "F1", "F2", "F3", "F4")
# Where the default robots' spawn boxes are centred (m): staggered behind the leader like the
# paper's two-tier V, so that robots converging on their places do not cross each other's paths
# (a collision is, to the controller, a robot that did not move as commanded: a fault).
DEFAULT_SPAWN_CENTRES_M = {
    "L": (0.0, 0.0),
    "F1": (-1.0, 1.0),
    "F2": (-1.0, -1.0),
    "F3": (-2.0, 2.0),
    "F4": (-2.0, -2.0),
}
MAX_ROBOTS = 1000
# Rejection sampling of initial poses gives up after this many draws per robot: the spawn area
# is then too small for the robots, which is a scene error, not bad luck.
MAX_PLACEMENT_ATTEMPTS = 10_000


def _positive(where: str, name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{where}: {name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class InitialPose:
    """Where a robot starts: world frame, metres and radians."""

    x_m: float
    y_m: float
    theta_rad: float

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "theta_rad"):
            value = getattr(self, name)
            if not math.isfinite(value) or abs(value) > 1.0e6:
                raise ConfigError(f"initial pose: {name} must be finite and within ±1e6")


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One differential-drive robot. Defaults are a small indoor robot (see docs/PLANT.md)."""

    id: str
    length_m: float = 0.30  # chassis box along the heading
    width_m: float = 0.25  # chassis box across the heading
    mass_kg: float = 4.0
    wheel_radius_m: float = 0.05
    track_m: float = 0.30  # distance between the two wheels
    wheel_speed_limit_radps: float = 20.0  # |wheel speed| cap: 1.0 m/s straight with r = 0.05
    wheel_accel_limit_radps2: float = 40.0  # |wheel acceleration| cap while commanded
    brake_accel_limit_radps2: float = 400.0  # |wheel deceleration| cap when braking on timeout
    # Joint limits between the control body and the chassis. They bound how hard a robot pushes
    # in a collision; in free motion they must never bind (docs/PLANT.md, "Kinematic fidelity"),
    # so they are far above real traction: a command step is delivered within one physics step.
    traction_force_n: float = 5000.0
    traction_torque_nm: float = 500.0
    friction: float = 0.5  # Coulomb friction coefficient of chassis-to-chassis contacts
    spawn_x_m: float = 0.0  # centre of this robot's spawn box, world frame
    spawn_y_m: float = 0.0
    initial_pose: InitialPose | None = None  # None: drawn by the simulator (see place_robots)

    def __post_init__(self) -> None:
        problem = name_problem(self.id)
        if problem is not None:
            raise ConfigError(f"robot id: {problem}")
        where = f"robot {self.id!r}"
        for f in fields(self):
            if f.name not in ("id", "initial_pose", "friction", "spawn_x_m", "spawn_y_m"):
                _positive(where, f.name, getattr(self, f.name))
        for name in ("spawn_x_m", "spawn_y_m"):
            if not (math.isfinite(getattr(self, name)) and abs(getattr(self, name)) <= 1.0e6):
                raise ConfigError(f"{where}: {name} must be finite and within ±1e6")
        if not (math.isfinite(self.friction) and self.friction >= 0.0):
            raise ConfigError(f"{where}: friction must be a finite number >= 0")

    @property
    def max_speed_mps(self) -> float:
        """Top forward speed, driving straight."""
        return self.wheel_speed_limit_radps * self.wheel_radius_m

    @property
    def radius_m(self) -> float:
        """Radius of the circle circumscribing the chassis (used to keep spawns apart)."""
        return 0.5 * math.hypot(self.length_m, self.width_m)


@dataclass(frozen=True, slots=True)
class SpawnArea:
    """Where `place_robots` draws the initial poses the scene does not give."""

    half_size_m: float = 2.0  # x, y uniform within ±half_size_m of the robot's spawn centre
    min_gap_m: float = 0.1  # clearance between the chassis' circumscribed circles
    heading_rad: float = 0.0  # headings are uniform in heading_rad ± heading_spread_rad
    heading_spread_rad: float = math.pi

    def __post_init__(self) -> None:
        _positive("spawn", "half_size_m", self.half_size_m)
        if not (math.isfinite(self.min_gap_m) and self.min_gap_m >= 0.0):
            raise ConfigError("spawn: min_gap_m must be a finite number >= 0")
        if not math.isfinite(self.heading_rad):
            raise ConfigError("spawn: heading_rad must be finite")
        if not (math.isfinite(self.heading_spread_rad) and 0.0 <= self.heading_spread_rad):
            raise ConfigError("spawn: heading_spread_rad must be a finite number >= 0")


@dataclass(frozen=True, slots=True)
class Scene:
    """The robots, in a fixed order (the order of every output and of every random draw)."""

    robots: tuple[RobotSpec, ...]
    spawn: SpawnArea = field(default_factory=SpawnArea)

    def __post_init__(self) -> None:
        if not 1 <= len(self.robots) <= MAX_ROBOTS:
            raise ConfigError(f"a scene needs 1-{MAX_ROBOTS} robots, got {len(self.robots)}")
        seen: set[str] = set()
        for spec in self.robots:
            if spec.id in seen:
                raise ConfigError(f"robot id {spec.id!r} appears twice")
            seen.add(spec.id)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(spec.id for spec in self.robots)


# The default spawn: within ±0.3 m of each robot's centre, headings within ±30° of +x.
DEFAULT_SPAWN = SpawnArea(half_size_m=0.3, min_gap_m=0.1, heading_spread_rad=math.pi / 6)


def _default_robot(robot_id: str) -> RobotSpec:
    x, y = DEFAULT_SPAWN_CENTRES_M[robot_id]
    return RobotSpec(robot_id, spawn_x_m=x, spawn_y_m=y)


def default_scene() -> Scene:
    """The leader and four followers of the paper, starting at seeded random poses near the
    origin, each near its place in the formation."""
    return Scene(tuple(_default_robot(robot_id) for robot_id in DEFAULT_ROBOTS), DEFAULT_SPAWN)


def numbered_scene(count: int, half_size_m: float | None = None) -> Scene:
    """`count` default robots named R0, R1, ... (benchmarks, stress tests)."""
    size = half_size_m if half_size_m is not None else max(2.0, 0.5 * math.sqrt(count))
    return Scene(tuple(RobotSpec(f"R{i}") for i in range(count)), SpawnArea(half_size_m=size))


def _overlaps(
    x: float, y: float, radius: float, placed: list[tuple[float, float, float]], gap: float
) -> bool:
    return any(math.hypot(x - px, y - py) < radius + pr + gap for px, py, pr in placed)


def place_robots(scene: Scene, rng: np.random.Generator) -> tuple[InitialPose, ...]:
    """Every robot's initial pose: the scene's where given, otherwise drawn from `rng`.

    Given poses are placed first; then, in scene order, each missing pose is drawn as three
    uniforms (x, y, heading) until its chassis clears every robot placed so far. The draws are
    the first the simulator makes. Raises ConfigError when given poses overlap or when the spawn
    area cannot hold the robots.
    """
    spawn = scene.spawn
    placed: list[tuple[float, float, float]] = []
    for spec in scene.robots:
        pose = spec.initial_pose
        if pose is not None:
            if _overlaps(pose.x_m, pose.y_m, spec.radius_m, placed, 0.0):
                raise ConfigError(f"robot {spec.id!r}: its initial pose overlaps another robot")
            placed.append((pose.x_m, pose.y_m, spec.radius_m))
    result: list[InitialPose] = []
    for spec in scene.robots:
        if spec.initial_pose is not None:
            result.append(spec.initial_pose)
            continue
        for _ in range(MAX_PLACEMENT_ATTEMPTS):
            u = rng.random(3)
            x = spec.spawn_x_m + float((2.0 * u[0] - 1.0) * spawn.half_size_m)
            y = spec.spawn_y_m + float((2.0 * u[1] - 1.0) * spawn.half_size_m)
            theta = spawn.heading_rad + float((2.0 * u[2] - 1.0) * spawn.heading_spread_rad)
            if not _overlaps(x, y, spec.radius_m, placed, spawn.min_gap_m):
                break
        else:
            raise ConfigError(
                f"cannot place robot {spec.id!r} in the spawn area "
                f"(half_size_m = {spawn.half_size_m}): make it larger"
            )
        placed.append((x, y, spec.radius_m))
        result.append(InitialPose(x, y, theta))
    return tuple(result)


# ---- TOML ---------------------------------------------------------------------------------------

_ROBOT_FLOATS = tuple(f.name for f in fields(RobotSpec) if f.name not in ("id", "initial_pose"))
_POSE_KEYS = ("x_m", "y_m", "theta_rad")


def _number(where: str, key: str, value: object) -> float:
    # TOML distinguishes 1 from 1.0; a scene author should not have to.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def _table(where: str, value: object) -> Mapping[str, object]:
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a table")
    return value


def _unknown(where: str, table: Mapping[str, object], allowed: tuple[str, ...]) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        raise ConfigError(f"{where}: unknown key {extra[0]!r} (allowed: {', '.join(allowed)})")


def _robot(index: int, table: Mapping[str, object], defaults: Mapping[str, Any]) -> RobotSpec:
    where = f"robot #{index + 1}"
    _unknown(where, table, ("id", *_ROBOT_FLOATS, *_POSE_KEYS))
    robot_id = table.get("id")
    if not isinstance(robot_id, str):
        raise ConfigError(f"{where}: id (a string) is required")
    where = f"robot {robot_id!r}"
    values: dict[str, Any] = dict(defaults)
    values.update({k: _number(where, k, table[k]) for k in _ROBOT_FLOATS if k in table})
    given = [k for k in _POSE_KEYS if k in table]
    pose = None
    if given:
        if len(given) != len(_POSE_KEYS):
            raise ConfigError(f"{where}: give all of x_m, y_m, theta_rad or none of them")
        pose = InitialPose(*(_number(where, k, table[k]) for k in _POSE_KEYS))
    # replace() re-runs the validation of __post_init__ on the merged values.
    return replace(RobotSpec(robot_id, initial_pose=pose), **values)


def parse_scene(document: Mapping[str, object], origin: str = "scene") -> Scene:
    """A scene from an already parsed TOML document. Raises ConfigError naming the bad key."""
    try:
        _unknown("top level", document, ("spawn", "defaults", "robot"))
        spawn_table = _table("[spawn]", document.get("spawn", {}))
        _unknown(
            "[spawn]",
            spawn_table,
            ("half_size_m", "min_gap_m", "heading_rad", "heading_spread_rad"),
        )
        spawn_values = {k: _number("[spawn]", k, v) for k, v in spawn_table.items()}
        robots = document.get("robot")
        # The default robots come with the default spawn layout; a scene's own robots with the
        # generic one (one box around the origin, any heading).
        spawn = replace(DEFAULT_SPAWN if robots is None else SpawnArea(), **spawn_values)
        defaults_table = _table("[defaults]", document.get("defaults", {}))
        _unknown("[defaults]", defaults_table, _ROBOT_FLOATS)
        defaults: dict[str, Any] = {
            k: _number("[defaults]", k, v) for k, v in defaults_table.items()
        }
        if robots is None:
            specs = tuple(replace(_default_robot(i), **defaults) for i in DEFAULT_ROBOTS)
        elif isinstance(robots, list):
            specs = tuple(
                _robot(i, _table(f"robot #{i + 1}", t), defaults) for i, t in enumerate(robots)
            )
        else:
            raise ConfigError("robot must be an array of tables ([[robot]])")
        return Scene(specs, spawn)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None


def load_scene(path: Path) -> Scene:
    """Read a scene TOML file. Raises ConfigError for a missing, unreadable or invalid file."""
    return parse_scene(read_toml(path, "--scene"), f"--scene {path}")
