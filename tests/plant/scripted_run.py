"""A fixed scenario run in-process, used by the determinism tests in this and other processes.

`python -m tests.plant.scripted_run SEED STEPS` prints the SHA-256 of every encoded state and
truth, and the final poses as float.hex strings, as one JSON object.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys

from plant.scene import default_scene
from plant.sim import Simulator
from protocol import encode
from protocol.messages import Command, FaultKind, FaultSpec, Twist, WheelSide


def run(seed: int, steps: int) -> dict[str, object]:
    sim = Simulator(default_scene(), seed=seed, session=42)
    sim.set_fault(
        FaultSpec(robot="F1", kind=FaultKind.NOISE, sigma_pos_m=0.01, sigma_theta_rad=0.01)
    )
    sim.set_fault(FaultSpec(robot="F2", kind=FaultKind.DROP, probability=0.2))
    sim.set_fault(FaultSpec(robot="L", kind=FaultKind.LOE, gamma=0.4, at_s=0.3))
    sim.set_fault(FaultSpec(robot="F3", kind=FaultKind.WHEEL, gamma=0.3, side=WheelSide.RIGHT))
    digest = hashlib.sha256()
    for k in range(steps):
        for i, robot in enumerate(sim.robots):
            # Robots converge on the origin, so they collide too.
            truth = sim.truths()[i].pose
            heading = math.atan2(-truth.y, -truth.x)
            turn = math.remainder(heading - truth.theta, math.tau)
            cmd = Command(robot, 9, k, sim.tick, Twist(0.6 * math.cos(turn), 2.0 * turn))
            sim.command(cmd)
        sim.step()
        for msg in (*sim.states(), *sim.truths()):
            digest.update(encode(msg))
    final = [[float.hex(v) for v in (t.pose.x, t.pose.y, t.pose.theta)] for t in sim.truths()]
    return {"digest": digest.hexdigest(), "final": final}


if __name__ == "__main__":
    print(json.dumps(run(int(sys.argv[1]), int(sys.argv[2]))))
