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
import inspect
import os
import subprocess
import sys
from pathlib import Path
from types import FrameType, FunctionType, ModuleType

import pytest

import plant
import plant.sim
import plant.world
from ftccli.native import ROOT
from plant import native
from plant.scene import numbered_scene
from plant.sim import Simulator
from protocol.messages import Command, FaultKind, FaultSpec, Twist
from tools.inits import written_out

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


def _run(build: str) -> tuple[str, str]:
    done = subprocess.run(
        [sys.executable, "-c", WORKLOAD],
        cwd=ROOT,
        env={**os.environ, native.BUILD.env: build},
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    flag, digest = done.stdout.split()
    return flag, digest


def test_the_suite_runs_on_the_compiled_plant() -> None:
    """`make test` builds the plant before the tests; a stale or missing build would leave the
    suite testing only the source."""
    assert plant.BUILD.native, f"{plant.BUILD.reason}: run `make native`"
    for name in native.MODULES:
        assert Path(importlib.import_module(f"plant.{name}").__file__ or "").suffix == ".so", name


def test_the_compiled_plant_gives_the_sources_bits() -> None:
    assert native.BUILD.stale() is None, "no fresh compiled plant: run `make native`"
    source, compiled = _run("python"), _run("native")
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


def _from_source(name: str) -> ModuleType:
    """`plant.<name>` executed afresh from its .py file, under another name."""
    fresh_name = f"_source_of_plant_{name}"
    spec = importlib.util.spec_from_file_location(fresh_name, native.BUILD.source_path(name))
    assert spec is not None and spec.loader is not None
    fresh = importlib.util.module_from_spec(spec)
    sys.modules[fresh_name] = fresh  # dataclasses looks its module up while the class is made
    try:
        spec.loader.exec_module(fresh)
    finally:
        del sys.modules[fresh_name]
    return fresh


def test_the_compiled_dataclasses_take_the_sources_arguments() -> None:
    """Every dataclass of a compiled module takes the arguments, and defaults, of the source's;
    and the `__init__`s tools/inits.py wrote out are compiled (not Python functions)."""
    written = 0
    for name in native.MODULES:
        running, source = importlib.import_module(f"plant.{name}"), _from_source(name)
        _, done = written_out(native.BUILD.source_path(name).read_text(encoding="utf-8"))
        for cls_name, cls in vars(source).items():
            if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
                continue
            if cls.__module__ != source.__name__:
                continue
            compiled = getattr(running, cls_name)
            expected = [(p.name, p.default) for p in inspect.signature(cls).parameters.values()]
            got = [(p.name, p.default) for p in inspect.signature(compiled).parameters.values()]
            assert got == expected, f"{name}.{cls_name}"
            interpreted = isinstance(compiled.__init__, FunctionType)
            assert interpreted == (cls_name not in done), f"{name}.{cls_name}"
            written += cls_name in done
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
