"""Suite-wide settings: the Hypothesis profile every property test runs under.

`ci` (the default): no per-example deadline, because a loaded 2-core machine can stall any
example for hundreds of milliseconds and a deadline would then fail a correct test; and
derandomised, so every run of the suite draws the same examples and a failure reproduces on
the next run instead of vanishing. `explore` is for a developer hunting new counterexamples:
`HYPOTHESIS_PROFILE=explore make unit` (random draws, more examples, still no deadline).
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore",
    deadline=None,
    max_examples=1000,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# Tests that share a fixture wider than a function (a module's rig, a class's fleet, the viz
# suite's two lockstep runs) stay on one worker under `pytest -n N --dist loadgroup`, so the
# fixture is built once; every other test is scheduled on its own, whatever it starts. The
# deploy suite's session-scoped certificates take 0.2 s: each worker makes its own.
_SHARED = (
    "calibration/test_studies.py",
    "calibration/test_cli_calibrate.py",
    "controller/test_transitions.py",
    "hil/test_isolation.py",
    "hil/test_fleet.py",
    "plant/test_fault_cli.py",
    "ros2/test_loopback.py",
)


def _group(path: str) -> str | None:
    rel = path.split("tests/", 1)[-1]
    top = rel.split("/", 1)[0]
    if top == "viz":
        return top  # tests/viz/conftest.py's session-scoped lockstep runs
    return rel if rel in _SHARED else None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        group = _group(item.path.as_posix())
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
