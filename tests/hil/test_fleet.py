"""HIL scenarios of issue 11: what real fleets meet, injected from outside on one shared pair.

One controller per fleet (a second one refused, `--takeover` makes the old one stand down), one
plant per fleet (a second plant's states refused and reported, the first one followed until it
is gone), sequence numbers that cannot be poisoned (a forged command and a forged state), a
robot not obeying reported, a lossy link visible without flapping, and SIGHUP closing both
programs in order. The scenarios run in file order on one rig (module scope): each leaves the
pair running, controlled by the newest controller, for the next.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from lab.fleet import STOP_BOUND_S, Program
from protocol.codec import decode, encode
from protocol.errors import RejectReason
from protocol.messages import Command, Mode, Pose, RobotState, StateFlag, Status, Twist
from protocol.receive import RESYNC_S
from tests.hil.harness import Rig
from tests.hil.scenario import ROBOTS, STARTUP_S, all_in, start_pair, wait_status
from tests.netutil import endpoint, free_port, wait_for

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
ROGUE_SESSION = 0xBAD5E55


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    with Rig(tmp_path_factory.mktemp("fleet"), fleet="fleet") as rig:
        rig.workdir.joinpath("old.rec").write_bytes(b"an earlier recording")
        start_pair(rig, ctl_args=("--record", str(rig.workdir / "run.rec")))
        yield rig


def _controllers(rig: Rig) -> list[Program]:
    return [p for p in rig.programs if p.name == "controller" and p.alive()]


def _plant_status(rig: Rig, match: object, timeout_s: float, what: str):  # type: ignore[no-untyped-def]
    def probe():  # type: ignore[no-untyped-def]
        s = rig.observer.plant_status()
        return s if s is not None and match(s) else None  # type: ignore[operator]

    return wait_for(probe, timeout_s, what)


def _rejected(status: object, reason: RejectReason) -> int:
    return status.rejected_count(reason)  # type: ignore[attr-defined, no-any-return]


def test_a_second_controller_is_refused_and_leaves_an_existing_recording_alone(rig: Rig) -> None:
    old = rig.workdir / "old.rec"
    before = old.read_bytes()
    proc = rig.cli("ftc-controller", "run", "--record", str(old), timeout_s=30.0)
    assert proc.returncode == 2, proc.stderr
    assert "another controller is running on fleet 'fleet'" in proc.stderr
    assert "--takeover" in proc.stderr and "Traceback" not in proc.stderr
    assert old.read_bytes() == before
    assert len(_controllers(rig)) == 1


# The default formation and F9, a robot the plant does not have.
WITH_F9 = "".join(
    f'[[robot]]\nid = "{rid}"\n' + (f'parent = "{p}"\ndx = {dx}\ndy = {dy}\n' if p else "")
    for rid, p, dx, dy in (
        ("L", None, 0, 0), ("F1", "L", -1.0, 1.0), ("F2", "L", -1.0, -1.0),
        ("F3", "F1", -1.0, 1.0), ("F4", "F2", -1.0, -1.0), ("F9", "F4", -1.0, -1.0),
    )
)  # fmt: skip


def test_takeover_makes_the_old_controller_stand_down_and_exit_0(rig: Rig) -> None:
    (old,) = _controllers(rig)
    before = rig.observer.fresh_status()
    formation = rig.workdir / "with-f9.toml"
    formation.write_text(WITH_F9)
    new = rig.start_controller("--takeover", "--formation", str(formation))
    assert old.proc.wait(timeout=20) == 0
    old.stopped = True
    assert "standing down: controller" in old.tail() and "stood down for" in old.tail()
    taken = wait_status(
        rig,
        lambda s: s.session not in (before.session,) and all_in(s, Mode.NOMINAL),
        STARTUP_S,
        "the new controller in charge",
    )
    plant = _plant_status(
        rig, lambda p: p.controller_session == taken.session, 10.0, "the plant obeying it"
    )
    # The old one stopped before the new one started: the plant never saw the two at once.
    assert _rejected(plant, RejectReason.SESSION_CONFLICT) == 0
    assert "took over from" in new.tail(200)
    # A formation robot the plant does not have is stale, and the controller says why.
    wait_for(
        lambda: "robot F9 of the formation: no state" in new.tail(200) or None,
        10.0,
        "the warning about F9",
    )
    assert rig.observer.fresh_status().robot("F9").mode is Mode.STALE
    # The recording of the old one is complete and replays bit for bit.
    replay = rig.cli_local("ftc-controller", "replay", str(rig.workdir / "run.rec"))
    assert replay.returncode == 0, replay.stderr


def _put_commands(z: zenoh.Session, rig: Rig, session: int, seq0: int, n: int) -> None:
    for k in range(n):
        for robot in ROBOTS:
            cmd = Command(robot, session, seq0 + k, 10**9, Twist(0.8, 2.0))
            z.put(rig.keys.cmd(robot), encode(cmd))
        time.sleep(0.01)


def test_a_rogue_controller_is_refused_counted_and_shown(rig: Rig) -> None:
    z = rig.observer.session
    in_effect: list[int] = []
    sub = z.declare_subscriber(
        rig.keys.all_states,
        lambda s: in_effect.append(decode(s.payload.to_bytes(), RobotState).cmd_seq),
    )
    _put_commands(z, rig, ROGUE_SESSION, 10**12, 50)
    plant = _plant_status(
        rig,
        lambda p: (
            p.other_controller_session == ROGUE_SESSION
            and _rejected(p, RejectReason.SESSION_CONFLICT) == 50 * len(ROBOTS)
        ),
        10.0,
        "every rogue command refused as session_conflict",
    )
    sub.undeclare()
    assert plant.controller_session == rig.observer.fresh_status().session
    assert in_effect and max(in_effect) < 10**12  # no robot ever obeyed the rogue


def test_one_forged_command_seq_does_not_silence_a_robot(rig: Rig) -> None:
    z = rig.observer.session
    status = rig.observer.fresh_status()
    got: list[Command] = []
    sub = z.declare_subscriber(
        rig.keys.cmd("F1"), lambda s: got.append(decode(s.payload.to_bytes(), Command))
    )
    wait_for(lambda: got or None, 5.0, "a command of the controller")
    sub.undeclare()
    # The controller's own session, the largest seq there is.
    forged = Command("F1", status.session, 2**63 - 1, 10**9, Twist(0.0, 0.0))
    z.put(rig.keys.cmd("F1"), encode(forged))
    _plant_status(
        rig,
        lambda p: _rejected(p, RejectReason.SEQ_JUMP) == 1,
        10.0,
        "the forged seq refuted by the real stream",
    )
    flags: list[int] = []
    sub = z.declare_subscriber(
        rig.keys.state("F1"), lambda s: flags.append(decode(s.payload.to_bytes(), RobotState).flags)
    )
    wait_for(lambda: len(flags) >= 50 or None, 5.0, "states of F1")
    sub.undeclare()
    assert not any(f & StateFlag.CMD_TIMEOUT for f in flags)  # it obeys the controller still


def test_forged_states_neither_silence_nor_hijack_a_robot(rig: Rig) -> None:
    z = rig.observer.session
    got: list[RobotState] = []
    sub = z.declare_subscriber(
        rig.keys.state("F2"), lambda s: got.append(decode(s.payload.to_bytes(), RobotState))
    )
    real = wait_for(lambda: got[-1] if got else None, 5.0, "a state of F2")
    sub.undeclare()
    seen = len(rig.observer.event_log())
    forged_seq = RobotState(
        "F2", real.session, 2**63 - 1, real.tick, real.t, Pose(50.0, 50.0, 0.0), real.twist, -1
    )
    forged_session = RobotState(
        "F2", 0xF0F0, 0, real.tick, real.t, Pose(-50.0, 0.0, 0.0), real.twist, -1
    )
    z.put(rig.keys.state("F2"), encode(forged_seq))
    z.put(rig.keys.state("F2"), encode(forged_session))
    later = wait_status(
        rig,
        lambda s: (
            s.rejected_count(RejectReason.SEQ_JUMP) == 1
            and s.rejected_count(RejectReason.SESSION_CONFLICT) >= 1
        ),
        10.0,
        "both forgeries refused",
    )
    assert later.other_plant_session == 0xF0F0 and later.plant_session == real.session
    time.sleep(0.5)  # any effect would show as an event within a few ticks
    assert [e for e in rig.observer.event_log()[seen:] if e.robot == "F2"] == []
    assert all_in(rig.observer.fresh_status(), Mode.NOMINAL)


class _Rogue:
    """Commands of another controller session to every robot but `spare`, at 100 Hz: zero
    speed, so that the robots stay where they are."""

    def __init__(self, z: zenoh.Session, rig: Rig, session: int, spare: str) -> None:
        self._z, self._rig, self._session, self._spare = z, rig, session, spare
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        seq = 0
        while not self._stop.is_set():
            for robot in ROBOTS:
                if robot != self._spare:
                    cmd = Command(robot, self._session, seq, 10**9, Twist(0.0, 0.0))
                    self._z.put(self._rig.keys.cmd(robot), encode(cmd))
            seq += 1
            time.sleep(0.01)

    def __enter__(self) -> _Rogue:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def test_a_robot_not_obeying_is_reported_by_the_controller(rig: Rig) -> None:
    (controller,) = _controllers(rig)
    ours = rig.observer.fresh_status().session
    rogue = ROGUE_SESSION + 1
    with _Rogue(rig.observer.session, rig, rogue, spare="F3"):
        # The controller falls silent for longer than the plant waits for it (SIGSTOP, as a
        # hung process would): the rogue, which kept sending, is obeyed from then on, fleet-wide.
        controller.proc.send_signal(signal.SIGSTOP)
        time.sleep(RESYNC_S + 0.5)
        controller.proc.send_signal(signal.SIGCONT)
        _plant_status(
            rig,
            lambda p: p.controller_session == rogue and p.other_controller_session == ours,
            10.0,
            "the plant obeying the rogue, refusing the controller",
        )
        # F3 gets no command the plant accepts: it brakes and says so; the controller shows it.
        flagged = wait_status(
            rig,
            lambda s: s.robot("F3").link is not None and s.robot("F3").link.cmd_timeout,  # type: ignore[union-attr]
            10.0,
            "F3's command timeout in the controller's status",
        )
        assert flagged.robot("F1").link is not None and not flagged.robot("F1").link.cmd_timeout
        wait_for(
            lambda: "F3 reports a command timeout" in controller.tail(200) or None,
            10.0,
            "the controller's warning",
        )
    # The rogue stops: after a second of its silence the plant obeys the controller again.
    _plant_status(rig, lambda p: p.controller_session == ours, 10.0, "the controller obeyed again")
    wait_status(
        rig,
        lambda s: (
            all_in(s, Mode.NOMINAL)
            and all(r.link is not None and not r.link.cmd_timeout for r in s.robots)
        ),
        20.0,
        "every robot obeying the controller again",
    )


def test_a_lossy_link_is_visible_and_does_not_flap(rig: Rig) -> None:
    seen = len(rig.observer.event_log())
    proc = rig.plant_cli(
        "fault", "set", "--robot", "F4", "--kind", "drop", "--probability", "0.9",
        "--duration", "5",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr

    def lossy(s: Status) -> bool:
        link = s.robot("F4").link
        return link is not None and link.lost > 50 and link.rate_hz < 30

    worst = wait_status(rig, lossy, 10.0, "F4's losses shown")
    assert worst.robot("F4").link is not None
    wait_for(
        lambda: True if rig.plant_cli("fault", "list").stdout.startswith("no faults") else None,
        15.0,
        "the drop fault over",
    )
    wait_status(rig, lambda s: all_in(s, Mode.NOMINAL), 10.0, "F4 back")
    f4 = [e for e in rig.observer.event_log()[seen:] if e.robot == "F4"]
    assert len(f4) <= 6, [(e.from_mode.value, e.to_mode.value, round(e.t, 2)) for e in f4]
    assert all(e.to_mode in (Mode.STALE, Mode.NOMINAL) for e in f4)  # no false fault alarm


def test_a_second_plant_is_refused_and_the_first_followed_until_it_is_gone(rig: Rig) -> None:
    first = rig.observer.fresh_status()
    port = free_port()
    second = rig.start(
        "plant-b", "ftc-plant", ["run", "--seed", "9", "--listen", endpoint(port)], listen=False
    )
    shown = wait_status(
        rig,
        lambda s: (
            s.other_plant_session is not None
            and s.rejected_count(RejectReason.SESSION_CONFLICT)
            > first.rejected_count(RejectReason.SESSION_CONFLICT) + 50
        ),
        STARTUP_S,
        "the second plant's states refused",
    )
    assert shown.plant_session == first.plant_session and all_in(shown, Mode.NOMINAL)
    code, _ = second.interrupt()
    assert code == 0
    time.sleep(2 * RESYNC_S)
    after = rig.observer.fresh_status()
    assert after.plant_session == first.plant_session and all_in(after, Mode.NOMINAL)


def test_sighup_stops_both_programs_in_order(rig: Rig) -> None:
    (controller,) = _controllers(rig)
    z = rig.observer.session
    last: dict[str, Command] = {}
    sub = z.declare_subscriber(
        rig.keys.all_cmds,
        lambda s: last.__setitem__((c := decode(s.payload.to_bytes(), Command)).robot, c),
    )
    wait_for(lambda: len(last) >= len(ROBOTS) or None, 5.0, "commands to every robot")
    start = time.monotonic()
    controller.proc.send_signal(signal.SIGHUP)
    assert controller.proc.wait(timeout=STOP_BOUND_S + 3) == 0
    controller.stopped = True
    assert time.monotonic() - start < STOP_BOUND_S
    time.sleep(0.2)
    sub.undeclare()
    assert all(c.twist.v == 0.0 and c.twist.w == 0.0 for c in last.values())  # zero, last
    tail = controller.tail(20)
    assert "session closed (stopped by SIGHUP)" in tail and "every robot commanded" in tail
    # The program ran on the compiled core that `make test` built (controller.native).
    assert "; core: compiled" in controller.log.read_text(errors="replace")
    for plant in [p for p in rig.programs if p.name == "plant" and p.alive()]:
        plant.proc.send_signal(signal.SIGHUP)
        assert plant.proc.wait(timeout=STOP_BOUND_S + 3) == 0
        plant.stopped = True
        assert "session closed (stopped by SIGHUP)" in plant.tail(5)
        # And the plant on its compiled build (plant.native).
        assert "; plant: compiled" in plant.log.read_text(errors="replace")
