"""`ftc-controller status` shows each robot's fault class and what it identified."""

from __future__ import annotations

from rich.console import Console

from controller.cli._output import describe_fault, status_view
from protocol.messages import (
    FaultClass,
    FaultReport,
    LoopStats,
    Mode,
    RobotStatus,
    Status,
    Strategy,
)


def test_each_class_prints_its_parameters() -> None:
    assert describe_fault(None) == "-"
    assert describe_fault(FaultReport(FaultClass.UNKNOWN)) == "unknown"
    wheel = FaultReport(FaultClass.WHEEL_LEFT, gamma_v=0.15, gamma_left=0.3, gamma_right=0.0)
    assert describe_fault(wheel) == "wheel_left γv 0.15 γL 0.30 γR 0.00"
    bias = FaultReport(FaultClass.SENSOR_BIAS, bias_x_m=0.1, bias_y_m=-0.05, bias_theta_rad=0.0)
    assert describe_fault(bias) == "sensor_bias bias (+0.100, -0.050) m"
    noise = FaultReport(FaultClass.SENSOR_NOISE, sigma_m=0.005)
    assert describe_fault(noise) == "sensor_noise σ 5.0 mm"
    assert describe_fault(FaultReport(FaultClass.LINK, drop_rate=0.35)) == "link 35% lost"
    intermittent = FaultReport(FaultClass.LOE, gamma_v=0.4, recurrences=2)
    assert describe_fault(intermittent) == "loe γv 0.40 recurring ×2"


def test_the_status_table_has_a_fault_column() -> None:
    rows = tuple(
        RobotStatus(rid, mode, None, 0.0, 1.0, 0.0, 0.0, True, 0.0, 0.0, fault=fault)
        for rid, mode, fault in (
            ("L", Mode.NOMINAL, None),
            ("F1", Mode.DETECTED, FaultReport(FaultClass.LOE_ROTATION, gamma_w=0.25)),
        )
    )
    status = Status(
        1, 10, 0.1, 2, Strategy.TABLE, 6.0, rows, LoopStats(100.0, 10, 0, *[0.0] * 6), ()
    )
    console = Console(width=250, record=True)
    console.print(status_view(status))
    text = console.export_text()
    assert "fault" in text
    assert "loe_rotation γω 0.25" in text
