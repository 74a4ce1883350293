"""The loss estimator's periodic rebuild of its running sums, kept as the samples arrive.

Right after a rebuild the estimator's sums are the window's from scratch, so its slope and
standard error are, bit for bit, those `fit_since` computes from the window's samples (the
same pushes in the same order); this holds whether the sums came from the segments kept since
the last rebuild or, after a restart dropped some of those samples, from the samples again.
"""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from controller.core.estimator import LossEstimator

WINDOW = 20

# One event per draw: a sample (chord, along, lateral), a skipped tick, or a restart at an onset
# a few samples back.
events = st.lists(
    st.one_of(
        st.tuples(
            st.just("add"),
            st.floats(-0.02, 0.02).filter(lambda c: c != 0.0),
            st.floats(-0.01, 0.01),
            st.floats(-0.002, 0.002),
        ),
        st.tuples(st.just("gap")),
        st.tuples(st.just("restart"), st.integers(0, 2 * WINDOW)),
    ),
    min_size=1,
    max_size=8 * WINDOW,
)


def _estimator() -> LossEstimator:
    return LossEstimator(
        window=WINDOW, span=5, threshold=0.05, sigma=3.0, min_m=1e-3, noise_ticks=10, warmup=5
    )


@settings(max_examples=200, deadline=None)
@given(events)
def test_the_sums_after_a_rebuild_are_the_window_from_scratch(
    script: list[tuple[str, *tuple[float, ...]]],
) -> None:
    est = _estimator()
    for event in script:
        if event[0] == "add":
            est.add(*event[1:])
            if est._since_rebuild == 0:  # this sample rebuilt the sums
                fit = est.fit_since(0)
                if math.isfinite(fit.se):
                    assert (est.slope, est.se) == (fit.slope, fit.se)
        elif event[0] == "gap":
            est.gap()
        else:
            est.restart(max(0, est.count - int(event[1])))


def test_a_restart_that_drops_samples_since_the_rebuild_rebuilds_from_the_samples() -> None:
    """Both ways of rebuilding run, and each gives the window's sums from scratch."""
    est = _estimator()
    checked = 0
    for k in range(6 * WINDOW):
        est.add(0.01 + 1e-4 * (k % 7), -0.002 * (k % 3), 1e-4 * (k % 5))
        if k == 3 * WINDOW + 5:
            est.restart(est.count - 3)  # drops samples taken since the last rebuild
        if est._since_rebuild == 0:
            fit = est.fit_since(0)
            assert (est.slope, est.se) == (fit.slope, fit.se)
            checked += 1
    assert checked >= 5
