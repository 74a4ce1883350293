"""The paper's settling time: the time after which the error stays below 2 % of its start."""

from __future__ import annotations

import math

import pytest

from controller.core.settling import SettleTracker, settling_time


def test_exponential_decay_closed_form() -> None:
    # e(t) = e^{-t}: below 2 % after ln(50) = 3.912 s; sampled every 1 ms
    t = [k * 0.001 for k in range(10000)]
    e = [math.exp(-x) for x in t]
    assert settling_time(t, e) == pytest.approx(math.log(50.0), abs=1e-3)
    assert settling_time(t, e, fraction=0.05) == pytest.approx(math.log(20.0), abs=1e-3)


def test_leaving_the_band_again_counts() -> None:
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    assert settling_time(t, [1.0, 0.01, 0.5, 0.01, 0.0]) == 3.0
    assert settling_time(t, [-1.0, 0.01, -0.5, -0.01, 0.0]) == 3.0  # |error|


def test_never_settled_is_nan() -> None:
    assert math.isnan(settling_time([0.0, 1.0, 2.0], [1.0, 0.5, 0.3]))
    assert math.isnan(settling_time([], []))
    assert math.isnan(settling_time([0.0, 1.0], [1.0, math.nan]))


def test_relative_to_first_sample_and_zero_start() -> None:
    assert settling_time([10.0, 11.0, 12.0], [1.0, 0.0, 0.0]) == 1.0
    assert settling_time([0.0, 1.0], [0.0, 0.0]) == 0.0


def test_lengths_must_match() -> None:
    with pytest.raises(ValueError, match="samples"):
        settling_time([0.0], [1.0, 2.0])


def test_tracker() -> None:
    tr = SettleTracker(0.02, floor_m=0.01)
    assert not tr.update(2.0)  # band 0.04
    assert tr.update(0.03)
    assert not tr.update(0.05)
    tr.reset()
    assert not tr.update(0.1)  # band max(0.002, 0.01)
    assert tr.update(0.01)


def test_tracker_is_held_while_its_reference_has_not_settled() -> None:
    """A follower in its band has not settled before the robot its place hangs on."""
    tr = SettleTracker(0.02, floor_m=0.02)
    assert not tr.update(0.01, held=True)
    assert not tr.settled
    assert tr.update(0.01)
