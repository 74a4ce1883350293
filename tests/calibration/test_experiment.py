"""One lockstep trial: it settles when healthy, slower under a heavier fault, identically for a
seed, and stopping at rest changes nothing."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

import lab.calibration.experiment as experiment
from controller.core.formation import default_formation
from controller.files import load_formation
from lab.calibration.experiment import Setup, Trial, run_trial, settling_time_banded
from plant.scene import default_scene
from protocol.errors import ConfigError
from protocol.messages import Mode

SETUP = Setup(default_scene(), default_formation(), horizon_s=15.0)


def test_healthy_run_settles() -> None:
    leg = run_trial(SETUP, Trial(0.0, 2.0, 0)).leg
    assert leg.robots == default_formation().robots
    assert all(math.isfinite(s) and s > 0 for s in leg.settling_s), leg.settling_s
    assert leg.formation_s == max(leg.settling_s)
    assert leg.at_rest and leg.duration_s < SETUP.horizon_s
    assert leg.initial_error_m[0] == pytest.approx(SETUP.goal_ahead_m)  # the leader's goal
    assert all(m == frozenset({Mode.NOMINAL}) for m in leg.modes)  # no false alarm
    assert leg.max_gain == (2.0,) * 5


def test_heavier_fault_settles_slower_at_the_same_gain() -> None:
    light = run_trial(SETUP, Trial(0.2, 2.0, 1)).leg
    heavy = run_trial(SETUP, Trial(0.6, 2.0, 1)).leg
    assert math.isfinite(light.formation_s) and math.isfinite(heavy.formation_s)
    for robot, a, b in zip(light.robots, light.settling_s, heavy.settling_s, strict=True):
        assert b > a, robot
    # the fault was noticed (strategy off: the gain stays, the robot stays DETECTED)
    assert all(Mode.DETECTED in m for m in heavy.modes)
    assert not heavy.failed and not heavy.stale


def test_more_gain_settles_faster_within_the_useful_range() -> None:
    slow = run_trial(SETUP, Trial(0.4, 1.0, 0)).leg
    fast = run_trial(SETUP, Trial(0.4, 3.0, 0)).leg
    assert fast.formation_s < slow.formation_s


def test_same_seed_same_times_other_seed_other_poses() -> None:
    a = run_trial(SETUP, Trial(0.4, 1.5, 3))
    b = run_trial(SETUP, Trial(0.4, 1.5, 3))
    assert a == b  # every field: finite here, so == is exact
    c = run_trial(SETUP, Trial(0.4, 1.5, 4))
    assert c.leg.initial_error_m[1:] != a.leg.initial_error_m[1:]


def test_stopping_at_rest_changes_no_settling_time(monkeypatch: pytest.MonkeyPatch) -> None:
    short = dataclasses.replace(SETUP, horizon_s=10.0)
    early = run_trial(short, Trial(0.2, 2.5, 2)).leg
    assert early.at_rest
    monkeypatch.setattr(experiment, "REST_S", 1e9)
    full = run_trial(short, Trial(0.2, 2.5, 2)).leg
    assert not full.at_rest and full.duration_s == pytest.approx(10.0)
    assert full.settling_s == early.settling_s


def test_never_settled_is_nan() -> None:
    leg = run_trial(dataclasses.replace(SETUP, horizon_s=3.0), Trial(0.8, 1.0, 0)).leg
    assert all(math.isnan(s) for s in leg.settling_s)
    assert math.isnan(leg.formation_s) and math.isnan(leg.mean_s)


def test_banded_settling_time() -> None:
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    e = [1.0, 0.5, 0.015, 0.025, 0.001]
    assert settling_time_banded(t, e, 0.02, 0.0) == 4.0  # the paper's rule: a 2 cm band here
    assert settling_time_banded(t, e, 0.02, 0.03) == 2.0  # a 3 cm floor
    assert settling_time_banded(t, e, 0.02, 0.6) == 1.0
    assert math.isnan(settling_time_banded(t, [1.0, 1, 1, 1, 1], 0.02, 0.02))
    assert settling_time_banded(t, [0.0, 0.01, 0.03, 0.0, 0.0], 0.02, 0.02) == 3.0  # e0 = 0
    assert settling_time_banded(t, [0.0] * 5, 0.02, 0.0) == 0.0
    assert math.isnan(settling_time_banded([], [], 0.02, 0.02))


def test_setup_checks_scene_against_formation(tmp_path: Path) -> None:
    path = tmp_path / "two.toml"
    path.write_text('[[robot]]\nid = "L"\n\n[[robot]]\nid = "F1"\nparent = "L"\ndx = -1.0\n')
    with pytest.raises(ConfigError, match="not the formation's"):
        Setup(default_scene(), load_formation(path))
    with pytest.raises(ConfigError, match="horizon"):
        Setup(default_scene(), default_formation(), horizon_s=0.0)
    with pytest.raises(ConfigError, match="fault level"):
        Trial(1.5, 1.0, 0)
