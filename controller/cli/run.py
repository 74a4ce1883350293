"""`ftc-controller run`: the fixed-rate controller process.

The shape of every `run` (`ftccli.run`): every option, file and path is checked before the
session opens (exit 2 with the reason); then the fleet is claimed (one controller per fleet:
another one running makes this one refuse with exit 2, unless `--takeover`); the loop runs until
SIGINT, SIGTERM, SIGHUP, `--duration` or a takeover by another controller; then every robot is
commanded to zero, the recording is flushed and closed, the session closes, and the program
exits 0.
"""

from __future__ import annotations

import logging
import secrets
import threading
from pathlib import Path
from typing import Annotated

import typer
import zenoh

import controller
from controller.cli._options import LawOption, TableOption
from controller.cli.goal import load_route
from controller.core.config import Law
from ftccli.exits import guard
from ftccli.numbers import bounded, optional_bounded
from ftccli.run import configure_logging, serve
from ftccli.zenoh_flags import zenoh_options
from protocol.messages import GoalOp, GoalRequest, Strategy
from protocol.session import Role, ZenohSettings, build_config, describe

app = typer.Typer()
log = logging.getLogger("ftc-controller")
MAX_DURATION_S = 1.0e9  # plant time's own bound (docs/PROTOCOL.md)


@app.command()
@guard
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
    law: LawOption = Law.TRACKING,
    table: TableOption = None,
    core_config: Annotated[
        Path | None,
        typer.Option(
            "--core-config",
            metavar="FILE",
            help="TOML of core settings over the defaults, e.g. a real robot's [limits].",
        ),
    ] = None,
    route: Annotated[
        Path | None,
        typer.Option(
            "--route",
            metavar="FILE",
            help="Start on this route (TOML [[waypoint]] tables, as `ftc-controller route`).",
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
        Path | None,
        typer.Option("--record", help="Record every tick to this file (replaced at start)."),
    ] = None,
    record_max_mb: Annotated[
        float,
        typer.Option(
            "--record-max-mb", help="Stop recording (not the run) when the file reaches this."
        ),
    ] = 1024.0,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Stop after this many seconds.")
    ] = None,
    takeover: Annotated[
        bool,
        typer.Option(
            "--takeover", help="Make a controller already running on the fleet stand down."
        ),
    ] = False,
    cpu: Annotated[int | None, typer.Option("--cpu", help="Pin the process to this CPU.")] = None,
    rt_priority: Annotated[
        int | None, typer.Option("--rt-priority", help="SCHED_FIFO priority (1-99).")
    ] = None,
    *,
    link: ZenohSettings,
) -> None:
    """Run the formation controller until SIGINT/SIGTERM/SIGHUP (or --duration)."""
    # Imported here, not at the top: the other commands must start fast (no numpy).
    from controller.service.node import ControllerNode, ServiceOptions
    from controller.service.realtime import (
        RealtimeError,
        check_cpu,
        check_priority,
        pin_cpu,
        set_fifo_priority,
    )
    from controller.service.recorder import Recorder, check_path
    from controller.service.setup import (
        RATE_MAX_HZ,
        RATE_MIN_HZ,
        load_core_config,
        make_setup,
        parse_waypoint,
    )
    from controller.service.takeover import claim_fleet

    configure_logging()
    bounded("--rate", rate, RATE_MIN_HZ, RATE_MAX_HZ)
    optional_bounded("--duration", duration, 0.0, MAX_DURATION_S, open_lo=True)
    max_bytes = round(bounded("--record-max-mb", record_max_mb, 0.0, 1.0e6, open_lo=True) * 2**20)
    if cpu is not None:
        check_cpu(cpu)
    if rt_priority is not None:
        check_priority(rt_priority)
    if record is not None:
        check_path(record)
    session_id = secrets.randbits(64)
    setup = make_setup(
        initial_goal=parse_waypoint(goal) if goal is not None else None,
        session=session_id,
        rate_hz=rate,
        formation_file=formation,
        table_file=table,
        strategy=strategy,
        law=law,
        target_settling_s=target_settling,
        base=load_core_config(core_config) if core_config is not None else None,
    )
    conf_line = describe(build_config(link, Role.CONNECTOR))
    for apply, value in ((pin_cpu, cpu), (set_fifo_priority, rt_priority)):
        if value is not None:
            try:
                apply(value)
            except RealtimeError as exc:  # not permitted here: run anyway, and say so
                log.warning("%s", exc)
    initial: tuple[GoalRequest, ...] = ()
    if route is not None:
        initial = (GoalRequest(GoalOp.ROUTE, waypoints=load_route(route)),)
    options = ServiceOptions(
        rate_hz=rate, lockstep=lockstep, duration_s=duration, initial_requests=initial
    )

    def body(session: zenoh.Session, stop: threading.Event) -> None:
        predecessor = claim_fleet(session, link.keys, session_id, takeover)
        recorder = Recorder(record, setup.to_plain(), max_bytes) if record else None
        try:
            node = ControllerNode(
                session, link.keys, setup.build(), session_id, options, sink=recorder
            )
            log.info(
                "session %016x, %d robots %s, %g Hz%s%s; %s; core: %s",
                session_id,
                len(setup.formation.robots),
                ",".join(setup.formation.robots),
                rate,
                " lockstep" if lockstep else "",
                f", took over from {predecessor:016x}" if predecessor is not None else "",
                conf_line,
                controller.CORE.label,
            )
            summary = node.run(stop)
            log.info(
                "stopped after %d ticks, %d overruns, %d messages rejected; every robot "
                "commanded to zero",
                summary.ticks,
                summary.overruns,
                summary.rejected,
            )
            if summary.successor is not None:
                log.info("stood down for controller %016x", summary.successor)
        finally:
            if recorder is not None:
                recorder.close()
                log.info("recording %s closed (%d bytes)", record, recorder.written)

    reason = serve("ftc-controller", link, Role.CONNECTOR, body)
    log.info("session closed (stopped by %s)", reason)
