"""What a slow or flapping Foxglove viewer costs `ftc-controller view` and its other viewers.

    .venv/bin/python -m bench.viz_latency [--seconds 8]

Starts `ftc-plant run` and `ftc-controller run` (the leader driving a goal), then for each
scenario a fresh `ftc-controller view` and a healthy WebSocket viewer subscribed to
`/robots/L/pose`, plus, by scenario, a viewer that subscribes to every channel and never reads
(`slow`), one that connects, subscribes and disconnects in a loop (`flapping`), or both.
Measured, for each scenario:
- latency: from a state's arrival on this process's own Zenoh session to the arrival of the
  frame that shows it at the healthy viewer (the view draws at 25 frames/s, so it includes up to
  one frame period of waiting), p50/p99/max in ms;
- the healthy viewer's frame rate;
- the view's own Zenoh intake: states accepted per second (the plant sends 500/s) and its frame
  work time, from its closing report.
Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from lab.fleet import BIN, Program, free_port, launch, reap
from protocol.codec import decode
from protocol.keys import Keys
from protocol.messages import RobotState
from protocol.session import Role, ZenohSettings, open_session
from tests.viz.wsclient import FoxgloveClient, connect_when_up

FLEET = "vizbench"
SCENARIOS = ("alone", "slow", "flapping", "slow+flapping")
_REPORT = re.compile(
    r"(\d+) frames, (\d+) states, .* frame work p50 (\d+) µs, max (\d+) µs, (\d+) late"
)

FRAME_RATE_HZ = 25.0  # the view's default


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


def scenario(name: str, seconds: float, endpoint: str, workdir: Path) -> dict[str, object]:
    port = free_port()
    argv = [str(BIN / "ftc-controller"), "view", "--port", str(port), "--connect", endpoint]
    view = launch("view", [*argv, "--fleet", FLEET], workdir / f"view-{name}.log")
    url = f"ws://127.0.0.1:{port}"
    stop = threading.Event()
    flaps = 0
    threads: list[threading.Thread] = []
    slow: FoxgloveClient | None = None
    arrivals: dict[float, float] = {}  # L's state t -> monotonic arrival on Zenoh
    try:
        connect_when_up(url, 30.0).close()
        if "slow" in name:
            slow = FoxgloveClient(url)
            slow.wait_advertised(["/fleet/scene"], 10.0)
            slow.subscribe(list(slow.channels))

        def flapper() -> None:
            nonlocal flaps
            while not stop.is_set():
                with FoxgloveClient(url) as c:
                    c.wait_advertised(["/fleet/scene"], 5.0)
                    c.subscribe(list(c.channels))
                flaps += 1

        if "flapping" in name:
            threads.append(threading.Thread(target=flapper, daemon=True))
            threads[-1].start()
        latencies: list[float] = []
        frames = 0
        raw: list[tuple[float, bytes]] = []

        def on_state(sample: zenoh.Sample) -> None:
            # Only a timestamp and a list append: no Zenoh call, no waiting, in the callback.
            raw.append((time.monotonic(), sample.payload.to_bytes()))

        with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
            z.declare_subscriber(Keys(FLEET).state("L"), on_state)
            received = []
            with FoxgloveClient(url) as client:
                client.wait_advertised(["/robots/L/pose"], 10.0)
                client.subscribe(["/robots/L/pose"])
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    got = client.receive(0.5)
                    if got is not None:
                        received.append(got)
            for at, payload in list(raw):
                arrivals[round(decode(payload, RobotState).t, 6)] = at
        for got in received:
            frames += 1
            stamp = got.message.timestamp
            t = round(stamp.seconds + stamp.nanos / 1e9, 6)
            if t in arrivals:
                latencies.append((got.arrived - arrivals[t]) * 1e3)
    finally:
        stop.set()
        for thread in threads:
            thread.join(10.0)
        if slow is not None:
            slow.close()
        view.interrupt()
        reap([view])
    report = _REPORT.findall(view.log.read_text())
    view_frames, states, work_p50, work_max, late = (int(v) for v in report[-1])
    return {
        "scenario": name,
        "latency_ms": {
            "p50": round(_pct(latencies, 0.5), 2),
            "p99": round(_pct(latencies, 0.99), 2),
            "max": round(max(latencies), 2) if latencies else None,
            "samples": len(latencies),
        },
        "healthy_viewer_frames_per_s": round(frames / seconds, 1),
        "flapping_cycles": flaps,
        # States taken in per frame period: 500/s when the view misses none of the plant's.
        "view_states_per_s": round(states / max(view_frames, 1) * FRAME_RATE_HZ, 1),
        "view_frame_work_us": {"p50": work_p50, "max": work_max},
        "view_late_frames": late,
        "view_frames": view_frames,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    programs: list[Program] = []
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        try:
            zflags = ["--fleet", FLEET]
            plant = [str(BIN / "ftc-plant"), "run", "--listen", endpoint, *zflags]
            programs.append(launch("plant", plant, workdir / "plant.log"))
            ctl = [str(BIN / "ftc-controller"), "run", "--connect", endpoint, *zflags]
            programs.append(launch("controller", ctl, workdir / "controller.log"))
            time.sleep(3.0)  # both up (a benchmark, not a test: a fixed settle time is fine)
            goal = [str(BIN / "ftc-controller"), "goal", "40", "0", "--connect", endpoint]
            subprocess.run([*goal, *zflags], check=True, capture_output=True, timeout=30)
            for name in SCENARIOS:
                results.append(scenario(name, args.seconds, endpoint, workdir))
        finally:
            reap(programs)
    print(json.dumps({"seconds": args.seconds, "plant_states_per_s": 500, "results": results}))


if __name__ == "__main__":
    main()
