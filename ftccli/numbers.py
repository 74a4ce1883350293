"""Checking the numbers a command line is given, before anything runs.

typer turns `inf` and `nan` into floats; every option that means a time, a rate or a size is
checked here to be finite and within its documented bounds, and refused (ConfigError, exit 2)
with the option's name otherwise. This module knows nothing of what the options do.
"""

from __future__ import annotations

import math

from protocol.errors import ConfigError


def bounded(name: str, value: float, lo: float, hi: float, *, open_lo: bool = False) -> float:
    """`value` when it is finite and within [lo, hi] ((lo, hi] with `open_lo`); else ConfigError
    "NAME must be a number in [lo, hi], got VALUE"."""
    below = value <= lo if open_lo else value < lo
    if not math.isfinite(value) or below or value > hi:
        interval = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
        raise ConfigError(f"{name} must be a number in {interval}, got {value:g}")
    return value


def optional_bounded(
    name: str, value: float | None, lo: float, hi: float, *, open_lo: bool = False
) -> float | None:
    return None if value is None else bounded(name, value, lo, hi, open_lo=open_lo)


def integer(name: str, value: int, lo: int, hi: int) -> int:
    if not lo <= value <= hi:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {value}")
    return value
