"""Shared helpers of the plant tests: closed-form unicycle motion, a command feeder, and the
digest of a crowded run with every kind of fault."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import replace

from plant.scene import InitialPose, RobotSpec, Scene, numbered_scene
from plant.sim import Simulator
from protocol import encode
from protocol.messages import Command, FaultKind, FaultSpec, LossAxis, Twist, WheelSide

T = 0.01  # the default control period


def arc(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact unicycle motion at constant (v, w) for dt."""
    if w == 0.0:
        return x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta
    r = v / w
    return (
        x + r * (math.sin(theta + w * dt) - math.sin(theta)),
        y - r * (math.cos(theta + w * dt) - math.cos(theta)),
        theta + w * dt,
    )


def spaced_scene(count: int = 1, **spec: float) -> Scene:
    """Robots R0.. far apart (10 m) so that they never touch, all heading +x."""
    return Scene(
        tuple(
            replace(RobotSpec(f"R{i}", initial_pose=InitialPose(10.0 * i, 0.0, 0.0)), **spec)
            for i in range(count)
        )
    )


class Driver:
    """Sends one command per robot per tick, with increasing seq, like a controller."""

    def __init__(self, sim: Simulator, session: int = 77) -> None:
        self.sim = sim
        self.session = session
        self.seq = 0

    def send(self, v: float, w: float, robots: Sequence[str] | None = None) -> None:
        for robot in robots if robots is not None else self.sim.robots:
            cmd = Command(robot, self.session, self.seq, self.sim.tick, Twist(v, w))
            assert self.sim.command(cmd) is None
        self.seq += 1

    def run(self, v: float, w: float, steps: int) -> None:
        for _ in range(steps):
            self.send(v, w)
            self.sim.step()

    def ramp_to(self, v: float, w: float, steps: int = 100) -> None:
        """Reach (v, w) from the current motion with feasible steps, then hold a few steps."""
        m = self.sim.motions()[0]
        for i in range(1, steps + 1):
            f = i / steps
            self.send(m.v_mps + f * (v - m.v_mps), m.w_radps + f * (w - m.w_radps))
            self.sim.step()


def crowd_digest(count: int, steps: int, half_size_m: float = 1.0) -> str:
    """SHA-256 of every state, truth and delivered motion of `count` robots crowded into a
    square of half side `half_size_m` and driven to the origin (they collide), with faults of
    every actuator kind, measurement faults with draws and a command timeout: the bits of a
    whole plant run."""
    sim = Simulator(numbered_scene(count, half_size_m=half_size_m), seed=4, session=3)
    robots = sim.robots
    sim.set_fault(FaultSpec(robot=robots[0], kind=FaultKind.LOE, gamma=0.4, at_s=0.1))
    sim.set_fault(FaultSpec(robot=robots[1], kind=FaultKind.NOISE, sigma_pos_m=0.01))
    sim.set_fault(FaultSpec(robot=robots[2], kind=FaultKind.DROP, probability=0.3))
    sim.set_fault(FaultSpec(robot=robots[3], kind=FaultKind.STUCK, at_s=0.2, duration_s=0.2))
    sim.set_fault(FaultSpec(robot=robots[3], kind=FaultKind.WHEEL, gamma=0.5, side=WheelSide.LEFT))
    sim.set_fault(
        FaultSpec(robot=robots[4], kind=FaultKind.RAMP, gamma=0.5, ramp_s=0.3, axis=LossAxis.W)
    )
    digest = hashlib.sha256()
    for k in range(steps):
        for i, robot in enumerate(robots):
            if i == 5 and 10 <= k < 40:
                continue  # this one times out and brakes
            pose = sim.truths()[i].pose
            turn = math.remainder(math.atan2(-pose.y, -pose.x) - pose.theta, math.tau)
            sim.command(Command(robot, 9, k, sim.tick, Twist(1.5 * math.cos(turn), 5.0 * turn)))
        sim.step()
        for msg in (*sim.states(), *sim.truths()):
            digest.update(encode(msg))
        for m in sim.motions():
            digest.update(f"{m.v_mps.hex()} {m.w_radps.hex()}".encode())
    return digest.hexdigest()
