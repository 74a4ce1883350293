"""`ftc-controller view`: the fleet live in Foxglove, over the Foxglove WebSocket protocol."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Annotated

import typer

from ftccli.exits import EXIT_REFUSED, EXIT_USAGE, fail
from ftccli.run import StopSignals
from ftccli.zenoh_flags import zenoh_options
from protocol.errors import ConfigError
from protocol.session import Role, ZenohSettings, build_config, closing, describe, open_session

app = typer.Typer()
log = logging.getLogger("ftc-controller.view")


@app.command()
@zenoh_options
def view(
    port: Annotated[
        int, typer.Option("--port", help="WebSocket port for Foxglove (0: any free port).")
    ] = 8765,
    host: Annotated[
        str,
        typer.Option("--host", help="Address to serve on (0.0.0.0: let other machines in)."),
    ] = "127.0.0.1",
    rate: Annotated[float, typer.Option("--rate", help="Frames per second (1 to 100).")] = 25.0,
    formation: Annotated[
        Path | None,
        typer.Option("--formation", help="The controller's formation TOML (default: the paper's)."),
    ] = None,
    *,
    link: ZenohSettings,
) -> None:
    """Serve the fleet's poses, scene, status, events and faults to Foxglove until Ctrl-C."""
    # Imported here: the other commands must not load the view (nor its optional extra).
    from controller.viz.extra import ExtraMissing, require

    if not 1.0 <= rate <= 100.0:
        raise fail(f"--rate must be in [1, 100] frames/s, got {rate:g}", EXIT_REFUSED)
    if not 0 <= port <= 65535:
        raise fail(f"--port must be in [0, 65535], got {port}", EXIT_REFUSED)
    try:
        require("view")
    except ExtraMissing as exc:
        raise fail(str(exc), EXIT_USAGE) from None
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")

    import foxglove

    from controller.core.formation import default_formation
    from controller.files import load_formation
    from controller.viz.channels import FleetChannels
    from controller.viz.documents import StatusDocuments
    from controller.viz.observer import Observer, ObserverStats

    try:
        shape = load_formation(formation) if formation else default_formation()
        conf_line = describe(build_config(link, Role.CONNECTOR))
    except ConfigError as exc:
        raise fail(str(exc), EXIT_USAGE) from None
    context = foxglove.Context()
    channels = FleetChannels(context, shape.robots, truths=True)
    try:
        server = foxglove.start_server(
            name=f"ftc fleet {link.fleet}", host=host, port=port, context=context
        )
    except RuntimeError as exc:
        reason = str(exc).split(": ", 1)[-1]
        raise fail(
            f"cannot serve Foxglove on {host}:{port}: {reason} "
            "(another `ftc-controller view`? choose another --port)",
            EXIT_USAGE,
        ) from None

    def report(stats: ObserverStats) -> None:
        log.info(
            "%d frames, %d states, %d statuses, %d events, %d rejected; frame work p50 %.0f µs,"
            " max %.0f µs, %d late",
            stats.frames,
            stats.states,
            stats.statuses,
            stats.events,
            stats.rejected,
            stats.frame_work_p50_us,
            stats.frame_work_max_us,
            stats.late_frames,
        )

    # SIGINT, SIGTERM and SIGHUP stop it as they stop `run` (ftccli.run.StopSignals).
    with StopSignals() as signals:
        try:
            with closing(open_session(link, Role.CONNECTOR), "ftc-controller view") as session:
                observer = Observer(
                    session,
                    link.keys,
                    shape,
                    channels,
                    StatusDocuments(),
                    rate,
                )
                log.info(
                    "serving fleet %r on ws://%s:%d for Foxglove (Open connection -> Foxglove "
                    "WebSocket); %s",
                    link.fleet,
                    host,
                    server.port,
                    conf_line,
                )
                observer.run(signals.stop, report)
                report(observer.stats())
        except ConfigError as exc:
            raise fail(str(exc), EXIT_USAGE) from None
        finally:
            server.stop()
            channels.close()
