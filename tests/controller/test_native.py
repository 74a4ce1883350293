"""The compiled core (controller.native, built by `make native`): the same bits as the source,
chosen only while it is the source's build.

`make test` builds it first, so that the rest of the suite runs on it; here a closed-loop
workload runs in two processes, one on each core, and every output must agree. The build's
dataclass `__init__`s (tools/inits.py) take the source's arguments and are compiled, and a
compiled tick runs none of the core's own code interpreted.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path
from types import FrameType

import pytest

import controller
from bench.scale import FAULTY, FAULTY_GAMMA, tree
from controller import native
from controller.core.api import TickInput
from ftccli.native import ROOT, Choice, digest, interpreter
from lab.core_bench import WARMUP_TICKS, make_controller, step_samples
from tests.controller.source import from_source
from tests.native_build import check_dataclasses, run_on

pytestmark = pytest.mark.timeout(300)

# Every TickOutput of: the 5-robot tree nominal and with two losses (estimator, isolation fits,
# compensation), 80 robots (the pairs and barrier rows on arrays), and closed-loop isolation
# trials of several fault classes on the pymunk plant, in lockstep; each process prints one digest.
WORKLOAD = """
import hashlib, sys
import controller
from bench.scale import tree
from lab.core_bench import step_samples
from lab.isolation import run_trial
from protocol.messages import FaultClass

digest = hashlib.sha256()
for formation, ticks, losses in (
    (tree(5), 300, None), (tree(5), 700, {"R2": 0.3, "R4": 0.3}), (tree(80), 130, None),
):
    outputs = []
    step_samples(formation, ticks, losses=losses, outputs=outputs)
    for out in outputs:
        digest.update(repr(out).encode())
for seed, truth in enumerate((FaultClass.LOE, FaultClass.WHEEL_LEFT, FaultClass.SENSOR_BIAS)):
    digest.update(repr(run_trial(200 + seed, truth, after_s=3.0)).encode())
print(controller.CORE.native, digest.hexdigest())
"""


def test_the_suite_runs_on_the_compiled_core() -> None:
    """`make test` builds the core before the tests; a stale or missing build would leave the
    suite testing only the source."""
    assert controller.CORE.native, f"{controller.CORE.reason}: run `make native`"


def test_the_compiled_core_gives_the_sources_bits() -> None:
    assert native.BUILD.stale() is None, "no fresh compiled core: run `make native`"
    source = run_on(native.BUILD, "python", WORKLOAD)
    compiled = run_on(native.BUILD, "native", WORKLOAD)
    assert source[0] == "False" and compiled[0] == "True"
    assert compiled[1] == source[1]


def _manifest(tmp_path: Path, **changes: object) -> Path:
    recorded = {
        "interpreter": interpreter(),
        "modules": {m: digest(native.BUILD.source_path(m)) for m in native.MODULES},
    }
    recorded.update(changes)
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(recorded), encoding="utf-8")
    return path


def test_a_build_is_used_only_while_it_is_the_sources(tmp_path: Path) -> None:
    assert native.BUILD.stale(_manifest(tmp_path)) is None
    hashes = {m: digest(native.BUILD.source_path(m)) for m in native.MODULES}
    edited = {**hashes, "estimator": hashlib.sha256(b"an older estimator").hexdigest()}
    assert native.BUILD.stale(_manifest(tmp_path, modules=edited)) == (
        "controller.core.estimator changed since the build"
    )
    fewer = {m: h for m, h in hashes.items() if m != "safety"}
    assert (
        native.BUILD.stale(_manifest(tmp_path, modules=fewer))
        == "built from another list of modules"
    )
    assert native.BUILD.stale(_manifest(tmp_path, interpreter="3.10.0 .so")) == (
        "built for another interpreter"
    )
    assert native.BUILD.stale(tmp_path / "none.json") == "no build (make native)"
    (tmp_path / "bad.json").write_text("{", encoding="utf-8")
    assert (native.BUILD.stale(tmp_path / "bad.json") or "").startswith("unreadable manifest")


def test_ftc_core_chooses_or_refuses(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(native.BUILD.env, "python")
    assert native.select() == Choice(False, "FTC_CORE=python")
    monkeypatch.setenv(native.BUILD.env, "fast")
    with pytest.raises(ImportError, match="FTC_CORE must be 'python' or 'native', not 'fast'"):
        native.select()
    monkeypatch.setenv(native.BUILD.env, "native")
    monkeypatch.setattr(native, "BUILD", dataclasses.replace(native.BUILD, folder=tmp_path))
    with pytest.raises(ImportError, match="FTC_CORE=native, but the compiled core cannot run: no"):
        native.select()
    monkeypatch.delenv(native.BUILD.env)
    assert native.select() == Choice(False, "no build (make native)")


def test_the_source_runs_when_asked() -> None:
    """Under FTC_CORE=python every core module is its .py file, compiled or not."""
    probe = (
        "import controller, controller.core.estimator as m\n"
        "print(controller.CORE.native, m.__file__)"
    )
    for core, flag, suffix in (("python", "False", ".py"), ("native", "True", ".so")):
        done = subprocess.run(
            [sys.executable, "-c", probe],
            cwd=ROOT,
            env={**os.environ, native.BUILD.env: core},
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        )
        got_flag, path = done.stdout.split()
        assert got_flag == flag and path.endswith(suffix), done.stdout


def test_the_compiled_dataclasses_take_the_sources_arguments() -> None:
    """The build writes a dataclass's `__init__` out (tools/inits.py) so that mypyc compiles
    it: every compiled dataclass takes the arguments, and defaults, of the one `dataclasses`
    writes for the source's class; and those the build wrote are compiled."""
    written = check_dataclasses(native.BUILD, from_source)
    assert written >= 15


def test_a_compiled_tick_runs_none_of_the_cores_own_code_interpreted() -> None:
    """What mypyc leaves interpreted in a compiled module runs in Python frames: the methods
    `dataclasses` and `enum` write (a NamedTuple's `__new__`, a dataclass's `__init__`, an
    Enum's `__hash__`). None of them may run on a tick, nominal or compensating a loss; the
    protocol's messages and the API types are Python, and may."""
    assert controller.CORE.native, f"{controller.CORE.reason}: run `make native`"
    compiled = {f"{native.BUILD.package}.{m}" for m in native.MODULES}
    seen: set[str] = set()

    def profile(frame: FrameType, event: str, _arg: object) -> None:
        if event != "call":
            return
        owner = frame.f_locals.get("self", frame.f_locals.get("_cls"))
        cls = owner if isinstance(owner, type) else type(owner)
        if cls.__module__ in compiled:
            seen.add(f"{cls.__qualname__}: {frame.f_code.co_name}")

    for losses in (None, dict.fromkeys(FAULTY, FAULTY_GAMMA)):
        inputs: list[TickInput] = []
        step_samples(tree(5), 400, losses=losses, inputs=inputs)
        ctl = make_controller(tree(5))
        for inp in inputs[:WARMUP_TICKS]:
            ctl.step(inp)
        sys.setprofile(profile)
        try:
            for inp in inputs[WARMUP_TICKS:]:
                ctl.step(inp)
        finally:
            sys.setprofile(None)
    assert not seen, sorted(seen)
