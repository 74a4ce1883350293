"""`ftc-controller goal X Y [THETA]` and `ftc-controller route FILE`: move the leader."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from controller.cli._output import as_json, describe_goal_reply
from protocol.cli_options import EXIT_FAILED, EXIT_REFUSED, ask_or_exit, fail, zenoh_options
from protocol.errors import ConfigError, InvalidMessage
from protocol.messages import GoalOp, GoalReply, GoalRequest, Waypoint
from protocol.session import ZenohSettings
from protocol.tomlfile import read_toml

app = typer.Typer()
# Negative coordinates must not be mistaken for options: `goal -2 1.5` is a goal.
_NUMBERS = {"ignore_unknown_options": True}


def send_goal(link: ZenohSettings, request: GoalRequest, json_out: bool) -> None:
    reply = ask_or_exit(link, link.keys.controller_goal, request, GoalReply, "controller")
    typer.echo(as_json(reply) if json_out else describe_goal_reply(reply))
    if not reply.ok:
        raise typer.Exit(EXIT_REFUSED)


@app.command(context_settings=_NUMBERS)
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
        raise fail(f"invalid goal: {exc}", EXIT_REFUSED) from None
    send_goal(link, request, json_out)


def load_route(path: Path) -> tuple[Waypoint, ...]:
    """Waypoints from a TOML file of `[[waypoint]]` tables with x, y and optional theta."""
    try:
        data = read_toml(path, "route")
    except ConfigError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    entries = data.get("waypoint")
    if not isinstance(entries, list) or not entries:
        raise fail(f"{path}: expected one or more [[waypoint]] tables", EXIT_FAILED)
    waypoints = []
    for i, entry in enumerate(entries):
        unknown = set(entry) - {"x", "y", "theta"}
        if unknown:
            raise fail(f"{path}: waypoint {i + 1}: unknown keys {sorted(unknown)}", EXIT_FAILED)
        try:
            waypoints.append(
                Waypoint(float(entry["x"]), float(entry["y"]), float(entry.get("theta", 0.0)))
            )
        except KeyError as exc:
            raise fail(f"{path}: waypoint {i + 1}: missing {exc}", EXIT_FAILED) from None
        except (TypeError, ValueError) as exc:
            raise fail(f"{path}: waypoint {i + 1}: {exc}", EXIT_FAILED) from None
    return tuple(waypoints)


@app.command()
@zenoh_options
def route(
    file: Annotated[Path, typer.Argument(help="TOML file of [[waypoint]] tables (x, y, theta).")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Send the leader along a route of waypoints."""
    waypoints = load_route(file)
    try:
        request = GoalRequest(GoalOp.ROUTE, waypoints=waypoints)
    except InvalidMessage as exc:
        raise fail(f"{file}: invalid route: {exc}", EXIT_REFUSED) from None
    send_goal(link, request, json_out)


@app.command()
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
        raise fail(f"invalid target: {exc}", EXIT_REFUSED) from None
    send_goal(link, request, json_out)
