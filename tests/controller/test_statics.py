"""The core's own `isfinite` against math.isfinite (controller.core.statics)."""

from __future__ import annotations

import math
import sys

from hypothesis import given
from hypothesis import strategies as st

from controller.core.statics import isfinite

EDGES = (0.0, -0.0, 5e-324, sys.float_info.max, -sys.float_info.max, math.inf, -math.inf, math.nan)


@given(st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(EDGES))
def test_isfinite_is_maths(x: float) -> None:
    assert isfinite(x) is math.isfinite(x)


def test_isfinite_of_an_int() -> None:
    assert isfinite(3) and isfinite(-(2**53))
