"""Building the core from the command line's choices, and rebuilding it from a recording.

One place turns (formation file, table file, rate, strategy, target) into a `Controller`, and
the same description, stored in a recording's header, rebuilds an identical one for replay.
Knows nothing of Zenoh.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.core.config import CoreConfig, Law
from controller.core.controller import Controller
from controller.core.formation import Formation, default_formation
from controller.core.table import CoefficientTable
from controller.files import choose_table, load_formation
from protocol.codec import from_plain, plain
from protocol.errors import ConfigError, DecodeError
from protocol.messages import Strategy, Waypoint
from protocol.tomlfile import read_toml

STALE_PERIODS = 10
SAMPLE_DT_PERIODS = 5

# The control rates both `ftc-controller run --rate` and the core accept (one bound, one place).
RATE_MIN_HZ = 1.0
RATE_MAX_HZ = 1000.0


@dataclass(frozen=True, slots=True)
class CoreSetup:
    """Everything that determines the core's behaviour, besides its inputs."""

    config: CoreConfig
    formation: Formation
    table: CoefficientTable
    session: int

    def build(self) -> Controller:
        return Controller(self.config, self.formation, self.table, self.session)

    def to_plain(self) -> dict[str, Any]:
        return {
            "config": plain(self.config),
            "formation": plain(self.formation),
            "table": plain(self.table),
            "session": self.session,
        }

    @classmethod
    def from_plain(cls, data: dict[str, Any]) -> CoreSetup:
        """Raises ConfigError when the stored setup cannot be rebuilt."""
        try:
            return cls(
                config=from_plain(CoreConfig, data["config"]),
                formation=from_plain(Formation, data["formation"]),
                table=from_plain(CoefficientTable, data["table"]),
                session=int(data["session"]),
            )
        except (KeyError, TypeError, ValueError, DecodeError) as exc:
            raise ConfigError(f"the recorded setup cannot be rebuilt: {exc}") from None


def make_setup(
    *,
    session: int,
    rate_hz: float,
    formation_file: Path | None = None,
    table_file: Path | str | None = None,
    strategy: Strategy | None = None,
    law: Law | None = None,
    target_settling_s: float | None = None,
    initial_goal: Waypoint | None = None,
    base: CoreConfig | None = None,
) -> CoreSetup:
    """The core for the given options (None: the documented default). Raises ConfigError."""
    if not RATE_MIN_HZ <= rate_hz <= RATE_MAX_HZ:  # also false for NaN
        raise ConfigError(
            f"--rate must be a number in [{RATE_MIN_HZ:g}, {RATE_MAX_HZ:g}] Hz, got {rate_hz:g}"
        )
    period_s = 1.0 / rate_hz
    changes: dict[str, Any] = {"period_s": period_s}
    config = base or CoreConfig()
    # Below the default 100 Hz (a ROS robot's odometry at 20-50 Hz, docs/ROS2.md), the two
    # time tolerances keep their meaning in periods: STALE after 10 periods without a fresh
    # state, residuals across at most 5. At 20 Hz the defaults (0.1 s, 0.05 s) would be 2 and
    # 1 periods: one late sample would make a robot STALE or skip its residual.
    changes["stale_timeout_s"] = max(config.stale_timeout_s, STALE_PERIODS * period_s)
    changes["max_sample_dt_s"] = max(config.max_sample_dt_s, SAMPLE_DT_PERIODS * period_s)
    if strategy is not None:
        changes["strategy"] = strategy
    if law is not None:
        changes["law"] = law
    if target_settling_s is not None:
        changes["target_settling_s"] = target_settling_s
    if initial_goal is not None:
        changes["initial_goal"] = initial_goal
    config = dataclasses.replace(config, **changes)
    formation = load_formation(formation_file) if formation_file else default_formation()
    table = choose_table(table_file, config.law)
    return CoreSetup(config, formation, table, session)


def load_core_config(path: Path) -> CoreConfig:
    """`ftc-controller run --core-config FILE`: a TOML file of CoreConfig fields (docs/
    CONTROLLER.md) over the defaults, with the robot model in a [limits] table, e.g. a real
    robot's wheels (docs/ROS2.md). `period_s` is `--rate`'s. Raises ConfigError naming the file
    and the key."""
    origin = f"--core-config {path}"
    document = read_toml(path, "--core-config")
    defaults = plain(CoreConfig())
    assert isinstance(defaults, dict)
    allowed = sorted(k for k in defaults if k != "period_s")
    for key in document:
        if key == "period_s":
            raise ConfigError(f"{origin}: period_s is set by --rate")
        if key not in defaults:
            raise ConfigError(f"{origin}: unknown key {key!r} (allowed: {', '.join(allowed)})")
    merged = {**defaults, **document}
    limits = document.get("limits")
    if limits is not None:
        if not isinstance(limits, dict):
            raise ConfigError(f"{origin}: limits must be a table ([limits])")
        known = defaults["limits"]
        assert isinstance(known, dict)
        extra = sorted(set(limits) - set(known))
        if extra:
            raise ConfigError(
                f"{origin}: [limits]: unknown key {extra[0]!r} (allowed: {', '.join(known)})"
            )
        merged["limits"] = {**known, **limits}
    try:
        return from_plain(CoreConfig, merged)
    except (DecodeError, ConfigError) as exc:
        raise ConfigError(f"{origin}: {exc}") from None


def parse_waypoint(text: str) -> Waypoint:
    """`X,Y` or `X,Y,THETA` (m, m, rad). Raises ConfigError saying what is wrong."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (2, 3):
        raise ConfigError(f"--goal {text!r}: expected X,Y or X,Y,THETA")
    try:
        return Waypoint(*(float(p) for p in parts))
    except ValueError as exc:
        raise ConfigError(f"--goal {text!r}: {exc}") from None
