"""The live view as a user runs it: `ftc-plant run`, `ftc-controller run` and `ftc-controller view`
as three processes on loopback, and a client speaking the Foxglove WebSocket protocol.

One rig for the module (starting three programs costs seconds on two cores); the tests run in
file order on it, and each waits for conditions, never for a fixed time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from protocol.messages import Mode
from tests.hil.harness import Rig
from tests.hil.scenario import ROBOTS, goal, inject, start_pair, wait_status
from tests.netutil import free_port
from tests.viz.wsclient import FoxgloveClient, connect_when_up, scene_modes

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]
FRAME_RATE_HZ = 25.0
STARTUP_S = 30.0


class LiveRig:
    def __init__(self, rig: Rig, port: int) -> None:
        self.rig = rig
        self.port = port
        self.url = f"ws://127.0.0.1:{port}"


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveRig]:
    with Rig(tmp_path_factory.mktemp("live"), fleet="viz") as rig:
        start_pair(rig)
        port = free_port()
        rig.start(
            "view",
            "ftc-controller",
            ["view", "--port", str(port), "--rate", str(FRAME_RATE_HZ)],
            listen=False,
        )
        connect_when_up(f"ws://127.0.0.1:{port}", STARTUP_S).close()
        yield LiveRig(rig, port)
        codes = rig.stop_all()
        assert all(code == 0 for code in codes.values()), codes


def _client(live: LiveRig, topics: list[str]) -> FoxgloveClient:
    client = FoxgloveClient(live.url)
    client.wait_advertised(topics, 10.0)
    client.subscribe(topics)
    return client


def test_five_robots_arrive_with_the_modes_the_controller_reports(live: LiveRig) -> None:
    with _client(live, ["/fleet/scene", "/controller/status"]) as client:
        assert client.server_info["name"] == "ftc fleet viz"
        expected = {"/tf", "/fleet/scene", "/controller/status", "/controller/events"}
        expected |= {"/plant/faults"} | {f"/robots/{r}/pose" for r in ROBOTS}
        expected |= {f"/robots/{r}/pose_true" for r in ROBOTS}
        assert set(client.channels) == expected
        assert client.channels["/controller/status"]["schemaName"] == "ftc.ControllerStatus"
        assert client.channels["/fleet/scene"]["schemaName"] == "foxglove.SceneUpdate"
        ghosts = {f"ghost/{r}" for r in ROBOTS}  # every desired pose known: the route too
        # Poses may reach the view before the controller's first status: until then a robot's
        # mode is drawn unknown. Wait for a scene that knows both.
        scene = client.until(
            lambda m: (
                m.topic == "/fleet/scene"
                and ghosts <= {e.id for e in m.message.entities}
                and "unknown" not in scene_modes(m.message).values()
            ),
            10.0,
            "a scene with every robot's desired pose and mode",
        )
        status = client.until(lambda m: m.topic == "/controller/status", 10.0, "a status")
        modes = scene_modes(scene.message)
        assert sorted(modes) == sorted(ROBOTS)
        reported = {r: row["mode"] for r, row in status.message["robots"].items()}
        assert modes == reported
        # ... and those are the controller's own, as its Status on Zenoh says.
        on_zenoh = wait_status(live.rig, lambda s: len(s.robots) == 5, 10.0)
        assert reported == {r.robot: r.mode.value for r in on_zenoh.robots}
        ids = {e.id for e in scene.message.entities}
        assert {f"robot/{r}" for r in ROBOTS} <= ids
        assert {f"link/{r}" for r in ROBOTS if r != "L"} <= ids
        assert "route" in ids


def test_a_fault_injected_with_the_cli_turns_up_as_an_event(live: LiveRig) -> None:
    rig = live.rig
    with _client(live, ["/controller/events", "/plant/faults", "/fleet/scene"]) as client:
        goal(rig, 3.0, 0.0)
        wait_status(rig, lambda s: s.robot("F3").v > 0.2, 15.0, "F3 moving")
        fault = inject(rig, "F3", "loe", "--gamma", "0.4")
        log = client.until(
            lambda m: (
                m.topic == "/controller/events"
                and m.message.message.startswith("F3: nominal -> detected")
            ),
            15.0,
            "the detection of F3 in the event log",
        )
        assert log.log_time_ns >= round(fault.start_t * 1e9)
        assert log.message.name == "ftc-controller/F3"
        assert log.message.level == 3  # WARNING
        faults = client.until(
            lambda m: m.topic == "/plant/faults" and m.message["faults"], 10.0, "F3's fault"
        )
        assert faults.message["faults"][0]["robot"] == "F3"
        assert faults.message["faults"][0]["kind"] == "loe"
        assert faults.message["robots"] == {"F3": "loe"}
        scene = client.until(
            lambda m: (
                m.topic == "/fleet/scene"
                and scene_modes(m.message)["F3"] in (Mode.DETECTED.value, Mode.COMPENSATED.value)
            ),
            10.0,
            "F3 drawn in its new mode",
        )
        assert scene_modes(scene.message)["L"] == Mode.NOMINAL.value


def test_a_slow_and_a_flapping_viewer_cost_the_others_nothing(live: LiveRig) -> None:
    """A viewer that subscribes to everything and never reads, and one that connects and
    disconnects in a loop: a third viewer still gets every frame on time, and the plant time
    it sees keeps up with the plant time on Zenoh."""
    stop = threading.Event()
    flaps = 0

    def flapper() -> None:
        nonlocal flaps
        while not stop.is_set():
            with FoxgloveClient(live.url) as c:
                c.wait_advertised(["/fleet/scene"], 5.0)
                c.subscribe(list(c.channels))
            flaps += 1
            stop.wait(0.02)  # about 40 cycles a second: flapping, without starving this test

    slow = _client(live, [])
    slow.subscribe(list(slow.channels))  # ... and never reads a byte
    thread = threading.Thread(target=flapper, daemon=True)
    thread.start()
    try:
        with _client(live, ["/fleet/scene"]) as client:
            client.receive(5.0)
            window_s, started, frames, lag_s = 3.0, time.monotonic(), 0, []
            while time.monotonic() - started < window_s:
                got = client.receive(1.0)
                assert got is not None, "the healthy viewer got nothing for a second"
                frames += 1
                truths = live.rig.observer.truths()  # the test's own Zenoh session
                plant_t = max(t.t for t in truths.values())
                lag_s.append(plant_t - got.log_time_ns / 1e9)
    finally:
        stop.set()
        thread.join(10.0)
        slow.close()
    rate = frames / window_s
    lag_s.sort()
    print(
        f"healthy viewer: {rate:.1f} frames/s, plant-time lag p50 {lag_s[len(lag_s) // 2]:.3f}"
        f" s, max {lag_s[-1]:.3f} s; {flaps} connect/disconnect cycles"
    )
    assert flaps >= 3
    assert rate >= 0.6 * FRAME_RATE_HZ
    assert lag_s[len(lag_s) // 2] < 0.25  # a frame period plus a few ticks
    assert lag_s[-1] < 1.0


def test_a_port_in_use_is_one_clear_line(live: LiveRig) -> None:
    proc = live.rig.cli("ftc-controller", "view", "--port", str(live.port), timeout_s=60)
    assert proc.returncode == 2  # cannot do it as asked: 2 (README, exit codes)
    lines = proc.stderr.strip().splitlines()
    assert len([ln for ln in lines if ln.startswith("error:")]) == 1, proc.stderr
    assert f"cannot serve Foxglove on 127.0.0.1:{live.port}" in proc.stderr
    assert "in use" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_view_stops_cleanly(live: LiveRig) -> None:
    view = next(p for p in live.rig.programs if p.name == "view")
    code, took = view.interrupt()
    assert code == 0, view.tail()
    assert took < 5.0
    assert view.group_gone()
    assert "frames" in view.tail()  # its closing report
