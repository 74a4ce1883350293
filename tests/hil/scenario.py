"""Steps shared by the HIL scenarios: start the pair, send a goal, inject a fault through the
CLIs exactly as a user would, and wait for what the controller reports."""

from __future__ import annotations

import json
from collections.abc import Callable

from controller.core.config import CoreConfig
from controller.core.formation import default_formation
from protocol.codec import from_plain
from protocol.messages import ActiveFault, Event, Mode, Status
from tests.hil.harness import Rig
from tests.netutil import wait_for

ROBOTS = default_formation().robots  # the default fleet's, in formation order
STARTUP_S = 30.0


def start_pair(
    rig: Rig, plant_args: tuple[str, ...] = (), ctl_args: tuple[str, ...] = ()
) -> Status:
    """Plant and controller up, every robot seen (the plant followed) and NOMINAL. The observer
    subscribes before the controller starts, so it sees every event the controller publishes."""
    rig.start_plant("--seed", "2", *plant_args)
    rig.wait_alive("plant", STARTUP_S)
    rig.start_controller(*ctl_args)
    rig.wait_alive("controller", STARTUP_S)
    return wait_status(
        rig,
        lambda s: len(s.robots) == 5 and s.plant_session is not None and all_in(s, Mode.NOMINAL),
        STARTUP_S,
        "every robot seen and nominal",
    )


def all_in(status: Status, mode: Mode, robots: tuple[str, ...] = ROBOTS) -> bool:
    return all(status.robot(r).mode is mode for r in robots)


def wait_status(
    rig: Rig, match: Callable[[Status], bool], timeout_s: float, what: str = ""
) -> Status:
    def probe() -> Status | None:
        status = rig.observer.status()
        return status if status is not None and status.robots and match(status) else None

    return wait_for(probe, timeout_s, what or "a matching controller status")


def goal(rig: Rig, x: float, y: float) -> None:
    proc = rig.controller_cli("goal", str(x), str(y))
    assert proc.returncode == 0, proc.stderr


def inject(rig: Rig, robot: str, kind: str, *args: str) -> ActiveFault:
    """`ftc-plant fault set ... --json`; the fault the plant accepted (with its start time)."""
    return inject_reply(rig, robot, kind, *args)[0]


def inject_reply(rig: Rig, robot: str, kind: str, *args: str) -> tuple[ActiveFault, float]:
    """As `inject`, with the plant time at which the plant handled the request."""
    proc = rig.plant_cli("fault", "set", "--robot", robot, "--kind", kind, *args, "--json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    reply = json.loads(proc.stdout)
    return from_plain(ActiveFault, reply["fault"]), float(reply["t"])


def first_event(rig: Rig, robot: str, to: Mode, after_t: float, timeout_s: float) -> Event:
    return rig.observer.wait_event(
        lambda e: e.robot == robot and e.to_mode is to and e.t >= after_t,
        timeout_s,
        f"{robot} -> {to.value} after t={after_t:.2f}",
    )


# After a robot comes back from STALE its samples are no evidence for the transient hold-off
# (docs/CONTROLLER.md): the drive catches up with a command the predictor did not see.
_CORE = CoreConfig()
RESUME_HOLDOFF_S = _CORE.transient_holdoff_ticks * _CORE.period_s


def detection_latency_s(rig: Rig, robot: str, start_t: float, detected: Event) -> float:
    """Plant time from a fault's start to its detection, counted from the first state that
    could be evidence. A robot at rest, or passing through zero speed, shows no loss: the
    count starts when it last started to truly move at `v_min` (ground truth; a CLI that a
    loaded machine slows down may inject the fault just before the robot reverses). A stall
    past the stale timeout takes the robot STALE (a link event, no fault): the count starts
    again after its hold-off. On an idle machine, injecting into a moving robot, this is
    `detected.t - start_t`."""
    back = [
        e.t
        for e in rig.observer.event_log()
        if e.robot == robot and e.from_mode is Mode.STALE and start_t <= e.t <= detected.t
    ]
    moving_t = rig.observer.moving_since(robot, start_t, detected.t, _CORE.v_min_mps)
    evidence_t = max([start_t, moving_t or start_t, *(t + RESUME_HOLDOFF_S for t in back)])
    # Plant times are whole ticks: 2.5 - 2.4 must read 0.1, not 0.10000000000000009.
    return round(detected.t - evidence_t, 6)


def events(rig: Rig) -> str:
    """Every event so far, one line each, for an assertion's message (a string: pytest shows
    it whole)."""
    return "\n".join(
        f"t={e.t:.2f} {e.robot} {e.from_mode.value}->{e.to_mode.value}: {e.reason}"
        for e in rig.observer.event_log()
    )


FAULT_MODES = (Mode.DETECTED, Mode.COMPENSATED, Mode.SATURATED, Mode.FAILED)


def fault_events(rig: Rig, robots: tuple[str, ...] = ROBOTS) -> list[Event]:
    """Every event that moved one of `robots` into a fault mode. A stall of a loaded machine
    may take a robot STALE and back (link events, reported as such); a fault mode is a claim
    about the robot, and a healthy robot must never get one."""
    return [e for e in rig.observer.event_log() if e.robot in robots and e.to_mode in FAULT_MODES]


def settled(status: Status, robots: tuple[str, ...] = ROBOTS, error_m: float = 0.05) -> bool:
    return all(status.robot(r).settled and status.robot(r).error_m < error_m for r in robots)


def gains_cli(rig: Rig, gamma: float, tier: int = 0) -> tuple[float, float]:
    """(gain, predicted settling time) `ftc-controller gains` gives a robot of `tier`."""
    args = ("gains", "--gamma", repr(gamma), "--tier", str(tier), "--json")
    proc = rig.cli_local("ftc-controller", *args)
    assert proc.returncode == 0, proc.stderr
    answer = json.loads(proc.stdout)
    return float(answer["x"]), float(answer["predicted_settling_s"])
