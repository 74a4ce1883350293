"""The controller's files: formations and coefficient tables read from TOML (the shipped tables
too, controller.tables).

The core takes parsed data (`formation_from_mapping`, `table_from_mapping`) and reads no file;
this is the layer that does. Every error is a ConfigError naming the file and what is wrong.
"""

from __future__ import annotations

from pathlib import Path

from controller.core.formation import Formation, formation_from_mapping
from controller.core.laws import Law
from controller.core.table import CoefficientTable, builtin_table, table_from_mapping
from controller.tables import shipped_table_file
from protocol.tomlfile import read_toml

PAPER_TABLE = "paper"  # `--table paper`: the paper's Table 4 (a file named so: ./paper)


def load_table(path: Path | str) -> CoefficientTable:
    """Read a table from a TOML file. Raises ConfigError saying which file and what is wrong."""
    where = f"coefficient table {Path(path)}"
    return table_from_mapping(read_toml(path, "coefficient table"), where)


def choose_table(choice: Path | str | None, law: Law) -> CoefficientTable:
    """The table `--table` names: None, the shipped one calibrated with `law`; "paper", the
    paper's Table 4; anything else, a TOML file. Whether it fits `law` is the core's check."""
    if choice is None:
        return load_table(shipped_table_file(law))
    if str(choice) == PAPER_TABLE:
        return builtin_table()
    return load_table(choice)


def load_formation(path: Path | str) -> Formation:
    """Read a formation from a TOML file. Raises ConfigError saying which file and why."""
    return formation_from_mapping(read_toml(path, "formation"), f"formation {Path(path)}")
