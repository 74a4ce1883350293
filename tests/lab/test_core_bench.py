"""The core benchmark's closed loop (lab.core_bench) gives its inputs for replay: what
`bench.instructions` counts is the steps the loop took, replayed into a fresh controller."""

from __future__ import annotations

import pytest

from bench.scale import FAULTY, FAULTY_GAMMA, tree
from controller.core.api import TickInput, TickOutput
from lab.core_bench import WARMUP_TICKS, make_controller, step_samples
from protocol.messages import Mode

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize(
    "losses", [{}, dict.fromkeys(FAULTY, FAULTY_GAMMA)], ids=["nominal", "faulty"]
)
def test_the_recorded_inputs_replay_to_the_loops_outputs(losses: dict[str, float]) -> None:
    inputs: list[TickInput] = []
    outputs: list[TickOutput] = []
    ticks = WARMUP_TICKS + 60
    samples = step_samples(tree(5), ticks, losses=losses, inputs=inputs, outputs=outputs)
    assert len(inputs) == ticks and len(outputs) == len(samples) == ticks - WARMUP_TICKS
    ctl = make_controller(tree(5))
    replayed = [ctl.step(inp) for inp in inputs][WARMUP_TICKS:]
    assert replayed == outputs
    if losses:  # the faulty case reaches the fault modes within the ticks measured
        modes = {r.robot: r.mode for r in outputs[-1].robots}
        assert all(modes[rid] is not Mode.NOMINAL for rid in FAULTY), modes
