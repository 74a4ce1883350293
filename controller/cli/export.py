"""`ftc-controller export RUN.ftcrec --out RUN.mcap`: a recording as an MCAP file that Foxglove
(and, with `--profile ros2`, the ROS 2 tools) open, with the live view's channels."""

from __future__ import annotations

import enum
import time
from pathlib import Path
from typing import Annotated

import typer

from ftccli.exits import EXIT_USAGE, fail
from protocol.errors import ConfigError

app = typer.Typer()


class Profile(enum.StrEnum):
    FOXGLOVE = "foxglove"  # foxglove schemas (protobuf) and JSON: the live view's channels
    ROS2 = "ros2"  # a rosbag2 file: nav_msgs/Odometry, geometry_msgs/Twist, tf2_msgs/TFMessage


@app.command()
def export(
    file: Annotated[Path, typer.Argument(help="A recording made with `run --record FILE`.")],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="The MCAP file (default: FILE.mcap).")
    ] = None,
    faults: Annotated[
        Path | None,
        typer.Option(
            "--faults",
            metavar="FILE",
            help="The plant's faults, as `ftc-plant fault list --json` prints them.",
        ),
    ] = None,
    profile: Annotated[
        Profile, typer.Option("--profile", help="foxglove schemas, or a rosbag2 (ros2) file.")
    ] = Profile.FOXGLOVE,
) -> None:
    """Convert a recording to MCAP: poses, transforms, the scene, status, events, faults."""
    # Imported here: the other commands must not load the view (nor its optional extra).
    from controller.viz.extra import ExtraMissing, require

    target = out if out is not None else file.with_suffix(".mcap")
    try:
        require("export", "mcap_ros2" if profile is Profile.ROS2 else "foxglove")
    except ExtraMissing as exc:
        raise fail(str(exc), EXIT_USAGE) from None
    from controller.service.recorder import RecordingError
    from controller.viz.ticks import DamagedRecording, ExportError, load_faults

    started = time.perf_counter()
    try:
        listing = load_faults(faults) if faults is not None else ()
        if profile is Profile.ROS2:
            from controller.viz.ros2 import export_ros2

            summary = export_ros2(file, target)
        else:
            from controller.viz.export import export as export_foxglove

            summary = export_foxglove(file, target, listing)
    except OSError as exc:
        where = exc.filename or file
        raise fail(f"{where}: {exc.strerror or exc}", EXIT_USAGE) from None
    except (RecordingError, DamagedRecording, ExportError, ConfigError) as exc:
        raise fail(str(exc), EXIT_USAGE) from None
    took = time.perf_counter() - started
    if summary.torn_bytes:
        typer.echo(
            f"warning: {file} ends in a torn record ({summary.torn_bytes} bytes, the run was "
            "killed mid-write): exported the complete ticks before it",
            err=True,
        )
    typer.echo(
        f"exported {summary.ticks} ticks ({summary.frames} with states, {summary.events} events) "
        f"to {target}: {summary.size_bytes / 1e6:.1f} MB in {took:.1f} s"
    )
