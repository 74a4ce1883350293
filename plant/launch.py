"""Building the simulator for `ftc-plant run` from its options, before any Zenoh exists.

Every option, the scene and the fault schedule are checked here (ConfigError with the reason);
the CLI module imports this lazily, so that `ftc-plant fault ...` starts without numpy or pymunk.
This module knows nothing of Zenoh or the command line's parsing.
"""

from __future__ import annotations

import math
import secrets
import sys
from pathlib import Path

from plant.scene import Scene, default_scene, load_scene
from plant.schedule import check_schedule, load_fault_schedule
from plant.sim import Simulator
from plant.world import joint_demand
from protocol.errors import ConfigError
from protocol.messages import FaultSpec


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"{name} must be a number > 0, got {value!r}")


def warn_weak_joints(sim: Simulator) -> None:
    for spec in sim.scene.robots:
        demand = joint_demand(spec, sim.world.substeps)
        if spec.traction_force_n < demand.force_n or spec.traction_torque_nm < demand.torque_nm:
            sys.stderr.write(
                f"ftc-plant: warning: robot {spec.id!r}: traction limits below "
                f"{demand.force_n:.0f} N / {demand.torque_nm:.0f} N m: it will lag its commands "
                "when accelerating hard (see docs/PLANT.md)\n"
            )


def prepare(
    scene_file: Path | None,
    schedule_file: Path | None,
    seed: int,
    rate_hz: float,
    physics_dt_s: float,
    cmd_timeout_s: float,
    lockstep_timeout_s: float,
    duration_s: float | None,
) -> tuple[Simulator, tuple[FaultSpec, ...]]:
    _positive("--rate", rate_hz)
    _positive("--lockstep-timeout", lockstep_timeout_s)
    if duration_s is not None:
        _positive("--duration", duration_s)
    scene: Scene = default_scene() if scene_file is None else load_scene(scene_file)
    schedule: tuple[FaultSpec, ...] = ()
    if schedule_file is not None:
        schedule = load_fault_schedule(schedule_file)
        try:
            check_schedule(schedule, scene.ids)
        except ConfigError as exc:
            raise ConfigError(f"--fault-schedule {schedule_file}: {exc}") from None
    sim = Simulator(
        scene,
        seed=seed,
        # Not from the seed: two incarnations with the same seed must still tell apart.
        session=secrets.randbits(64),
        control_period_s=1.0 / rate_hz,
        physics_dt_s=physics_dt_s,
        cmd_timeout_s=cmd_timeout_s,
    )
    for spec in schedule:
        sim.faults.set(spec, 0.0)
    return sim, schedule
