"""The robots file of `ftc-ros2 run --robots FILE`: which ROS robot is which formation robot.

TOML, checked whole at start; any mistake is a ConfigError naming the file and the entry:

    [defaults]                 # optional; every robot may override each key
    odom_topic = "odom"        # nav_msgs/msg/Odometry, relative to the robot's namespace
    cmd_topic = "cmd_vel"
    cmd_type = "Twist"         # or "TwistStamped" (Jazzy and later stacks, e.g. Nav2)
    cmd_frame_id = "base_link" # header.frame_id of a TwistStamped
    # track_m = 0.233          # wheel separation: only `wheel` faults need it

    [[robot]]
    id = "L"                   # the formation's robot id (ftc-controller's formation)
    namespace = "/tb1"         # the robot's ROS namespace (zenoh-bridge-ros2dds: the bridge's)
    odom_frame = { x_m = 0.0, y_m = 0.0, theta_rad = 0.0 }

`odom_frame` is the pose of the robot's odometry frame in the formation's world frame: where the
robot stood, and which way it faced, when its odometry started (usually at boot).

This module knows nothing of Zenoh or of how the entries are used.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from protocol.errors import ConfigError
from protocol.ids import name_problem
from protocol.tomlfile import read_toml
from ros2.names import MsgType, Topic, check_namespace, check_topic

CMD_TYPES = {"Twist": MsgType.TWIST, "TwistStamped": MsgType.TWIST_STAMPED}
_ROBOT_KEYS = ("id", "namespace", "odom_frame")
_DEFAULT_KEYS = ("odom_topic", "cmd_topic", "cmd_type", "cmd_frame_id", "track_m")
_FRAME_KEYS = ("x_m", "y_m", "theta_rad")


@dataclass(frozen=True, slots=True)
class Frame:
    """A planar pose in the world frame: x, y in m, theta in rad."""

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class RobotEntry:
    id: str
    namespace: str
    odom_frame: Frame = Frame()
    odom_topic: str = "odom"
    cmd_topic: str = "cmd_vel"
    cmd_type: MsgType = MsgType.TWIST
    cmd_frame_id: str = "base_link"
    track_m: float | None = None

    @property
    def odom(self) -> Topic:
        return Topic(self.namespace, self.odom_topic, MsgType.ODOMETRY)

    @property
    def cmd(self) -> Topic:
        return Topic(self.namespace, self.cmd_topic, self.cmd_type)


def _unknown(where: str, table: Mapping[str, object], allowed: tuple[str, ...]) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        raise ConfigError(f"{where}: unknown key {extra[0]!r} (allowed: {', '.join(allowed)})")


def _number(where: str, key: str, value: object, limit: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
    if not math.isfinite(value) or abs(value) > limit:
        raise ConfigError(f"{where}: {key} must be finite and within ±{limit:g}, got {value!r}")
    return float(value)


def _settings(
    where: str, table: Mapping[str, object], base: dict[str, object]
) -> dict[str, object]:
    out = dict(base)
    for key in ("odom_topic", "cmd_topic"):
        if key in table:
            try:
                out[key] = check_topic(table[key])  # type: ignore[arg-type]
            except ConfigError as exc:
                raise ConfigError(f"{where}: {key}: {exc}") from None
    if "cmd_type" in table:
        value = table["cmd_type"]
        if value not in CMD_TYPES:
            raise ConfigError(
                f"{where}: cmd_type must be one of {', '.join(CMD_TYPES)}, got {value!r}"
            )
        out["cmd_type"] = CMD_TYPES[str(value)]
    if "cmd_frame_id" in table:
        value = table["cmd_frame_id"]
        if not isinstance(value, str) or not value or len(value) > 256:
            raise ConfigError(f"{where}: cmd_frame_id must be a string of 1-256 characters")
        out["cmd_frame_id"] = value
    if "track_m" in table:
        track = _number(where, "track_m", table["track_m"], 10.0)
        if track <= 0.0:
            raise ConfigError(f"{where}: track_m must be > 0, got {track!r}")
        out["track_m"] = track
    return out


def _frame(where: str, value: object) -> Frame:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: odom_frame must be a table {{ x_m, y_m, theta_rad }}")
    _unknown(f"{where}: odom_frame", value, _FRAME_KEYS)
    return Frame(
        *(_number(f"{where}: odom_frame", k, value.get(k, 0.0), 1.0e6) for k in _FRAME_KEYS)
    )


def parse_robots(
    document: Mapping[str, object], origin: str = "robots file"
) -> tuple[RobotEntry, ...]:
    """The entries of an already parsed document, in file order. Raises ConfigError."""
    try:
        _unknown("top level", document, ("defaults", "robot"))
        defaults_table = document.get("defaults", {})
        if not isinstance(defaults_table, dict):
            raise ConfigError("[defaults] must be a table")
        _unknown("[defaults]", defaults_table, _DEFAULT_KEYS)
        base = _settings("[defaults]", defaults_table, {})
        robots = document.get("robot")
        if not isinstance(robots, list) or not robots:
            raise ConfigError("needs at least one [[robot]] table")
        entries: list[RobotEntry] = []
        seen_keys: dict[str, str] = {}
        for index, table in enumerate(robots):
            where = f"robot #{index + 1}"
            if not isinstance(table, dict):
                raise ConfigError(f"{where} must be a table ([[robot]])")
            robot_id = table.get("id")
            problem = name_problem(robot_id)
            if problem is not None:
                raise ConfigError(f"{where}: id {problem}")
            assert isinstance(robot_id, str)
            where = f"robot {robot_id!r}"
            _unknown(where, table, (*_ROBOT_KEYS, *_DEFAULT_KEYS))
            if any(e.id == robot_id for e in entries):
                raise ConfigError(f"{where}: listed twice")
            if "namespace" not in table:
                raise ConfigError(f"{where}: namespace is required (e.g. '/tb1', or '/')")
            try:
                namespace = check_namespace(table["namespace"])
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
            settings = _settings(where, table, base)
            entry = RobotEntry(
                robot_id,
                namespace,
                _frame(where, table.get("odom_frame", {})),
                **settings,  # type: ignore[arg-type]
            )
            for topic in (entry.odom, entry.cmd):
                name = topic.fully_qualified
                if name in seen_keys:
                    raise ConfigError(
                        f"{where}: topic {name} is already robot {seen_keys[name]!r}'s"
                    )
                seen_keys[name] = robot_id
            entries.append(entry)
        return tuple(entries)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None


def load_robots(path: Path) -> tuple[RobotEntry, ...]:
    """Read and check a robots file. Raises ConfigError naming the file and the entry."""
    return parse_robots(read_toml(path, "--robots"), f"--robots {path}")
