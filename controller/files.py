"""The controller's files: formations and coefficient tables read from TOML.

The core takes parsed data (`formation_from_mapping`, `table_from_mapping`) and reads no file;
this is the layer that does. Every error is a ConfigError naming the file and what is wrong.
"""

from __future__ import annotations

from pathlib import Path

from controller.core.formation import Formation, formation_from_mapping
from controller.core.table import CoefficientTable, table_from_mapping
from protocol.tomlfile import read_toml


def load_table(path: Path | str) -> CoefficientTable:
    """Read a table from a TOML file. Raises ConfigError saying which file and what is wrong."""
    where = f"coefficient table {Path(path)}"
    return table_from_mapping(read_toml(path, "coefficient table"), where)


def load_formation(path: Path | str) -> Formation:
    """Read a formation from a TOML file. Raises ConfigError saying which file and why."""
    return formation_from_mapping(read_toml(path, "formation"), f"formation {Path(path)}")
