"""Coefficient tables shipped with ftc-controller, one per control law: `tracking.toml` and
`paper.toml`, each made by `ftc-controller calibrate --law LAW --start settled` on the built-in
scene and formation (its `source` is the command line; docs/CALIBRATION.md, "The shipped
tables and the promise"). `run` and `gains` use the one of the law in force unless `--table`
says otherwise; `--table paper` is the paper's Table 4.
"""

from __future__ import annotations

from pathlib import Path

from controller.core.laws import Law

TABLES_DIR = Path(__file__).parent


def shipped_table_file(law: Law) -> Path:
    """The shipped table calibrated with `law`."""
    return TABLES_DIR / f"{law.value}.toml"
