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

from types import ModuleType

from controller.native import BUILD
from tests.native_build import from_file


def from_source(module: str) -> ModuleType:
    """`controller.core.<module>` executed afresh from its .py file, under another name."""
    return from_file(BUILD.source_path(module), f"_source_of_{module}")
