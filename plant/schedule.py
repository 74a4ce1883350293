"""Fault schedules: a TOML list of timed faults that the plant applies itself.

    # scripted.toml -- one [[fault]] table per fault, keys as in FaultSpec (docs/PROTOCOL.md)
    [[fault]]
    robot = "L"
    kind = "loe"
    gamma = 0.5
    at_s = 1.0          # plant time; or after_s (from the start); neither: from the start
    duration_s = 2.0    # optional

Every fault is checked when the file is read (its fields, as the wire would) and against the
scene's robots before the plant starts, so a typo stops `ftc-plant run` with a clear message
instead of a scenario that silently lacks a fault.

This module does not know pymunk, Zenoh or the clock.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from protocol.errors import ConfigError, InvalidMessage
from protocol.messages import FaultKind, FaultSpec, LossAxis, WheelSide
from protocol.tomlfile import read_toml

_FLOAT_KEYS = tuple(
    f.name for f in fields(FaultSpec) if f.name not in ("robot", "kind", "side", "axis")
)
_KEYS = ("robot", "kind", "side", "axis", *_FLOAT_KEYS)


def _spec(index: int, table: object) -> FaultSpec:
    where = f"fault #{index + 1}"
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table ([[fault]])")
    extra = sorted(set(table) - set(_KEYS))
    if extra:
        raise ConfigError(f"{where}: unknown key {extra[0]!r} (allowed: {', '.join(_KEYS)})")
    robot = table.get("robot")
    if not isinstance(robot, str):
        raise ConfigError(f"{where}: robot (a string) is required")
    kind_name = table.get("kind")
    try:
        if not isinstance(kind_name, str):
            raise ValueError(kind_name)
        kind = FaultKind(kind_name)
    except ValueError:
        known = ", ".join(k.value for k in FaultKind)
        raise ConfigError(f"{where}: unknown kind {kind_name!r} (known: {known})") from None
    side = None
    if "side" in table:
        try:
            side = WheelSide(table["side"])
        except ValueError:
            raise ConfigError(f"{where}: side must be left or right") from None
    values: dict[str, Any] = {}
    if "axis" in table:
        try:
            values["axis"] = LossAxis(table["axis"])
        except ValueError:
            raise ConfigError(f"{where}: axis must be v, w or both") from None
    for key in _FLOAT_KEYS:
        if key in table:
            value = table[key]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
            values[key] = float(value)
    try:
        return FaultSpec(robot=robot, kind=kind, side=side, **values)
    except InvalidMessage as exc:
        raise ConfigError(f"{where}: {exc}") from None


def parse_fault_schedule(document: Mapping[str, object]) -> tuple[FaultSpec, ...]:
    """The faults of a parsed schedule document. Raises ConfigError naming the bad entry."""
    extra = sorted(set(document) - {"fault"})
    if extra:
        raise ConfigError(f"unknown key {extra[0]!r} (a schedule has only [[fault]] tables)")
    entries = document.get("fault", [])
    if not isinstance(entries, list):
        raise ConfigError("fault must be an array of tables ([[fault]])")
    return tuple(_spec(i, entry) for i, entry in enumerate(entries))


def load_fault_schedule(path: Path) -> tuple[FaultSpec, ...]:
    """Read a schedule file. Raises ConfigError for a missing, unreadable or invalid file."""
    origin = f"--fault-schedule {path}"
    document = read_toml(path, "--fault-schedule")
    try:
        return parse_fault_schedule(document)
    except ConfigError as exc:
        raise ConfigError(f"{origin}: {exc}") from None


def check_schedule(specs: Sequence[FaultSpec], robots: Sequence[str]) -> None:
    """Raise ConfigError when a scheduled fault names a robot the scene does not have."""
    for i, spec in enumerate(specs):
        if spec.robot not in robots:
            raise ConfigError(
                f"fault #{i + 1}: unknown robot {spec.robot!r} (known: {', '.join(robots)})"
            )
