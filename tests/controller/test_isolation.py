"""The isolation fits and the classifier on the exact kinematic model, one class at a time:
a unicycle driven by known commands through a known fault, its residuals fed sample by sample."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from controller.core.accommodate import invert
from controller.core.classify import Rules, classify
from controller.core.isolation import Fits, Hypothesis, IsolationWindow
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


# The matrix formulation the closed forms were derived from (the module docs): g = M·(a_v, a_w).
_M = {
    Hypothesis.LOE: np.array([[1.0, 0.0], [0.0, 0.0]]),
    Hypothesis.LOE_ROTATION: np.array([[0.0, 0.0], [0.0, 1.0]]),
    Hypothesis.BOTH: np.array([[1.0, 0.0], [0.0, 1.0]]),
    Hypothesis.WHEEL_LEFT: np.array([[0.5, -0.5], [-0.5, 0.5]]),
    Hypothesis.WHEEL_RIGHT: np.array([[0.5, 0.5], [0.5, 0.5]]),
}


def _matrix_fits(
    samples: list[tuple[int, int, float, float, float, float]], since_tick: int
) -> dict[str, float]:
    """The fits by least squares on the 4 × 4 scatter of the centred running sums: an oracle
    written from the definitions, with numpy's general solver for the pairs."""
    kept = [s for s in samples if s[0] >= since_tick]
    segs = sorted({s[1] for s in kept})
    blocks = []
    for seg in segs:
        inc = np.array([[s[2], s[4], s[3], s[5]] for s in kept if s[1] == seg])
        pts = np.vstack([np.zeros(4), np.cumsum(inc, axis=0)])
        blocks.append(pts - pts.mean(axis=0))
    x = np.vstack(blocks)
    c = x.T @ x
    caa, cap, total = c[:2, :2], c[:2, 2:], float(np.trace(c[2:, 2:]))
    out = {}
    for h, m in _M.items():
        energy, cross = float(np.trace(m @ caa @ m.T)), float(np.trace(m @ cap))
        out[h.value] = cross / energy
        out[h.value + "_rss"] = total - cross * cross / energy
    for name, (m1, m2) in {
        "axis": (_M[Hypothesis.LOE], _M[Hypothesis.LOE_ROTATION]),
        "wheels": (_M[Hypothesis.WHEEL_LEFT], _M[Hypothesis.WHEEL_RIGHT]),
    }.items():
        gram = np.array([[float(np.trace(a @ caa @ b.T)) for b in (m1, m2)] for a in (m1, m2)])
        rhs = np.array([float(np.trace(a @ cap)) for a in (m1, m2)])
        out[name + "_1"], out[name + "_2"] = np.linalg.solve(gram, rhs)
    out["total"] = total
    return out


def _assert_matches(
    fits: Fits | None, samples: list[tuple[int, int, float, float, float, float]], since: int
) -> None:
    """`fits` are the matrix formulation's on the samples from plant tick `since` on."""
    kept = [s for s in samples if s[0] >= since]
    if len(kept) < 3:
        assert fits is None
        return
    assert fits is not None
    want = _matrix_fits(samples, since)
    close = {"rel": 1e-9, "abs": 1e-15}
    for h, f in fits.by.items():
        assert f.gamma == pytest.approx(want[h.value], **close), h
        assert f.rss_m2 == pytest.approx(max(want[h.value + "_rss"], 0.0), rel=1e-6, abs=1e-15)
    assert (fits.gamma_v, fits.gamma_w) == pytest.approx((want["axis_1"], want["axis_2"]), **close)
    assert (fits.gamma_left, fits.gamma_right) == pytest.approx(
        (want["wheels_1"], want["wheels_2"]), **close
    )
    assert fits.total_m2 == pytest.approx(want["total"], **close)
    assert (fits.samples, fits.segments) == (len(kept), len({s[1] for s in kept}))
    assert fits.points == fits.samples + fits.segments


