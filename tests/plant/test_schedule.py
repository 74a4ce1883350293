"""Fault schedule files: parsed into FaultSpecs, every mistake named."""

from __future__ import annotations

from pathlib import Path

import pytest

from plant.schedule import check_schedule, load_fault_schedule, parse_fault_schedule
from protocol.errors import ConfigError
from protocol.messages import FaultKind, FaultSpec, LossAxis, WheelSide

pytestmark = pytest.mark.timeout(30)


def test_a_schedule_parses_into_specs(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        '[[fault]]\nrobot = "L"\nkind = "loe"\ngamma = 0.5\nat_s = 1\nduration_s = 2.0\n'
        '[[fault]]\nrobot = "F1"\nkind = "wheel"\ngamma = 0.2\nside = "right"\nafter_s = 3\n'
        '[[fault]]\nrobot = "F2"\nkind = "loe"\ngamma = 0.3\naxis = "w"\n'
    )
    assert load_fault_schedule(path) == (
        FaultSpec(robot="L", kind=FaultKind.LOE, gamma=0.5, at_s=1.0, duration_s=2.0),
        FaultSpec(robot="F1", kind=FaultKind.WHEEL, gamma=0.2, side=WheelSide.RIGHT, after_s=3.0),
        FaultSpec(robot="F2", kind=FaultKind.LOE, gamma=0.3, axis=LossAxis.W),
    )
    assert parse_fault_schedule({}) == ()


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ({"faults": []}, "unknown key 'faults'"),
        ({"fault": [{"robot": "L", "kind": "loe", "gama": 0.5}]}, "fault #1: unknown key 'gama'"),
        ({"fault": [{"kind": "stuck"}]}, "fault #1: robot (a string) is required"),
        ({"fault": [{"robot": "L", "kind": 3}]}, "fault #1: unknown kind 3"),
        ({"fault": [{"robot": "L", "kind": "loe", "gamma": "x"}]}, "gamma must be a number"),
        ({"fault": [{"robot": "L", "kind": "loe"}]}, "fault #1: gamma: a loe fault needs gamma"),
        ({"fault": [{"robot": "L", "kind": "wheel", "gamma": 0.1, "side": "up"}]},
         "side must be left or right"),
        ({"fault": [{"robot": "L", "kind": "loe", "gamma": 0.1, "axis": "z"}]},
         "axis must be v, w or both"),
    ],
)  # fmt: skip
def test_mistakes_are_named(document: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_fault_schedule(document)


def test_unknown_robots_are_refused_before_start() -> None:
    specs = (FaultSpec(robot="F9", kind=FaultKind.STUCK),)
    with pytest.raises(ConfigError, match=r"fault #1: unknown robot 'F9' \(known: L, F1\)"):
        check_schedule(specs, ("L", "F1"))
