"""What the core knows about one robot's stream: its plant session, the states it has seen, the
commands it sent, and the residual samples those give.

`RobotTrack.ingest` classifies each state (new session, old or repeated, fresh) and, for a fresh
state that follows the previous one exactly (seq + 1, same session, known command, no command
timeout, plausible Δt), returns the residual of that step. It also measures how steadily fresh
states arrive (`steady_for`), the evidence a STALE robot needs to resume. This module knows
nothing of modes, gains or formations.
"""

from __future__ import annotations

import enum
import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Final

from controller.core.kinematics import Pose2, RobotLimits, wrap
from controller.core.residual import Residual, residual
from protocol.messages import CMD_TIMEOUT_BIT, RobotState

OLD_SESSIONS_KEPT: Final = 8
# Hysteresis of staleness: a STALE robot resumes only after its fresh states have kept arriving
# for RESUME_HOLD_TIMEOUTS stale timeouts, none more than STEADY_GAP_FRACTION of a stale timeout
# after the previous one. One state now and then (a lossy link) keeps it STALE, reported, rather
# than flapping between STALE and its mode.
RESUME_HOLD_TIMEOUTS: Final = 2.0
STEADY_GAP_FRACTION: Final = 0.5
# A step shorter than this is a duplicate or a clock fault, not motion.
MIN_SAMPLE_DT_S: Final = 1.0e-4
# After a gap, a base for the drive model is accepted when its prediction matches the measured
# twist this closely: far below the 0.02 m/s and 0.13 rad/s one acceleration step changes.
RESYNC_TOL_MPS: Final = 1.0e-3
RESYNC_TOL_RADPS: Final = 5.0e-3


class Arrival(enum.Enum):
    """How a state relates to what the core already holds for its robot."""

    FIRST = "first"  # the first state ever seen for this robot
    NEW_SESSION = "new_session"  # the plant restarted
    FRESH = "fresh"  # a newer state of the same session
    OLD = "old"  # same or lower seq, or a superseded session: ignored


@dataclass(frozen=True, slots=True)
class Held:
    """What the track keeps of the newest state it took: the state's numbers, read from the
    message once. A read of a protocol message's attribute is a Python lookup, ~65 instructions
    in the compiled core, and the track, the channel and the steering read them some forty
    times a state; this record's fields the compiled core reads in C."""

    session: int
    seq: int
    tick: int
    t: float
    x: float  # the pose as measured (the sensor bias held is not subtracted: `pose` is)
    y: float
    theta: float
    v: float  # the measured twist
    w: float
    cmd_seq: int
    flags: int


def held(state: RobotState) -> Held:
    """The numbers of `state`, its times, poses and speeds as floats."""
    p, tw = state.pose, state.twist
    return Held(
        state.session,
        state.seq,
        state.tick,
        float(state.t),
        float(p.x),
        float(p.y),
        float(p.theta),
        float(tw.v),
        float(tw.w),
        state.cmd_seq,
        state.flags,
    )


@dataclass(frozen=True, slots=True)
class Step:
    """A fresh step of one robot, with why it gives no residual (`skip`) or the residual."""

    arrival: Arrival
    residual: Residual | None  # None when `skip` says why not
    skip: str  # empty when `residual` is set
    v_cmd: float  # the command the plant reported in effect, m/s (0 if unknown)
    dt_s: float = 0.0  # the step's plant time (set with `residual`)


