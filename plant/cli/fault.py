"""`ftc-plant fault set|clear|list`: talk to a running plant's fault queryable.

Exit codes (`ftccli.exits`): 0 done; 2 refused (by the plant, with its reason, or by the same
checks run here before sending: gamma out of [0, 1], an unknown kind, a field the kind does not
take, a timeout that is not a number of seconds in [0.1, 3600]) or a bad Zenoh configuration;
3 no plant answered within the timeout (2 s); 1 anything else (a garbled reply).
This module does not know how the plant carries a request out.
"""

# No `from __future__ import annotations` here: typer reads the options from the evaluated
# `Annotated[...]` hints of the signature that `zenoh_options` rebuilds.

import json
from dataclasses import fields
from typing import Annotated

import typer

from ftccli.ask import ask_peer
from ftccli.exits import PeerRefused, guard
from ftccli.numbers import bounded
from ftccli.zenoh_flags import zenoh_options
from protocol import to_wire
from protocol.errors import ConfigError, InvalidMessage
from protocol.messages import (
    ActiveFault,
    FaultKind,
    FaultOp,
    FaultReply,
    FaultRequest,
    FaultSpec,
    LossAxis,
    WheelSide,
)
from protocol.session import ZenohSettings

app = typer.Typer(no_args_is_help=True)

DEFAULT_TIMEOUT_S = 2.0
MAX_TIMEOUT_S = 3600.0

_KINDS = ", ".join(k.value for k in FaultKind)
_DEFAULTS = FaultSpec(robot="x", kind=FaultKind.STUCK)
_SHOWN = [f.name for f in fields(FaultSpec) if f.name not in ("robot", "kind")]

Json = Annotated[bool, typer.Option("--json", help="Print the plant's reply as JSON.")]
Timeout = Annotated[
    float, typer.Option("--timeout", metavar="S", help="How long to wait for the plant (s).")
]


def describe(fault: ActiveFault) -> str:
    """One line for a fault: id, kind, robot, the parameters it sets, and when it acts."""
    spec = fault.spec
    params = " ".join(
        f"{name}={getattr(spec, name)}"
        for name in _SHOWN
        if getattr(spec, name) != getattr(_DEFAULTS, name)
        and name not in ("at_s", "after_s", "duration_s")
    )
    until = "until cleared" if fault.end_t is None else f"until t={fault.end_t:.3f} s"
    return (
        f"fault {fault.id}: {spec.kind.value} on {spec.robot}"
        f"{' (' + params + ')' if params else ''}, from t={fault.start_t:.3f} s {until}"
    )


def _send(link: ZenohSettings, request: FaultRequest, timeout_s: float) -> FaultReply:
    bounded("--timeout", timeout_s, 0.1, MAX_TIMEOUT_S)
    reply = ask_peer(link, link.keys.plant_fault, request, FaultReply, "plant", timeout_s)
    if not reply.ok:
        raise PeerRefused(f"refused: {reply.reason}")
    return reply


def _print_json(reply: FaultReply) -> None:
    typer.echo(json.dumps(to_wire(reply)))


