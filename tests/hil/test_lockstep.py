"""HIL scenario 9: plant and controller in lockstep reproduce a run exactly."""

from __future__ import annotations

from pathlib import Path

import msgpack
import pytest

from protocol.messages import Event, Mode
from tests.hil.harness import Rig

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
SCHEDULE = """
[[fault]]
robot = "F1"
kind = "loe"
gamma = 0.3
at_s = 1.5

[[fault]]
robot = "L"
kind = "loe"
gamma = 0.2
at_s = 2.5
"""


def _lockstep_run(workdir: Path, name: str) -> tuple[list[Event], list[dict[str, object]]]:
    schedule = workdir / "faults.toml"
    schedule.write_text(SCHEDULE)
    record = workdir / f"{name}.ftcrec"
    with Rig(workdir / name) as rig:
        (workdir / name).mkdir(exist_ok=True)
        # Neither side may fall back to the wall clock: the plant waits for every command as
        # long as the test lasts, the controller ticks on the plant's states or TickDone only.
        plant = rig.start_plant(
            "--lockstep",
            "--lockstep-timeout",
            "600",
            "--seed",
            "5",
            "--duration",
            "5",
            "--fault-schedule",
            str(schedule),
        )
        rig.wait_alive("plant")
        controller = rig.start_controller("--lockstep", "--goal", "3,0", "--record", str(record))
        code = plant.proc.wait(timeout=90)  # the plant stops itself at plant time 5 s
        plant.stopped = True
        assert code == 0, plant.tail()
        # The controller's last tick is the one that mourns the plant: every robot STALE.
        rig.observer.wait_event(
            lambda e: e.to_mode is Mode.STALE and e.robot == "F4", 30.0, "the mourning tick"
        )
        code, _ = controller.interrupt()
        assert code == 0
        assert "lockstep timeouts 0" in plant.tail(), plant.tail()
        assert "announced but not received" not in controller.tail(), controller.tail()
        events = rig.observer.event_log()
    with record.open("rb") as f:
        records = [r for r in msgpack.Unpacker(f, raw=False, strict_map_key=False)]
    return events, [r for r in records if r.get("kind") == "tick"]


def _without_sessions(event: Event) -> tuple[object, ...]:
    return (
        event.seq,
        event.tick,
        event.t,
        event.robot,
        event.from_mode,
        event.to_mode,
        event.reason,
        event.gamma_est,
        event.gain,
    )


def _final_poses(ticks: list[dict[str, object]]) -> dict[str, tuple[float, float, float]]:
    last = next(t["in"] for t in reversed(ticks) if t["in"]["states"])  # type: ignore[index]
    assert isinstance(last, dict)
    return {
        s["robot"]: (s["pose"]["x"], s["pose"]["y"], s["pose"]["theta"]) for s in last["states"]
    }


def test_two_lockstep_runs_with_one_seed_are_identical(tmp_path: Path) -> None:
    events_a, ticks_a = _lockstep_run(tmp_path, "a")
    events_b, ticks_b = _lockstep_run(tmp_path, "b")
    assert [e.to_mode for e in events_a if e.robot == "F1"][:2] == [Mode.DETECTED, Mode.COMPENSATED]
    assert any(e.robot == "L" and e.to_mode is Mode.DETECTED for e in events_a)
    assert [_without_sessions(e) for e in events_a] == [_without_sessions(e) for e in events_b]
    # Plant ticks 0..500, every one answered, then one tick for the plant's departure (STALE).
    assert len(ticks_a) == len(ticks_b) == 502
    assert all(e.tick == 501 for e in events_a if e.to_mode is Mode.STALE)
    assert {e.robot for e in events_a if e.to_mode is Mode.STALE} == {"L", "F1", "F2", "F3", "F4"}
    assert _final_poses(ticks_a) == _final_poses(ticks_b)  # exact floats

    # And every tick's commands, bit for bit (the sessions aside).
    def twists(ticks: list[dict[str, object]]) -> list[object]:
        return [[c["twist"] for c in t["out"]["commands"]] for t in ticks]  # type: ignore[index]

    assert twists(ticks_a) == twists(ticks_b)
