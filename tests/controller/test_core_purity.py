"""The core does no I/O, reads no clock and draws no random numbers: its modules import none of
the modules that could (checked on the source, so a lazy import inside a function counts too)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[2] / "controller" / "core"
BANNED = {
    # named by the issue
    "zenoh",
    "msgpack",
    "typer",
    "time",
    "threading",
    "random",
    # clocks, randomness, processes, networks, consoles
    "datetime",
    "secrets",
    "uuid",
    "os",
    "sys",
    "io",
    "shutil",
    "socket",
    "select",
    "selectors",
    "ssl",
    "asyncio",
    "subprocess",
    "multiprocessing",
    "concurrent",
    "signal",
    "logging",
    "urllib",
    "http",
}
BANNED_ATTRIBUTES = {("np", "random"), ("numpy", "random")}
MODULES = sorted(CORE.glob("*.py"))


def _imports(tree: ast.AST) -> list[str]:
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module is not None:
            names.append(node.module)
            names += [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def test_core_has_modules() -> None:
    assert {p.stem for p in MODULES} >= {
        "api",
        "config",
        "controller",
        "estimator",
        "formation",
        "gains",
        "kinematics",
        "law",
        "modes",
        "settling",
        "table",
        "tracking",
    }


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_no_io_clock_or_randomness(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    bad = [
        name
        for name in _imports(tree)
        if name.split(".")[0] in BANNED or name.startswith("numpy.random")
    ]
    assert not bad, f"{path.name} imports {bad}"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            assert (node.value.id, node.attr) not in BANNED_ATTRIBUTES, (
                f"{path.name}:{node.lineno} uses {node.value.id}.{node.attr}"
            )
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in {"open", "print", "input", "exec", "eval"}, (
                f"{path.name}:{node.lineno} calls {node.func.id}()"
            )


def test_the_checker_catches_a_banned_import() -> None:
    tree = ast.parse("def f():\n    import time\n    from os import path\n")
    assert [n for n in _imports(tree) if n.split(".")[0] in BANNED] == ["time", "os", "os.path"]
