"""The names of the control laws, shared by the configuration and the coefficient tables (a table
is calibrated with one law, and describes the plant under that law only).

This module knows nothing of how either law computes a command.
"""

from __future__ import annotations

import enum


class Law(enum.StrEnum):
    """Which control law turns a pose and a desired pose into a command."""

    PAPER = "paper"  # the paper's go-to-point law (controller.core.law)
    TRACKING = "tracking"  # Kanayama tracking with feedforward of the moving place
