"""State-to-command round trip through ftc-controller, beside a raw Zenoh ping-pong.

    .venv/bin/python bench/latency.py [--ticks 2000] [--robots 5] [--pause-ms 0]

Plays the plant itself (a protocol-level stand-in, so the number is the controller's and the
wire's, not the physics'): publishes the states of tick k for every robot and measures, at the
plant, the time until the commands answering tick k have arrived from an `ftc-controller run
--lockstep` subprocess (lockstep, so the controller ticks on arrival instead of on its own clock).
Then, in the same run, a raw zenoh-python ping-pong between this process and an echo subprocess:
as many messages a round as there are robots, of a state's size. Prints JSON with p50/p99 of
both and their ratio (goal: <= 1.5).

Both clocks start as the first message goes out and stop as the last answer arrives: the
stand-in's building and encoding of its states comes before, its decoding of the commands after
(`bench_encode_p50_us`, `bench_decode_p50_us`), as the raw side's payload is made before and never
decoded. Both sides run their rounds back to back, as lockstep does, or `--pause-ms` apart (a
pause lets the caches go cold and costs each process a wake-up: the same on both sides, or the
ratio compares a hot controller with a cold echo). The echo answers each ping as it arrives,
so its work overlaps the later pings' transit; the controller starts a tick only once its last
state is in, so all of its work adds to the trip. The stand-in sends each tick's TickDone after
its states, as the plant does; the controller needs it only when a state is missing.

Where the round trip goes: the controller's own Status gives the compute time of its ticks
(`core.step` and the publishing of the commands, p50/p99 over the run), and this process times
encoding and publishing a tick's states and decoding its commands; what is left of the round
trip beyond raw Zenoh's is the hand-off between threads and processes (`breakdown`).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import zenoh

from controller.core.formation import default_formation
from protocol.codec import decode, encode
from protocol.keys import Keys
from protocol.messages import Command, Pose, RobotState, Status, TickDone, Twist
from protocol.session import Role, ZenohSettings, open_session

BIN = Path(sys.executable).parent
GOAL_RATIO = 1.5  # the round trip against raw ping-pong, p50 and p99
ROBOTS = default_formation().robots  # the default fleet's, in formation order
ECHO = """
import sys, time, zenoh
from protocol.session import Role, ZenohSettings, open_session
with open_session(ZenohSettings(connect=(sys.argv[1],)), Role.CONNECTOR) as z:
    pub = z.declare_publisher("bench/pong", congestion_control=zenoh.CongestionControl.DROP)
    sub = z.declare_subscriber("bench/ping", lambda s: pub.put(s.payload))
    while True:
        time.sleep(1)
