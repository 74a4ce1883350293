"""Both executables exist, answer --help and list their commands."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


@pytest.mark.parametrize(
    ("program", "commands"),
    [
        ("ftc-plant", ["run", "fault"]),
        (
            "ftc-controller",
            ["run", "goal", "route", "target", "status", "gains", "replay", "calibrate", "study"],
        ),
    ],
)
def test_help_lists_commands(program: str, commands: list[str]) -> None:
    out = subprocess.run(
        [str(BIN / program), "--help"], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    # The entries of the help's command table, exactly: first word of each row, in order.
    listed = [m.group(1) for m in re.finditer(r"^│ (\w+)\s{2,}\S", out, re.MULTILINE)]
    assert listed == commands
    for command in commands:  # every one answers --help itself
        sub = subprocess.run(
            [str(BIN / program), command, "--help"], capture_output=True, text=True, timeout=60
        )
        assert sub.returncode == 0 and "Usage:" in sub.stdout, (command, sub.stderr)


def test_shared_zenoh_flags_on_every_command() -> None:
    out = subprocess.run(
        [str(BIN / "ftc-plant"), "fault", "list", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    for flag in ("--mode", "--connect", "--listen", "--zenoh-config", "--cfg", "--fleet"):
        assert flag in out


def test_bad_fleet_is_a_clear_error() -> None:
    proc = subprocess.run(
        [str(BIN / "ftc-plant"), "fault", "list", "--fleet", "a/b"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "invalid fleet" in proc.stderr
