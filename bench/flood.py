"""A flood of large messages on every command key (and optionally every state key) while the
plant and the controller run: do their loops keep time, and is every bad message counted?

    .venv/bin/python -m bench.flood [--seconds 3] [--rate 1000] [--size 65536]
                                    [--keys cmd|all|sink]

Starts `ftc-plant run` and `ftc-controller run` as separate processes on a free loopback port,
waits until every robot is NOMINAL, then measures two phases of `--seconds` each: idle, and with
a flooder process putting `--rate` msgpack maps of `--size` bytes per second on each robot's
command key (`--keys all`: on its state key too; `--keys sink`: the same flood, on keys only a
third process reads, the control experiment: what the flooder's own CPU costs the machine). For
each phase: the plant's late steps, the controller's overruns, both programs' rejected counts and
resident memory, and what was sent. Prints JSON. Goal (docs/PLANT.md): late steps and overruns
under the flood at their level under the control flood.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import msgpack
import zenoh

from controller.core.formation import default_formation
from lab.fleet import BIN, Program, free_port, launch, reap
from protocol.codec import decode
from protocol.keys import Keys
from protocol.messages import Mode, PlantStatus, Status
from protocol.session import Role, ZenohSettings, open_session

FLEET = "flood"
ROBOTS = default_formation().robots  # the default fleet's, in formation order


def payload(size: int) -> bytes:
    """A msgpack map of exactly `size` bytes (at least a few dozen): an envelope that looks
    like a command, then thousands of small entries, so that decoding it all costs the most."""
    body: dict[str, object] = {"v": 1, "type": "command"}
    i = 0
    while len(msgpack.packb(body)) < size - 16:
        body[f"k{i}"] = i
        i += 1
    raw: bytes = msgpack.packb(body)
    pad = size - len(raw)
    if pad > 0:  # one more string entry makes up the exact size
        for n in range(pad, 0, -1):
            trial = dict(body, z="x" * n)
            packed: bytes = msgpack.packb(trial)
            if len(packed) <= size:
                raw = packed
                break
    return raw


def flooder(endpoint: str, keys_kind: str, rate: float, size: int, seconds: float) -> None:
    """Run as a subprocess: put the payload on every key at `rate` per key, print the count."""
    keys = Keys(FLEET)
    targets = [keys.cmd(r) for r in ROBOTS]
    if keys_kind == "all":
        targets += [keys.state(r) for r in ROBOTS]
    if keys_kind == "sink":
        targets = [f"{keys.prefix}/sink/{r}" for r in ROBOTS]
    data = payload(size)
    sent = 0
    with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
        pubs = [z.declare_publisher(k) for k in targets]
        time.sleep(0.5)  # let the links form
        start = time.monotonic()
        n = 0
        while (now := time.monotonic()) < start + seconds:
            due = start + n / rate
            if now < due:
                time.sleep(due - now)
            for pub in pubs:
                pub.put(data)
                sent += 1
            n += 1
    print(json.dumps({"sent": sent, "per_key_hz": n / seconds, "payload_bytes": len(data)}))


def sink(endpoint: str) -> None:
    """Run as a subprocess: read the control flood, as cheaply as a receiver can."""
    with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
        sub = z.declare_subscriber(f"{Keys(FLEET).prefix}/sink/*", zenoh.handlers.RingChannel(64))
        while True:
            while sub.try_recv() is not None:
                pass
            time.sleep(0.01)


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


class Watch:
    """The newest Status and PlantStatus."""

    def __init__(self, z: zenoh.Session, keys: Keys) -> None:
        self._status = z.declare_subscriber(keys.controller_status, zenoh.handlers.RingChannel(1))
        self._plant = z.declare_subscriber(keys.plant_status, zenoh.handlers.RingChannel(1))
        self.status: Status | None = None
        self.plant: PlantStatus | None = None

    def poll(self) -> None:
        while (s := self._status.try_recv()) is not None:
            self.status = decode(s.payload.to_bytes(), Status)
        while (s := self._plant.try_recv()) is not None:
            self.plant = decode(s.payload.to_bytes(), PlantStatus)

    def fresh(self, timeout_s: float = 5.0) -> tuple[Status, PlantStatus]:
        """A Status and a PlantStatus both published after this call."""
        self.poll()
        self.status, self.plant = None, None
        deadline = time.monotonic() + timeout_s
        while self.status is None or self.plant is None:
            if time.monotonic() > deadline:
                raise SystemExit("no fresh status from both programs")
            time.sleep(0.02)
            self.poll()
        return self.status, self.plant


def snapshot(watch: Watch, plant: Program, controller: Program) -> dict[str, Any]:
    status, plant_status = watch.fresh()
    return {
        "late_steps": plant_status.late_steps,
        "overruns": status.loop.overruns,
        "plant_rejected": {r.reason.value: r.count for r in plant_status.rejected},
        "controller_rejected": {r.reason.value: r.count for r in status.rejected},
        "stale_robots": sum(r.mode is Mode.STALE for r in status.robots),
        "plant_rss_mb": round(rss_mb(plant.pid), 1),
        "controller_rss_mb": round(rss_mb(controller.pid), 1),
    }


def delta(after: dict[str, Any], before: dict[str, Any]) -> dict[str, Any]:
    def sub(a: dict[str, int], b: dict[str, int]) -> dict[str, int]:
        return {k: a[k] - b.get(k, 0) for k in a if a[k] - b.get(k, 0)}

    return {
        "late_steps": after["late_steps"] - before["late_steps"],
        "overruns": after["overruns"] - before["overruns"],
        "plant_rejected": sub(after["plant_rejected"], before["plant_rejected"]),
        "controller_rejected": sub(after["controller_rejected"], before["controller_rejected"]),
        "stale_robots_after": after["stale_robots"],
        "plant_rss_mb": after["plant_rss_mb"],
        "controller_rss_mb": after["controller_rss_mb"],
    }


def measure(args: argparse.Namespace, workdir: Path) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    zflags = ["--fleet", FLEET]
    programs: list[Program] = []
    try:
        plant = launch(
            "plant", [str(BIN / "ftc-plant"), "run", "-l", endpoint, *zflags], workdir / "p.log"
        )
        programs.append(plant)
        with open_session(ZenohSettings(connect=(endpoint,), fleet=FLEET), Role.CONNECTOR) as z:
            watch = Watch(z, Keys(FLEET))
            argv = [str(BIN / "ftc-controller"), "run", "-e", endpoint, *zflags]
            controller = launch("controller", argv, workdir / "c.log")
            programs.append(controller)
            deadline = time.monotonic() + 30.0
            while not (
                watch.status is not None
                and len(watch.status.robots) == len(ROBOTS)
                and all(r.mode is Mode.NOMINAL for r in watch.status.robots)
            ):
                if time.monotonic() > deadline:
                    raise SystemExit(f"the pair did not come up: see {workdir}")
                time.sleep(0.05)
                watch.poll()
            time.sleep(1.0)  # past start-up
            start = snapshot(watch, plant, controller)
            time.sleep(args.seconds)
            idle = snapshot(watch, plant, controller)
            if args.keys == "sink":
                sink_argv = [sys.executable, "-m", "bench.flood", "--sink", endpoint]
                programs.append(launch("sink", sink_argv, workdir / "s.log"))
                time.sleep(1.0)
            flood_argv = [sys.executable, "-m", "bench.flood", "--flooder", endpoint]
            flood_argv += ["--keys", args.keys, "--rate", str(args.rate), "--size", str(args.size)]
            flood_argv += ["--seconds", str(args.seconds)]
            flood = launch("flooder", flood_argv, workdir / "f.log")
            programs.append(flood)
            flood.proc.wait(timeout=args.seconds + 60)
            flooded = snapshot(watch, plant, controller)
            sent = json.loads(flood.tail(1))
            time.sleep(2.0)
            recovered = snapshot(watch, plant, controller)
    finally:
        reap(programs)
    return {
        "seconds": args.seconds,
        "flood": {"keys": args.keys, "rate_per_key_hz": args.rate, **sent},
        "idle": delta(idle, start),
        "flooded": delta(flooded, idle),
        "after_2_s": {"stale_robots": recovered["stale_robots"]},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rate", type=float, default=1000.0, help="messages/s on each key")
    parser.add_argument("--size", type=int, default=64 * 1024, help="bytes per message")
    parser.add_argument("--keys", choices=("cmd", "all", "sink"), default="cmd")
    parser.add_argument("--flooder", metavar="ENDPOINT", help=argparse.SUPPRESS)
    parser.add_argument("--sink", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.sink:
        sink(args.sink)
        return 0
    if args.flooder:
        flooder(args.flooder, args.keys, args.rate, args.size, args.seconds)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(measure(args, Path(tmp)), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
