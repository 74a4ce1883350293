"""HIL: the V holds its shape along a route while a fault is injected, detected and compensated
at runtime, and the compensated robot reports what it achieved against what it was promised."""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import pytest

from controller.core.formation import default_formation
from controller.core.kinematics import Pose2
from lab.motion import pairwise_error, places
from protocol.messages import Event, Mode, Status, Trigger
from tests.hil.harness import Rig, assert_clean_exit
from tests.hil.scenario import fault_events, first_event, inject, settled, start_pair, wait_status

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
ROUTE = [(2.5, 0.0), (5.0, 1.5), (7.5, 1.5)]
FROM_ONSET_S = 3.0  # the shape is measured from this long after the fault's onset
# Generous: bench.motion measures mean 2.7 cm, p95 5.9 cm with this fault in lockstep; real time
# on a loaded machine adds late ticks and states.
MEAN_BOUND_M = 0.15
MAX_BOUND_M = 0.40
PROMISE_BAND = 0.2  # achieved within ±20 % of promised (bench.promise measures 0.96-1.01)


def _route_done(status: Status) -> bool:
    return settled(status) and status.robot("L").error_m < 0.05


def test_a_route_with_a_runtime_fault_keeps_the_shape_and_reports_the_promise(
    rig: Rig, tmp_path: Path
) -> None:
    start_pair(rig)
    # The robots start scattered: the V forms at rest first, so that the route measures
    # holding the shape, not forming it.
    wait_status(rig, settled, 40.0, "the V formed at rest")
    path = tmp_path / "route.toml"
    path.write_text("".join(f"[[waypoint]]\nx = {x}\ny = {y}\n\n" for x, y in ROUTE))
    proc = rig.controller_cli("route", str(path))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    wait_status(rig, lambda s: s.robot("L").v > 0.3, 10.0, "the leader driving")
    fault = inject(rig, "F2", "loe", "--gamma", "0.4")
    compensated = first_event(rig, "F2", Mode.COMPENSATED, fault.start_t, 5.0)
    assert abs(compensated.gamma_est - 0.4) <= 0.05, compensated

    ideal = places(default_formation())
    errors: list[float] = []
    seen: set[tuple[int, ...]] = set()
    final: Status | None = None
    deadline = time.monotonic() + 60.0
    while final is None:
        assert time.monotonic() < deadline, "the route was never finished and settled"
        truths = rig.observer.truths()
        stamp = tuple(t.tick for t in truths.values())
        moving = truths and min(t.t for t in truths.values()) >= fault.start_t + FROM_ONSET_S
        if moving and len(truths) == 5 and stamp not in seen:
            seen.add(stamp)
            poses = {r: Pose2(t.pose.x, t.pose.y, t.pose.theta) for r, t in truths.items()}
            errors.append(pairwise_error(poses, ideal))
        status = rig.observer.status()
        if status is not None and _route_done(status):
            final = status
        time.sleep(0.02)
    assert len(errors) >= 20, len(errors)  # the route lasts well beyond the measured start
    assert statistics.fmean(errors) <= MEAN_BOUND_M, (statistics.fmean(errors), max(errors))
    assert max(errors) <= MAX_BOUND_M, max(errors)

    # Then the leg the promise speaks of: a 1 m goal step from the V at rest, with the fault.
    f2 = final.robot("F2")
    assert f2.mode is Mode.COMPENSATED and f2.predicted_settling_s is not None
    x, y = ROUTE[-1]
    # Events are stamped on the plant's clock (Status.t in real time is the controller's):
    # the route's own `settled` notices all came before this plant time, the step's after it.
    stepped = max(t.t for t in rig.observer.truths().values())
    proc = rig.controller_cli("goal", str(x + 1.0), str(y))
    assert proc.returncode == 0, proc.stdout + proc.stderr

    def notice() -> Event | None:
        return next(
            (
                e
                for e in rig.observer.event_log()
                if e.robot == "F2" and e.trigger is Trigger.SETTLED and e.t > stepped
            ),
            None,
        )

    deadline = time.monotonic() + 30.0
    while (settled_notice := notice()) is None:
        assert time.monotonic() < deadline, "F2 never reported settling after the step"
        time.sleep(0.05)
    achieved = settled_notice.achieved_settling_s
    promised = f2.predicted_settling_s
    assert achieved is not None and math.isfinite(achieved)
    assert (1.0 - PROMISE_BAND) * promised <= achieved <= (1.0 + PROMISE_BAND) * promised, (
        achieved,
        promised,
    )
    assert not fault_events(rig, ("L", "F1", "F3", "F4"))
    assert_clean_exit(rig.stop_all(), rig.programs)
