"""The compiled build of the controller core: chosen at import, only when it is the source's.

`make native` (tools/native.py) compiles the core modules in `MODULES` with mypyc, from the
same Python source, into build/native/ (git-ignored), with a manifest of each module's SHA-256.
Importing `controller` calls `select()` before any core module loads, which uses the build only
while the manifest is this source's (ftccli.native, shared with the plant's build). Both give the
same bits (tests/controller/test_native.py).

What mypyc compiles is a copy of the source in which tools/inits.py has written out each
dataclass's `__init__` (the one `dataclasses` writes would run interpreted), on a line that was
blank; the manifest holds the hashes of the source itself.

`FTC_CORE=python` runs the source even when a fresh build exists, `FTC_CORE=native` refuses to
start without one (ImportError naming why); unset, whichever is available.

Which modules: the per-tick numerics. Left as Python:
- the configuration, formation and table: they validate what users write, and mypyc stores a
  bool given for an int as an int (a `True` would pass as 1); and they are pickled to the
  calibration's workers, which a compiled frozen class survives only with a `__reduce__`
  (kinematics.RobotLimits, inside every configuration, has one);
- the gain calculator: `ftc-controller gains --json` prints its GainResolution through
  protocol.codec.plain, which reads the class's annotations, and mypyc keeps `int | None` there
  as `type`;
- the API types, which the service records and replays the same way.
A module added to `MODULES` must not validate what users write, be pickled, or have its
annotations read at run time, unless it allows for mypyc as `kinematics.RobotLimits` does (its
`__reduce__`); tests that replace one of its globals patch `tests/controller/source.py`'s copy.

This module knows the file system and the environment; the core knows nothing of it.
"""

from __future__ import annotations

from ftccli.native import BUILD_DIR, Build, Choice

MODULES = (
    "accommodate", "centred", "channel", "classify", "controller", "effect", "estimator", "fifo",
    "hildreth", "isolation", "kinematics", "law", "laws", "modes", "onset", "pace", "pairs",
    "placement", "policy", "probe", "promise", "pursuit", "reasons", "recurrence", "reference",
    "residual", "robot", "route", "safety", "samples", "screen", "segment", "sensor", "settling",
    "shaper", "statics", "steering", "stuck", "student", "tracking", "tracking_law",
)  # fmt: skip

BUILD = Build(
    package="controller.core",
    modules=MODULES,
    folder=BUILD_DIR / "native",
    group="ftc_core",
    env="FTC_CORE",
    what="compiled core",
)


def select() -> Choice:
    """Put the compiled core ahead of the source when it is fresh (see the module docs).
    Call before any `controller.core` module is imported: modules already loaded stay."""
    return BUILD.select()


__all__ = ["BUILD", "MODULES", "Choice", "select"]