@app.command("set")
@guard
@zenoh_options
def set_(
    link: ZenohSettings,
    robot: Annotated[str, typer.Option("--robot", help="The faulty robot.")],
    kind: Annotated[str, typer.Option("--kind", help=f"The fault model: {_KINDS}.")],
    gamma: Annotated[
        float, typer.Option(help="Loss in (0, 1]: loe, wheel, intermittent; ramp's final loss.")
    ] = 0.0,
    at: Annotated[
        float | None, typer.Option("--at", metavar="T", help="Start at plant time T (s).")
    ] = None,
    after: Annotated[
        float | None, typer.Option("--after", metavar="S", help="Start S seconds from now.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option(metavar="S", help="Remove it after S seconds.")
    ] = None,
    side: Annotated[str | None, typer.Option(help="wheel: left or right.")] = None,
    axis: Annotated[
        str,
        typer.Option(
            help="loe, ramp, intermittent: the loss acts on v (translation), w (rotation) or both."
        ),
    ] = LossAxis.V.value,
    ramp_s: Annotated[float, typer.Option(help="ramp: seconds to reach gamma.")] = 0.0,
    period_s: Annotated[float, typer.Option(help="intermittent: period, s.")] = 0.0,
    duty: Annotated[float, typer.Option(help="intermittent: on fraction, (0, 1).")] = 0.0,
    sigma_pos_m: Annotated[float, typer.Option(help="noise: std dev of x and y, m.")] = 0.0,
    sigma_theta_rad: Annotated[float, typer.Option(help="noise: std dev of theta.")] = 0.0,
    bias_x_m: Annotated[float, typer.Option(help="bias: offset of x, m.")] = 0.0,
    bias_y_m: Annotated[float, typer.Option(help="bias: offset of y, m.")] = 0.0,
    bias_theta_rad: Annotated[float, typer.Option(help="bias: offset of theta, rad.")] = 0.0,
    probability: Annotated[float, typer.Option(help="drop: chance a state is not sent.")] = 0.0,
    json_out: Json = False,
    timeout: Timeout = DEFAULT_TIMEOUT_S,
) -> None:
    """Inject a fault into one robot of the running plant."""
    try:
        fault_kind = FaultKind(kind)
    except ValueError:
        raise ConfigError(f"refused: unknown fault kind {kind!r} (known: {_KINDS})") from None
    wheel = None
    if side is not None:
        try:
            wheel = WheelSide(side)
        except ValueError:
            raise ConfigError(f"refused: side must be left or right, got {side!r}") from None
    try:
        loss_axis = LossAxis(axis)
    except ValueError:
        raise ConfigError(f"refused: axis must be v, w or both, got {axis!r}") from None
    try:
        spec = FaultSpec(
            robot=robot,
            kind=fault_kind,
            gamma=gamma,
            side=wheel,
            ramp_s=ramp_s,
            period_s=period_s,
            duty=duty,
            sigma_pos_m=sigma_pos_m,
            sigma_theta_rad=sigma_theta_rad,
            bias_x_m=bias_x_m,
            bias_y_m=bias_y_m,
            bias_theta_rad=bias_theta_rad,
            probability=probability,
            at_s=at,
            after_s=after,
            duration_s=duration,
            axis=loss_axis,
        )
    except InvalidMessage as exc:
        raise ConfigError(f"refused: {exc}") from None
    reply = _send(link, FaultRequest(FaultOp.SET, spec=spec), timeout)
    if json_out:
        _print_json(reply)
    elif reply.fault is not None:
        typer.echo(f"{describe(reply.fault)} (plant time now {reply.t:.3f} s)")


@app.command("clear")
@guard
@zenoh_options
def clear(
    link: ZenohSettings,
    robot: Annotated[str | None, typer.Option(help="Only this robot's faults.")] = None,
    fault_id: Annotated[int | None, typer.Option("--id", help="Only this fault.", min=1)] = None,
    json_out: Json = False,
    timeout: Timeout = DEFAULT_TIMEOUT_S,
) -> None:
    """Clear one fault, the faults of one robot, or all."""
    try:
        request = FaultRequest(FaultOp.CLEAR, robot=robot, fault_id=fault_id)
    except InvalidMessage as exc:
        raise ConfigError(f"refused: {exc}") from None
    reply = _send(link, request, timeout)
    if json_out:
        _print_json(reply)
        return
    if not reply.faults:
        typer.echo("no fault to clear")
    for fault in reply.faults:
        typer.echo(f"cleared {describe(fault)}")


@app.command("list")
@guard
@zenoh_options
def list_(
    link: ZenohSettings, json_out: Json = False, timeout: Timeout = DEFAULT_TIMEOUT_S
) -> None:
    """List the faults the plant holds (scheduled or in effect)."""
    reply = _send(link, FaultRequest(FaultOp.LIST), timeout)
    if json_out:
        _print_json(reply)
        return
    if not reply.faults:
        typer.echo(f"no faults held (plant time {reply.t:.3f} s)")
    for fault in reply.faults:
        typer.echo(describe(fault))
