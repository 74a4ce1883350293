"""Which controller core a benchmark measured: its JSON says, since the two differ about
twofold in speed (docs/CONTROLLER.md, "The compiled core")."""

from __future__ import annotations

import controller


def core_in_use() -> str:
    """`compiled`, or `python: ` and why the compiled core is not in use."""
    core = controller.CORE
    return "compiled" if core.native else f"python: {core.reason}"
