"""The compiled plant (plant.native, built by `make native`): the same bits as the source,
chosen only while it is the source's build.

`make test` builds it first, so that the rest of the suite runs on it; here crowded runs with
every kind of fault run in two processes, one on each build, and every state, truth and
delivered motion must agree. The build's freshness rules are ftccli.native's, tested with the
controller core's build (tests/controller/test_native.py); what is the plant's own is here.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import sys
from pathlib import Path
from types import FrameType, ModuleType

import pytest

import plant
import plant.actuator
import plant.sim
import plant.world
from plant import native
from plant.scene import numbered_scene
from plant.sim import Simulator
from protocol.messages import Command, FaultKind, FaultSpec, Twist
from tests.native_build import check_dataclasses, from_file, run_on

pytestmark = pytest.mark.timeout(300)

# Floats robot by robot (8) and arrays across robots (20), each through a timeout, collisions
# and faults of every kind; then a closed-loop isolation trial on the controller.
WORKLOAD = """
import hashlib
import plant
from lab.isolation import run_trial
from protocol.messages import FaultClass
from tests.plant.helpers import crowd_digest

digest = hashlib.sha256()
for count, half_size_m in ((8, 1.0), (20, 2.0)):
    digest.update(crowd_digest(count, 120, half_size_m).encode())
digest.update(repr(run_trial(7, FaultClass.WHEEL_RIGHT, after_s=3.0)).encode())
print(plant.BUILD.native, digest.hexdigest())
"""


def test_the_suite_runs_on_the_compiled_plant() -> None:
    """`make test` builds the plant before the tests; a stale or missing build would leave the
    suite testing only the source."""
    assert plant.BUILD.native, f"{plant.BUILD.reason}: run `make native`"
    for name in native.MODULES:
        assert Path(importlib.import_module(f"plant.{name}").__file__ or "").suffix == ".so", name


def test_the_compiled_plant_gives_the_sources_bits() -> None:
    assert native.BUILD.stale() is None, "no fresh compiled plant: run `make native`"
    source = run_on(native.BUILD, "python", WORKLOAD)
    compiled = run_on(native.BUILD, "native", WORKLOAD)
    assert source[0] == "False" and compiled[0] == "True"
    assert compiled[1] == source[1]


def test_ftc_plant_chooses_or_refuses(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FTC_PLANT", "python")
    assert native.select() == plant.native.Choice(False, "FTC_PLANT=python")
    monkeypatch.setenv("FTC_PLANT", "native")
    monkeypatch.setattr(native, "BUILD", dataclasses.replace(native.BUILD, folder=tmp_path))
    with pytest.raises(ImportError, match="FTC_PLANT=native, but the compiled plant cannot run"):
        native.select()


def test_a_patched_module_global_reaches_the_compiled_code(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """tests/plant/test_batched.py compares the two paths by patching BATCH_MIN_ROBOTS: mypyc
    reads a global that is not Final from the module's dictionary, so the patch takes."""
    scene = numbered_scene(3, half_size_m=2.0)
    monkeypatch.setattr(plant.world, "BATCH_MIN_ROBOTS", 1)
    monkeypatch.setattr(plant.sim, "BATCH_MIN_ROBOTS", 1)
    assert Simulator(scene).world._batched
    monkeypatch.setattr(plant.world, "BATCH_MIN_ROBOTS", 1000)
    monkeypatch.setattr(plant.sim, "BATCH_MIN_ROBOTS", 1000)
    assert not Simulator(scene).world._batched


def test_only_the_interpreted_plant_limits_the_drives_on_arrays() -> None:
    """Compiled, the drive's limits run robot by robot at any size (cheaper than numpy's calls
    from compiled code); interpreted, on arrays from BATCH_MIN_ROBOTS robots on."""
    assert plant.actuator.COMPILED == plant.BUILD.native
    big = Simulator(numbered_scene(plant.world.BATCH_MIN_ROBOTS, half_size_m=3.0))
    assert big.world._batched
    assert (big._limiters._each is not None) == plant.BUILD.native


def _from_source(name: str) -> ModuleType:
    return from_file(native.BUILD.source_path(name), f"_source_of_plant_{name}")


def test_the_compiled_dataclasses_take_the_sources_arguments() -> None:
    """Every dataclass of a compiled module takes the arguments, and defaults, of the source's;
    and the `__init__`s tools/inits.py wrote out are compiled (not Python functions)."""
    written = check_dataclasses(native.BUILD, _from_source)
    assert written >= 7


def test_a_compiled_step_runs_only_the_chord_formulas_interpreted() -> None:
    """In a step of the compiled plant (floats robot by robot, faults held), the only Python
    frames of plant code are plant.chord's formulas, which mypyc cannot compile."""
    assert plant.BUILD.native, f"{plant.BUILD.reason}: run `make native`"
    seen: set[str] = set()

    def profile(frame: FrameType, event: str, _arg: object) -> None:
        module = frame.f_globals.get("__name__", "")
        if event == "call" and module.startswith("plant.") and module != "plant.chord":
            seen.add(f"{module}: {frame.f_code.co_name}")

    sim = Simulator(numbered_scene(6, half_size_m=1.0), seed=2, session=1)
    robots = sim.robots
    sim.set_fault(FaultSpec(robot=robots[0], kind=FaultKind.LOE, gamma=0.4))
    sim.set_fault(FaultSpec(robot=robots[1], kind=FaultKind.NOISE, sigma_pos_m=0.01))
    sys.setprofile(profile)
    try:
        for k in range(30):
            for robot in robots:
                sim.command(Command(robot, 9, k, sim.tick, Twist(0.5, 1.0)))
            sim.step()
            sim.states()
            sim.truths()
    finally:
        sys.setprofile(None)
    assert not seen, sorted(seen)
