"""Suite-wide settings: the Hypothesis profile every property test runs under.

`ci` (the default): no per-example deadline, because a loaded 2-core machine can stall any
example for hundreds of milliseconds and a deadline would then fail a correct test; and
derandomised, so every run of the suite draws the same examples and a failure reproduces on
the next run instead of vanishing. `explore` is for a developer hunting new counterexamples:
`HYPOTHESIS_PROFILE=explore make unit` (random draws, more examples, still no deadline).
"""

from __future__ import annotations

import os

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
