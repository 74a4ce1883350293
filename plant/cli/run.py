"""`ftc-plant run`: simulate the robots and serve them over Zenoh.

Reads the scene and the fault schedule and checks every option before opening Zenoh (exit 2
with the reason), prints one start-up line on stderr, runs until SIGINT, SIGTERM or
`--duration`, then closes the session and exits 0. This module does not know physics or the
protocol's messages beyond handing them to the node.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Annotated

import typer

from protocol.cli_options import fail, zenoh_options
from protocol.errors import ConfigError
from protocol.session import (
    Role,
    ZenohSettings,
    build_config,
    closing,
    describe,
    open_session,
)

app = typer.Typer()


@app.command()
@zenoh_options
def run(
    link: ZenohSettings,
    scene: Annotated[
        Path | None,
        typer.Option(metavar="FILE", help="Scene TOML (default: L, F1-F4 at seeded poses)."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random draw.")] = 0,
    rate: Annotated[float, typer.Option(metavar="HZ", help="Control rate.")] = 100.0,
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
    """Run the simulated robots until SIGINT/SIGTERM (or --duration)."""
    # Imported here, not at the top: `ftc-plant fault ...` must start fast (no numpy, pymunk).
    from plant.launch import prepare, warn_weak_joints
    from plant.node import NodeOptions, PlantNode

    try:
        sim, schedule = prepare(
            scene, fault_schedule, seed, rate, physics_dt, cmd_timeout, lockstep_timeout, duration
        )
        conf_line = describe(build_config(link, Role.LISTENER))
    except ConfigError as exc:
        raise fail(str(exc), 2) from None
    warn_weak_joints(sim)
    stopping: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopping.append(signum)  # only note it: the loop sees it within 50 ms

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            session = open_session(link, Role.LISTENER)
        except ConfigError as exc:
            raise fail(str(exc), 1) from None
        with closing(session, "ftc-plant"):
            sys.stderr.write(
                f"ftc-plant: {len(sim.robots)} robots ({', '.join(sim.robots)}), seed {seed}, "
                f"session {sim.session:#018x}, {rate:g} Hz "
                f"{'lockstep' if lockstep else 'real time'}, physics dt {sim.physics_dt_s:g} s, "
                f"cmd timeout {cmd_timeout:g} s, {len(schedule)} scheduled faults, "
                f"fleet {link.fleet}; {conf_line}\n"
            )
            sys.stderr.flush()
            options = NodeOptions(
                lockstep=lockstep, lockstep_timeout_s=lockstep_timeout, duration_s=duration
            )
            node = PlantNode(sim, session, link.keys, options)
            try:
                node.run(lambda: bool(stopping))
            finally:
                node.close()
            status = node.status()
            sys.stderr.write(
                f"ftc-plant: stopped at tick {status.tick} (t={status.t:.3f} s), "
                f"late steps {status.late_steps}, lockstep timeouts {status.lockstep_timeouts}, "
                f"rejected {sum(r.count for r in status.rejected)}\n"
            )
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
