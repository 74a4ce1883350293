"""How fast the plant simulates, in lockstep with a stand-in controller. Prints JSON.

    .venv/bin/python -m bench.plant_rtf                  # in-process, 5 and 50 robots
    .venv/bin/python -m bench.plant_rtf --wire           # also over Zenoh, plant in a subprocess
    .venv/bin/python -m bench.plant_rtf --robots 5 --seconds 20 --physics-dt 0.0005

In-process: the stand-in controller reads `Simulator.states()`, computes a proportional
go-to-goal command per robot (goals on a circle, so robots cross and collide; from
plant.world.BATCH_MIN_ROBOTS robots on, for all of them at once on arrays: `Laws`), hands each
to `Simulator.command` and calls `step()`: lockstep with no transport. With `--wire`, the same
controller runs here against `ftc-plant run --lockstep` in another process, over loopback Zenoh
(states in, commands out). Reported per run: simulated seconds, wall seconds, real-time factor
(simulated / wall), physics steps per second (space steps, each advancing every robot) and
control steps per second. Wall time is the best of `--repeat` runs: the machine is shared.

The anchor, measured in the same run: pymunk's own `space.step` on the same world (the bodies
and joints the run ended with), as many steps as the run made, nothing else; `vs_pymunk` is
the run's wall time over the anchor's (1.0 would mean the plant's Python costs nothing). The
stand-in controller builds its commands with `protocol.build.constructor(Command)` and
`(Twist)` (the same validated messages, without the frozen __init__), so that its own cost
weighs less on the plant's.

In-process, the loop is timed twice: as a whole (`wall_s`, `real_time_factor`: the plant and
the stand-in controller, what a lockstep user of `Simulator` sees), and only inside the
simulator's own calls, `states()`, `command()` and `step()` (`plant_wall_s`,
`plant_real_time_factor`: what the plant costs; the controller's law is not the plant's). Each
tick the controller computes every command first, then hands them all in, so that the two
clocks read around whole phases.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from itertools import repeat
from pathlib import Path

import numpy as np
import pymunk
import zenoh

import plant
from plant.scene import Scene, default_scene, numbered_scene
from plant.sim import Simulator
from plant.world import BATCH_MIN_ROBOTS
from protocol import Keys, decode, encode
from protocol.build import constructor
from protocol.messages import Command, RobotState, Twist
from protocol.session import Role, ZenohSettings, open_session

SESSION = 0xBE7C4
_command = constructor(Command)
_twist = constructor(Twist)


def goals(robots: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Goal of robot i: the point opposite its index on a circle, so that paths cross."""
    n = len(robots)
    radius = max(2.0, 0.4 * n / math.pi)
    return {
        r: (
            radius * math.cos(2 * math.pi * (i + n / 2) / n),
            radius * math.sin(2 * math.pi * i / n),
        )
        for i, r in enumerate(robots)
    }


def law(state: RobotState, goal: tuple[float, float]) -> Twist:
    """Proportional go-to-goal: turn toward the goal, drive in proportion to the distance."""
    dx, dy = goal[0] - state.pose.x, goal[1] - state.pose.y
    turn = math.remainder(math.atan2(dy, dx) - state.pose.theta, math.tau)
    v = max(-0.8, min(0.8, 0.8 * math.hypot(dx, dy) * math.cos(turn)))
    w = max(-3.0, min(3.0, 2.0 * turn))
    return _twist(v, w)


