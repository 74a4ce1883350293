"""The per-tick series the demo's report and plots are drawn from (read from the recording).

Its own module so that the report and the plots depend on it, not on each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Series:
    """Per tick, from the recording: plant time (s, from the route) and each robot's row."""

    t: np.ndarray
    gamma: dict[str, np.ndarray]
    gain: dict[str, np.ndarray]
    residual: dict[str, np.ndarray]
    error_m: dict[str, np.ndarray]
    settled: dict[str, np.ndarray]
    x: dict[str, np.ndarray]
    y: dict[str, np.ndarray]
    mode: dict[str, list[str]]
    promised: dict[str, np.ndarray]  # predicted_settling_s in force (NaN: none)
