"""The sensor and link rules (controller.core.sensor) on residual sequences with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from controller.core.sensor import BiasTracker, HeadingNoise, LinkRate, condition
from protocol.messages import FaultClass


def tracker() -> BiasTracker:
    return BiasTracker(jump_min_m=0.03, jump_min_rad=0.1, jump_sigma=10.0, confirm=5)


def feed(t: BiasTracker, residuals: list[tuple[float, float, float]]) -> list[bool | None]:
    return [t.step(*r) for r in residuals]


def test_a_step_that_stays_is_confirmed_as_a_bias_after_the_confirmation_samples() -> None:
    t = tracker()
    quiet = [(0.0, 0.0, 0.0)] * 10
    seen = feed(t, [*quiet, (0.08, -0.06, 0.0), *quiet])
    assert seen[:10] == [None] * 10
    assert seen[10:15] == [False] * 5  # the candidate and the samples that judge it
    assert seen[15] is True and seen[16:] == [None] * 5
    assert t.bias == pytest.approx((0.08, -0.06, 0.0))
    report = t.report()
    assert report is not None and report.fault_class is FaultClass.SENSOR_BIAS
    assert (report.bias_x_m, report.bias_y_m) == pytest.approx((0.08, -0.06))


def test_a_step_that_is_undone_later_clears_the_bias() -> None:
    t = tracker()
    quiet = [(0.0, 0.0, 0.0)] * 10
    feed(t, [*quiet, (0.1, 0.0, 0.0), *quiet])
    assert t.bias is not None
    seen = feed(t, [(-0.1, 0.0, 0.0), *quiet])
    assert True in seen and t.bias is None and t.report() is None


def test_one_wild_pose_reads_as_a_step_and_back_and_is_no_bias() -> None:
    t = tracker()
    quiet = [(0.0, 0.0, 0.0)] * 10
    seen = feed(t, [*quiet, (0.05, 0.0, 0.0), (-0.05, 0.0, 0.0), *quiet])
    assert True not in seen and t.bias is None


def test_noise_alone_confirms_no_step_and_shows_its_sigma() -> None:
    rng = np.random.default_rng(4)
    sigma = 0.005
    poses = rng.standard_normal((3001, 2)) * sigma
    t = tracker()
    seen = feed(t, [(float(d[0]), float(d[1]), 0.0) for d in np.diff(poses, axis=0)])
    assert True not in seen and t.bias is None
    assert t.sigma_m == pytest.approx(sigma, rel=0.15)


def test_a_heading_step_is_a_bias_too() -> None:
    t = tracker()
    quiet = [(0.0, 0.0, 0.0)] * 10
    feed(t, [*quiet, (0.0, 0.0, 0.3), *quiet])
    assert t.bias == pytest.approx((0.0, 0.0, 0.3))


def test_gaps_break_the_integrated_residual() -> None:
    t = tracker()
    feed(t, [(0.0, 0.0, 0.0)] * 5 + [(0.1, 0.0, 0.0)] * 2)
    assert t.holding
    t.gap()
    assert not t.holding


def test_link_rate_counts_gaps_in_seq_over_its_window() -> None:
    link = LinkRate(10)
    for missing in [0] * 5 + [1] * 5:
        link.arrived(missing)
    assert link.full and link.rate == pytest.approx(5 / 15)
    for _ in range(10):
        link.arrived(0)
    assert link.rate == 0.0


def test_condition_reports_link_before_noise_and_nothing_when_healthy() -> None:
    link = LinkRate(4)
    for missing in (1, 1, 0, 0):
        link.arrived(missing)
    got = condition(link, 0.01, link_flag=0.1, noise_flag_m=0.002)
    assert got is not None and got.fault_class is FaultClass.LINK
    assert got.drop_rate == pytest.approx(2 / 6)
    link.reset()
    for _ in range(4):
        link.arrived(0)
    got = condition(link, 0.01, link_flag=0.1, noise_flag_m=0.002)
    assert got is not None and got.fault_class is FaultClass.SENSOR_NOISE
    assert got.sigma_m == 0.01
    assert condition(link, 0.001, link_flag=0.1, noise_flag_m=0.002) is None


def test_heading_noise_is_learnt_from_differences_and_a_smooth_loss_is_not_noise() -> None:
    rng = np.random.default_rng(2)
    noise = HeadingNoise()
    sigma = 0.001  # of the heading, as wheel arc
    poses = rng.standard_normal(2001) * sigma
    for y in np.diff(poses):
        noise.add(float(y))
    assert noise.power_m2 == pytest.approx(2 * sigma**2, rel=0.5)  # a residual's: 2σ²
    smooth = HeadingNoise()
    jolts = [smooth.add(1e-4 * (1 + 0.01 * k)) for k in range(100)]  # a loss in a slow turn
    assert jolts[0] is False and not any(jolts[2:])
    assert smooth.power_m2 < 1e-12
    assert smooth.add(5e-4) is True  # a step: the onset of a loss, or of a noisy heading
