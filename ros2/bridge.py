"""One robot between ROS and the protocol: odometry in, `RobotState` out; `Command` in,
`cmd_vel` out. Pure: every input comes with the time it arrived, nothing reads a clock.

Rate pairing (docs/ROS2.md). A ROS robot applies each `cmd_vel` as it arrives and reports its
odometry at its own rate. A `RobotState` must name the one command that drove the robot since
the previous state (`cmd_seq`), so the adapter forwards commands only at odometry instants:
each accepted odometry sample k first sends the newest command held (sample-and-hold), then
publishes state k with `cmd_seq` = the command sent at sample k-1. The command in effect over
every state interval is then exactly one, as on the simulated plant, up to the robot's own
actuation delay (transport and its motor loop, a few ms). The controller must tick at the
odometry rate (`ftc-controller run --rate` = `ftc-ros2 run --rate`), best in lockstep on the
odometry rounds ros2.node announces: a faster controller's commands between two samples would
never reach the robot, and its acceleration limit would assume the wrong period.

Time. The state's `t` is the odometry's `header.stamp` moved onto the adapter's clock by an
offset fixed at the first sample of each session (robot clocks need not be synchronised, and
sim time works too), chosen so that this sample lands on a tick of the grid t = k * period:
`tick` = round(t / period), `t` is the stamp itself (exact residual intervals). A sample on a
tick already published (odometry faster than `--rate`) is skipped: it neither publishes nor
sends a command, so decimation keeps one command per state interval.

Sessions. The adapter is one plant session for the whole fleet (docs/PROTOCOL.md: a receiver
follows one sender session for every robot), so every state carries the adapter's session and a
`seq` the adapter counts per robot, across restarts of the robot. A restarted robot is a new
odometry stream: rmw_zenoh tells it by a new publisher GID (a second publisher on the same topic
while the first is still heard is refused, `other_publisher`); zenoh-bridge-ros2dds carries no
GID, so a robot heard again after being silent for `silence_s` is taken for one. A new stream
gets a new clock offset and an unknown command in effect (its first state is flagged
`CMD_TIMEOUT`, so it is no evidence), and its ticks continue the robot's.

Shaping (ros2.drive): each command is limited like the simulated plant's drive limits it, with
the controller's robot model, before it is sent: when two controller commands fell between two
samples, the robot then gets what the controller predicts.

Faults (docs/PROTOCOL.md, FaultKind): actuator kinds transform the command sent (plant's
FaultedDrive, after the limits as on the plant), measurement kinds the state published (plant's
`measure`); both evaluated on the sample's tick.

This module does not know Zenoh, CDR, the clock or the command line.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from plant.actuator import STOP, DriveLimiter, DriveLimits, Motion
from plant.fault_models import FaultedDrive, measure
from plant.faults import FaultBook
from protocol.errors import RejectReason
from protocol.messages import CMD_TIMEOUT_BIT, Command, Pose, RobotState, Twist
from ros2.attachment import Attachment
from ros2.cdr import OdometrySample
from ros2.drive import default_limits
from ros2.robots import Frame, RobotEntry

QUATERNION_TOL = 1.0e-3  # |‖q‖ − 1| above this is not an orientation
POSE_LIMIT_M = 1.0e6  # Pose ranges of docs/PROTOCOL.md
V_LIMIT_MPS = 100.0
W_LIMIT_RADPS = 1000.0
TIME_LIMIT_S = 1.0e9


class Drop(enum.StrEnum):
    """Why an odometry sample from the ROS side was dropped. Counted per reason."""

    UNKNOWN_ROBOT = "unknown_robot"  # odometry on a topic of no robot in the robots file
    WRONG_TYPE = "wrong_type"  # another message type on a robot's odometry topic
    WRONG_TYPE_HASH = "wrong_type_hash"  # Odometry of another distro (`--distro`)
    MISSING_ATTACHMENT = "missing_attachment"  # rmw_zenoh form without its attachment
    BAD_ATTACHMENT = "bad_attachment"  # not the 33-byte form (e.g. an old labelled one)
    BAD_CDR = "bad_cdr"  # the payload does not parse as an Odometry
    WRONG_SIZE = "wrong_size"  # the payload is shorter or longer than its content
    NON_FINITE = "non_finite"  # NaN or infinity in the pose or the twist
    BAD_QUATERNION = "bad_quaternion"  # orientation not a unit quaternion
    OUT_OF_RANGE = "out_of_range"  # pose, speed or time beyond docs/PROTOCOL.md's ranges
    STAMP_BACKWARDS = "stamp_backwards"  # header.stamp not after the last one of its publisher
    OLD_SEQ = "old_seq"  # attachment sequence number not above the last one (a duplicate)
    OTHER_PUBLISHER = "other_publisher"  # a second odometry publisher on a robot's topic


@dataclass(frozen=True, slots=True)
class Timing:
    """The adapter's periods, s. Build with `Timing.for_rate`."""

    period_s: float  # the tick of the controller and of the odometry (`--rate`)
    cmd_timeout_s: float  # no command for this long: send zeros and flag cmd_timeout
    silence_s: float  # no odometry for this long: the robot is not heard from

    @classmethod
    def for_rate(
        cls, rate_hz: float, cmd_timeout_s: float | None = None, silence_s: float | None = None
    ) -> Timing:
        """Defaults in periods, never shorter than the simulated plant's at 100 Hz: a command
        timeout of 20 periods (0.2 s at 100 Hz; twice the controller's stale timeout of 10
        periods, so the controller stops a robot before the robot does) and a silence of 10."""
        period = 1.0 / rate_hz
        return cls(
            period,
            max(0.2, 20 * period) if cmd_timeout_s is None else cmd_timeout_s,
            max(0.1, 10 * period) if silence_s is None else silence_s,
        )


