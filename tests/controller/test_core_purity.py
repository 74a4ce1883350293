"""The core does no I/O, reads no clock and draws no random numbers: its modules import none of
the modules that could (checked on the source, so a lazy import inside a function counts too),
nor does any module of this project that they import, however indirectly (a core that calls a
helper which reads a file does I/O)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "controller" / "core"
PROJECT = ("controller", "plant", "protocol", "lab", "ftccli")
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
    # files
    "pathlib",
    "tomllib",
    "glob",
    "tempfile",
    "importlib",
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


def _source_of(module: str) -> Path | None:
    parts = module.split(".")
    if parts[0] not in PROJECT:
        return None
    for candidate in (
        ROOT.joinpath(*parts).with_suffix(".py"),
        ROOT.joinpath(*parts, "__init__.py"),
    ):
        if candidate.exists():
            return candidate
    return None


def _closure() -> dict[Path, list[str]]:
    """Every project module the core reaches through imports, with the imports of each."""
    seen: dict[Path, list[str]] = {}
    pending = list(MODULES)
    while pending:
        path = pending.pop()
        if path in seen:
            continue
        names = _imports(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        seen[path] = names
        pending += [p for n in names if (p := _source_of(n)) is not None and p not in seen]
    return seen


def test_nothing_the_core_imports_does_io_either() -> None:
    closure = _closure()
    outside = sorted(str(p.relative_to(ROOT)) for p in closure if CORE not in p.parents)
    assert any(p.startswith("protocol/") for p in outside)  # the walk does leave the core
    bad = {
        str(path.relative_to(ROOT)): found
        for path, names in closure.items()
        if (found := [n for n in names if n.split(".")[0] in BANNED])
    }
    assert not bad, f"the core reaches modules that do I/O: {bad}"


def test_the_closure_catches_an_indirect_file_read() -> None:
    # protocol.tomlfile reads files: a core module importing it would be caught.
    path = _source_of("protocol.tomlfile")
    assert path is not None
    names = _imports(ast.parse(path.read_text(encoding="utf-8")))
    assert any(n.split(".")[0] in BANNED for n in names)