class Laws:
    """`law` for every robot of a tick at once, on numpy arrays (from
    plant.world.BATCH_MIN_ROBOTS robots on, where the plant's world takes arrays too): for fifty
    robots the per-robot law costs about a sixth of the loop, which then weighs on the plant's
    figure.
    The same law up to rounding (numpy's `arctan2` and `hypot` are not libm's bit for bit, and
    the turn is wrapped with `round` where `law` takes `math.remainder`): a bench's stand-in
    needs no bits of its own."""

    def __init__(self, robots: Sequence[str], targets: dict[str, tuple[float, float]]) -> None:
        self._robots = tuple(robots)
        self._goal_x = np.array([targets[r][0] for r in robots])
        self._goal_y = np.array([targets[r][1] for r in robots])

    def commands(self, states: Sequence[RobotState], seq: int) -> list[Command]:
        """Every robot's command of tick `seq` (states in scene order, none missing: this bench
        injects no faults, so the plant drops none)."""
        if tuple(s.robot for s in states) != self._robots:
            raise ValueError("the stand-in expects every robot's state, in scene order")
        poses = [s.pose for s in states]
        dx = self._goal_x - np.array([p.x for p in poses])
        dy = self._goal_y - np.array([p.y for p in poses])
        turn = np.arctan2(dy, dx) - np.array([p.theta for p in poses])
        turn -= math.tau * np.round(turn / math.tau)
        v = np.clip(0.8 * np.hypot(dx, dy) * np.cos(turn), -0.8, 0.8)
        w = np.clip(2.0 * turn, -3.0, 3.0)
        twists = map(_twist, v.tolist(), w.tolist())
        return list(
            map(
                _command,
                self._robots,
                repeat(SESSION),
                repeat(seq),
                [s.tick for s in states],
                twists,
            )
        )


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def scene_of(count: int) -> Scene:
    return default_scene() if count == 5 else numbered_scene(count)


def in_process(
    count: int, seconds: float, rate_hz: float, physics_dt_s: float
) -> tuple[float, float, float]:
    """Wall seconds to simulate `seconds` of plant time in lockstep, in this process; of them,
    the seconds inside the simulator's calls; and wall seconds of the anchor (pymunk alone,
    the same number of steps on the same world)."""
    sim = Simulator(
        scene_of(count), seed=0, session=1, control_period_s=1 / rate_hz, physics_dt_s=physics_dt_s
    )
    targets = goals(sim.robots)
    laws = Laws(sim.robots, targets) if len(sim.robots) >= BATCH_MIN_ROBOTS else None
    ticks = round(seconds * rate_hz)
    clock = time.perf_counter
    in_plant = 0.0
    start = clock()
    for seq in range(ticks):
        t0 = clock()
        states = sim.states()
        t1 = clock()
        if laws is not None:
            commands = laws.commands(states, seq)
        else:
            commands = [
                _command(s.robot, SESSION, seq, s.tick, law(s, targets[s.robot])) for s in states
            ]
        t2 = clock()
        for cmd in commands:
            sim.command(cmd)
        sim.step()
        in_plant += (t1 - t0) + (clock() - t2)
    wall = clock() - start
    space, dt = sim.world.space, sim.physics_dt_s
    steps = ticks * sim.world.substeps
    start = clock()
    for _ in range(steps):
        space.step(dt)
    return wall, in_plant, clock() - start


def _scene_file(count: int, folder: Path) -> Path:
    path = folder / f"bench-{count}.toml"
    scene = scene_of(count)
    spawn = scene.spawn
    lines = [
        f"[spawn]\nhalf_size_m = {spawn.half_size_m!r}\nmin_gap_m = {spawn.min_gap_m!r}\n"
        f"heading_rad = {spawn.heading_rad!r}\nheading_spread_rad = {spawn.heading_spread_rad!r}\n"
    ]
    # Each robot's spawn centre too: the default scene staggers them (a V), and one box of
    # half_size 0.3 m around the origin has no room for five robots.
    lines += [
        f'[[robot]]\nid = "{r.id}"\nspawn_x_m = {r.spawn_x_m!r}\nspawn_y_m = {r.spawn_y_m!r}\n'
        for r in scene.robots
    ]
    path.write_text("\n".join(lines))
    return path


