"""The Zenoh node of `ftc-ros2 run`: the plant side of docs/PROTOCOL.md for a ROS 2 fleet.

Declared on the one session it is given, for the fleet `keys` and every robot of the file:
- ROS side: a subscriber on the robot's odometry topic with any type and hash (rmw_zenoh) or on
  its plain key (ros2dds), plus one catch-all for odometry of robots not in the file; a
  `cmd_vel` publisher (congestion DROP) whose samples carry rmw_zenoh's attachment; and, in the
  rmw_zenoh form, the node's liveliness token and one per publisher (MP) and subscription (MS),
  so `ros2 node list` and `ros2 topic info` see the adapter;
- protocol side: a `RobotState` publisher per robot (DROP, REAL_TIME), one `Command` ring for
  `robot/*/cmd`, the `plant/fault` queryable, `PlantStatus` at 2 Hz, a `TickDone` on
  `plant/tick` for every odometry round (BLOCK, REAL_TIME, after the round's states: what a
  lockstep controller ticks on), a subscriber to the controller's status (to warn when its rate
  is not `--rate`), and `alive/plant` with `alive/plant/{session}`, held while at least one
  robot is heard from.

The loop wakes on every odometry sample (a callback only queues it and sets an event) and at
least every `period`: it takes the commands that arrived, handles each sample through the
robot's `RobotBridge` (send the held command on `cmd_vel`, then publish the state), answers
fault queries, announces the rounds that are complete, stops robots that went silent and keeps
the token in line with what is heard.
Every sample or message that is refused is counted by reason; nothing a peer sends stops the
loop. Callbacks never block and never call Zenoh.

This module does not know the command line or signals: `run` takes a `stop()` predicate.
"""

from __future__ import annotations

import collections
import logging
import secrets
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import zenoh

from plant.actuator import DriveLimits, Motion
from plant.faults import FaultBook
from protocol import DecodeError, Keys, RejectReason, decode, encode
from protocol.messages import Command, PlantStatus, RejectCount, RobotState, Status, TickDone
from protocol.publishers import plant_status_publisher, state_publisher, tick_publisher
from protocol.query import ENCODING
from protocol.receive import RejectCounters
from ros2.attachment import Attachment, gid_of
from ros2.bridge import Drop, RobotBridge, Timing
from ros2.cdr import encode_command
from ros2.fault_service import answer_fault
from ros2.intake import Accepted, OdometryIntake
from ros2.names import Distro, KeyForm, MsgType, Node, Qos
from ros2.robots import RobotEntry

log = logging.getLogger("ftc-ros2")
QUERY_RING = 32
INBOX_LEN = 4096  # odometry samples queued between two loop turns (oldest dropped beyond)
STATUS_PERIOD_S = 0.5
LOG_EVERY_S = 5.0
RATE_TOL = 0.2  # an odometry rate more than 20 % off `--rate` is reported


class _Declared(Protocol):
    def undeclare(self) -> Any: ...


@dataclass(frozen=True, slots=True)
class Ros2Options:
    form: KeyForm = KeyForm.RMW_ZENOH
    domain: int = 0
    distro: Distro = Distro.JAZZY
    rate_hz: float = 20.0
    cmd_timeout_s: float | None = None  # None: Timing.for_rate's default
    silence_s: float | None = None
    faults: bool = True  # answer fault `set` requests
    seed: int = 0  # of the noise and drop faults' draws
    duration_s: float | None = None
    # The controller's robot model (ros2.drive); None: the simulated robot's defaults.
    limits: DriveLimits | None = None
    # Announce each odometry round with a `TickDone`, for `ftc-controller run --lockstep`.
    rounds: bool = True
    round_wait: float = 0.5  # periods a round waits for the robots after its first state


