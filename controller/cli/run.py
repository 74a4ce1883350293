"""`ftc-controller run`: the fixed-rate controller process."""

from __future__ import annotations

import logging
import secrets
import signal
import sys
import threading
from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from protocol.cli_options import EXIT_FAILED, EXIT_REFUSED, fail, zenoh_options
from protocol.errors import ConfigError
from protocol.messages import Strategy
from protocol.session import (
    Role,
    ZenohSettings,
    build_config,
    closing,
    describe,
    open_session,
)

app = typer.Typer()
log = logging.getLogger("ftc-controller")


@app.command()
@zenoh_options
def run(
    formation: Annotated[
        Path | None, typer.Option("--formation", help="Formation TOML (default: the paper's).")
    ] = None,
    rate: Annotated[float, typer.Option("--rate", help="Control rate, Hz (1 to 1000).")] = 100.0,
    target_settling: Annotated[
        float | None,
        typer.Option("--target-settling", help="Target settling time y_target, s."),
    ] = None,
    strategy: Annotated[
        Strategy, typer.Option("--strategy", help="Compensation strategy.")
    ] = Strategy.TABLE,
    table: Annotated[
        Path | None, typer.Option("--table", help="Coefficient table TOML (default: Table 4).")
    ] = None,
    core_config: Annotated[
        Path | None,
        typer.Option(
            "--core-config",
            metavar="FILE",
            help="TOML of core settings over the defaults, e.g. a real robot's [limits].",
        ),
    ] = None,
    goal: Annotated[
        str | None,
        typer.Option(
            "--goal",
            metavar="X,Y[,THETA]",
            help="The leader's goal from the first tick (m, m, rad); default: hold still.",
        ),
    ] = None,
    lockstep: Annotated[
        bool, typer.Option("--lockstep", help="Tick on the plant's states, not the wall clock.")
    ] = False,
    record: Annotated[
        Path | None, typer.Option("--record", help="Record every tick to this file.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this many seconds.")
    ] = None,
    cpu: Annotated[int | None, typer.Option("--cpu", help="Pin the process to this CPU.")] = None,
    rt_priority: Annotated[
        int | None, typer.Option("--rt-priority", help="SCHED_FIFO priority (1-99).")
    ] = None,
    *,
    link: ZenohSettings,
) -> None:
    """Run the formation controller until SIGINT/SIGTERM (or --duration)."""
    # Imported here, not at the top: the other commands must start fast (no numpy).
    from controller.service.node import ControllerNode, ServiceOptions
    from controller.service.realtime import RealtimeError, pin_cpu, set_fifo_priority
    from controller.service.recorder import Recorder
    from controller.service.setup import load_core_config, make_setup, parse_waypoint

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if not 1.0 <= rate <= 1000.0:
        raise fail(f"--rate must be in [1, 1000] Hz, got {rate:g}", EXIT_REFUSED)
    if duration is not None and duration <= 0:
        raise fail(f"--duration must be > 0 s, got {duration:g}", EXIT_REFUSED)
    session_id = secrets.randbits(64)
    try:
        setup = make_setup(
            initial_goal=parse_waypoint(goal) if goal is not None else None,
            session=session_id,
            rate_hz=rate,
            formation_file=formation,
            table_file=table,
            strategy=strategy,
            target_settling_s=target_settling,
            base=load_core_config(core_config) if core_config is not None else None,
        )
        conf_line = describe(build_config(link, Role.CONNECTOR))
    except ConfigError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    for setting in ((pin_cpu, cpu), (set_fifo_priority, rt_priority)):
        apply, value = setting
        if value is not None:
            try:
                apply(value)
            except RealtimeError as exc:
                log.warning("%s", exc)
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    options = ServiceOptions(rate_hz=rate, lockstep=lockstep, duration_s=duration)
    recorder = Recorder(record, setup.to_plain()) if record else None
    try:
        with closing(open_session(link, Role.CONNECTOR), "ftc-controller") as session:
            node = ControllerNode(
                session, link.keys, setup.build(), session_id, options, sink=recorder
            )
            log.info(
                "session %016x, %d robots %s, %g Hz%s; %s",
                session_id,
                len(setup.formation.robots),
                ",".join(setup.formation.robots),
                rate,
                " lockstep" if lockstep else "",
                conf_line,
            )
            summary = node.run(stop)
            log.info(
                "stopped after %d ticks, %d overruns, %d messages rejected",
                summary.ticks,
                summary.overruns,
                summary.rejected,
            )
    except ConfigError as exc:
        raise fail(str(exc), EXIT_FAILED) from None
    finally:
        if recorder is not None:
            recorder.close()
    sys.stdout.flush()
