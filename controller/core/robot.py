"""One robot's record in the core: its evidence (its channel), its mode, and what the
controller does with it (gain, settling, promise, the fault it isolated, how often that fault
came back). Shared by the mode policy, the steering and the controller; it decides nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.core.accommodate import INVERTED
from controller.core.channel import RobotChannel
from controller.core.gains import GainResolution
from controller.core.modes import ModeMachine
from controller.core.probe import Probe
from controller.core.recurrence import Recurrence
from controller.core.settling import SettleTracker
from controller.core.statics import COMPENSATED, SATURATED
from protocol.messages import FaultReport, Mode


def resolved(mode: Mode) -> bool:
    """`mode` is one whose gain was resolved (COMPENSATED, SATURATED). Tested by identity: `in`
    a tuple of them calls the enum's comparison for each member it is not (~60 instructions,
    compiled), and the core asks dozens of times a tick."""
    return mode is COMPENSATED or mode is SATURATED


@dataclass(slots=True)
class Robot:
    """One robot: its evidence (channel), its mode, and what the controller does with it."""

    id: str
    ch: RobotChannel
    probe: Probe
    settle: SettleTracker
    gain: float
    machine: ModeMachine = field(default_factory=ModeMachine)
    resolution: GainResolution | None = None
    gamma_used: float = 0.0  # the γ̂ the gain in force was resolved for
    error_m: float = 0.0
    disturbed_t: float = 0.0  # plant time of the last disturbance (settling is measured from it)
    announced: bool = False  # its settling since that disturbance has been reported
    promised_s: float | None = None  # this tick's promise (controller.core.promise), if any
    # Its nominal depth in the formation: a follower that re-references past a FAILED parent
    # keeps its tier's curves, the slower ones (an upper bound).
    tier: int = 0
    fault: FaultReport | None = None  # the fault isolated (None: none declared)
    recur: Recurrence = field(default_factory=Recurrence)  # its fault's recurrences

    @property
    def mode(self) -> Mode:
        return self.machine.mode

    def disturb(self, t: float) -> None:
        """A goal, mode or reference change at plant time `t`: settling is measured afresh."""
        self.settle.reset()
        self.disturbed_t = t
        self.announced = False

    @property
    def loss(self) -> float:
        """The loss of effectiveness being compensated (γ̂ when COMPENSATED or SATURATED);
        0 when the command is inverted through the fault instead (controller.core.accommodate)."""
        # `inverted` spelled out: asked several times per robot per tick, the mode is read once
        if not resolved(self.machine.mode) or self._inverts():
            return 0.0
        return self.ch.est.gamma

    @property
    def inverted(self) -> bool:
        """Compensated by inverting the command through its fault (rotation loss, wheel)."""
        return resolved(self.machine.mode) and self._inverts()

    def _inverts(self) -> bool:
        fault = self.fault
        return fault is not None and fault.fault_class in INVERTED
