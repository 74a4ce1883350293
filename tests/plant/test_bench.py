"""The benchmark script runs and prints what it promises (a smoke test, not a timing test)."""

from __future__ import annotations

import json

import pytest

from bench import plant_rtf
from plant.sim import Simulator

pytestmark = pytest.mark.timeout(60)


def test_bench_prints_json_for_each_fleet_size(capsys: pytest.CaptureFixture[str]) -> None:
    assert plant_rtf.main(["--robots", "5", "7", "--seconds", "0.05", "--repeat", "1"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert [(r["mode"], r["robots"]) for r in runs] == [("in_process", 5), ("in_process", 7)]
    for r in runs:
        assert r["real_time_factor"] > 0 and r["physics_steps_per_s"] > 0
        assert r["plant_real_time_factor"] >= r["real_time_factor"]
        assert r["pymunk_only_real_time_factor"] > 0 and r["vs_pymunk"] > 0


def test_the_stand_in_s_laws_on_arrays_are_its_law_per_robot() -> None:
    """`Laws` (50 robots and more) gives every robot the command `law` gives it, up to rounding:
    the 50-robot figure is of the same controller as the 5-robot one."""
    sim = Simulator(plant_rtf.scene_of(50), seed=0, session=1)
    targets = plant_rtf.goals(sim.robots)
    laws = plant_rtf.Laws(sim.robots, targets)
    for seq in range(200):  # they cross, collide and turn: headings all round the circle
        states = sim.states()
        commands = laws.commands(states, seq)
        for state, cmd in zip(states, commands, strict=True):
            want = plant_rtf.law(state, targets[state.robot])
            assert (cmd.robot, cmd.seq, cmd.tick) == (state.robot, seq, state.tick)
            assert cmd.twist.v == pytest.approx(want.v, rel=1e-9, abs=1e-12)
            assert cmd.twist.w == pytest.approx(want.w, rel=1e-9, abs=1e-12)
            sim.command(cmd)
        sim.step()
    with pytest.raises(ValueError, match="every robot's state"):
        laws.commands(sim.states()[1:], 200)