def over_zenoh(count: int, seconds: float, rate_hz: float, physics_dt_s: float) -> float:
    """Wall seconds for `ftc-plant run --lockstep` to simulate `seconds` against us."""
    robots = scene_of(count).ids
    targets = goals(robots)
    keys = Keys()
    with tempfile.TemporaryDirectory() as folder:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        plant = subprocess.Popen(
            [
                str(Path(sys.executable).parent / "ftc-plant"), "run", "--lockstep",
                "--listen", endpoint, "--scene", str(_scene_file(count, Path(folder))),
                "--rate", str(rate_hz), "--physics-dt", str(physics_dt_s),
                "--duration", str(seconds + 1.0), "--lockstep-timeout", "5",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip
        try:
            time.sleep(1.0)  # let it open its session before ours (no fork after Zenoh)
            with open_session(ZenohSettings(connect=(endpoint,)), Role.CONNECTOR) as z:
                return _drive(
                    z, keys, robots, targets, round(seconds * rate_hz), lambda: plant.poll() is None
                )
        finally:
            plant.terminate()
            plant.wait(timeout=10)


def _drive(
    z: zenoh.Session,
    keys: Keys,
    robots: Sequence[str],
    targets: dict[str, tuple[float, float]],
    ticks: int,
    plant_alive: Callable[[], bool],
) -> float:
    lock = threading.Lock()
    newest: dict[str, RobotState] = {}
    arrived = threading.Event()

    def on_state(sample: zenoh.Sample) -> None:
        state = decode(sample.payload.to_bytes(), RobotState)
        with lock:
            newest[state.robot] = state
        arrived.set()

    z.declare_subscriber(keys.all_states, zenoh.handlers.Callback(on_state))
    pubs = {
        r: z.declare_publisher(keys.cmd(r), congestion_control=zenoh.CongestionControl.DROP)
        for r in robots
    }
    token = z.liveliness().declare_token(keys.alive_controller)
    start = 0.0
    for tick in range(ticks + 1):
        while True:
            with lock:
                ready = len(newest) == len(robots) and all(s.tick >= tick for s in newest.values())
                states = list(newest.values())
            if ready:
                break
            if not arrived.wait(1.0) and not plant_alive():
                raise SystemExit(
                    "ftc-plant exited before the run ended (run it by hand to see why)"
                )
            arrived.clear()
        if tick == 0:
            start = time.perf_counter()
        for state in states:
            pubs[state.robot].put(
                encode(_command(state.robot, SESSION, tick, tick, law(state, targets[state.robot])))
            )
    token.undeclare()  # type: ignore[no-untyped-call]
    return time.perf_counter() - start


def report(
    count: int, seconds: float, rate_hz: float, physics_dt_s: float, wall_s: float
) -> dict[str, object]:
    control_steps = round(seconds * rate_hz)
    physics_steps = control_steps * round(1 / rate_hz / physics_dt_s)
    return {
        "robots": count,
        "rate_hz": rate_hz,
        "physics_dt_s": physics_dt_s,
        "sim_s": seconds,
        "wall_s": round(wall_s, 4),
        "real_time_factor": round(seconds / wall_s, 1),
        "physics_steps_per_s": round(physics_steps / wall_s),
        "control_steps_per_s": round(control_steps / wall_s),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, nargs="*", default=[5, 50])
    parser.add_argument("--seconds", type=float, default=10.0, help="plant time per run")
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--physics-dt", type=float, default=0.001)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--wire", action="store_true", help="also run over Zenoh")
    args = parser.parse_args(argv)
    runs = []
    for count in args.robots:
        walls = [
            in_process(count, args.seconds, args.rate, args.physics_dt) for _ in range(args.repeat)
        ]
        wall = min(w for w, _, _ in walls)
        in_plant = min(p for _, p, _ in walls)
        anchor = min(a for _, _, a in walls)
        runs.append(
            {
                "mode": "in_process",
                **report(count, args.seconds, args.rate, args.physics_dt, wall),
                "plant_wall_s": round(in_plant, 4),
                "plant_real_time_factor": round(args.seconds / in_plant, 1),
                "pymunk_only_wall_s": round(anchor, 4),
                "pymunk_only_real_time_factor": round(args.seconds / anchor, 1),
                "vs_pymunk": round(wall / anchor, 2),
            }
        )
        if args.wire:
            wall = min(
                over_zenoh(count, args.seconds, args.rate, args.physics_dt)
                for _ in range(args.repeat)
            )
            runs.append(
                {
                    "mode": "zenoh_lockstep",
                    **report(count, args.seconds, args.rate, args.physics_dt, wall),
                }
            )
    print(
        json.dumps(
            {
                "python": platform.python_version(),
                "pymunk": pymunk.version,
                "machine": platform.machine(),
                "plant": plant.BUILD.label,  # compiled (plant.native) or the Python source
                "runs": runs,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