@dataclass(slots=True)
class _Robot:
    """A robot's bridge with its Zenoh entities and its send counter."""

    bridge: RobotBridge
    cmd_key: str
    cmd_pub: zenoh.Publisher
    state_pub: zenoh.Publisher
    gid: bytes
    sent: int = 0  # cmd_vel samples sent (the attachment's sequence number)
    idle_ns: int = 0  # when zeros last went to this robot while it was silent
    # the newest odometry stamps, ns: to tell the operator when the rate is not `--rate`
    stamps: collections.deque[int] = field(default_factory=lambda: collections.deque(maxlen=20))


class Ros2Node:
    """Serves a ROS fleet on one Zenoh session. Use `run`, then `close` (in a finally)."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        robots: Sequence[RobotEntry],
        options: Ros2Options,
        clock_ns: Callable[[], int] = time.monotonic_ns,
        wall_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self.keys = keys
        self.options = options
        self.timing = Timing.for_rate(options.rate_hz, options.cmd_timeout_s, options.silence_s)
        self.session_id = secrets.randbits(64)
        self._clock_ns = clock_ns
        self._wall_ns = wall_ns
        self._start_ns = clock_ns()
        self._entries = {r.id: r for r in robots}
        self._known = frozenset(self._entries)
        self.faults = FaultBook(tuple(self._entries), self.timing.period_s)
        # A wheel fault needs a wheel separation: the robots file's, else a given model's.
        model_track = None if options.limits is None else options.limits.track_m
        self._tracks = {r.id: r.track_m or model_track for r in robots}
        self.drops: Counter[Drop] = Counter()
        self.rejected = RejectCounters()
        self._first_seen: set[tuple[Drop, str]] = set()
        self._next_log = 0.0
        self._logged_total = 0
        self._warned_rates: set[float] = set()
        self._rate_warned: set[str] = set()
        self._inbox: collections.deque[tuple[str, bytes, bytes | None]] = collections.deque(
            maxlen=INBOX_LEN
        )
        self._wake = threading.Event()
        self._intake = OdometryIntake(robots, options.form, options.domain, options.distro)
        rng = np.random.default_rng(options.seed)
        form, domain, distro = options.form, options.domain, options.distro
        self.ros_node = Node(domain, str(session.zid()))
        drop = zenoh.CongestionControl.DROP
        self._robots: dict[str, _Robot] = {}
        self._tokens: list[zenoh.LivelinessToken] = []
        if form is KeyForm.RMW_ZENOH:
            self._tokens.append(session.liveliness().declare_token(self.ros_node.token()))
        for index, entry in enumerate(robots):
            cmd_key = entry.cmd.key(form, domain, distro)
            pub_token = self.ros_node.entity_token(2 * index + 2, True, entry.cmd, distro, Qos())
            if form is KeyForm.RMW_ZENOH:
                sub_token = self.ros_node.entity_token(
                    2 * index + 1, False, entry.odom, distro, Qos(depth=1, best_effort=True)
                )
                self._tokens.append(session.liveliness().declare_token(sub_token))
                self._tokens.append(session.liveliness().declare_token(pub_token))
            robot = _Robot(
                RobotBridge(entry, self.session_id, self.timing, self.faults, rng, options.limits),
                cmd_key,
                session.declare_publisher(cmd_key, congestion_control=drop),
                state_publisher(session, keys, entry.id),
                gid_of(pub_token),
            )
            self._robots[entry.id] = robot
        self._odom_subs = [
            session.declare_subscriber(
                entry.odom.any_type_key(form, domain), zenoh.handlers.Callback(self._on_odometry)
            )
            for entry in robots
        ]
        self._catch_all = [
            session.declare_subscriber(key, zenoh.handlers.Callback(self._on_any_odometry))
            for key in self._catch_all_keys(robots)
        ]
        self._cmd_sub = session.declare_subscriber(
            keys.all_cmds, zenoh.handlers.RingChannel(max(64, 8 * len(robots)))
        )
        self._queries = session.declare_queryable(
            keys.plant_fault, zenoh.handlers.RingChannel(QUERY_RING)
        )
        self._status_pub = plant_status_publisher(session, keys)
        self._controller = session.declare_subscriber(
            keys.controller_status, zenoh.handlers.RingChannel(1)
        )
        self._tick_pub = tick_publisher(session, keys) if options.rounds else None
        # tick -> (robots whose state of that tick went out, first state's arrival ns, its t)
        self._rounds: dict[int, tuple[list[str], int, float]] = {}
        self._announced = -1
        self._session = session
        self._alive: list[zenoh.LivelinessToken] = []  # held while a robot is heard
        self._next_status = 0.0
        self._plant_t: float | None = None

    def _catch_all_keys(self, robots: Sequence[RobotEntry]) -> list[str]:
        if self.options.form is KeyForm.RMW_ZENOH:
            return [f"{self.options.domain}/**/{MsgType.ODOMETRY.dds_name}/*"]
        return sorted({f"**/{r.odom_topic}" for r in robots})

    # ---- callbacks: Zenoh threads; only queue, never block, never call Zenoh --------------

    def _on_odometry(self, sample: zenoh.Sample) -> None:
        attachment = sample.attachment
        self._inbox.append(
            (
                str(sample.key_expr),
                sample.payload.to_bytes(),
                None if attachment is None else attachment.to_bytes(),
            )
        )
        self._wake.set()

    def _on_any_odometry(self, sample: zenoh.Sample) -> None:
        # The robots' own topics arrive through their subscribers too: count only the others.
        key = str(sample.key_expr)
        if self._intake.robot_of(key)[0] is None:
            self._inbox.append((key, b"", None))
            self._wake.set()

    # ---- time ------------------------------------------------------------------------------

    def now_s(self) -> float:
        """Adapter time: seconds since start. A robot's first state is put at this time."""
        return (self._clock_ns() - self._start_ns) / 1e9

    def plant_t(self) -> float:
        """Plant time: the time of the newest state published (the robots' clocks moved onto
        the adapter's), adapter time before any. Faults are scheduled on it, so that `at_s`,
        `after_s` and `start_t` mean the same as the states' `t` whatever the latency."""
        return self.now_s() if self._plant_t is None else self._plant_t

    def tick(self) -> int:
        return max(0, round(self.plant_t() / self.timing.period_s))

    # ---- inputs ----------------------------------------------------------------------------

    def _drop(self, reason: Drop, key: str, robot: str | None = None) -> None:
        self.drops[reason] += 1
        if (reason, key) not in self._first_seen and len(self._first_seen) < 256:
            self._first_seen.add((reason, key))
            who = f"robot {robot}: " if robot else ""
            log.warning("%sodometry dropped (%s) on %s; counted from now on", who, reason, key)

    def _take_commands(self, now_ns: int) -> None:
        while (sample := self._cmd_sub.try_recv()) is not None:
            robot = self.keys.robot_of(str(sample.key_expr))
            try:
                cmd = decode(sample.payload.to_bytes(), Command, robots=self._known)
            except DecodeError as exc:
                self.rejected.count(exc.reason)
                continue
            if cmd.robot != robot:
                self.rejected.count(RejectReason.UNKNOWN_ROBOT)
                continue
            refused = self._robots[cmd.robot].bridge.command(cmd, now_ns)
            if refused is not None:
                self.rejected.count(refused)

    def _take_odometry(self, now_ns: int) -> None:
        now_s = (now_ns - self._start_ns) / 1e9
        while self._inbox:
            key, payload, attachment = self._inbox.popleft()
            taken = self._intake.take(key, payload, attachment)
            if not isinstance(taken, Accepted):
                self._drop(taken, key)
                continue
            robot = self._robots[taken.robot]
            outcome = robot.bridge.odometry(taken.odometry, taken.source, now_ns, now_s)
            if isinstance(outcome, Drop):
                self._drop(outcome, key, taken.robot)
                continue
            robot.stamps.append(taken.odometry.stamp_ns)
            if outcome.send is not None:
                self._send(robot, outcome.send)
            if outcome.state is not None:
                self._publish_state(robot, outcome.state)
            if outcome.send is not None:
                tick = robot.bridge.last_tick
                if tick > self._announced:
                    robots, first_ns, t = self._rounds.get(tick, ([], now_ns, 0.0))
                    if outcome.state is not None:
                        robots.append(taken.robot)
                        t = max(t, outcome.state.t)
                    self._rounds[tick] = (robots, first_ns, t)

    def _serve_queries(self) -> None:
        for _ in range(QUERY_RING):
            query = self._queries.try_recv()
            if query is None:
                return
            with query:
                payload = query.payload.to_bytes() if query.payload is not None else b""
                # The next step to run starts at the next sample: an actuator fault set now acts
                # on the command sent there, as the plant's acts on its next step.
                now = self.plant_t() + (0.0 if self._plant_t is None else self.timing.period_s)
                result = answer_fault(payload, self.faults, now, self.options.faults, self._tracks)
                if result.rejected is not None:
                    self.rejected.count(result.rejected)
                try:
                    query.reply(self.keys.plant_fault, encode(result.reply), encoding=ENCODING)
                except zenoh.ZError:
                    pass  # the querier went away

    # ---- outputs ---------------------------------------------------------------------------

    def _send(self, robot: _Robot, motion: Motion) -> None:
        entry = robot.bridge.entry
        wall = self._wall_ns()
        payload = encode_command(
            entry.cmd_type, motion.v_mps, motion.w_radps, wall, entry.cmd_frame_id
        )
        robot.sent += 1
        if self.options.form is KeyForm.RMW_ZENOH:
            attachment = Attachment(robot.sent, wall, robot.gid).to_bytes()
            robot.cmd_pub.put(payload, attachment=attachment)
        else:
            robot.cmd_pub.put(payload)

    def _publish_state(self, robot: _Robot, state: RobotState) -> None:
        robot.state_pub.put(encode(state))
        if self._plant_t is None or state.t > self._plant_t:
            self._plant_t = state.t

    def _announce_rounds(self, now_ns: int) -> None:
        """`TickDone` for each odometry round, oldest first, once every robot heard has sent
        its sample of that tick (or a later one), or `round_wait` periods after the round's
        first sample: robots whose odometry runs on their own clocks are never held up by a
        late one, which then joins the next round. A robot whose state a `drop` fault withheld
        counts as done and is not listed, as on the simulated plant."""
        if self._tick_pub is None:
            return
        wait_ns = self.options.round_wait * self.timing.period_s * 1e9
        while self._rounds:
            tick = min(self._rounds)
            robots, first_ns, t = self._rounds[tick]
            waiting = [
                r
                for r in self._robots.values()
                if r.bridge.heard(now_ns) and r.bridge.last_tick < tick
            ]
            if waiting and now_ns - first_ns < wait_ns:
                return
            del self._rounds[tick]
            self._announced = tick
            if robots:
                done = TickDone(self.session_id, tick, t, tuple(robots))
                self._tick_pub.put(encode(done))

    def _stop_silent(self, now_ns: int) -> None:
        """Robots heard before and silent now get zeros once a period: the controller cannot see
        them, so nobody else would stop them."""
        period_ns = round(self.timing.period_s * 1e9)
        for robot in self._robots.values():
            bridge = robot.bridge
            if bridge.heard_ns is None or bridge.heard(now_ns):
                continue
            if now_ns - robot.idle_ns >= period_ns:
                robot.idle_ns = now_ns
                self._send(robot, bridge.idle_send())

    def _update_token(self, now_ns: int) -> None:
        heard = any(r.bridge.heard(now_ns) for r in self._robots.values())
        if heard and not self._alive:
            liveliness = self._session.liveliness()
            self._alive = [
                liveliness.declare_token(self.keys.alive_plant_session(self.session_id)),
                liveliness.declare_token(self.keys.alive_plant),
            ]
            log.info("robots heard from: %s declared", self.keys.alive_plant)
        elif not heard and self._alive:
            for token in reversed(self._alive):
                token.undeclare()  # type: ignore[no-untyped-call]
            self._alive = []
            log.warning(
                "no robot heard for %.3g s: %s undeclared",
                self.timing.silence_s,
                self.keys.alive_plant,
            )

    def counters(self) -> tuple[RejectCount, ...]:
        return self.rejected.snapshot()

    def status(self) -> PlantStatus:
        return PlantStatus(
            session=self.session_id,
            tick=self.tick(),
            t=self.plant_t(),
            lockstep=False,
            late_steps=0,
            lockstep_timeouts=0,
            active_faults=len(self.faults),
            rejected=self.counters(),
        )

    def _housekeeping(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self._next_status:
            return
        self._next_status = now + STATUS_PERIOD_S
        self._status_pub.put(encode(self.status()))
        self._check_controller_rate()
        total = sum(self.drops.values())
        if total != self._logged_total and now >= self._next_log:
            self._logged_total, self._next_log = total, now + LOG_EVERY_S
            log.warning("odometry dropped since start: %s", self.drop_summary())
        self._check_odometry_rates()

    def drop_summary(self) -> str:
        return ", ".join(f"{r.value} {n}" for r, n in sorted(self.drops.items())) or "none"

    def _check_controller_rate(self) -> None:
        sample = self._controller.try_recv()
        if sample is None:
            return
        try:
            status = decode(sample.payload.to_bytes(), Status)
        except DecodeError:
            return
        rate = status.loop.rate_hz
        if abs(rate - self.options.rate_hz) > 1e-6 * self.options.rate_hz:
            if rate not in self._warned_rates:
                self._warned_rates.add(rate)
                log.warning(
                    "the controller ticks at %g Hz but ftc-ros2 pairs odometry at %g Hz: "
                    "residuals and γ̂ are wrong until both agree (ftc-controller run --rate %g)",
                    rate,
                    self.options.rate_hz,
                    self.options.rate_hz,
                )

    def _check_odometry_rates(self) -> None:
        for robot in self._robots.values():
            stamps = robot.stamps
            if len(stamps) < 2 or stamps[-1] <= stamps[0]:
                continue
            rate = (len(stamps) - 1) * 1e9 / (stamps[-1] - stamps[0])
            paired = self.options.rate_hz
            # Faster odometry is decimated onto the ticks (one command per state still holds);
            # slower leaves the controller commands the robot never gets, and the controller's
            # acceleration limit then predicts less than the robot did.
            if rate >= (1 - RATE_TOL) * paired:
                continue
            if robot.bridge.robot not in self._rate_warned:
                self._rate_warned.add(robot.bridge.robot)
                log.warning(
                    "robot %s: odometry arrives at %.1f Hz, slower than --rate %g Hz: run "
                    "both programs at the odometry rate",
                    robot.bridge.robot,
                    rate,
                    self.options.rate_hz,
                )

    # ---- loop ------------------------------------------------------------------------------

    def run(self, stop: Callable[[], bool]) -> None:
        """Serve until `stop()` or the duration, then send every robot heard a zero command."""
        wait_s = min(0.02, self.timing.period_s)
        duration = self.options.duration_s
        try:
            while not stop():
                self._wake.wait(wait_s)
                self._wake.clear()
                now_ns = self._clock_ns()
                self._take_commands(now_ns)
                self._take_odometry(now_ns)
                self._announce_rounds(now_ns)
                self._serve_queries()
                self._stop_silent(now_ns)
                self._update_token(now_ns)
                self._housekeeping()
                if duration is not None and self.now_s() >= duration:
                    return
        finally:
            for robot in self._robots.values():
                self._send(robot, robot.bridge.stop())
            self._housekeeping(force=True)

    def close(self) -> None:
        """Undeclare everything (the liveliness tokens first, so peers see the plant go)."""
        entities: list[_Declared] = [
            *reversed(self._alive),
            *self._tokens,
            self._queries,
            self._cmd_sub,
            self._controller,
            self._status_pub,
            *([self._tick_pub] if self._tick_pub is not None else []),
            *self._odom_subs,
            *self._catch_all,
            *(r.cmd_pub for r in self._robots.values()),
            *(r.state_pub for r in self._robots.values()),
        ]
        self._alive = []
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass
