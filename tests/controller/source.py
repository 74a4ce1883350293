"""A core module run from its Python source, whichever core this process runs.

With the compiled core (controller.native), a module's functions call each other in C: a test
that replaces one of a module's globals (`monkeypatch.setattr`) would change nothing, and
pass without testing what it says. Such tests patch `from_source(...)`: a fresh module executed
from the source file, under another name, whose functions look their globals up as Python does.
Everything it imports is the process's own (compiled or not), so it computes what the module
computes: the compiled core is built from the same source and gives the same bits
(tests/controller/test_native.py).
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

from controller.native import source_path


def from_source(module: str) -> ModuleType:
    """`controller.core.<module>` executed afresh from its .py file (not put in sys.modules
    under the real name: the process's own module stays what every other module uses)."""
    name = f"_source_of_{module}"
    spec = importlib.util.spec_from_file_location(name, source_path(module))
    assert spec is not None and spec.loader is not None
    fresh = importlib.util.module_from_spec(spec)
    sys.modules[name] = fresh  # dataclasses looks its module up while the class is made
    try:
        spec.loader.exec_module(fresh)
    finally:
        del sys.modules[name]
    return fresh
