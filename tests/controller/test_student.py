"""Student's t critical values (controller.core.student) and the detector's margin built on them:
a standard error estimated from one or two degrees of freedom is no ground for 3 of them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.core.channel import make_estimator
from controller.core.config import CoreConfig
from controller.core.student import critical, upper_tail

CFG = CoreConfig()
Z_975 = 1.959963984540054  # the normal quantile of a 2.5 % upper tail


@pytest.mark.parametrize(
    ("dof", "table"),
    [(1, 12.706), (2, 4.303), (3, 3.182), (5, 2.571), (10, 2.228), (30, 2.042), (120, 1.980)],
)
def test_the_95_percent_two_sided_values_of_any_t_table(dof: int, table: float) -> None:
    assert critical(Z_975, dof) == pytest.approx(table, abs=5e-4)


def test_at_three_sigma_the_value_falls_with_the_degrees_of_freedom_to_three() -> None:
    values = [critical(3.0, d) for d in range(1, 400)]
    assert values[0] == pytest.approx(1.0 / math.tan(math.pi * 0.5 * math.erfc(3 / 2**0.5)))
    assert all(a > b for a, b in zip(values, values[1:], strict=False))
    assert values[-1] > 3.0 and critical(3.0, 10**6) == 3.0
    assert critical(3.0, 0) == math.inf  # no degree of freedom: no standard error to trust


def test_the_tail_it_keeps_is_the_normal_one() -> None:
    normal = 0.5 * math.erfc(3.0 / math.sqrt(2.0))
    for dof in (1, 2, 7, 50):
        assert upper_tail(critical(3.0, dof), dof) == pytest.approx(normal, rel=1e-9)


def test_a_fit_knows_its_degrees_of_freedom() -> None:
    est = make_estimator(CFG)
    for y in (0.0, 1e-4):
        est.add(0.004, -y, 0.0)
    assert est.fit_since(0).dof == 1  # 3 points, one segment's intercept, one slope
    est.gap()
    for y in (0.0, 1e-4, 2e-4):
        est.add(0.004, -y, 0.0)
    fit = est.fit_since(0)
    assert (fit.samples, fit.dof) == (5, 7 - 2 - 1)


@pytest.mark.parametrize("samples", [2, 3])
def test_healthy_noisy_fits_of_few_samples_rarely_clear_the_t_margin(samples: int) -> None:
    """Pure noise along the track, 1 mm a sample at 4 mm a tick: 3 plain standard errors are
    cleared by one fit in seven at 1 or 2 degrees of freedom (a false fault each time, if the
    rest of the evidence held); the t margin by fewer than one in a hundred."""
    rng = np.random.default_rng(7)
    trials = 4000
    by_t = by_z = 0
    for _ in range(trials):
        est = make_estimator(CFG)
        for _ in range(samples):
            est.add(0.004, float(rng.normal(0.0, 1e-3)), 0.0)
        fit = est.fit_since(0)
        by_t += fit.slope - critical(CFG.detect_z, fit.dof) * fit.se > 0.0
        by_z += fit.slope - CFG.detect_z * fit.se > 0.0
    assert by_z / trials > 0.1
    assert by_t / trials < 0.01
