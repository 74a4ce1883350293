"""The protocol's modes and the math functions the core uses on every tick, as constants.

In the compiled core (controller.native) a module constant declared `Final` is a C static, read
in about a nanosecond, where the same names read through their class or module are attribute
lookups (measured here, compiled, per read):
- `Mode.FAILED`: ~110 ns. Python 3.11's EnumType has a `__getattr__` hook, so every member
  read goes through `slot_tp_getattr_hook` and two type lookups (interpreted too: ~130 ns).
  The core compares modes a few dozen times a tick. Enums the core declares itself are
  compiled with it, and read fast as they are;
- `math.hypot`, `math.remainder`, `math.atan2`: mypyc has no primitive for these (it has for
  `sqrt`, `sin`, `cos`), so each call first looks the function up in the `math` module (~30 ns
  of a `hypot`'s ~110).
The values are the same objects, so every comparison and result is the same. `isfinite` is the
one written here: `x - x == 0.0` is true exactly for a finite float (inf - inf and nan are
nan), and compiled it is a subtraction, where `math.isfinite` is a call through Python's.

This module knows nothing but those names.
"""

from __future__ import annotations

import math
from typing import Final

from protocol.messages import Mode

NOMINAL: Final = Mode.NOMINAL
DETECTED: Final = Mode.DETECTED
COMPENSATED: Final = Mode.COMPENSATED
SATURATED: Final = Mode.SATURATED
FAILED: Final = Mode.FAILED
STALE: Final = Mode.STALE

hypot: Final = math.hypot
remainder: Final = math.remainder
atan2: Final = math.atan2


def isfinite(x: float) -> bool:
    """`math.isfinite(x)` for a float (the core's numbers; what users write, a config's values,
    is checked with `math.isfinite` itself)."""
    return x - x == 0.0