@dataclass(frozen=True, slots=True)
class Outcome:
    """What one accepted odometry sample produces: the command to send now (None: a skipped
    sample) and the state to publish (None: skipped, or withheld by a `drop` fault)."""

    send: Motion | None
    state: RobotState | None


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rotation about z) of a unit quaternion, rad in (−π, π]."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def check_odometry(odo: OdometrySample) -> Drop | None:
    """Why `odo` cannot be a measurement (NaN, not a rotation, absurd values), or None."""
    values = (odo.x_m, odo.y_m, odo.z_m, odo.qx, odo.qy, odo.qz, odo.qw)
    if not all(math.isfinite(v) for v in (*values, odo.v_mps, odo.vy_mps, odo.w_radps)):
        return Drop.NON_FINITE
    norm = math.sqrt(odo.qx**2 + odo.qy**2 + odo.qz**2 + odo.qw**2)
    if abs(norm - 1.0) > QUATERNION_TOL:
        return Drop.BAD_QUATERNION
    if abs(odo.v_mps) > V_LIMIT_MPS or abs(odo.w_radps) > W_LIMIT_RADPS:
        return Drop.OUT_OF_RANGE
    if max(abs(odo.x_m), abs(odo.y_m)) > POSE_LIMIT_M or odo.stamp_ns < 0:
        return Drop.OUT_OF_RANGE
    return None


