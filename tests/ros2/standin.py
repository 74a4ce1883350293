"""A ROS-shaped stand-in fleet for the loopback HIL tests: the pymunk simulator behind a front
end that speaks like robots on rmw_zenoh (or behind zenoh-bridge-ros2dds), run as its own
process: `python -m tests.ros2.standin --connect EP --write-robots FILE --report FILE ...`.

Each simulated robot publishes `nav_msgs/msg/Odometry` on `<ns>/odom` at `--rate`, in its own
odometry frame (the pose where it started), stamped with the fleet's clock, with rmw_zenoh's
33-byte attachment (rmw_zenoh form); and takes `cmd_vel` (Twist or TwistStamped as the robots
file it writes says). Everything here is written independently of the adapter: the keys from
rmw_zenoh's documented format, the payloads with mcap-ros2-support (never rosbags), the
attachments with zenoh's own serializer. Every sample received in the ROS key space is checked
(exact key, attachment form, sequence numbers from 1 per publisher, one GID per publisher,
source time, payload bytes canonical and of the right type) and every violation is reported.

The robots are ideal actuators: a cmd_vel acts from the odometry instant it answers, constant
over the step, and their acceleration limit is above the controller's, so they deliver it
unchanged. After
publishing sample k the fleet waits until each robot whose odometry went out got a cmd_vel
(from the first answer on; at most ANSWER_WAIT_S: on a loaded machine the answer may take
longer than a period, and the fleet then falls behind the wall clock and catches up; its
stamps are its own clock's), then
steps the physics one period with the newest command of each. docs/ROS2.md says what a real
robot adds (its actuation delay).

A queryable `standin/control` takes JSON: {"op": "silence"|"resume", "robot": ID} and
{"op": "report"}; the report (also written to --report at exit) is JSON. Exits 0 on SIGINT.
"""

from __future__ import annotations

import argparse
import json
import math
import secrets
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import zenoh
import zenoh.ext as ze
from rosbags.typesys import Stores, get_typestore

from plant.pacing import Deadlines
from plant.scene import parse_scene
from plant.sim import Simulator
from protocol.messages import Command, Twist
from protocol.session import Role, ZenohSettings, open_session
from tests.ros2 import msgdefs

NAMESPACES = {"L": "/tb1", "F1": "/tb2", "F2": "/tb3", "F3": "/tb4", "F4": "/tb5"}
CMD_TYPES = {"L": "TwistStamped", "F1": "Twist", "F2": "TwistStamped", "F3": "Twist", "F4": "Twist"}
TRACK_M = 0.30  # the default scene's wheel separation
CONTROL_KEY = "standin/control"
MAX_VIOLATIONS = 50
ACCEL_RADPS2 = 10 * 40.0  # 10x the controller's default model (40 rad/s^2)
ANSWER_WAIT_S = 0.5  # longest wait for the adapter's answer to one odometry sample
QUIET_S = 0.08  # no cmd_vel for this long: every answer to past samples is in (< any silence)


def _dds(msg: str) -> str:
    package, kind, name = msg.split("/")
    return f"{package}::{kind}::dds_::{name}_"


