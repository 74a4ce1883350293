"""The V in motion on the pymunk plant, in-process (lab.motion): the shape goals of
`python -m bench.motion` at reduced length, with generous bounds. The bench, with the full loop
and three seeds, measures mean 3.1 / 2.7 cm and p95 5.9 / 5.9 cm (no fault / loe 0.4 on F2)."""

from __future__ import annotations

import statistics

import pytest

from controller.core.config import Law
from lab.motion import shape_run

pytestmark = pytest.mark.timeout(120)
# The loop's first corner and straight: 1.5 → 6 → (9, 3), about 20 s at the leader's cap.
SHORT = ((1.5, 0.0), (6.0, 0.0), (9.0, 3.0), (12.0, 3.0))
CLEARANCE_M = 0.5  # CoreConfig.safety_clearance_m


@pytest.mark.parametrize("fault", [None, ("F2", 0.4, 3.0)], ids=["no fault", "loe 0.4 on F2"])
def test_the_tracking_law_holds_the_v_in_motion(fault: tuple[str, float, float] | None) -> None:
    run = shape_run(law=Law.TRACKING, fault=fault, route=SHORT, duration_s=30.0)
    errors = sorted(run.shape_error_m)
    assert len(errors) > 500, len(errors)  # most of the route was measured
    p95 = errors[int(0.95 * len(errors))]
    assert statistics.fmean(errors) <= 0.08 and p95 <= 0.20, (statistics.fmean(errors), p95)
    assert run.min_separation_m >= CLEARANCE_M, run.min_separation_m


def test_the_papers_law_does_not() -> None:
    """The reason the tracking law exists: the paper's point law lags its moving places."""
    run = shape_run(law=Law.PAPER, route=SHORT, duration_s=30.0)
    assert statistics.fmean(run.shape_error_m) > 0.3
