"""The drive model the adapter shapes commands with: the controller's robot model.

The controller and the odometry tick at the same rate but on unsynchronised clocks, so now and
then two controller commands fall between two samples of a robot, and the adapter sends only
the newer. The controller predicts that case the way the simulated plant's drive handles it:
the change from the command the robot had is limited to one period's acceleration
(`RobotLimits.deliver`). The adapter applies the same limit before it sends (the plant's
`DriveLimiter`: speed saturation keeping the curvature, then the acceleration limit per
sample), so the robot receives exactly the motion the controller predicts. It must therefore
use the controller's limits: `ftc-ros2 run --core-config FILE` reads the `[limits]` table of
the file given to `ftc-controller run --core-config`, and without it both use the simulated
robot's defaults. The base's own limits must be at least these (docs/ROS2.md).

This module knows nothing of Zenoh, ROS messages or the controller's code: it reads the file.
"""

from __future__ import annotations

import math
from pathlib import Path

from plant.actuator import DriveLimits
from plant.scene import RobotSpec
from protocol.errors import ConfigError
from protocol.tomlfile import read_toml

BRAKE_FACTOR = 10.0  # braking on a command timeout: 10x the acceleration limit, as the plant's
_KEYS = {
    "wheel_radius_m": "wheel_radius_m",
    "track_m": "track_m",
    "wheel_speed_max_radps": "wheel_speed_limit_radps",
    "wheel_accel_max_radps2": "wheel_accel_limit_radps2",
}


def default_limits() -> DriveLimits:
    """The simulated robot's drive, which is also the controller's default model."""
    return DriveLimits.of(RobotSpec("default"))


def load_limits(path: Path | None) -> DriveLimits:
    """The `[limits]` of a controller core config (other keys are the controller's business).
    Raises ConfigError naming the file and the key."""
    base = default_limits()
    if path is None:
        return base
    origin = f"--core-config {path}"
    table = read_toml(path, "--core-config").get("limits", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{origin}: limits must be a table ([limits])")
    values = {
        "wheel_radius_m": base.wheel_radius_m,
        "track_m": base.track_m,
        "wheel_speed_limit_radps": base.wheel_speed_limit_radps,
        "wheel_accel_limit_radps2": base.wheel_accel_limit_radps2,
    }
    for key, value in table.items():
        if key not in _KEYS:
            raise ConfigError(f"{origin}: [limits]: unknown key {key!r}")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{origin}: [limits]: {key} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{origin}: [limits]: {key} must be finite and > 0, got {value!r}")
        values[_KEYS[key]] = float(value)
    return DriveLimits(
        values["wheel_radius_m"],
        values["track_m"],
        values["wheel_speed_limit_radps"],
        values["wheel_accel_limit_radps2"],
        BRAKE_FACTOR * values["wheel_accel_limit_radps2"],
    )
