"""Same seed and same commands: bit-identical outputs, in this process and in another."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from plant.scene import default_scene
from plant.sim import Simulator
from tests.plant.scripted_run import run

pytestmark = pytest.mark.timeout(120)

ROOT = Path(__file__).resolve().parents[2]
STEPS = 300


def test_two_runs_in_one_process_are_bit_identical() -> None:
    assert run(7, STEPS) == run(7, STEPS)


def test_another_seed_gives_another_run() -> None:
    assert run(8, 50)["final"] != run(7, 50)["final"]


def test_a_run_in_another_process_is_bit_identical() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "tests.plant.scripted_run", "7", str(STEPS)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=100,
        check=True,
    )
    assert json.loads(out.stdout) == run(7, STEPS)


def test_the_session_id_is_not_drawn_from_the_seed() -> None:
    a = Simulator(default_scene(), seed=1, session=5)
    b = Simulator(default_scene(), seed=1, session=6)
    assert [s.pose for s in a.states()] == [s.pose for s in b.states()]
    assert {s.session for s in a.states()} == {5}
