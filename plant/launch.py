"""Building the simulator for `ftc-plant run` from its options, before any Zenoh exists.

Every option, the scene and the fault schedule are checked here (ConfigError with the reason);
the CLI module imports this lazily, so that `ftc-plant fault ...` starts without numpy or pymunk.
This module knows nothing of Zenoh or the command line's parsing.
"""

from __future__ import annotations

import logging
import math
import secrets
from dataclasses import dataclass
from pathlib import Path

from plant.faults import MAX_FAULTS
from plant.scene import Scene, default_scene, load_scene
from plant.schedule import check_schedule, load_fault_schedule
from plant.sim import Simulator
from plant.world import joint_demand
from protocol.errors import ConfigError
from protocol.messages import FaultSpec

log = logging.getLogger("ftc-plant")

RATE_MIN_HZ = 1.0
RATE_MAX_HZ = 1000.0
MAX_SUBSTEPS = 1000  # physics steps per control period: beyond, the plant cannot keep time
MAX_CMD_TIMEOUT_S = 10.0  # the robots' safety stop: a longer one is no stop at all
MIN_CMD_TIMEOUT_PERIODS = 2  # a shorter one brakes between every two commands
MAX_LOCKSTEP_TIMEOUT_S = 3600.0
MAX_DURATION_S = 1.0e9  # plant time's own bound (docs/PROTOCOL.md)


@dataclass(frozen=True, slots=True, kw_only=True)
class PlantOptions:
    """What `ftc-plant run` was asked for; `prepare` checks every value."""

    scene_file: Path | None = None
    schedule_file: Path | None = None
    seed: int = 0
    rate_hz: float = 100.0
    physics_dt_s: float = 0.001
    cmd_timeout_s: float = 0.2
    lockstep_timeout_s: float = 1.0
    duration_s: float | None = None


def _within(name: str, value: float, lo: float, hi: float, unit: str) -> None:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{name} must be a number in [{lo:g}, {hi:g}] {unit}, got {value!r}")


def _positive(name: str, value: float, hi: float, unit: str) -> None:
    if not (math.isfinite(value) and 0.0 < value <= hi):
        raise ConfigError(f"{name} must be a number in (0, {hi:g}] {unit}, got {value!r}")


def check_options(opts: PlantOptions) -> None:
    """Raise ConfigError naming the first option outside its documented bounds."""
    _within("--rate", opts.rate_hz, RATE_MIN_HZ, RATE_MAX_HZ, "Hz")
    period = 1.0 / opts.rate_hz
    _positive("--physics-dt", opts.physics_dt_s, period / 2, "s (two steps per period at least)")
    if period / opts.physics_dt_s > MAX_SUBSTEPS + 1e-6:
        raise ConfigError(
            f"--physics-dt {opts.physics_dt_s:g} s makes {period / opts.physics_dt_s:.0f} "
            f"physics steps per control period, at most {MAX_SUBSTEPS}"
        )
    _within(
        "--cmd-timeout",
        opts.cmd_timeout_s,
        MIN_CMD_TIMEOUT_PERIODS * period,
        MAX_CMD_TIMEOUT_S,
        "s (two control periods at least; it is the robots' safety stop)",
    )
    _positive("--lockstep-timeout", opts.lockstep_timeout_s, MAX_LOCKSTEP_TIMEOUT_S, "s")
    if opts.duration_s is not None:
        _positive("--duration", opts.duration_s, MAX_DURATION_S, "s")


def warn_weak_joints(sim: Simulator) -> None:
    for spec in sim.scene.robots:
        demand = joint_demand(spec, sim.world.substeps)
        if spec.traction_force_n < demand.force_n or spec.traction_torque_nm < demand.torque_nm:
            log.warning(
                "robot %r: traction limits below %.0f N / %.0f N m: it will lag its commands "
                "when accelerating hard (see docs/PLANT.md)",
                spec.id,
                demand.force_n,
                demand.torque_nm,
            )


def prepare(opts: PlantOptions) -> tuple[Simulator, tuple[FaultSpec, ...]]:
    """The simulator and its fault schedule. Raises ConfigError for a bad option or file."""
    check_options(opts)
    scene: Scene = default_scene() if opts.scene_file is None else load_scene(opts.scene_file)
    schedule: tuple[FaultSpec, ...] = ()
    if opts.schedule_file is not None:
        where = f"--fault-schedule {opts.schedule_file}"
        schedule = load_fault_schedule(opts.schedule_file)
        if len(schedule) > MAX_FAULTS:
            raise ConfigError(
                f"{where}: {len(schedule)} faults, the plant holds at most {MAX_FAULTS}"
            )
        try:
            check_schedule(schedule, scene.ids)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    sim = Simulator(
        scene,
        seed=opts.seed,
        # Not from the seed: two incarnations with the same seed must still tell apart.
        session=secrets.randbits(64),
        control_period_s=1.0 / opts.rate_hz,
        physics_dt_s=opts.physics_dt_s,
        cmd_timeout_s=opts.cmd_timeout_s,
    )
    for spec in schedule:
        sim.faults.set(spec, 0.0)
    return sim, schedule
