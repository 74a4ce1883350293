"""The pure core of the controller: no I/O, no clock, no randomness.

Modules in this package must not import zenoh, msgpack, typer, time, threading or random
(tests/controller/test_core_purity.py enforces it). Everything they need arrives as arguments.
The names most callers need are re-exported here; docs/CONTROLLER.md describes them.
"""

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import Formation, FormationNode, default_formation, load_formation
from controller.core.gains import GainResolution, resolve_gain
from controller.core.kinematics import RobotLimits
from controller.core.modes import IllegalTransition
from controller.core.settling import settling_time
from controller.core.table import (
    CoefficientTable,
    Level,
    OutOfRangePolicy,
    builtin_table,
    dump_table,
    load_table,
)

__all__ = [
    "CoefficientTable",
    "Controller",
    "CoreConfig",
    "Formation",
    "FormationNode",
    "GainResolution",
    "IllegalTransition",
    "Level",
    "OutOfRangePolicy",
    "RobotLimits",
    "TickInput",
    "TickOutput",
    "builtin_table",
    "default_formation",
    "dump_table",
    "load_formation",
    "load_table",
    "resolve_gain",
    "settling_time",
]
