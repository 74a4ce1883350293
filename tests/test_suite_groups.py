"""The suite's own scheduling: under `pytest -n 2 --dist loadgroup` (make unit) every test that
shares a fixture wider than a function stays on the worker that built it (tests/conftest.py).
A module that declares such a fixture and is not grouped would build it once per worker and,
for a rig, start a second fleet beside the first."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.conftest import _group

TESTS = Path(__file__).resolve().parent
WIDE = re.compile(r"""@pytest\.fixture\(scope="(module|class|session)"\)""")
# Wide fixtures cheap enough for each worker to build its own: the deploy certificates (0.2 s).
PER_WORKER = {TESTS / "deploy" / "conftest.py"}

pytestmark = pytest.mark.timeout(30)


def _wide_fixture_files() -> list[Path]:
    return sorted(
        p for p in TESTS.rglob("*.py") if WIDE.search(p.read_text()) and p not in PER_WORKER
    )


def test_every_module_with_a_wide_fixture_is_grouped() -> None:
    files = _wide_fixture_files()
    assert len(files) >= 9  # the scan finds what is there (10 files when this was written)
    for path in files:
        users = [path] if path.name != "conftest.py" else sorted(path.parent.glob("test_*.py"))
        for user in users:
            assert _group(user.as_posix()) is not None, f"{user} is not grouped"


def test_a_module_without_one_is_scheduled_test_by_test() -> None:
    assert _group((TESTS / "hil" / "test_faults.py").as_posix()) is None
    assert _group((TESTS / "controller" / "test_modes.py").as_posix()) is None
