"""`ftc-controller goal X Y [THETA]`, `route FILE` and `target S`: move the leader, change the
target settling time. Exit codes as in `ftccli.exits`: 2 for a bad argument or file and for a
refusal by the controller (its reason printed), 3 when no controller answers."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from controller.cli._output import as_json, describe_goal_reply
from ftccli.ask import ask_peer
from ftccli.exits import EXIT_REFUSED, guard
from ftccli.zenoh_flags import zenoh_options
from protocol.errors import ConfigError, InvalidMessage
from protocol.messages import GoalOp, GoalReply, GoalRequest, Waypoint
from protocol.session import ZenohSettings
from protocol.tomlfile import read_toml

app = typer.Typer()
# Negative coordinates must not be mistaken for options: `goal -2 1.5` is a goal.
_NUMBERS = {"ignore_unknown_options": True}


def send_goal(link: ZenohSettings, request: GoalRequest, json_out: bool) -> None:
    reply = ask_peer(link, link.keys.controller_goal, request, GoalReply, "controller")
    typer.echo(as_json(reply) if json_out else describe_goal_reply(reply))
    if not reply.ok:
        raise typer.Exit(EXIT_REFUSED)


@app.command(context_settings=_NUMBERS)
@guard
@zenoh_options
def goal(
    x: Annotated[float, typer.Argument(help="Goal x, m (world frame).")],
    y: Annotated[float, typer.Argument(help="Goal y, m.")],
    theta: Annotated[float, typer.Argument(help="Heading on arrival, rad.")] = 0.0,
    json_out: Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Send the leader to one goal pose."""
    try:
        request = GoalRequest(GoalOp.GOAL, waypoints=(Waypoint(x, y, theta),))
    except InvalidMessage as exc:
        raise ConfigError(f"invalid goal: {exc}") from None
    send_goal(link, request, json_out)


_WAYPOINT_KEYS = ("x", "y", "theta")


def _coordinate(where: str, entry: dict[str, object], key: str, default: float | None) -> float:
    value = entry.get(key, default)
    if value is None:
        raise ConfigError(f"{where}: {key} is missing")
    # TOML has real numbers: a string ("1") or a boolean (true) is a mistake, not 1.0.
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
    return float(value)


def load_route(path: Path) -> tuple[Waypoint, ...]:
    """Waypoints from a TOML file of `[[waypoint]]` tables with x, y and optional theta.

    Raises ConfigError naming the file and the waypoint at fault."""
    data = read_toml(path, "route")
    unknown_top = sorted(set(data) - {"waypoint"})
    if unknown_top:
        raise ConfigError(f"route {path}: unknown key {unknown_top[0]!r} (expected [[waypoint]])")
    entries = data.get("waypoint")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"route {path}: expected one or more [[waypoint]] tables")
    waypoints = []
    for i, entry in enumerate(entries):
        where = f"route {path}: waypoint {i + 1}"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: must be a [[waypoint]] table, got {entry!r}")
        unknown = sorted(set(entry) - set(_WAYPOINT_KEYS))
        if unknown:
            raise ConfigError(f"{where}: unknown keys {unknown}")
        x, y, theta = (
            _coordinate(where, entry, key, 0.0 if key == "theta" else None)
            for key in _WAYPOINT_KEYS
        )
        try:
            waypoints.append(Waypoint(x, y, theta))
        except InvalidMessage as exc:
            raise ConfigError(f"{where}: {exc}") from None
    return tuple(waypoints)


@app.command()
@guard
@zenoh_options
def route(
    file: Annotated[
        Path, typer.Argument(help=r"TOML file of \[\[waypoint]] tables (x, y, theta).")
    ],
    json_out: Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Send the leader along a route of waypoints."""
    waypoints = load_route(file)
    try:
        request = GoalRequest(GoalOp.ROUTE, waypoints=waypoints)
    except InvalidMessage as exc:
        raise ConfigError(f"route {file}: {exc}") from None
    send_goal(link, request, json_out)


@app.command()
@guard
@zenoh_options
def target(
    seconds: Annotated[float, typer.Argument(help="Target settling time y_target, s.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Change the target settling time that gain resolution aims for."""
    try:
        request = GoalRequest(GoalOp.TARGET, target_settling_s=seconds)
    except InvalidMessage as exc:
        raise ConfigError(f"invalid target: {exc}") from None
    send_goal(link, request, json_out)
