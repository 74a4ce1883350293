"""A program's compiled build: chosen at import, only when it is the source's.

`make native` (tools/native.py) compiles a program's per-tick modules with mypyc, from the same
Python source, into a folder of build/ (git-ignored), with a manifest of each module's SHA-256
and of the interpreter it was built for. A `Build` names the package, its compiled modules, that
folder and the environment variable that overrides the choice; the package's `__init__` calls
`Build.select()` before any of those modules loads: when the manifest holds exactly these
modules, for this interpreter, and every hash is the source's as it is now, the compiled modules
are put ahead of the source on the package's `__path__`; otherwise the program runs as Python.
So an edited module is never shadowed by a stale build: the build is simply not used until it is
rebuilt. Both give the same bits (tests/controller/test_native.py, tests/plant/test_native.py).

`<env>=python` runs the source even when a fresh build exists, `<env>=native` refuses to start
without one (ImportError naming why); unset, whichever is available.

Two builds use this: the controller core (controller.native) and the plant (plant.native).
This module knows the file system and the environment; the modules it selects know nothing of
it.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
BUILD_DIR = ROOT / "build"


@dataclass(frozen=True, slots=True)
class Choice:
    """Which build of a program's modules runs in this process, and why."""

    native: bool
    reason: str

    @property
    def label(self) -> str:
        """`compiled`, or `python (why not)`: what the logs and the benchmarks' JSON say."""
        return "compiled" if self.native else f"python ({self.reason})"


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def interpreter() -> str:
    """What a build is valid for: this Python, exactly, and its extension suffix."""
    return f"{sys.version} {importlib.machinery.EXTENSION_SUFFIXES[0]}"


@dataclass(frozen=True, slots=True)
class Build:
    """One program's compiled modules: `package`'s `modules`, built as the mypyc group `group`
    into `folder`, overridden by the environment variable `env`."""

    package: str  # dotted, e.g. "controller.core"
    modules: tuple[str, ...]
    folder: Path
    group: str  # mypyc's shared library: `<group>__mypyc` in `folder`
    env: str
    what: str  # for people: "compiled core", "compiled plant"

    @property
    def manifest(self) -> Path:
        return self.folder / "manifest.json"

    @property
    def package_dir(self) -> Path:
        return ROOT.joinpath(*self.package.split("."))

    def source_path(self, module: str) -> Path:
        return self.package_dir / f"{module}.py"

    def hashes(self) -> dict[str, str]:
        """Every compiled module's SHA-256, as it is now."""
        return {module: digest(self.source_path(module)) for module in self.modules}

    def stale(self, manifest: Path | None = None) -> str | None:
        """None when the build described by `manifest` (the folder's) is the source's, else
        why not."""
        path = manifest or self.manifest
        try:
            recorded = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return "no build (make native)"
        except (OSError, ValueError) as exc:
            return f"unreadable manifest: {exc}"
        if not isinstance(recorded, dict) or recorded.get("interpreter") != interpreter():
            return "built for another interpreter"
        modules = recorded.get("modules")
        if not isinstance(modules, dict) or sorted(modules) != sorted(self.modules):
            return "built from another list of modules"
        for module in self.modules:
            if modules[module] != digest(self.source_path(module)):
                return f"{self.package}.{module} changed since the build"
        return None

    def select(self) -> Choice:
        """Put the compiled modules ahead of the source when they are fresh (see the module
        docs). Call before any of them is imported: modules already loaded stay as they are."""
        wanted = os.environ.get(self.env, "")
        if wanted not in ("", "python", "native"):
            raise ImportError(f"{self.env} must be 'python' or 'native', not {wanted!r}")
        if wanted == "python":
            return Choice(False, f"{self.env}=python")
        problem = self.stale()
        if problem is not None:
            if wanted == "native":
                raise ImportError(f"{self.env}=native, but the {self.what} cannot run: {problem}")
            return Choice(False, problem)
        # The package alone (its __init__ may be running: this is what it calls), so that its
        # search path can take the build's folder first.
        package = importlib.import_module(self.package)
        self._load_group()
        folder = str(self.folder.joinpath(*self.package.split(".")))
        if folder not in package.__path__:
            package.__path__.insert(0, folder)
        return Choice(True, "compiled with mypyc from this source")

    def _load_group(self) -> ModuleType:
        """The shared library every compiled module's stub imports by its top-level name."""
        name = f"{self.group}__mypyc"
        loaded = sys.modules.get(name)
        if loaded is not None:
            return loaded
        path = self.folder / f"{name}{importlib.machinery.EXTENSION_SUFFIXES[0]}"
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:  # pragma: no cover - a broken build folder
            raise ImportError(f"cannot load {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module
