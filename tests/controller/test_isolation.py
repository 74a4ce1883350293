"""The isolation fits and the classifier on the exact kinematic model, one class at a time:
a unicycle driven by known commands through a known fault, its residuals fed sample by sample."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from controller.core.accommodate import invert
from controller.core.classify import Rules, classify
from controller.core.isolation import Fits, IsolationWindow
from controller.core.kinematics import Pose2, arc_step
from controller.core.residual import residual
from protocol.messages import FaultClass, FaultReport

T = 0.01
L = 0.3
Drive = Callable[[float, float], tuple[float, float]]


def healthy(v: float, w: float) -> tuple[float, float]:
    return v, w


def loe(g: float, axis: str) -> Drive:
    return lambda v, w: ((1 - g) * v if axis != "w" else v, (1 - g) * w if axis != "v" else w)


def wheel(g: float, side: str) -> Drive:
    def drive(v: float, w: float) -> tuple[float, float]:
        right, left = v + w * L / 2, v - w * L / 2
        if side == "left":
            left *= 1 - g
        else:
            right *= 1 - g
        return (right + left) / 2, (right - left) / L

    return drive


def run(
    drive: Drive, commands: list[tuple[float, float]], sigma_m: float = 0.0, seed: int = 1
) -> IsolationWindow:
    rng = np.random.default_rng(seed)
    win = IsolationWindow(200)
    truth = Pose2(0.0, 0.0, 0.3)

    def measured(p: Pose2) -> Pose2:
        if sigma_m == 0.0:
            return p
        n = rng.standard_normal(2) * sigma_m
        return Pose2(p.x + float(n[0]), p.y + float(n[1]), p.theta)

    prev = measured(truth)
    for k, (v, w) in enumerate(commands):
        truth = arc_step(truth, *drive(v, w), T)
        cur = measured(truth)
        r = residual(prev, cur, v, w, T)
        win.add(k, r.chord_m, -r.along_m, w * T * L / 2, -r.theta_rad * L / 2)
        prev = cur
    return win


STRAIGHT = [(0.5, 0.0)] * 30
TURNING = [(0.5, 0.8 * math.sin(k / 8.0)) for k in range(30)]
RULES = Rules()


@pytest.mark.parametrize(
    ("drive", "commands", "expected"),
    [
        (loe(0.3, "v"), STRAIGHT, FaultClass.LOE),
        (loe(0.3, "v"), TURNING, FaultClass.LOE),
        (loe(0.3, "both"), TURNING, FaultClass.LOE),
        (loe(0.3, "w"), TURNING, FaultClass.LOE_ROTATION),
        (wheel(0.3, "left"), STRAIGHT, FaultClass.WHEEL_LEFT),
        (wheel(0.3, "right"), STRAIGHT, FaultClass.WHEEL_RIGHT),
        (wheel(0.2, "left"), TURNING, FaultClass.WHEEL_LEFT),
        (wheel(0.2, "right"), TURNING, FaultClass.WHEEL_RIGHT),
    ],
)
def test_each_actuator_fault_is_told_apart_noise_free(
    drive: Drive, commands: list[tuple[float, float]], expected: FaultClass
) -> None:
    fits = run(drive, commands).fit(0)
    assert fits is not None
    assert classify(fits, 0.0, RULES).fault_class is expected


def test_identified_parameters_are_the_true_ones() -> None:
    report = classify(_fits(loe(0.3, "v"), TURNING), 0.0, RULES)
    assert report.gamma_v == pytest.approx(0.3, abs=1e-3)
    assert report.gamma_w == pytest.approx(0.0, abs=1e-3)  # it turned: γ_ω is known, zero
    report = classify(_fits(loe(0.3, "v"), STRAIGHT), 0.0, RULES)
    assert report.gamma_v == pytest.approx(0.3, abs=1e-3) and report.gamma_w is None
    report = classify(_fits(loe(0.25, "w"), TURNING), 0.0, RULES)
    assert report.gamma_w == pytest.approx(0.25, abs=1e-3)
    assert report.gamma_v == pytest.approx(0.0, abs=1e-3)
    for side in ("left", "right"):
        report = classify(_fits(wheel(0.4, side), STRAIGHT), 0.0, RULES)
        weak, other = (
            (report.gamma_left, report.gamma_right)
            if side == "left"
            else (report.gamma_right, report.gamma_left)
        )
        assert weak == pytest.approx(0.4, abs=0.01) and other == pytest.approx(0.0, abs=0.01)
        assert report.gamma_v == pytest.approx(0.2, abs=0.01)  # the mean of the two wheels


def test_spinning_on_the_spot_cannot_tell_rotation_from_both_wheels() -> None:
    spin = [(0.0, 1.5)] * 30
    assert classify(_fits(loe(0.3, "w"), spin), 0.0, RULES).fault_class is FaultClass.UNKNOWN


def test_a_frozen_drive_is_explained_by_no_hypothesis() -> None:
    frozen: Drive = lambda v, w: (0.2, 0.6)  # noqa: E731
    commands = [(0.5, 0.8 * math.sin(k / 5.0)) for k in range(40)]
    assert classify(_fits(frozen, commands), 0.0, RULES).fault_class is FaultClass.UNKNOWN


def test_under_noise_the_class_and_its_size_still_come_out() -> None:
    commands = [(0.5, 0.0)] * 100
    win = run(wheel(0.3, "left"), commands, sigma_m=0.001, seed=3)
    fits = win.fit(0)
    assert fits is not None
    report = classify(fits, 0.001 * math.sqrt(2), RULES)
    assert report.fault_class is FaultClass.WHEEL_LEFT
    assert report.gamma_left == pytest.approx(0.3, abs=0.03)


def test_fits_need_three_samples_and_respect_the_onset() -> None:
    win = run(loe(0.3, "v"), STRAIGHT[:2])
    assert win.fit(0) is None
    win = run(loe(0.3, "v"), STRAIGHT)
    assert win.fit(28) is None and win.fit(27) is not None


def _fits(drive: Drive, commands: list[tuple[float, float]]) -> Fits:
    fits = run(drive, commands).fit(0)
    assert fits is not None
    return fits


@pytest.mark.parametrize(
    ("report", "drive"),
    [
        (FaultReport(FaultClass.LOE_ROTATION, gamma_w=0.3), loe(0.3, "w")),
        (FaultReport(FaultClass.WHEEL_LEFT, gamma_left=0.4, gamma_right=0.0), wheel(0.4, "left")),
        (
            FaultReport(FaultClass.WHEEL_RIGHT, gamma_left=0.0, gamma_right=0.25),
            wheel(0.25, "right"),
        ),
    ],
)
def test_the_inverted_command_makes_the_faulty_drive_deliver_the_wanted_motion(
    report: FaultReport, drive: Drive
) -> None:
    for v, w in ((0.5, 0.0), (0.3, 1.2), (-0.2, -0.7), (0.0, 2.0)):
        assert drive(*invert(v, w, report, L)) == pytest.approx((v, w))


def test_a_loe_is_not_inverted_and_a_loss_near_one_is_capped() -> None:
    assert invert(0.5, 0.3, FaultReport(FaultClass.LOE, gamma_v=0.4), L) == (0.5, 0.3)
    v, w = invert(0.0, 1.0, FaultReport(FaultClass.LOE_ROTATION, gamma_w=1.0), L)
    assert (v, w) == (0.0, pytest.approx(10.0))  # the robot's limits apply after this