@dataclass
class Checker:
    """Checks every sample the fleet receives; thread-safe (called from Zenoh callbacks)."""

    form: str
    cmd_keys: dict[str, str]  # exact expected key -> robot
    cmd_types: dict[str, str]  # robot -> ROS type name
    own_keys: set[str]
    lock: threading.Lock = field(default_factory=threading.Lock)
    violations: list[str] = field(default_factory=list)
    violation_count: int = 0
    received: dict[str, int] = field(default_factory=dict)  # robot -> valid cmd_vel samples
    newest: dict[str, tuple[float, float]] = field(default_factory=dict)
    gids: dict[str, bytes] = field(default_factory=dict)
    last_seq: dict[bytes, int] = field(default_factory=dict)
    arrived: threading.Condition = field(default_factory=threading.Condition)

    def _violate(self, text: str) -> None:
        self.violation_count += 1
        if len(self.violations) < MAX_VIOLATIONS:
            self.violations.append(text)

    def on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key in self.own_keys:
            return
        with self.lock:
            robot = self.cmd_keys.get(key)
            if robot is None:
                self._violate(f"sample on unexpected key {key}")
                return
            attachment = sample.attachment
            if self.form == "rmw_zenoh":
                if attachment is None:
                    self._violate(f"{key}: no attachment (an rmw_zenoh subscriber drops it)")
                    return
                raw = attachment.to_bytes()
                if len(raw) != 33:
                    self._violate(f"{key}: attachment of {len(raw)} bytes, not 33")
                    return
                seq, t_ns, gid = ze.z_deserialize(
                    tuple[ze.Int64, ze.Int64, bytes], zenoh.ZBytes(raw)
                )
                if len(gid) != 16:
                    self._violate(f"{key}: GID of {len(gid)} bytes")
                    return
                if self.gids.setdefault(robot, gid) != gid:
                    self._violate(f"{key}: a second publisher GID {gid.hex()}")
                expected = self.last_seq.get(gid, 0) + 1
                if seq != expected:
                    self._violate(f"{key}: sequence number {seq}, expected {expected}")
                self.last_seq[gid] = seq
                if abs(t_ns - time.time_ns()) > 5e9:
                    self._violate(f"{key}: source time {t_ns} is not now")
            elif attachment is not None:
                self._violate(f"{key}: an attachment on a ros2dds key")
            payload = sample.payload.to_bytes()
            ros_type = self.cmd_types[robot]
            try:
                msg = msgdefs.decoder(ros_type)(payload)
            except Exception as exc:  # any decoding failure is the adapter's fault
                self._violate(f"{key}: payload is not a {ros_type}: {exc}")
                return
            twist = msg.twist if ros_type.endswith("TwistStamped") else msg
            canonical = (
                msgdefs.encoder(ros_type)(
                    {
                        "header": {
                            "stamp": {
                                "sec": msg.header.stamp.sec,
                                "nanosec": msg.header.stamp.nanosec,
                            },
                            "frame_id": msg.header.frame_id,
                        },
                        "twist": msgdefs.twist(twist.linear.x, twist.angular.z),
                    }
                )
                if ros_type.endswith("TwistStamped")
                else msgdefs.encoder(ros_type)(msgdefs.twist(twist.linear.x, twist.angular.z))
            )
            if canonical != payload:
                self._violate(f"{key}: payload bytes are not canonical CDR")
            if (twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y) != (0, 0, 0, 0):
                self._violate(f"{key}: a differential drive takes only linear.x and angular.z")
            if not (math.isfinite(twist.linear.x) and math.isfinite(twist.angular.z)):
                self._violate(f"{key}: non-finite command")
                return
            self.newest[robot] = (float(twist.linear.x), float(twist.angular.z))
            self.received[robot] = self.received.get(robot, 0) + 1
        with self.arrived:
            self.arrived.notify_all()

    def counts(self) -> dict[str, int]:
        with self.lock:
            return dict(self.received)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--keys", choices=("rmw_zenoh", "ros2dds"), default="rmw_zenoh")
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=2)
    parser.add_argument("--write-robots", type=Path, required=True)
    parser.add_argument("--report", type=Path, required=True)
    args = parser.parse_args()
    stopping: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopping.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    period = 1.0 / args.rate
    # The default robots with 10x the acceleration the controller assumes: as docs/ROS2.md asks
    # of a real base, so that the base never reshapes a command, not even a fault's step.
    scene = parse_scene({"defaults": {"wheel_accel_limit_radps2": ACCEL_RADPS2}})
    sim = Simulator(scene, seed=args.seed, session=1, control_period_s=period, cmd_timeout_s=0.5)
    robots = sim.robots
    frames = {r: sim.world.pose(i) for i, r in enumerate(robots)}
    store = get_typestore(Stores.ROS2_JAZZY)
    odom_hash = store.hash_rihs01("nav_msgs/msg/Odometry")
    cmd_types = {r: f"geometry_msgs/msg/{CMD_TYPES[r]}" for r in robots}

    def key(robot: str, topic: str, ros_type: str) -> str:
        path = f"{NAMESPACES[robot].strip('/')}/{topic}"
        if args.keys == "ros2dds":
            return path
        return f"{args.domain}/{path}/{_dds(ros_type)}/{store.hash_rihs01(ros_type)}"

    odom_keys = {r: key(r, "odom", "nav_msgs/msg/Odometry") for r in robots}
    cmd_keys = {key(r, "cmd_vel", cmd_types[r]): r for r in robots}
    lines = ["# written by tests/ros2/standin.py", "[defaults]", f"track_m = {TRACK_M}", ""]
    for r in robots:
        x, y, theta = frames[r]
        lines += [
            "[[robot]]",
            f'id = "{r}"',
            f'namespace = "{NAMESPACES[r]}"',
            f'cmd_type = "{CMD_TYPES[r]}"',
            f"odom_frame = {{ x_m = {x!r}, y_m = {y!r}, theta_rad = {theta!r} }}",
            "",
        ]
    args.write_robots.write_text("\n".join(lines))

    checker = Checker(args.keys, cmd_keys, cmd_types, set(odom_keys.values()))
    silenced: set[str] = set()
    settings = ZenohSettings(connect=tuple(args.connect), listen=tuple(args.listen))
    gids = {r: secrets.token_bytes(16) for r in robots}
    encode_odom = msgdefs.encoder("nav_msgs/msg/Odometry")
    waits: dict[str, float] = {"timeouts": 0, "samples": 0, "longest_s": 0.0, "resyncs": 0}
    start_wall = time.time_ns()
    answer_s: list[float] = []  # odometry out -> every robot's cmd_vel back, s

    def quantile(q: float) -> float | None:
        ordered = sorted(answer_s)
        return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else None

    def report() -> dict[str, Any]:
        with checker.lock:
            return {
                "violations": list(checker.violations),
                "violation_count": checker.violation_count,
                "received": dict(checker.received),
                "gids": {r: g.hex() for r, g in checker.gids.items()},
                "wait_timeouts": waits["timeouts"],
                "resyncs": waits["resyncs"],
                "samples": waits["samples"],
                "longest_wait_s": waits["longest_s"],
                "answer_p50_s": quantile(0.5),
                "answer_p99_s": quantile(0.99),
                "tick": sim.tick,
                "odom_hash": odom_hash,
            }

    with open_session(settings, Role.CONNECTOR) as session:
        watch = (
            [f"{args.domain}/**"]
            if args.keys == "rmw_zenoh"
            else [f"{ns.strip('/')}/**" for ns in NAMESPACES.values()]
        )
        subs = [session.declare_subscriber(k, checker.on_sample) for k in watch]
        pubs = {r: session.declare_publisher(odom_keys[r]) for r in robots}
        control = session.declare_queryable(CONTROL_KEY, zenoh.handlers.RingChannel(8))
        deadlines = Deadlines(period, 0.5 * period)
        seqs = dict.fromkeys(robots, 0)
        cmd_seq = 0
        in_step = False  # whether each cmd_vel received answers the sample before it
        fresh: set[str] = set()  # robots back from silence, not yet in step
        first_tick = 0  # the tick the deadlines count from
        try:
            while not stopping:
                # control requests between steps, never racing the physics
                while (query := control.try_recv()) is not None:
                    with query:
                        req = json.loads(query.payload.to_bytes() if query.payload else b"{}")
                        if req.get("op") == "silence":
                            silenced.add(req["robot"])
                        elif req.get("op") == "resume" and req["robot"] in silenced:
                            silenced.discard(req["robot"])
                            # The adapter sent it zeros while it was silent: one may still be
                            # on its way, so its first answer is not to be trusted.
                            fresh.add(req["robot"])
                        query.reply(CONTROL_KEY, json.dumps(report()).encode())
                # publish odometry k, stamped at the fleet's clock for tick k
                stamp = start_wall + round(sim.tick * period * 1e9)
                before = checker.counts()
                published = []
                for truth in sim.truths():
                    r = truth.robot
                    if r in silenced:
                        continue
                    fx, fy, ft = frames[r]
                    dx, dy = truth.pose.x - fx, truth.pose.y - fy
                    c, s = math.cos(ft), math.sin(ft)
                    odom = msgdefs.odometry(
                        stamp,
                        c * dx + s * dy,
                        -s * dx + c * dy,
                        truth.pose.theta - ft,
                        truth.twist.v,
                        truth.twist.w,
                    )
                    seqs[r] += 1
                    put: dict[str, Any] = {}
                    if args.keys == "rmw_zenoh":
                        put["attachment"] = ze.z_serialize(
                            (ze.Int64(seqs[r]), ze.Int64(time.time_ns()), gids[r])
                        )
                    pubs[r].put(encode_odom(odom), **put)
                    published.append(r)
                # In step: the next cmd_vel of each robot answers this sample; wait for them
                waits["samples"] += 1
                began = time.monotonic()
                expected = [r for r in published if r not in fresh]
                if in_step:
                    limit = began + ANSWER_WAIT_S
                    with checker.arrived:
                        while not all(
                            checker.counts().get(r, 0) > before.get(r, 0) for r in expected
                        ):
                            left = limit - time.monotonic()
                            if left <= 0:
                                waits["timeouts"] += 1
                                in_step = False
                                break
                            checker.arrived.wait(left)
                    if expected:
                        answer_s.append(time.monotonic() - began)
                waits["longest_s"] = max(waits["longest_s"], time.monotonic() - began)
                with checker.lock:
                    newest = dict(checker.newest)
                    checker.newest.clear()
                for r, (v, w) in newest.items():
                    cmd_seq += 1
                    sim.command(Command(r, 1, cmd_seq, sim.tick, Twist(v, w)))
                sim.step()
                if (not in_step or fresh) and any(checker.counts().values()):
                    # Out of step (start, a timeout, a robot back from silence): publish
                    # nothing until no answer has arrived for QUIET_S, so that every late
                    # answer is in; from then on each cmd_vel answers the sample before it.
                    waits["resyncs"] += 1
                    quiet_until = time.monotonic() + QUIET_S
                    seen = sum(checker.counts().values())
                    give_up = time.monotonic() + 2.0
                    while time.monotonic() < min(quiet_until, give_up) and not stopping:
                        time.sleep(0.005)
                        now_seen = sum(checker.counts().values())
                        if now_seen != seen:
                            seen, quiet_until = now_seen, time.monotonic() + QUIET_S
                    with checker.lock:
                        checker.newest.clear()  # answers to samples already stepped past
                    in_step, fresh = True, set()
                    deadlines.restart()
                    first_tick = sim.tick
                deadlines.wait(sim.tick - first_tick, lambda: bool(stopping))
        finally:
            args.report.write_text(json.dumps(report()))
            for entity in (*subs, *pubs.values(), control):
                entity.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
