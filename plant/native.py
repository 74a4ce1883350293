"""The compiled build of the simulator's per-step modules: chosen at import, only when fresh.

`make native` (tools/native.py) compiles the modules in `MODULES` with mypyc, from the same
Python source (their dataclass `__init__`s written out by tools/inits.py, as for the controller
core), into build/native-plant/ (git-ignored). Importing `plant` calls `select()` before any of
them loads, which uses the build only while its manifest is this source's (ftccli.native).
Both give the same bits (tests/plant/test_native.py). `FTC_PLANT=python` runs the source,
`FTC_PLANT=native` refuses to start without a fresh build; unset, whichever is available.

Which modules: what runs every control step, robot by robot (the actuator's limits and faults,
the fault book, the world's drive, the simulator's bookkeeping). Left as Python:
- plant.chord: its formulas are written once over `float | ndarray` (a constrained TypeVar),
  which mypyc cannot compile; it runs as Python, called from the compiled world;
- the scene, the node and the command line: they read what users write, or run once.
A module added here must not be pickled or have its annotations read at run time; a test that
replaces one of its globals works only for names that are not `Final` (mypyc looks the others
up in the module's dictionary, as Python does).

This module knows the file system and the environment; the simulator knows nothing of it.
"""

from __future__ import annotations

from ftccli.native import BUILD_DIR, Build, Choice

MODULES = ("actuator", "fault_models", "faults", "schedule", "sim", "world")

BUILD = Build(
    package="plant",
    modules=MODULES,
    folder=BUILD_DIR / "native-plant",
    group="ftc_plant",
    env="FTC_PLANT",
    what="compiled plant",
)


def select() -> Choice:
    """Put the compiled modules ahead of the source when they are fresh (see the module docs).
    Call before any of them is imported: modules already loaded stay."""
    return BUILD.select()
