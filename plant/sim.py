"""The simulator in-process: robots, actuators, faults and sensors, stepped by hand.

    sim = Simulator(default_scene(), seed=0, session=1234)
    states = sim.states()           # RobotState of tick 0, in scene order
    sim.command(Command(...))       # newest accepted command per robot, used from the next step
    sim.step()                      # one control period: tick 0 -> 1
    sim.faults.set(spec, sim.t)     # or sim.set_fault(spec)

Plant time is `tick * control_period_s`; nothing here reads a clock, so the same scene, seed,
commands and faults give bit-identical outputs in any process on the same build. Every random
draw comes from one `numpy.random.Generator` seeded with `seed`, in a fixed order: first the
initial poses the scene leaves open (plant.scene.place_robots), then, at the end of every step,
for each robot in scene order, the draws of its measurement faults in the order they were set.
The plant `session` id is not drawn from it: two incarnations with the same seed must differ, so
the caller draws it (the node uses `secrets.randbits(64)`).

Command filtering lives here, so that in-process users get the same rules as the wire: a
command for an unknown robot is refused, and every other one goes through the session and
sequence rules of `protocol.receive.StreamGate` on plant time (one controller session obeyed at
a time; another is refused while it is in charge; implausible seq jumps wait for confirmation).
Refusals are counted in `rejected` and their reason returned. A robot brakes to a stop (with its
brake limit) on every step that starts more than `cmd_timeout_s` after its newest command
arrived, or before any command; its states then carry `cmd_timeout` and `cmd_seq = -1`.

The numbers of every robot are kept as lists indexed by robot in scene order (structure of
arrays), and the limits of the drive (plant.actuator.DriveLimiters) and the world's physics run
for all robots at once, on numpy arrays from plant.world.BATCH_MIN_ROBOTS robots on (the limits
only in the interpreted source: `LIMITS_BATCH_MIN_ROBOTS`). Faults
touch few robots: only the robots holding a fault take the per-robot fault models
(plant.fault_models), in scene order, so that the draws keep their order.

This module does not know Zenoh, encoding, the wall clock or the command line.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import compress, repeat

import numpy as np

from plant.actuator import COMPILED, DriveLimiters, DriveLimits, Motion
from plant.fault_models import FaultedDrive, measure
from plant.faults import FaultBook
from plant.scene import Scene, place_robots
from plant.world import BATCH_MIN_ROBOTS, World
from protocol.build import constructor
from protocol.errors import ConfigError, RejectReason
from protocol.messages import (
    CMD_TIMEOUT_BIT,
    ActiveFault,
    Command,
    FaultSpec,
    Pose,
    RobotState,
    RobotTruth,
    Twist,
)
from protocol.receive import Held, RejectCounters, StreamGate

# The drive's limits on arrays from this many robots on (plant.actuator.DriveLimiters). Compiled
# (plant.native), a robot's limits on floats cost about 0.17 µs, less than one numpy call made
# from compiled code: floats were the cheaper at every size measured (a step's limits for 16
# robots 3 against 23 µs, 50: 8 against 27 µs, 500: 42 against 72 µs), so only the interpreted
# source takes the arrays. The same bits either way.
LIMITS_BATCH_MIN_ROBOTS = 2**62 if COMPILED else BATCH_MIN_ROBOTS
_TIMEOUT_EPS_S = 1e-9
# The tick of "no command yet": so far back that every timeout has passed (and int64 holds it).
_NEVER = -(2**60)
# `RobotState(...)` and friends without the frozen __init__'s setattr per field, validation
# included: the plant builds one state per robot per tick (protocol.compiled).
_state = constructor(RobotState)
_truth = constructor(RobotTruth)
_pose = constructor(Pose)
_twist = constructor(Twist)


class Simulator:
    """Differential-drive robots of one scene in a pymunk world; see the module docstring."""

    def __init__(
        self,
        scene: Scene,
        *,
        seed: int = 0,
        session: int = 0,
        control_period_s: float = 0.01,
        physics_dt_s: float = 0.001,
        cmd_timeout_s: float = 0.2,
    ) -> None:
        """Raises ConfigError for a bad period, physics step, timeout, seed or session."""
        if not (math.isfinite(control_period_s) and 0.0 < control_period_s <= 10.0):
            raise ConfigError(f"control period must be in (0, 10] s, got {control_period_s!r}")
        if not (math.isfinite(physics_dt_s) and 0.0 < physics_dt_s <= control_period_s):
            raise ConfigError(f"physics dt must be in (0, control period], got {physics_dt_s!r}")
        ratio = control_period_s / physics_dt_s
        substeps = round(ratio)
        if abs(ratio - substeps) > 1e-9 * ratio or substeps < 2:
            raise ConfigError(
                f"physics dt {physics_dt_s} s must divide the control period "
                f"{control_period_s} s into a whole number (>= 2) of steps"
            )
        if not (math.isfinite(cmd_timeout_s) and cmd_timeout_s > 0.0):
            raise ConfigError(f"command timeout must be > 0 s, got {cmd_timeout_s!r}")
        if seed < 0:
            raise ConfigError(f"seed must be >= 0, got {seed}")
        if not 0 <= session < 2**64:
            raise ConfigError("session must be in [0, 2**64)")
        self.scene = scene
        self.seed = seed
        self.session = session
        self.control_period_s = control_period_s
        self.physics_dt_s = control_period_s / substeps
        self.cmd_timeout_s = cmd_timeout_s
        self.robots: tuple[str, ...] = scene.ids
        self._index = {robot: i for i, robot in enumerate(self.robots)}
        self._rng = np.random.default_rng(seed)
        poses = place_robots(scene, self._rng)
        self.world = World(scene.robots, poses, physics_dt_s=self.physics_dt_s, substeps=substeps)
        self.faults = FaultBook(self.robots, control_period_s)
        limits = [DriveLimits.of(spec) for spec in scene.robots]
        self._limiters = DriveLimiters(limits, control_period_s, LIMITS_BATCH_MIN_ROBOTS)
        self._drives = [FaultedDrive(lim, control_period_s) for lim in limits]
        self._remembering: set[int] = set()  # robots whose drive keeps a stuck fault's memory
        n = len(self.robots)
        # The newest accepted command of each robot: its twist, seq and the tick it came at.
        self._target_v = [0.0] * n
        self._target_w = [0.0] * n
        self._cmd_seq = [-1] * n
        self._cmd_tick = [_NEVER] * n
        self.rejected = RejectCounters()  # commands refused by `command`, by reason
        self._gate = StreamGate(self.rejected)
        self._in_effect: list[int] = [-1] * n  # cmd_seq of the step that just ended
        self._flags: list[int] = [CMD_TIMEOUT_BIT] * n  # no command yet
        self._seq = -1  # every robot's state seq: one state per robot and tick
        self._delivered_v = [0.0] * n  # the motion delivered on the last step
        self._delivered_w = [0.0] * n
        self._motions: tuple[Motion, ...] | None = None
        self.tick = 0
        self._measured: tuple[list[float], list[float], list[float]] = ([], [], [])
        self._dropped: frozenset[int] = frozenset()
        self._states: tuple[RobotState, ...] | None = None
        self._truths: tuple[RobotTruth, ...] | None = None
        self._twists: list[Twist] | None = None
        self._measure()

    @property
    def t(self) -> float:
        """Plant time of the current tick, s."""
        return self.tick * self.control_period_s

    # ---- inputs ---------------------------------------------------------------------------

    def command(self, cmd: Command) -> RejectReason | Held | None:
        """Offer a command; it drives its robot from the start of the next step.

        Returns None when accepted, HELD when it waits for the next command to confirm it (a
        new controller session, a large seq jump), else why it was refused (counted in
        `rejected`): `UNKNOWN_ROBOT`, `OLD_SEQ`, `SEQ_JUMP`, `SESSION_CONFLICT` (another
        controller session is in charge).
        """
        i = self._index.get(cmd.robot)
        if i is None:
            self.rejected.count(RejectReason.UNKNOWN_ROBOT)
            return RejectReason.UNKNOWN_ROBOT
        verdict = self._gate.admit(cmd.robot, cmd.session, cmd.seq, self.t)
        if verdict is not None:
            return verdict
        self._target_v[i] = cmd.twist.v
        self._target_w[i] = cmd.twist.w
        self._cmd_seq[i] = cmd.seq
        self._cmd_tick[i] = self.tick
        return None

    def controller_lost(self, session: int | None = None) -> None:
        """A controller's liveliness token went (its own, of `session`; or the shared one, None):
        when it is the obeyed one's, another controller session may take over at once
        (otherwise only after `protocol.receive.RESYNC_S` of silence)."""
        self._gate.sender_lost(session)

    def controller_back(self, session: int) -> None:
        """A controller's own liveliness token appeared (again)."""
        self._gate.sender_back(session)

    @property
    def controller_session(self) -> int | None:
        """The controller session whose commands the robots obey (None before any)."""
        return self._gate.followed

    @property
    def other_controller_session(self) -> int | None:
        """The newest other controller session seen, refused or held (None if none)."""
        return self._gate.other

    def set_fault(self, spec: FaultSpec) -> ActiveFault:
        """`faults.set(spec, now)`: raises plant.faults.FaultRefused when refused."""
        return self.faults.set(spec, self.t)

    # ---- stepping -------------------------------------------------------------------------

    def step(self) -> None:
        """Advance one control period: tick k -> k+1."""
        k = self.tick
        timeout = self.cmd_timeout_s + _TIMEOUT_EPS_S
        # Braking: no command yet (its tick is far in the past), or the newest is too old.
        period = self.control_period_s
        stale = [(k - t) * period > timeout for t in self._cmd_tick]
        if any(stale):
            v, w = self._limiters.limit(self._target_v, self._target_w, stale)
            self._in_effect = [-1 if b else s for b, s in zip(stale, self._cmd_seq, strict=True)]
            self._flags = [CMD_TIMEOUT_BIT if b else 0 for b in stale]
        else:
            v, w = self._limiters.limit(self._target_v, self._target_w, None)
            self._in_effect = self._cmd_seq.copy()
            self._flags = [0] * len(self.robots)
        faulted = self.faults.faulted()
        if faulted or self._remembering:
            v, w = self._apply_faults(v, w, faulted, k)
        self._delivered_v, self._delivered_w = v, w
        self._motions = None
        self.world.advance(v, w)
        self.tick = k + 1
        self._measure()
        self.faults.expire(self.tick)

    def _apply_faults(
        self, v: list[float], w: list[float], faulted: tuple[int, ...], k: int
    ) -> tuple[list[float], list[float]]:
        """The limited motions `v`, `w` with each robot's actuator faults applied (per robot:
        few robots hold faults, and a fault's formulas depend on its kind and order)."""
        robots = sorted({*faulted, *self._remembering}) if self._remembering else faulted
        v, w = v.copy(), w.copy()
        held = self.faults.held
        for i in robots:
            drive = self._drives[i]
            # The drive's own memory of what it delivered is stale when it sat out a step.
            drive.delivered = Motion(self._delivered_v[i], self._delivered_w[i])
            motion = drive.apply(Motion(v[i], w[i]), held(self.robots[i]), k)
            v[i], w[i] = motion.v_mps, motion.w_radps
            if drive.remembers:
                self._remembering.add(i)
            else:
                self._remembering.discard(i)
        return v, w

    def _measure(self) -> None:
        """Measure every robot at the current tick (this is where measurement draws happen)."""
        k = self.tick
        self._seq += 1
        xs, ys, thetas = self.world.pose_lists()
        faulted = self.faults.faulted()
        dropped: set[int] = set()
        if faulted:
            xs, ys, thetas = list(xs), list(ys), list(thetas)  # the world's stay true
            held, rng = self.faults.held, self._rng
            for i in faulted:  # scene order: the draws' order
                m = measure(xs[i], ys[i], thetas[i], held(self.robots[i]), k, rng)
                xs[i], ys[i], thetas[i] = m.x_m, m.y_m, m.theta_rad
                if m.dropped:
                    dropped.add(i)
        self._measured = (xs, ys, thetas)
        self._dropped = frozenset(dropped)
        self._states = None
        self._truths = None
        self._twists = None

    # ---- outputs --------------------------------------------------------------------------
    # Built with `map` over the per-robot lists: the loop runs in C, which for a few robots
    # costs less than the messages' own construction.

    def _twist_list(self) -> list[Twist]:
        """Every robot's measured velocity this tick (shared by its state and its truth)."""
        if self._twists is None:
            self._twists = list(map(_twist, *self.world.velocities()))
        return self._twists

    def states(self) -> tuple[RobotState, ...]:
        """The measured states of the current tick, in scene order, dropped ones omitted."""
        if self._states is None:
            parts: tuple[Iterable[object], ...] = (
                self.robots,
                repeat(self.session),
                repeat(self._seq),
                repeat(self.tick),
                repeat(self.t),
                map(_pose, *self._measured),
                self._twist_list(),
                self._in_effect,
                self._flags,
            )
            if self._dropped:  # a dropped state is not even built
                dropped = self._dropped
                kept = [i not in dropped for i in range(len(self.robots))]
                parts = tuple(compress(part, kept) for part in parts)
            self._states = tuple(map(_state, *parts))
        return self._states

    def truths(self) -> tuple[RobotTruth, ...]:
        """The true poses and velocities of the current tick, in scene order."""
        if self._truths is None:
            self._truths = tuple(
                map(
                    _truth,
                    self.robots,
                    repeat(self.session),
                    repeat(self.tick),
                    repeat(self.t),
                    map(_pose, *self.world.pose_lists()),
                    self._twist_list(),
                )
            )
        return self._truths

    def motions(self) -> tuple[Motion, ...]:
        """The motion each robot delivered during the last step (limits and faults applied)."""
        if self._motions is None:
            self._motions = tuple(
                Motion(v, w) for v, w in zip(self._delivered_v, self._delivered_w, strict=True)
            )
        return self._motions