def world_pose(frame: Frame, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
    """A pose of the odometry frame expressed in the world frame."""
    c, s = math.cos(frame.theta_rad), math.sin(frame.theta_rad)
    return frame.x_m + c * x_m - s * y_m, frame.y_m + s * x_m + c * y_m, frame.theta_rad + yaw_rad


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class RobotBridge:
    """The state of one robot's two streams. Owned by the node; not thread-safe."""

    def __init__(
        self,
        entry: RobotEntry,
        adapter_session: int,
        timing: Timing,
        faults: FaultBook,
        rng: np.random.Generator,
        limits: DriveLimits | None = None,
    ) -> None:
        self.entry = entry
        self.robot = entry.id
        self.timing = timing
        self._faults = faults
        self._rng = rng
        limits = limits or default_limits()
        # ros2.drive: every command is shaped as the controller predicts the drive shapes it.
        self._limiter = DriveLimiter(limits, timing.period_s)
        # The wheel fault needs the wheel separation: the robots file's, else the model's.
        if entry.track_m is not None:
            limits = DriveLimits(
                limits.wheel_radius_m,
                entry.track_m,
                limits.wheel_speed_limit_radps,
                limits.wheel_accel_limit_radps2,
                limits.brake_accel_limit_radps2,
            )
        self._drive_limits = limits
        self._drive = FaultedDrive(self._drive_limits, timing.period_s)
        # the newest accepted command and when it arrived (ns, adapter clock)
        self._held: Command | None = None
        self._held_ns = 0
        self._cmd_session: int | None = None
        self._cmd_seq = -1
        self.heard_ns: int | None = None  # arrival of the newest accepted odometry sample
        self.session = adapter_session  # every state's: the adapter is the fleet's plant
        self.seq = -1  # the last RobotState.seq published, counted across robot restarts
        self.last_tick = -1  # the last tick published, also across restarts
        self.restarts = 0  # new odometry streams after the first (the robot restarted)
        self._start_stream(None)

    # ---- odometry streams --------------------------------------------------------------

    def _start_stream(self, gid: bytes | None) -> None:
        """A (re)started robot: its publisher `gid` (None in the ros2dds form)."""
        self.gid = gid
        if self.heard_ns is not None:
            self.restarts += 1
        self._offset_ns: int | None = None  # adapter time − stamp, fixed at the first sample
        self._last_stamp_ns = -1
        self._last_src_seq = 0
        self._theta: float | None = None  # unwrapped world heading of the last sample
        self._in_effect = -1  # cmd_seq sent at the previous published sample
        self._in_effect_flags = CMD_TIMEOUT_BIT  # what that command was: nothing known yet
        self._drive = FaultedDrive(self._drive_limits, self.timing.period_s)

    def heard(self, now_ns: int) -> bool:
        """Odometry accepted within the last `silence_s`."""
        return self.heard_ns is not None and now_ns - self.heard_ns <= self.timing.silence_s * 1e9

    # ---- commands ----------------------------------------------------------------------

    def command(self, cmd: Command, now_ns: int) -> RejectReason | None:
        """Hold `cmd` if it is newer than the held one of its controller session."""
        if cmd.session == self._cmd_session and cmd.seq <= self._cmd_seq:
            return RejectReason.OLD_SEQ
        self._cmd_session, self._cmd_seq = cmd.session, cmd.seq
        self._held, self._held_ns = cmd, now_ns
        return None

    def _fresh_command(self, now_ns: int) -> Command | None:
        held = self._held
        if held is None or now_ns - self._held_ns > self.timing.cmd_timeout_s * 1e9 + 1:
            return None
        return held

    def idle_send(self) -> Motion:
        """What to send a robot that is not heard from: brake it to a stop (its controller
        cannot see it), and make its first state when it resumes report a command timeout."""
        self._in_effect, self._in_effect_flags = -1, CMD_TIMEOUT_BIT
        return self._limiter.limit(STOP, braking=True)

    def stop(self) -> Motion:
        """The last command of all, on exit: zero, whatever the limits."""
        self._limiter.previous = STOP
        return STOP

    # ---- odometry ----------------------------------------------------------------------

    def odometry(
        self, odo: OdometrySample, source: Attachment | None, now_ns: int, now_s: float
    ) -> Outcome | Drop:
        """One decoded odometry sample arriving at `now_ns` (adapter clock, ns) = adapter time
        `now_s`; `source` is its attachment (None in the ros2dds form)."""
        bad = check_odometry(odo)
        if bad is not None:
            return bad
        if source is not None:
            if self.gid != source.gid:
                if self.gid is not None and self.heard(now_ns):
                    return Drop.OTHER_PUBLISHER
                self._start_stream(source.gid)
            elif source.seq <= self._last_src_seq:
                return Drop.OLD_SEQ
        elif self.heard_ns is not None and not self.heard(now_ns):
            self._start_stream(None)
        if odo.stamp_ns <= self._last_stamp_ns:
            return Drop.STAMP_BACKWARDS
        period = self.timing.period_s
        if self._offset_ns is None:
            # Put this first sample on the tick nearest to now: later ones keep its phase.
            first_tick = max(0, round(now_s / period))
            self._offset_ns = round(first_tick * period * 1e9) - odo.stamp_ns
        t = (odo.stamp_ns + self._offset_ns) / 1e9
        if not 0.0 <= t <= TIME_LIMIT_S:
            return Drop.OUT_OF_RANGE
        self._last_stamp_ns = odo.stamp_ns
        if source is not None:
            self._last_src_seq = source.seq
        self.heard_ns = now_ns
        tick = round(t / period)
        if tick <= self.last_tick:
            return Outcome(None, None)  # faster than --rate: decimated
        self.last_tick = tick
        self._faults.expire(tick)
        held = self._faults.held(self.robot)
        # 1. send: the newest command (braking to zero after the timeout), shaped by the drive
        # model, then the actuator faults, in the simulated plant's order
        cmd = self._fresh_command(now_ns)
        wanted = STOP if cmd is None else Motion(cmd.twist.v, cmd.twist.w)
        limited = self._limiter.limit(wanted, braking=cmd is None)
        # A command timeout stops the robot whatever its faults (a `stuck` fault must not keep
        # a robot driving on a dead controller): the faults act on live commands only.
        send = limited if cmd is None else self._drive.apply(limited, held, tick)
        # 2. state: what drove the robot since the previous sample, measured now
        x, y, yaw = world_pose(
            self.entry.odom_frame, odo.x_m, odo.y_m, yaw_of(odo.qx, odo.qy, odo.qz, odo.qw)
        )
        theta = yaw if self._theta is None else self._theta + wrap(yaw - self._theta)
        self._theta = theta
        self.seq += 1
        m = measure(x, y, theta, held, tick, self._rng) if held else None
        state = None
        if m is None or not m.dropped:
            px, py, pt = (x, y, theta) if m is None else (m.x_m, m.y_m, m.theta_rad)
            state = RobotState(
                self.robot,
                self.session,
                self.seq,
                tick,
                t,
                Pose(_clip(px, POSE_LIMIT_M), _clip(py, POSE_LIMIT_M), _clip(pt, POSE_LIMIT_M)),
                Twist(odo.v_mps, odo.w_radps),
                self._in_effect,
                self._in_effect_flags,
            )
        self._in_effect = -1 if cmd is None else cmd.seq
        self._in_effect_flags = CMD_TIMEOUT_BIT if cmd is None else 0
        return Outcome(send, state)


def _clip(value: float, limit: float) -> float:
    # A bias fault may push a measured pose past the protocol's range: clip rather than fail.
    return min(max(value, -limit), limit)