"""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def summary(samples_s: list[float]) -> dict[str, float]:
    us = np.array(samples_s) * 1e6
    return {
        "n": len(us),
        "p50_us": float(np.percentile(us, 50)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(us.max()),
    }


def ftc_round_trips(
    z: zenoh.Session,
    keys: Keys,
    robots: tuple[str, ...],
    ticks: int,
    pause_s: float,
    local: dict[str, list[float]],
) -> list[float]:
    """Round trips, s, `pause_s` apart; `local` collects this side's own work per tick
    (encode, publish, decode), s."""
    pubs = {r: z.declare_publisher(keys.state(r)) for r in robots}
    # As the plant in lockstep: the states, then the TickDone naming the robots sent.
    done_pub = z.declare_publisher(keys.plant_tick)
    cmds = z.declare_subscriber(keys.all_cmds, zenoh.handlers.FifoChannel(1024))
    session = secrets.randbits(64)
    rtts: list[float] = []
    last_cmd: dict[str, int] = {}
    for k in range(ticks):
        t = k * 0.01
        # The plant's building and encoding of its states is the plant's work, not the
        # controller's nor the wire's: done before the clock starts, as the raw ping-pong's
        # payload is made before its clock starts.
        before = time.perf_counter()
        payloads = [
            encode(
                RobotState(
                    r,
                    session,
                    k,
                    k,
                    t,
                    Pose(0.1 * k, 0.0, 0.0),
                    Twist(0.0, 0.0),
                    last_cmd.get(r, -1),
                )
            )
            for r in robots
        ]
        done = encode(TickDone(session, k, t, robots))
        sent = time.perf_counter()
        for r, payload in zip(robots, payloads, strict=True):
            pubs[r].put(payload)
        done_pub.put(done)
        published = time.perf_counter()
        decoding = 0.0
        answered: set[str] = set()
        arrived = sent
        deadline = sent + 1.0
        while len(answered) < len(robots) and time.perf_counter() < deadline:
            sample = cmds.try_recv()
            if sample is None:
                time.sleep(0.00005)
                continue
            # Its arrival ends the round trip if it answers the last robot; decoding it is the
            # plant's work again, timed apart.
            at = time.perf_counter()
            cmd = decode(sample.payload.to_bytes(), Command)
            decoding += time.perf_counter() - at
            if cmd.tick >= k:
                answered.add(cmd.robot)
                last_cmd[cmd.robot] = cmd.seq
                arrived = at
        if len(answered) == len(robots) and k >= 50:  # skip the warm-up
            rtts.append(arrived - sent)
            local["encode"].append(sent - before)
            local["publish"].append(published - sent)
            local["decode"].append(decoding)
        if pause_s:
            time.sleep(pause_s)
    return rtts


def raw_round_trips(
    z: zenoh.Session, payload_bytes: int, per_round: int, n: int, pause_s: float
) -> list[float]:
    """As many messages of the same size per round as the ftc round trip has robots, rounds
    `pause_s` apart."""
    pub = z.declare_publisher("bench/ping", congestion_control=zenoh.CongestionControl.DROP)
    sub = z.declare_subscriber("bench/pong", zenoh.handlers.FifoChannel(1024))
    payload = os.urandom(payload_bytes)
    rtts: list[float] = []
    for i in range(n + 50):
        sent = time.perf_counter()
        for _ in range(per_round):
            pub.put(payload)
        got = 0
        while got < per_round and time.perf_counter() - sent < 1.0:
            if sub.try_recv() is None:
                time.sleep(0.00005)
            else:
                got += 1
        if got == per_round and i >= 50:
            rtts.append(time.perf_counter() - sent)
        if pause_s:
            time.sleep(pause_s)
    return rtts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--robots", type=int, default=5)
    parser.add_argument(
        "--pause-ms",
        type=float,
        default=0.0,
        help="idle between rounds, on both sides (0: back to back, as lockstep runs)",
    )
    args = parser.parse_args()
    robots = ROBOTS[: args.robots]
    ep = f"tcp/127.0.0.1:{free_port()}"
    keys = Keys("bench")
    with open_session(ZenohSettings(listen=(ep,), fleet="bench"), Role.LISTENER) as z:
        controller = subprocess.Popen(
            [str(BIN / "ftc-controller"), "run", "--lockstep", "--connect", ep, "--fleet", "bench"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        echo = subprocess.Popen([sys.executable, "-c", ECHO, ep], start_new_session=True)
        try:
            deadline = time.monotonic() + 20
            while not list(z.liveliness().get(keys.alive_controller, timeout=0.5)):
                if time.monotonic() > deadline:
                    raise SystemExit("controller did not come up")
            status = z.declare_subscriber(keys.controller_status, zenoh.handlers.RingChannel(1))
            local: dict[str, list[float]] = {"encode": [], "publish": [], "decode": []}
            pause_s = args.pause_ms / 1000
            ftc = ftc_round_trips(z, keys, robots, args.ticks, pause_s, local)
            time.sleep(0.3)  # the controller's next Status covers the run's ticks
            last = status.try_recv()
            loop = None if last is None else decode(last.payload.to_bytes(), Status).loop
            payload = len(
                encode(
                    RobotState(
                        "F1", 2**63, 10**6, 10**6, 1e4, Pose(1.0, 2.0, 3.0), Twist(0.5, 0.1), 10**6
                    )
                )
            )
            raw = raw_round_trips(z, payload, len(robots), min(args.ticks, 2000), pause_s)
        finally:
            for proc in (controller, echo):
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
    ftc_s, raw_s = summary(ftc), summary(raw)
    print(
        json.dumps(
            {
                "robots": len(robots),
                "payload_bytes": payload,
                "pause_ms": args.pause_ms,
                "ftc_state_to_command": ftc_s,
                "raw_ping_pong": raw_s,
                "ratio_p50": ftc_s["p50_us"] / raw_s["p50_us"],
                "ratio_p99": ftc_s["p99_us"] / raw_s["p99_us"],
                "goal_ratio": GOAL_RATIO,
                "breakdown": {
                    "controller_compute_p50_us": None if loop is None else loop.compute_p50_us,
                    "controller_compute_p99_us": None if loop is None else loop.compute_p99_us,
                    "bench_encode_p50_us": summary(local["encode"])["p50_us"],
                    "bench_publish_p50_us": summary(local["publish"])["p50_us"],
                    "bench_decode_p50_us": summary(local["decode"])["p50_us"],
                    "rest_p50_us": ftc_s["p50_us"]
                    - raw_s["p50_us"]
                    - (0.0 if loop is None else loop.compute_p50_us),
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
