"""An intermittent fault: one that clears and comes back.

A loss that switches on and off (a loose connector, a slipping clutch; the plant's
`intermittent` fault) is detected, compensated and cleared again every period: with a 2 s
period the robot went NOMINAL → DETECTED → COMPENSATED → NOMINAL six times in 11 s, and every
cycle disturbed its settling and its promise. What such a robot needs is the accommodation
held and following its loss as it comes and goes, which the compensated mode already does
(its gain and feedforward follow γ̂ without an event), and an operator told that the fault
recurs.

So a fault detected again within `window_s` of its clear counts as a recurrence, and every
recurrence doubles the clean run the next clear needs (up to a most): after one or two the
robot stays compensated through an off phase shorter than the run. A detection later than the
window after a clear starts the count afresh, and so does a fault named as another class than
the one that cleared (a weak wheel after a loss is a second fault, not the first one again).
This module knows nothing of modes or the estimators; the policy tells it when a fault was
detected, named and cleared.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.messages import FaultClass


@dataclass(slots=True)
class Recurrence:
    """Per robot: how many times in a row its fault came back soon after it cleared."""

    cleared_t: float | None = None  # plant time of the last clear
    cleared_class: FaultClass | None = None  # the class of the fault that cleared then
    count: int = 0  # recurrences in a row

    def detected(self, t: float, window_s: float) -> None:
        """A fault was detected at plant time `t`."""
        soon = self.cleared_t is not None and t - self.cleared_t <= window_s
        self.count = self.count + 1 if soon else 0

    def named(self, fault_class: FaultClass) -> None:
        """The fault detected was named `fault_class`: another class than the one that
        cleared is another fault."""
        if fault_class is not FaultClass.UNKNOWN and fault_class is not self.cleared_class:
            self.count = 0

    def cleared(self, t: float, fault_class: FaultClass | None) -> None:
        self.cleared_t, self.cleared_class = t, fault_class

    def clear_ticks(self, base: int, most: int) -> int:
        """The clean run of excited ticks a clear needs now: `base`, doubled per recurrence."""
        return max(base, min(base << min(self.count, 30), most))
