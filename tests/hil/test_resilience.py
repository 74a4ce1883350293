"""HIL scenarios 6 and 7: either program killed with SIGKILL, and a new one taking over."""

from __future__ import annotations

import time

import pytest
import zenoh

from protocol.codec import decode
from protocol.messages import Mode, RobotState, StateFlag
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import (
    ROBOTS,
    all_in,
    first_event,
    goal,
    inject,
    start_pair,
    wait_status,
)
from tests.netutil import wait_for

pytestmark = [pytest.mark.hil, pytest.mark.timeout(90)]
CMD_TIMEOUT_S = 0.2  # ftc-plant run's default
STALE_TIMEOUT_S = 0.1  # ftc-controller run's default (CoreConfig.stale_timeout_s)
BRAKE_S = 0.1  # from 0.5 m/s at the wheels' 2 m/s² deceleration, with room for the last tick
# Wall-clock allowance for a loaded 2-core machine: scheduling of three processes and the
# observer's own polling between the controller's decision and the test seeing it.
LOADED_MARGIN_S = 1.5


def test_plant_killed_makes_every_robot_stale_and_a_new_plant_resets_estimators(rig: Rig) -> None:
    before = start_pair(rig)
    goal(rig, 4.0, 0.0)
    wait_status(rig, lambda s: s.robot("F2").v > 0.3, 10.0, "F2 moving")
    fault = inject(rig, "F2", "loe", "--gamma", "0.3")
    first_event(rig, "F2", Mode.COMPENSATED, fault.start_t, 5.0)
    plant = next(p for p in rig.programs if p.name == "plant")
    seen = len(rig.observer.event_log())
    killed_at = time.monotonic()
    plant.kill()

    def all_stale() -> list[float] | None:
        stale = {
            e.robot: at for at, e in rig.observer.timed_events()[seen:] if e.to_mode is Mode.STALE
        }
        return [stale[r] for r in ROBOTS] if set(stale) == set(ROBOTS) else None

    arrivals = wait_for(all_stale, 5.0 + LOADED_MARGIN_S, "every robot STALE")
    # The liveliness DELETE arrives in milliseconds, the stale timeout is the backstop: either
    # way the controller decides within stale_timeout_s of its own time.
    late = [round(a - killed_at, 4) for a in arrivals]
    assert max(arrivals) - killed_at <= STALE_TIMEOUT_S + LOADED_MARGIN_S, late
    lost = [e for e in rig.observer.event_log()[seen:] if e.to_mode is Mode.STALE]
    assert all("liveliness" in e.reason or "no fresh state" in e.reason for e in lost), lost

    rig.start_plant("--seed", "3")
    resumed = wait_status(
        rig,
        lambda s: s.plant_session not in (None, before.plant_session) and all_in(s, Mode.NOMINAL),
        20.0,
        "operation resumed on the new plant",
    )
    # F2's estimator was reset with the new session: no loss, nominal gain.
    # (a fresh estimator: whatever it has seen of the new session since is healthy motion)
    assert resumed.robot("F2").gamma_est < 0.01 and resumed.robot("F2").gain == 1.0
    goal(rig, 1.0, 1.0)
    wait_status(rig, lambda s: s.robot("L").v > 0.1, 10.0, "the leader driving again")
    assert_clean_exit(rig.stop_all(), [p for p in rig.programs if p is not plant])


def test_controller_killed_the_plant_stops_every_robot_and_a_new_controller_takes_over(
    rig: Rig,
) -> None:
    before = start_pair(rig)
    goal(rig, 6.0, 0.0)
    wait_for(
        lambda: True if all(abs(t.twist.v) > 0.2 for t in rig.observer.truths().values()) else None,
        15.0,
        "every robot driving",
    )
    flags: dict[str, int] = {}
    rig.observer.session.declare_subscriber(rig.keys.all_states, lambda s: _flag(s, flags))
    controller = next(p for p in rig.programs if p.name == "controller")
    # Plant time, not the wall clock: the command timeout runs on the plant's clock, and a
    # loaded machine may stretch wall time between the kill and the test's polling.
    killed_t = max(t.t for t in rig.observer.truths().values())
    controller.kill()

    def stopped() -> float | None:
        truths = rig.observer.truths()
        still = [t for t in truths.values() if abs(t.twist.v) > 1e-3 or abs(t.twist.w) > 1e-3]
        return min(t.t for t in truths.values()) if len(truths) == 5 and not still else None

    stopped_t = wait_for(stopped, 5.0 + LOADED_MARGIN_S, "every robot stopped by the plant")
    # The last command reached the plant at or before killed_t (+ the truths' delivery lag).
    assert stopped_t - killed_t <= CMD_TIMEOUT_S + BRAKE_S + 0.05, (killed_t, stopped_t)
    wait_for(lambda: True if len(flags) == 5 else None, 2.0, "cmd_timeout in every state")

    rig.start_controller()
    taken = wait_status(
        rig,
        # NOMINAL alone is every robot's mode before the first state: wait for the plant too.
        lambda s: (
            s.session != before.session and s.plant_session is not None and all_in(s, Mode.NOMINAL)
        ),
        20.0,
        "the new controller in charge",
    )
    assert taken.plant_session == before.plant_session  # the same plant, never restarted
    goal(rig, 2.0, 2.0)
    wait_for(
        lambda: True if abs(rig.observer.truths()["L"].twist.v) > 0.1 else None,
        10.0,
        "the leader driving for the new controller",
    )
    assert_clean_exit(rig.stop_all(), [p for p in rig.programs if p is not controller])


def _flag(sample: zenoh.Sample, flags: dict[str, int]) -> None:
    state = decode(sample.payload.to_bytes(), RobotState)
    if state.state_flags & StateFlag.CMD_TIMEOUT:
        flags[state.robot] = state.flags