@pytest.mark.parametrize("seed", range(12))
def test_the_closed_forms_are_the_least_squares_fits(seed: int) -> None:
    """Windows of random excitation and loss, with gaps (several segments), a full window
    (samples dropped off its start) and an onset inside a segment: every fit the window makes
    is the one the matrix formulation makes."""
    rng = np.random.default_rng(seed)
    win = IsolationWindow(60)
    samples: list[tuple[int, int, float, float, float, float]] = []
    seg = 0
    open_ = False
    g_v, g_w = rng.uniform(0.0, 0.5, 2)
    for tick in range(int(rng.integers(40, 90))):
        if rng.random() < 0.06:
            win.gap()
            open_ = False
            continue
        if not open_:
            seg, open_ = seg + 1, True
        a_v, a_w = float(rng.uniform(0.0, 0.008)), float(rng.uniform(-0.004, 0.004))
        y_v = g_v * a_v + float(rng.normal(0.0, 2e-4))
        y_w = g_w * a_w + float(rng.normal(0.0, 2e-4))
        win.add(tick, a_v, y_v, a_w, y_w)
        samples.append((tick, seg, a_v, y_v, a_w, y_w))
    samples = samples[-60:]
    since = samples[int(rng.integers(0, 20))][0]
    fits = win.fit(since)
    assert fits is not None
    _assert_matches(fits, samples, since)


@pytest.mark.parametrize("seed", range(6))
def test_the_window_kept_up_to_date_fits_what_it_holds(seed: int) -> None:
    """The window updates its sums as samples join and leave (the window's length, the onset)
    instead of summing again: over a long drive, with gaps, onsets moving forward and back, a
    segment many windows long, resets and a stretch with no fit (the window stops updating),
    every fit is the matrix formulation's on the samples the window holds."""
    rng = np.random.default_rng(100 + seed)
    window = 50
    win = IsolationWindow(window)
    samples: list[tuple[int, int, float, float, float, float]] = []
    seg, open_, since = 0, False, 0
    for tick in range(1500):
        if tick == 700:  # a new plant session
            win.reset()
            samples, open_, since = [], False, tick
        elif tick < 400 or rng.random() > 0.04:  # the first 400 ticks: one long segment
            if not open_:
                seg, open_ = seg + 1, True
            a_v, a_w = float(rng.uniform(0.0, 0.01)), float(rng.uniform(-0.005, 0.005))
            y_v = 0.3 * a_v + float(rng.normal(0.0, 2e-4))
            y_w = 0.1 * a_w + float(rng.normal(0.0, 2e-4))
            win.add(tick, a_v, y_v, a_w, y_w)
            samples = [*samples, (tick, seg, a_v, y_v, a_w, y_w)][-window:]
        else:
            win.gap()
            open_ = False
        if rng.random() < 0.05:  # an onset somewhere in the window, earlier or later than now
            since = samples[int(rng.integers(0, len(samples)))][0] if samples else tick
        if (tick % 7 == 0 and not 1000 <= tick < 1100) or tick > 1480:
            _assert_matches(win.fit(since), samples, since)


def test_ticks_that_step_back_are_fitted_by_tick_as_before() -> None:
    """Plant ticks only grow within a session; if they did not, the fits still take exactly
    the samples from the onset's tick on (summed afresh, not kept up to date): with onsets
    fixed or moving forward, the ones the window would keep up to date."""
    rng = np.random.default_rng(7)
    for onsets in ((0,), (112,), (112, 116), (0, 112, 120)):
        win = IsolationWindow(40)
        samples: list[tuple[int, int, float, float, float, float]] = []
        for k, tick in enumerate([*range(100, 130), *range(110, 125)]):
            a_v, a_w = float(rng.uniform(0.0, 0.01)), float(rng.uniform(-0.005, 0.005))
            y_v, y_w = 0.2 * a_v + float(rng.normal(0.0, 2e-4)), float(rng.normal(0.0, 2e-4))
            win.add(tick, a_v, y_v, a_w, y_w)
            samples = [*samples, (tick, 1, a_v, y_v, a_w, y_w)][-40:]
            since = onsets[min(k * len(onsets) // 45, len(onsets) - 1)]
            if k > 5:
                _assert_matches(win.fit(since), samples, since)
