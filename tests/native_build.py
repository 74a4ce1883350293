"""What the tests of a compiled build share (ftccli.native: the controller core's and the
plant's): a workload run in a fresh process on one build or the other, a module executed afresh
from its source, and the check that the build's dataclasses are the source's.

This module knows neither the core nor the plant: each test hands it its `Build`.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import inspect
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import FunctionType, ModuleType

from ftccli.native import ROOT, Build
from tools.inits import written_out


def run_on(build: Build, choice: str, workload: str) -> tuple[str, str]:
    """Run `workload` (Python source printing two words: the build's `native` flag and a
    digest) in a fresh process with `build.env` set to `choice`; returns the two words."""
    done = subprocess.run(
        [sys.executable, "-c", workload],
        cwd=ROOT,
        env={**os.environ, build.env: choice},
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    flag, digest = done.stdout.split()
    return flag, digest


def from_file(path: Path, name: str) -> ModuleType:
    """The module in `path` executed afresh under `name` (not left in sys.modules: the process's
    own module stays what every other module uses)."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    fresh = importlib.util.module_from_spec(spec)
    sys.modules[name] = fresh  # dataclasses looks its module up while the class is made
    try:
        spec.loader.exec_module(fresh)
    finally:
        del sys.modules[name]
    return fresh


def check_dataclasses(build: Build, source_of: Callable[[str], ModuleType]) -> int:
    """Assert that every dataclass of the build's modules takes the arguments, and defaults, of
    the one `dataclasses` writes for the source's class (`source_of(module)`), and that the
    `__init__`s tools/inits.py wrote out are compiled; returns how many it wrote."""
    written = 0
    for name in build.modules:
        running, source = importlib.import_module(f"{build.package}.{name}"), source_of(name)
        _, done = written_out(build.source_path(name).read_text(encoding="utf-8"))
        for cls_name, cls in vars(source).items():
            if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
                continue
            if cls.__module__ != source.__name__:
                continue
            compiled = getattr(running, cls_name)
            expected = [(p.name, p.default) for p in inspect.signature(cls).parameters.values()]
            got = [(p.name, p.default) for p in inspect.signature(compiled).parameters.values()]
            assert got == expected, f"{name}.{cls_name}"
            interpreted = isinstance(compiled.__init__, FunctionType)  # what `exec` wrote
            assert interpreted == (cls_name not in done), f"{name}.{cls_name}"
            written += cls_name in done
    return written
