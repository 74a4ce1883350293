"""`ftc-plant run`: simulate the robots and serve them over Zenoh.

The shape of every `run` (`ftccli.run`): the scene, the fault schedule and every option are
checked before Zenoh opens (exit 2 with the reason); one start-up line; the loop runs until
SIGINT, SIGTERM, SIGHUP or `--duration`; then the last status is published, the node's
declarations go (its liveliness token first), the session closes, and the program exits 0.
This module does not know physics or the protocol's messages beyond handing them to the node.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Annotated

import typer
import zenoh

import plant
from ftccli.exits import guard
from ftccli.run import configure_logging, serve
from ftccli.zenoh_flags import zenoh_options
from protocol.session import Role, ZenohSettings, build_config, describe

app = typer.Typer()
log = logging.getLogger("ftc-plant")


@app.command()
@guard
@zenoh_options
def run(
    link: ZenohSettings,
    scene: Annotated[
        Path | None,
        typer.Option(metavar="FILE", help="Scene TOML (default: L, F1-F4 at seeded poses)."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random draw.")] = 0,
    rate: Annotated[float, typer.Option(metavar="HZ", help="Control rate (1 to 1000).")] = 100.0,
    physics_dt: Annotated[
        float, typer.Option(metavar="S", help="Physics step; must divide the control period.")
    ] = 0.001,
    lockstep: Annotated[
        bool, typer.Option(help="Step on the controller's commands, not on the wall clock.")
    ] = False,
    lockstep_timeout: Annotated[
        float, typer.Option(metavar="S", help="Lockstep: step anyway after this long (counted).")
    ] = 1.0,
    cmd_timeout: Annotated[
        float, typer.Option(metavar="S", help="Brake a robot with no command for this long.")
    ] = 0.2,
    duration: Annotated[
        float | None, typer.Option(metavar="S", help="Stop after this much plant time.")
    ] = None,
    fault_schedule: Annotated[
        Path | None, typer.Option(metavar="FILE", help="TOML list of timed faults to apply.")
    ] = None,
) -> None:
    """Run the simulated robots until SIGINT/SIGTERM/SIGHUP (or --duration)."""
    # Imported here, not at the top: `ftc-plant fault ...` must start fast (no numpy, pymunk).
    from plant.launch import PlantOptions, prepare, warn_weak_joints
    from plant.node import NodeOptions, PlantNode

    configure_logging()
    sim, schedule = prepare(
        PlantOptions(
            scene_file=scene,
            schedule_file=fault_schedule,
            seed=seed,
            rate_hz=rate,
            physics_dt_s=physics_dt,
            cmd_timeout_s=cmd_timeout,
            lockstep_timeout_s=lockstep_timeout,
            duration_s=duration,
        )
    )
    conf_line = describe(build_config(link, Role.LISTENER))
    warn_weak_joints(sim)

    def body(session: zenoh.Session, stop: threading.Event) -> None:
        log.info(
            "%d robots (%s), seed %d, session %#018x, %g Hz %s, physics dt %g s, cmd timeout "
            "%g s, %d scheduled faults, fleet %s; %s; plant: %s",
            len(sim.robots),
            ", ".join(sim.robots),
            seed,
            sim.session,
            rate,
            "lockstep" if lockstep else "real time",
            sim.physics_dt_s,
            cmd_timeout,
            len(schedule),
            link.fleet,
            conf_line,
            plant.BUILD.label,
        )
        options = NodeOptions(
            lockstep=lockstep, lockstep_timeout_s=lockstep_timeout, duration_s=duration
        )
        node = PlantNode(sim, session, link.keys, options)
        try:
            node.run(stop.is_set)
        finally:
            node.close()
        status = node.status()
        log.info(
            "stopped at tick %d (t=%.3f s), late steps %d, lockstep timeouts %d, rejected %d",
            status.tick,
            status.t,
            status.late_steps,
            status.lockstep_timeouts,
            sum(r.count for r in status.rejected),
        )

    reason = serve("ftc-plant", link, Role.LISTENER, body)
    log.info("session closed (stopped by %s)", reason)
