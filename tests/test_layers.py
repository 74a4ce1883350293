"""The repository's layers hold, and the check that guards them bites.

`make lint` runs import-linter on the contracts in pyproject.toml: tools and bench above the
lab, the lab above both programs, the programs above protocol; a pure core. Here: a copy of the
tree with one deliberate violation fails that check, and the controller's own commands, run for
real, never load the simulator.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).parent / "lint-imports"
PACKAGES = ("protocol", "ftccli", "plant", "controller", "lab", "ros2", "tools", "bench")

pytestmark = pytest.mark.timeout(120)


def _copy_tree(dest: Path) -> None:
    for name in PACKAGES:
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", dest / "pyproject.toml")


def _lint(where: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(LINT), "--no-cache"],
        cwd=where,
        capture_output=True,
        text=True,
        timeout=100,
        env={"PYTHONPATH": str(where), "PATH": "/usr/bin:/bin"},
    )


@pytest.mark.parametrize(
    ("module", "line", "contract"),
    [
        ("controller/core/law.py", "import lab.closedloop", "Layers"),
        ("protocol/ids.py", "import controller.core.kinematics", "Layers"),
        ("controller/core/law.py", "import controller.files", "The core is pure"),
    ],
)
def test_a_layering_violation_fails_the_lint(
    tmp_path: Path, module: str, line: str, contract: str
) -> None:
    _copy_tree(tmp_path)
    assert _lint(tmp_path).returncode == 0  # the copy is clean, like the tree
    target = tmp_path / module
    target.write_text(target.read_text(encoding="utf-8") + f"\n{line}  # violation\n")
    result = _lint(tmp_path)
    assert result.returncode != 0, result.stdout
    assert "BROKEN" in result.stdout and contract in result.stdout, result.stdout


PROBE = textwrap.dedent(
    """
    import atexit, sys
    def report():
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("plant", "pymunk", "lab"))
        sys.stderr.write("LOADED " + ",".join(loaded) + "\\n")
    atexit.register(report)
    sys.argv = ["ftc-controller", *sys.argv[1:]]
    from controller.cli import main
    main()
    """
)


@pytest.mark.parametrize(
    ("argv", "code"),
    [
        (["gains", "--gamma", "0.3"], 0),
        (["run", "--duration", "0.3", "--fleet", "layers"], 0),  # a real run, no plant
        (["status", "--once", "--fleet", "layers"], 3),  # nobody answers
        (["calibrate", "--help"], 0),
    ],
    ids=lambda a: a[0] if isinstance(a, list) else None,
)
def test_the_controllers_commands_never_load_the_simulator(argv: list[str], code: int) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            PROBE,
            *argv,
            *(["-l", "tcp/127.0.0.1:0"] if argv[0] == "run" else []),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == code, proc.stderr[-2000:]
    line = next(ln for ln in proc.stderr.splitlines() if ln.startswith("LOADED"))
    loaded = [m for m in line.removeprefix("LOADED ").split(",") if m]
    if argv[0] == "calibrate":
        assert "lab.cli.calibrate" in loaded  # the lab's command, loaded only now
    else:
        assert loaded == [], (argv, loaded, proc.stderr[-2000:])


# A settings declaration, not logic: ~80 fields of 3-5 lines each (unit and documentation, from
# which docs/CONTROLLER.md's configuration table is generated) and their range checks.
_LONG_BY_NATURE = {"config.py"}
CORE_MODULE_MAX_LINES = 350


def test_no_module_of_the_core_grows_into_a_god_object() -> None:
    """One concern per module (issue: no module of controller/core over about 300 lines)."""
    sizes = {
        p.name: len(p.read_text(encoding="utf-8").splitlines())
        for p in (ROOT / "controller" / "core").glob("*.py")
        if p.name not in _LONG_BY_NATURE
    }
    too_long = {name: n for name, n in sizes.items() if n > CORE_MODULE_MAX_LINES}
    assert not too_long, too_long
