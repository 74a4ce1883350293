"""The words of every Event's `reason`: what the controller saw, for the people reading the log.
Programs read `Event.trigger`; nothing parses these. This module knows nothing but numbers."""

from __future__ import annotations

from controller.core.config import CoreConfig
from controller.core.estimator import Fit
from controller.core.gains import GainResolution
from controller.core.student import critical
from protocol.messages import FaultReport


def _bypass(parent: str | None) -> str:
    return f"children re-reference to {parent}" if parent else "goal passes on"


def detect(
    cfg: CoreConfig,
    onset_tick: int,
    fit: Fit,
    floor_m: float,
    *,
    rotation: bool = False,
) -> str:
    what = "rotation" if rotation else "translation"
    z = critical(cfg.detect_z, fit.dof)
    return (
        f"{what} loss since tick {onset_tick}: fit {fit.slope:.3f} ± {fit.se:.3f} over "
        f"{fit.samples} samples (threshold {cfg.detect_threshold:g} + {z:.3g} se, "
        f"noise floor {floor_m * 1e3:.3f} mm)"
    )


def bias(report: FaultReport) -> str:
    return (
        f"the measured pose stepped by ({report.bias_x_m or 0.0:+.3f} m, "
        f"{report.bias_y_m or 0.0:+.3f} m, {report.bias_theta_rad or 0.0:+.3f} rad), which no "
        "command explains: sensor bias, subtracted from its poses; gain unchanged"
    )


def bias_gone() -> str:
    return "a later step cancelled the sensor bias held: its poses are taken as measured again"


def fail(cfg: CoreConfig, gamma: float, run: int, parent: str | None) -> str:
    return (
        f"γ̂ {gamma:.3f} ≥ γ_fail {cfg.gamma_fail:g} for {run} excited ticks: stopping; "
        + _bypass(parent)
    )


def clear(cfg: CoreConfig, gamma: float, run: int) -> str:
    return f"γ̂ {gamma:.3f} < {cfg.clear_threshold:g} for {run} excited ticks"


def resolution(why: str, gamma: float, se: float, samples: int, res: GainResolution) -> str:
    if res.saturated and not res.feasible:
        detail = f"y_target {res.target_settling_s:g} s ≤ floor c {res.c:.3f} s: gain x_max"
    elif res.saturated:
        detail = f"needs x {res.x_raw:.3f} > x_max: gain x_max"
    else:
        detail = f"gain {res.x:.3f} for y_target {res.target_settling_s:g} s"
    return f"{why}: γ̂ {gamma:.3f} (se {se:.4f}, {samples} samples); {detail}"


def stuck(
    cfg: CoreConfig, frozen: tuple[float, float], drive: tuple[float, float], parent: str | None
) -> str:
    return (
        f"measured twist frozen at v {frozen[0]:.3f} m/s, w {frozen[1]:.3f} rad/s for "
        f"{cfg.stuck_window_ticks} ticks while the drive should deliver "
        f"v {drive[0]:.3f}, w {drive[1]:.3f}: no gain can help; stopping, " + _bypass(parent)
    )


def recover(cfg: CoreConfig, slope: float, se: float, samples: int) -> str:
    return (
        f"probe move: γ̂ {slope:.3f} ± {se:.3f} over {samples} samples "
        f"< γ_fail {cfg.gamma_fail:g}, and its motion followed the commands"
    )


def contact(cfg: CoreConfig, other: str, distance_m: float) -> str:
    return (
        f"within {distance_m:.3f} m of {other} (contact distance "
        f"{cfg.contact_distance_m:g} m): its samples are not evidence until "
        f"{cfg.contact_holdoff_ticks} ticks after they part"
    )


def lose(cfg: CoreConfig, plant_alive: bool, quiet_s: float, ever_seen: bool) -> str:
    if not plant_alive:
        return "the plant's liveliness token is gone"
    if not ever_seen:
        return f"no state yet after {quiet_s:.3f} s"
    return f"no fresh state for {quiet_s:.3f} s (timeout {cfg.stale_timeout_s:g} s)"
