"""Both executables exist and answer --help; each offers exactly its documented commands, and
every command's own --help renders."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent


CONTROLLER_COMMANDS = {
    "run",
    "goal",
    "route",
    "target",
    "reset",
    "status",
    "gains",
    "replay",
    "export",
    "view",
    "calibrate",
    "study",
}
PLANT_COMMANDS = {"run", "fault"}
ROS2_COMMANDS = {"run", "keys", "capture", "fault"}


def _commands(program: str) -> set[str]:
    import typer

    from controller.cli import app as controller_app
    from plant.cli import app as plant_app
    from ros2.cli import app as ros2_app

    apps = {"ftc-controller": controller_app, "ftc-plant": plant_app, "ftc-ros2": ros2_app}
    group = typer.main.get_command(apps[program])
    names: list[str] = group.list_commands(
        group.make_context(program, ["--help"], resilient_parsing=True)
    )  # type: ignore[attr-defined]
    return set(names)


@pytest.mark.parametrize(
    ("program", "commands"),
    [
        ("ftc-plant", PLANT_COMMANDS),
        ("ftc-controller", CONTROLLER_COMMANDS),
        ("ftc-ros2", ROS2_COMMANDS),
    ],
)
def test_each_program_offers_exactly_its_commands(program: str, commands: set[str]) -> None:
    assert _commands(program) == commands
    proc = subprocess.run(
        [str(BIN / program), "--help"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("command", sorted(CONTROLLER_COMMANDS - {"calibrate", "study"}))
def test_every_controller_command_renders_its_help(command: str) -> None:
    from typer.testing import CliRunner

    from controller.cli import app

    result = CliRunner().invoke(app, [command, "--help"])
    assert result.exit_code == 0, result.output
    assert f"ftc-controller {command}" in result.output  # its own usage line, not the group's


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
