"""The compiled build of the controller core: chosen at import, only when it is the source's.

`make native` (tools/native.py) compiles the core modules in `MODULES` with mypyc, from the
same Python source, into build/native/ (git-ignored), with a manifest of each module's SHA-256.
Importing `controller` calls `select()` before any core module loads: when the manifest holds
exactly these modules, for this interpreter, and every hash is the source's as it is now, the
compiled modules are put ahead of the source on `controller.core.__path__`; otherwise the core
runs as Python. So an edited module is never shadowed by a stale build: the build is simply not
used until it is rebuilt. Both give the same bits (tests/controller/test_native.py).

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

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
NATIVE_DIR = ROOT / "build" / "native"
MANIFEST = NATIVE_DIR / "manifest.json"
GROUP = "ftc_core"  # mypyc's shared library: `ftc_core__mypyc` beside the manifest
ENV = "FTC_CORE"
PACKAGE = "controller.core"

MODULES = (
    "accommodate", "centred", "channel", "classify", "controller", "effect", "estimator",
    "isolation", "kinematics", "law", "laws", "modes", "onset", "pace", "pairs",
    "placement", "policy", "probe", "promise", "pursuit", "reasons", "recurrence", "residual",
    "robot", "route", "safety", "samples", "screen", "segment", "sensor", "settling", "shaper",
    "steering", "stuck", "student", "tracking", "tracking_law",
)  # fmt: skip


@dataclass(frozen=True, slots=True)
class Choice:
    """Which core runs in this process, and why."""

    native: bool
    reason: str

    @property
    def label(self) -> str:
        """`compiled`, or `python (why not)`: what the logs and the benchmarks' JSON say."""
        return "compiled" if self.native else f"python ({self.reason})"


def source_path(module: str) -> Path:
    return ROOT / "controller" / "core" / f"{module}.py"


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def interpreter() -> str:
    """What a build is valid for: this Python, exactly, and its extension suffix."""
    return f"{sys.version} {importlib.machinery.EXTENSION_SUFFIXES[0]}"


def stale(manifest: Path | None = None) -> str | None:
    """None when the build described by `manifest` (build/native's) is the source's, else why
    not."""
    path = manifest or MANIFEST
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return "no build (make native)"
    except (OSError, ValueError) as exc:
        return f"unreadable manifest: {exc}"
    if not isinstance(recorded, dict) or recorded.get("interpreter") != interpreter():
        return "built for another interpreter"
    modules = recorded.get("modules")
    if not isinstance(modules, dict) or sorted(modules) != sorted(MODULES):
        return "built from another list of modules"
    for module in MODULES:
        if modules[module] != digest(source_path(module)):
            return f"{PACKAGE}.{module} changed since the build"
    return None


def _load_group(folder: Path) -> ModuleType:
    """The shared library every compiled module's stub imports by its top-level name."""
    name = f"{GROUP}__mypyc"
    loaded = sys.modules.get(name)
    if loaded is not None:
        return loaded
    path = folder / f"{name}{importlib.machinery.EXTENSION_SUFFIXES[0]}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - a broken build folder
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def select() -> Choice:
    """Put the compiled core ahead of the source when it is fresh (see the module docs).
    Call before any `controller.core` module is imported: modules already loaded stay."""
    wanted = os.environ.get(ENV, "")
    if wanted not in ("", "python", "native"):
        raise ImportError(f"{ENV} must be 'python' or 'native', not {wanted!r}")
    if wanted == "python":
        return Choice(False, f"{ENV}=python")
    problem = stale()
    if problem is not None:
        if wanted == "native":
            raise ImportError(f"{ENV}=native, but the compiled core cannot run: {problem}")
        return Choice(False, problem)
    import controller.core as core  # the package alone: its __init__ imports nothing

    _load_group(NATIVE_DIR)
    folder = str(NATIVE_DIR / "controller" / "core")
    if folder not in core.__path__:
        core.__path__.insert(0, folder)
    return Choice(True, "compiled with mypyc from this source")
