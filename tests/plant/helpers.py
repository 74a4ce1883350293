"""Shared helpers of the plant tests: closed-form unicycle motion and a command feeder."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

from plant.scene import InitialPose, RobotSpec, Scene
from plant.sim import Simulator
from protocol.messages import Command, Twist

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