class RobotTrack:
    """Per-robot stream state. Mutable; owned by the Controller."""

    __slots__ = (
        "limits",
        "period_s",
        "max_dt_s",
        "resume_skip",
        "history_len",
        "delay_s",
        "session",
        "old_sessions",
        "state",
        "pose",
        "last_fresh_t",
        "skip",
        "next_seq",
        "history",
        "cmd_v",
        "cmd_w",
        "drive",
        "syncing",
        "steady_gap_s",
        "steady_since",
        "offset",
    )

    def __init__(
        self,
        *,
        limits: RobotLimits,
        period_s: float,
        max_dt_s: float,
        resume_skip: int,
        history: int,
        delay_s: float = 0.0,
        steady_gap_s: float = math.inf,
    ) -> None:
        self.limits = limits
        self.delay_s = delay_s
        self.period_s = period_s
        self.max_dt_s = max_dt_s
        self.resume_skip = resume_skip
        self.history_len = history
        self.session: int | None = None
        # Superseded plant sessions and the last seq seen of each (the newest OLD_SESSIONS_KEPT).
        self.old_sessions: OrderedDict[int, int] = OrderedDict()
        self.state: Held | None = None  # the newest state taken
        self.pose: Pose2 | None = None
        self.last_fresh_t: float | None = None  # controller time of the last fresh state
        self.skip = 0  # samples still to skip (after a resume, restart or timeout)
        self.next_seq = 0
        self.history: dict[int, tuple[float, float]] = {}
        self.cmd_v = 0.0  # last command sent: the acceleration limiter's base
        self.cmd_w = 0.0
        # The motion the plant's drive delivered in the last step, as modelled from the
        # commands it reported applying (None: not known, e.g. after a gap).
        self.drive: tuple[float, float] | None = None
        self.steady_gap_s = steady_gap_s  # the longest gap between fresh states still "steady"
        self.steady_since: float | None = None  # controller time the steady run began
        # After a gap the model restarts from the measured twist and may be off while the drive
        # is acceleration-limited: its samples are not used until the model reaches the command.
        self.syncing = False
        # A sensor bias held (controller.core.sensor): subtracted from every measured pose.
        self.offset: tuple[float, float, float] | None = None

    def measured(self, state: Held) -> Pose2:
        """The state's pose, less the sensor bias held."""
        if self.offset is None:
            return Pose2(state.x, state.y, state.theta)
        ox, oy, ot = self.offset
        return Pose2(state.x - ox, state.y - oy, wrap(state.theta - ot))

    def set_offset(self, offset: tuple[float, float, float] | None) -> None:
        """Hold a new sensor bias (None: none); the pose held is corrected at once."""
        self.offset = offset
        if self.state is not None:
            self.pose = self.measured(self.state)

    def ingest(self, state: Held, now: float, assumed_loss: float = 0.0) -> Step | None:
        """Take a state (its numbers, `held` from the message); None when it is old or
        repeated (nothing changes). `assumed_loss` is the loss of effectiveness the caller
        holds the robot to have (0 unless compensated): after a gap the drive model restarts
        from the measured speed divided by 1 − loss."""
        superseded = self.old_sessions.get(state.session)
        if superseded is not None and state.seq <= superseded:
            return None  # a late state of a superseded plant session
        prev = self.state
        if self.session is None:
            arrival = Arrival.FIRST
        elif state.session != self.session:
            # A restarted plant, or (the service's gate decided) a plant followed again after
            # another one: the states it sends now are newer than any seen of it.
            arrival = Arrival.NEW_SESSION
            if prev is not None:
                self.old_sessions[self.session] = prev.seq
                self.old_sessions.move_to_end(self.session)
                while len(self.old_sessions) > OLD_SESSIONS_KEPT:
                    self.old_sessions.popitem(last=False)
            self.old_sessions.pop(state.session, None)
        elif prev is not None and state.seq <= prev.seq:
            return None
        else:
            arrival = Arrival.FRESH
        self.session = state.session
        # The previous state's pose as `measured` gives it now: held with it, and made again
        # whenever the offset changes (set_offset).
        prev_pose_m = self.pose
        self.state = state
        self.pose = self.measured(state)
        if (
            self.steady_since is None
            or self.last_fresh_t is None
            or now - self.last_fresh_t > self.steady_gap_s
        ):
            self.steady_since = now
        self.last_fresh_t = now
        if arrival is not Arrival.FRESH:
            self.rebase()
            self.skip = self.resume_skip if arrival is Arrival.NEW_SESSION else 0
            return Step(arrival, None, "no previous state of this session", 0.0)
        assert prev is not None
        cmd = self.history.get(state.cmd_seq)
        v_cmd = cmd[0] if cmd is not None else 0.0
        why = ""
        dt = state.t - prev.t
        if state.flags & CMD_TIMEOUT_BIT:
            why = "robot reports a command timeout"
            self.skip = self.resume_skip
            self.rebase()
        elif state.seq != prev.seq + 1:
            why = f"{state.seq - prev.seq - 1} state(s) lost"
        elif cmd is None:
            why = "command in effect unknown" if state.cmd_seq >= 0 else "no command yet"
        elif not MIN_SAMPLE_DT_S <= dt <= self.max_dt_s:
            why = f"implausible step {dt:.4g} s"
        elif self.skip > 0:
            self.skip -= 1
            why = "settling after a resume"
        before = self.history.get(prev.cmd_seq) if self.delay_s > 0.0 else None
        if not why and self.delay_s > 0.0 and before is None:
            why = "previous command unknown (needed for the actuation delay)"
        if why or cmd is None:
            self.drive = None
            return Step(arrival, None, why, v_cmd)
        # Predict with what the drive delivers for this command from what it delivered before:
        # identical to the command unless the plant skipped one of ours (two arrived within
        # one of its steps) and its acceleration limit then shaped the jump, so that the drive
        # lags the commands. After a gap that lag is unknown, and a wrong base reads as a loss
        # for as long as the drive stays acceleration-limited (measured on the pymunk plant
        # under load: a drive 0.03 m/s behind its commands after one lost state read as a loss
        # of 0.12 over a whole ramp, and was declared).
        if self.drive is None:
            v, w = self._resync(cmd, self.history.get(prev.cmd_seq), prev, state, assumed_loss)
        else:
            # Arguments spelled out, one tuple unpacked at a time: a starred call, or a nested
            # unpacking, goes through Python's protocols, not C.
            cv, cw = cmd
            dv, dw = self.drive
            v, w = self.limits.deliver(cv, cw, dv, dw, self.period_s)
            if self.syncing and (v, w) == self.limits.deliver(cv, cw, cv, cw, self.period_s):
                self.syncing = False  # the drive has reached the command: the model is exact
        self.drive = (v, w)
        if self.syncing:
            return Step(arrival, None, "drive model catching up after a gap", v_cmd)
        assert prev_pose_m is not None  # held with `prev`
        r = residual(prev_pose_m, self.pose, v, w, dt, before=before, delay_s=self.delay_s)
        return Step(arrival, r, "", v_cmd, dt)

    def _resync(
        self,
        cmd: tuple[float, float],
        before_cmd: tuple[float, float] | None,
        prev: Held,
        state: Held,
        assumed_loss: float,
    ) -> tuple[float, float]:
        """The drive's motion over this step when its state after a gap is unknown.

        Two bases are plausible: the command in effect during the previous step (the drive
        had reached it: the usual case, and unbiased under an undetected loss) and the previous
        measured twist, which is the delivered motion of a healthy drive ((1 − γ) of it under
        a loss γ, hence the division by 1 − `assumed_loss`). A base is taken when what it
        predicts for this step matches this step's measured twist (speed scaled by the assumed
        loss), or, for the command in effect, its turn rate alone (a loss of effectiveness
        leaves the turn rate alone). Otherwise the model restarts from the twist and its
        samples are held back ("syncing") until it reaches the command in effect: from then on
        the drive delivers exactly the command whatever it started from."""
        keep = 1.0 - assumed_loss if 0.0 <= assumed_loss < 1.0 else 1.0
        measured = (state.v, state.w)
        twist_base = (prev.v / keep, prev.w)
        bases = [b for b in (before_cmd, twist_base) if b is not None]
        for base in bases:
            v, w = self.limits.deliver(*cmd, *base, self.period_s)
            if (
                abs(v * keep - measured[0]) <= RESYNC_TOL_MPS
                and abs(w - measured[1]) <= RESYNC_TOL_RADPS
            ):
                self.syncing = False
                return v, w
        if before_cmd is not None:
            v, w = self.limits.deliver(*cmd, *before_cmd, self.period_s)
            if abs(w - measured[1]) <= RESYNC_TOL_RADPS:
                self.syncing = False
                return v, w
        self.syncing = True
        return self.limits.deliver(*cmd, *twist_base, self.period_s)

    def steady_for(self, now: float) -> float:
        """How long fresh states have kept arriving steadily, s (0 when they have not)."""
        if self.steady_since is None or self.last_fresh_t is None:
            return 0.0
        if now - self.last_fresh_t > self.steady_gap_s:
            return 0.0
        return now - self.steady_since

    def unsteady(self) -> None:
        """The robot went STALE: its next steady run starts with its next fresh state."""
        self.steady_since = None

    def expect_resume(self) -> None:
        """The robot comes back from STALE: skip the first samples while it catches up."""
        self.skip = self.resume_skip
        self.rebase()

    def rebase(self) -> None:
        """Limit acceleration from what the robot measures it is doing, not from the last
        command sent: after a (re)start, a stale period or a command timeout the two differ."""
        self.drive = None
        if self.state is not None:
            self.cmd_v, self.cmd_w = self.limits.saturate(self.state.v, self.state.w)

    def record(self, v: float, w: float) -> int:
        """Remember a command sent; returns its seq."""
        seq = self.next_seq
        self.next_seq += 1
        self.history[seq] = (v, w)
        old = seq - self.history_len
        if old in self.history:
            del self.history[old]
        self.cmd_v, self.cmd_w = v, w
        return seq

    def limited(self, v: float, w: float) -> tuple[float, float]:
        """(v, w) saturated to the speed limits, then to the acceleration limit from the last
        command sent."""
        v, w = self.limits.saturate(v, w)
        return self.limits.limit_accel(v, w, self.cmd_v, self.cmd_w, self.period_s)
