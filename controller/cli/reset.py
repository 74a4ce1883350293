"""`ftc-controller reset --robot ID`: re-test one robot from NOMINAL with a fresh estimator.

The operator's way back for a robot that is FAILED (or held in a fault mode) when the evidence
that put it there no longer holds: the controller forgets that robot's estimates and watches it
again from nothing, so a fault still there is found again while the robot moves.
"""

from __future__ import annotations

from typing import Annotated

import typer

from controller.cli.goal import send_goal
from ftccli.exits import EXIT_REFUSED, fail
from ftccli.zenoh_flags import zenoh_options
from protocol.errors import InvalidMessage
from protocol.messages import GoalOp, GoalRequest
from protocol.session import ZenohSettings

app = typer.Typer()


@app.command()
@zenoh_options
def reset(
    robot: Annotated[str, typer.Option("--robot", help="The robot to re-test, e.g. F2.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")] = False,
    *,
    link: ZenohSettings,
) -> None:
    """Re-test one robot from NOMINAL: its estimates start again from nothing."""
    try:
        request = GoalRequest(GoalOp.RESET, robot=robot)
    except InvalidMessage as exc:
        raise fail(f"invalid robot: {exc}", EXIT_REFUSED) from None
    send_goal(link, request, json_out)
