"""What the controller says is wrong with a robot: the fault's class and its identified size.

Carried, optional (added in v1), in `RobotStatus.fault` and `Event.fault`. The decision rules
behind each class are the controller's (docs/CONTROLLER.md, "Telling faults apart"); this
module only names the classes and validates the numbers.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from protocol.messages import _checks as check


class FaultClass(enum.StrEnum):
    """Which component is at fault, as far as the residuals can tell."""

    LOE = "loe"  # the drive delivers (1 - gamma_v) of the commanded translation
    LOE_ROTATION = "loe_rotation"  # the drive delivers (1 - gamma_w) of the commanded rotation
    WHEEL_LEFT = "wheel_left"  # the left wheel delivers (1 - gamma_left) of its speed
    WHEEL_RIGHT = "wheel_right"  # the right wheel delivers (1 - gamma_right) of its speed
    STUCK = "stuck"  # the drive's output no longer follows the commands at all
    SENSOR_BIAS = "sensor_bias"  # the measured pose jumped by a step no command explains
    SENSOR_NOISE = "sensor_noise"  # the residual's spread is up, its mean zero
    LINK = "link"  # states are missing (gaps in their seq): the link, not the robot
    UNKNOWN = "unknown"  # a fault, but the evidence cannot tell which (yet): never a guess


@dataclass(frozen=True, slots=True)
class FaultReport:
    """One robot's fault: its class and the parameters the class identifies (nil otherwise)."""

    fault_class: FaultClass
    gamma_v: float | None = None  # translation loss, [0, 1]
    gamma_w: float | None = None  # rotation loss, [0, 1] (nil until the robot has turned)
    gamma_left: float | None = None  # left wheel's loss, [0, 1]
    gamma_right: float | None = None  # right wheel's loss, [0, 1]
    se: float | None = None  # standard error of the class's loss parameter
    bias_x_m: float | None = None  # sensor_bias: the step in the measured pose (world frame)
    bias_y_m: float | None = None
    bias_theta_rad: float | None = None
    sigma_m: float | None = None  # sensor_noise: std dev of the measured position, m
    drop_rate: float | None = None  # link: fraction of states missing, [0, 1]
    # an actuator fault detected again this many times in a row soon after it cleared
    # (intermittent); nil when it has not recurred
    recurrences: int | None = None

    def __post_init__(self) -> None:
        for name in ("gamma_v", "gamma_w", "gamma_left", "gamma_right", "drop_rate"):
            check.optional_finite(name, getattr(self, name), 0.0, 1.0)
        check.optional_finite("se", self.se, 0.0)
        check.optional_finite("bias_x_m", self.bias_x_m, -1.0e3, 1.0e3)
        check.optional_finite("bias_y_m", self.bias_y_m, -1.0e3, 1.0e3)
        check.optional_finite("bias_theta_rad", self.bias_theta_rad, -7.0, 7.0)
        check.optional_finite("sigma_m", self.sigma_m, 0.0)
        if self.recurrences is not None:
            check.integer("recurrences", self.recurrences, 1, 10**6)
