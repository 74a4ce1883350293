"""The pymunk world: one chassis per robot, driven through a kinematic control body.

Each robot is a dynamic box joined to a kinematic control body by a `PivotJoint` and a
`GearJoint`, both with `max_bias = 0` (pure velocity constraints: no position correction) and a
finite `max_force` (the traction and torque limits of the scene). Setting the control body's
velocity therefore sets the chassis' velocity whenever the joints can deliver it, while contacts
with other robots push back through the same solver: robots collide and shove each other.

Chipmunk integrates positions with the velocity solved on the *previous* physics step, so a
velocity set before step i moves the body during step i+1. `advance` plans one control period
of N >= 2 physics steps around that, so that a robot in free motion lands exactly on the arc of
the unicycle model, q(k+1) = arc(q(k), v, w, T) (docs/PLANT.md, "Kinematic fidelity"):

- before step 1, step 1 will move the body with the velocity it already has (u0, w0); the control
  velocity for steps 2..N is set to cover the rest of the arc's chord: (D - u0 dt) / ((N-1) dt),
  and the turn rate to (w T - w0 dt) / ((N-1) dt);
- before step N, the control velocity is set along the heading the body will have after step N,
  turned by w T / 2, at the chord speed: the velocity with which the next period begins if its
  command is the same, so that the compensation above is then zero.

Within a period the body thus translates along the chord of its arc while it turns; at every
control step boundary its pose is that of the arc, to float round-off.

Every robot's numbers live in arrays indexed by robot in scene order (structure of arrays):
`advance` takes the delivered (v, w) of all robots as two arrays, and the poses and velocities
after it are arrays too. Chipmunk reads and writes every body's velocity in one call per
direction (pymunk's batch iterators, `_Records`), so the Python work per control period does not
grow with the number of robots but for numpy's element loops. Each element goes through the
same IEEE operations, in the same order, as the per-robot formulas it replaced: the results are
bit for bit the same.

This module does not know commands, faults, limits, random numbers, Zenoh or the clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pymunk
import pymunk.batch
from pymunk import _chipmunk as pymunk_chipmunk

from plant.chord import ON_ARRAYS, ON_FLOATS, FloatArray, Period, plan
from plant.scene import InitialPose, RobotSpec

# Below this many robots the formulas run robot by robot on floats, from this many on arrays
# (plant.chord: the same bits either way). Measured on a 2-core x86-64: numpy's ~0.4 µs per
# call costs more than a robot's formula up to about a dozen robots.
BATCH_MIN_ROBOTS = 16

# The inner loop talks to Chipmunk through pymunk's own cffi bindings: pymunk's properties wrap
# each C call in Python (a Vec2d per read, an assert per write, a typing __setattr__), which cost
# more than the physics for a handful of robots. Same C functions, same arguments, same order:
# the results are bit for bit those of the properties. See `World.advance` for `cpSpaceStep`.
_cp = pymunk_chipmunk.lib
_ffi = pymunk_chipmunk.ffi
_Fields = pymunk.batch.BodyFields
_KINEMATICS = _Fields.ANGLE | _Fields.POSITION | _Fields.VELOCITY | _Fields.ANGULAR_VELOCITY
_VELOCITIES = _Fields.VELOCITY | _Fields.ANGULAR_VELOCITY

COLLISION_SLOP_M = 1e-3  # Chipmunk's default (0.1) is tuned for pixels, not metres
SOLVER_ITERATIONS = 10


def _selector(rows: list[int]) -> slice | npt.NDArray[np.intp]:
    """The rows as a slice when evenly spaced (a view, and cheaper), else as an index array."""
    step = rows[1] - rows[0] if len(rows) > 1 else 1
    if step > 0 and rows == list(range(rows[0], rows[0] + step * len(rows), step)):
        return slice(rows[0], rows[0] + step * len(rows), step)
    return np.array(rows, dtype=np.intp)


class _Records:
    """One float record per body of a space, in Chipmunk's own body order, that Chipmunk's batch
    iterators (pymunk's `pmSpaceBody{Get,Set}IteratorFuncBatched`) fill or read in place.

    pymunk.batch's functions build their C arguments on every call and hand back a fresh buffer;
    here the arguments are built once, over a numpy array that the C side writes into: one C
    call per read or write of every body. The C array has slack beyond the records so that its
    push never grows it (a grown array would be reallocated by C, away from numpy's memory).
    The space must hold exactly the bodies it held when the records were made, or a read would
    overrun them: `check` says so (World.advance calls it once per period: nothing else changes
    the space within one).
    """

    _SLACK = 8

    def __init__(self, space: pymunk.Space, fields: pymunk.batch.BodyFields) -> None:
        bodies = len(space.bodies)
        self._space = space
        self._space_ptr = space._space
        self._bodies = bodies
        layout = pymunk.batch.get_body_layout(fields)
        self.columns = {field: offset for field, (offset, _) in layout.fields.items()}
        stride = layout.float_stride
        self.count = bodies * stride
        self._flat = np.zeros(self.count + self._SLACK)
        self.rows: FloatArray = self._flat[: self.count].reshape(bodies, stride)
        self._c_floats = _ffi.from_buffer("cpFloat[]", self._flat)  # keeps the export alive
        self._array = _ffi.new("pmFloatArray *")
        self._array.arr = self._c_floats
        self._array.max = len(self._flat)
        self._ints = _ffi.new("pmIntArray *")  # unused: no BODY_ID among the fields
        self._data = _ffi.new("pmBatchedData *")
        self._data.fields = fields.value
        self._data.floatArray = self._array
        self._data.intArray = self._ints
        self._get = _ffi.addressof(_cp, "pmSpaceBodyGetIteratorFuncBatched")
        self._set = _ffi.addressof(_cp, "pmSpaceBodySetIteratorFuncBatched")

    def check(self) -> None:
        """Raises RuntimeError when bodies were added to or removed from the space."""
        if len(self._space.bodies) != self._bodies:
            raise RuntimeError("bodies were added to or removed from the world's space")

    def read(self) -> FloatArray:
        """Every body's fields into `rows` (and return them)."""
        self._array.num = 0
        _cp.cpSpaceEachBody(self._space_ptr, self._get, self._data)
        return self.rows

    def write(self) -> None:
        """Every body's fields from `rows` (the setter reads the records from the start)."""
        self._array.num = 0
        _cp.cpSpaceEachBody(self._space_ptr, self._set, self._data)


@dataclass(frozen=True, slots=True)
class JointDemand:
    """The largest force and torque the joints must deliver for the drive to stay exact."""

    force_n: float
    torque_nm: float


def joint_demand(spec: RobotSpec, substeps: int) -> JointDemand:
    """What one robot's joints must deliver in free motion, braking at its brake limit.

    A change dv of the delivered speed is made up over N - 1 physics steps of one control
    period (see `World.advance`): the chassis' velocity jumps by dv * N / (N - 1) in one physics
    step dt = T / N. The largest dv is a wheel change of brake_accel * T, straight (dv = its
    times r) or spinning the wheels apart (dw = 2 r / track times it).
    """
    n = substeps
    wheel_step_radps_per_dt = spec.brake_accel_limit_radps2 * n * n / (n - 1)
    inertia = spec.mass_kg * (spec.length_m**2 + spec.width_m**2) / 12.0
    return JointDemand(
        force_n=spec.mass_kg * spec.wheel_radius_m * wheel_step_radps_per_dt,
        torque_nm=inertia * 2.0 * spec.wheel_radius_m / spec.track_m * wheel_step_radps_per_dt,
    )


@dataclass(frozen=True, slots=True)
class BodyState:
    """True pose and body-frame velocity of one chassis."""

    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float  # forward speed (along the chord direction of the current turn, see below)
    w_radps: float


@dataclass(frozen=True, slots=True)
class RobotParts:
    """The pymunk objects of one robot (tests assert their settings)."""

    body: pymunk.Body
    control: pymunk.Body
    shape: pymunk.Poly
    pivot: pymunk.PivotJoint
    gear: pymunk.GearJoint


class World:
    """A pymunk space with the robots of a scene, advanced one control period at a time.

    After construction and after every `advance`, `x_m`, `y_m`, `theta_rad` (true poses) and
    `vx_mps`, `vy_mps`, `w_radps` (world-frame velocities) are float arrays indexed by robot in
    scene order; `v_mps()` is the forward speed of each.
    """

    def __init__(
        self,
        specs: Sequence[RobotSpec],
        poses: Sequence[InitialPose],
        *,
        physics_dt_s: float,
        substeps: int,
    ) -> None:
        if substeps < 2:
            raise ValueError("a control period needs at least 2 physics steps")
        self.physics_dt_s = physics_dt_s
        self.substeps = substeps
        self.period_s = physics_dt_s * substeps
        period = Period.of(physics_dt_s, substeps)
        self._on_arrays = plan(ON_ARRAYS, period)
        self._on_floats = plan(ON_FLOATS, period)
        self._batched = len(specs) >= BATCH_MIN_ROBOTS
        space = pymunk.Space(threaded=False)  # threaded runs are not reproducible
        space.gravity = (0.0, 0.0)  # seen from above
        space.damping = 1.0
        space.iterations = SOLVER_ITERATIONS
        space.collision_slop = COLLISION_SLOP_M
        self.space = space
        self._parts: list[RobotParts] = []
        # Added in scene order, each robot's objects in a fixed order: reproducible bit for bit.
        for spec, pose in zip(specs, poses, strict=True):
            self._parts.append(self._add_robot(spec, pose))
        self._space_ptr = space._space
        # Chipmunk handles (cpBody*) of the control bodies, for the per-robot path.
        self._control_ptrs = [p.control._body for p in self._parts]
        bodies = list(space.bodies)
        # Where each robot's chassis and control body sit in Chipmunk's body order (the order
        # the batch iterators visit them in; bodies are added here only, never removed).
        row = {body: i for i, body in enumerate(bodies)}
        self._body_rows = _selector([row[p.body] for p in self._parts])
        self._control_rows = _selector([row[p.control] for p in self._parts])
        self._kinematics = _Records(space, _KINEMATICS)  # at the end of a period
        self._midway = _Records(space, _KINEMATICS)  # before its last physics step
        self._velocities = _Records(space, _VELOCITIES)  # what the controls are set from
        cols = self._kinematics.columns
        self._theta_col = cols[_Fields.ANGLE]
        self._x_col = cols[_Fields.POSITION]
        self._vx_col = cols[_Fields.VELOCITY]
        self._w_col = cols[_Fields.ANGULAR_VELOCITY]
        cols = self._velocities.columns
        self._set_vx_col, self._set_w_col = cols[_Fields.VELOCITY], cols[_Fields.ANGULAR_VELOCITY]
        self._read()
        self._check_layout(bodies)

    def _check_layout(self, bodies: Sequence[pymunk.Body]) -> None:
        """The batch records say what pymunk's properties say (a guard against a pymunk whose
        batch layout or body order differs from the one this module was written against)."""
        rows = self._kinematics.rows
        for i, body in enumerate(bodies):
            want = (body.angle, *body.position, *body.velocity, body.angular_velocity)
            got = (
                rows[i, self._theta_col],
                rows[i, self._x_col],
                rows[i, self._x_col + 1],
                rows[i, self._vx_col],
                rows[i, self._vx_col + 1],
                rows[i, self._w_col],
            )
            if tuple(map(float, got)) != want:  # pragma: no cover - another pymunk
                raise RuntimeError("pymunk's batch records do not match its bodies")

    def _add_robot(self, spec: RobotSpec, pose: InitialPose) -> RobotParts:
        size = (spec.length_m, spec.width_m)
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = (pose.x_m, pose.y_m)
        control.angle = pose.theta_rad
        body = pymunk.Body(spec.mass_kg, pymunk.moment_for_box(spec.mass_kg, size))
        body.position = (pose.x_m, pose.y_m)
        body.angle = pose.theta_rad
        shape = pymunk.Poly.create_box(body, size, 0.0)
        shape.friction = spec.friction
        shape.elasticity = 0.0
        pivot = pymunk.PivotJoint(control, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = spec.traction_force_n
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = spec.traction_torque_nm
        self.space.add(control, body, shape, pivot, gear)
        return RobotParts(body, control, shape, pivot, gear)

    def parts(self, index: int) -> RobotParts:
        return self._parts[index]

    def _read(self) -> None:
        # A copy (the records are overwritten by the next period's reads), one field per row:
        # numpy's loops run faster on contiguous fields than on a record's strided column.
        fields = self._kinematics.read()[self._body_rows].T.copy()
        self.theta_rad: FloatArray = fields[self._theta_col]
        self.x_m: FloatArray = fields[self._x_col]
        self.y_m: FloatArray = fields[self._x_col + 1]
        self.vx_mps: FloatArray = fields[self._vx_col]
        self.vy_mps: FloatArray = fields[self._vx_col + 1]
        self.w_radps: FloatArray = fields[self._w_col]
        self._fields = fields
        self._lists: list[list[float]] | None = None  # the same fields as Python floats
        self._velocities_now: tuple[list[float], list[float]] | None = None
        self._poses: list[tuple[float, float, float]] | None = None

    def _as_floats(self) -> list[list[float]]:
        """`_fields` as lists of Python floats (one call converts all, once per period)."""
        if self._lists is None:
            self._lists = self._fields.tolist()
        return self._lists

    def _drive_controls(self, vx: FloatArray, vy: FloatArray, w: FloatArray) -> None:
        """Set every control body's velocity (robot i's to vx[i], vy[i], w[i]), in one C call.

        The setter visits every body of the space: the chassis' rows carry the velocities they
        have (read just before), so that only the control bodies change."""
        records = self._velocities
        rows = records.read()
        controls, col = self._control_rows, self._set_vx_col
        rows[controls, col] = vx
        rows[controls, col + 1] = vy
        rows[controls, self._set_w_col] = w
        records.write()

    def advance(self, v_mps: Sequence[float], w_radps: Sequence[float]) -> None:
        """Run one control period with robot i delivering (v_mps[i], w_radps[i]) throughout.

        The first physics step goes through `pymunk.Space.step`, which also settles what Python
        changed in the space since the last one (bodies added, queued removals, callbacks); the
        other N - 1 call `cpSpaceStep` directly: between them nothing but velocities changes,
        and the wrapper would do nothing else. (That holds while the world registers no
        collision callbacks, which could queue work for the wrapper: add one, and every step
        must go through `Space.step`.)
        """
        self._kinematics.check()  # the records of all three were made for the same bodies
        dt = self.physics_dt_s
        chassis = (self.theta_rad, self.vx_mps, self.vy_mps, self.w_radps)
        if self._batched:
            w_array = np.array(w_radps)
            half, speed, vx, vy, w = self._on_arrays.start_controls(
                np.array(v_mps), w_array, *chassis
            )
            self._drive_controls(vx, vy, w)
        else:
            # Robot by robot, each control body through its own two C calls: for a few robots
            # cheaper than filling the batch records from Python floats.
            set_velocity, set_turn = _cp.cpBodySetVelocity, _cp.cpBodySetAngularVelocity
            start, end = self._on_floats.start_controls, self._on_floats.end_controls
            halves: list[float] = []
            speeds: list[float] = []
            for control, v, w, theta0, vx0, vy0, w0 in zip(
                self._control_ptrs,
                v_mps,
                w_radps,
                *self._chassis_lists(),
                strict=True,
            ):
                half_i, speed_i, vx_i, vy_i, w_i = start(v, w, theta0, vx0, vy0, w0)
                set_velocity(control, (vx_i, vy_i))
                set_turn(control, w_i)
                halves.append(half_i)
                speeds.append(speed_i)
        self.space.step(dt)
        space, space_step = self._space_ptr, _cp.cpSpaceStep
        for _ in range(self.substeps - 2):
            space_step(space, dt)
        rows = self._midway.read()
        bodies = self._body_rows
        theta, w_body = rows[bodies, self._theta_col], rows[bodies, self._w_col]
        if self._batched:
            self._drive_controls(*self._on_arrays.end_controls(theta, w_body, half, speed), w_array)
        else:
            for control, w, theta1, w1, half_i, speed_i in zip(
                self._control_ptrs,
                w_radps,
                theta.tolist(),
                w_body.tolist(),
                halves,
                speeds,
                strict=True,
            ):
                set_velocity(control, end(theta1, w1, half_i, speed_i))
                set_turn(control, w)
        space_step(space, dt)
        self._read()

    def _chassis_lists(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """theta, vx, vy, w of every chassis as Python floats."""
        fields = self._as_floats()
        vx = self._vx_col
        return fields[self._theta_col], fields[vx], fields[vx + 1], fields[self._w_col]

    def velocities(self) -> tuple[list[float], list[float]]:
        """Every chassis' forward speed v (plant.chord.forward_speed; in free motion exactly the
        delivered v) and turn rate w now, in scene order, as Python floats."""
        if self._velocities_now is None:
            chassis = (self.theta_rad, self.vx_mps, self.vy_mps, self.w_radps)
            if self._batched:
                v = self._on_arrays.forward_speed(*chassis).tolist()
            else:
                v = list(map(self._on_floats.forward_speed, *self._chassis_lists()))
            self._velocities_now = (v, self._as_floats()[self._w_col])
        return self._velocities_now

    def state(self, index: int) -> BodyState:
        """The chassis' pose and velocity now (at the end of the last control period)."""
        x, y, theta = self.pose(index)
        v, w = self.velocities()
        return BodyState(x, y, theta, v[index], w[index])

    def pose_lists(self) -> tuple[list[float], list[float], list[float]]:
        """Every chassis' x, y and theta now, in scene order, as Python floats (not copies:
        the caller must not change them)."""
        fields = self._as_floats()
        x = self._x_col
        return fields[x], fields[x + 1], fields[self._theta_col]

    def poses(self) -> list[tuple[float, float, float]]:
        """Every chassis' pose now, in scene order, as Python floats."""
        if self._poses is None:
            fields = self._as_floats()
            x = self._x_col
            self._poses = list(zip(fields[x], fields[x + 1], fields[self._theta_col], strict=True))
        return self._poses

    def pose(self, index: int) -> tuple[float, float, float]:
        return self.poses()[index]
