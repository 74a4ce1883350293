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

from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import Formation, default_formation, load_formation
from controller.core.table import CoefficientTable, builtin_table, load_table
from protocol.codec import from_plain, plain
from protocol.errors import ConfigError, DecodeError
from protocol.messages import Strategy, Waypoint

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
    table_file: Path | None = None,
    strategy: Strategy | None = None,
    target_settling_s: float | None = None,
    initial_goal: Waypoint | None = None,
    base: CoreConfig | None = None,
) -> CoreSetup:
    """The core for the given options (None: the documented default). Raises ConfigError."""
    if not RATE_MIN_HZ <= rate_hz <= RATE_MAX_HZ:  # also false for NaN
        raise ConfigError(
            f"--rate must be a number in [{RATE_MIN_HZ:g}, {RATE_MAX_HZ:g}] Hz, got {rate_hz:g}"
        )
    changes: dict[str, Any] = {"period_s": 1.0 / rate_hz}
    if strategy is not None:
        changes["strategy"] = strategy
    if target_settling_s is not None:
        changes["target_settling_s"] = target_settling_s
    if initial_goal is not None:
        changes["initial_goal"] = initial_goal
    config = dataclasses.replace(base or CoreConfig(), **changes)
    formation = load_formation(formation_file) if formation_file else default_formation()
    table = load_table(table_file) if table_file else builtin_table()
    return CoreSetup(config, formation, table, session)


def parse_waypoint(text: str) -> Waypoint:
    """`X,Y` or `X,Y,THETA` (m, m, rad). Raises ConfigError saying what is wrong."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (2, 3):
        raise ConfigError(f"--goal {text!r}: expected X,Y or X,Y,THETA")
    try:
        return Waypoint(*(float(p) for p in parts))
    except ValueError as exc:
        raise ConfigError(f"--goal {text!r}: {exc}") from None
