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

This module does not know commands, faults, limits, random numbers, Zenoh or the clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import pymunk
from pymunk import _chipmunk as pymunk_chipmunk

from plant.actuator import Motion
from plant.scene import InitialPose, RobotSpec

# The inner loop talks to Chipmunk through pymunk's own cffi bindings: pymunk's properties wrap
# each C call in Python (a Vec2d per read, an assert per write, a typing __setattr__), which cost
# more than the physics for a handful of robots. Same C functions, same arguments, same order:
# the results are bit for bit those of the properties. See `World.advance` for `cpSpaceStep`.
_cp = pymunk_chipmunk.lib

COLLISION_SLOP_M = 1e-3  # Chipmunk's default (0.1) is tuned for pixels, not metres
SOLVER_ITERATIONS = 10


def sinc(x: float) -> float:
    """sin(x)/x, with sinc(0) = 1."""
    return math.sin(x) / x if x != 0.0 else 1.0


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
    """A pymunk space with the robots of a scene, advanced one control period at a time."""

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
        self._bodies = [p.body for p in self._parts]
        self._controls = [p.control for p in self._parts]
        # Chipmunk handles (cpBody*, cpSpace*) of the same objects, for the inner loop.
        self._body_ptrs = [b._body for b in self._bodies]
        self._control_ptrs = [c._body for c in self._controls]
        self._space_ptr = space._space
        self._kin: list[tuple[float, float, float, float, float, float]] = []
        self._states: list[BodyState | None] = []
        self._read()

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
        get_position, get_velocity = _cp.cpBodyGetPosition, _cp.cpBodyGetVelocity
        get_angle, get_angular_velocity = _cp.cpBodyGetAngle, _cp.cpBodyGetAngularVelocity
        kin = []
        for body in self._body_ptrs:
            p = get_position(body)
            u = get_velocity(body)
            kin.append((p.x, p.y, get_angle(body), u.x, u.y, get_angular_velocity(body)))
        self._kin = kin
        self._states = [None] * len(kin)

    def advance(self, motions: Sequence[Motion]) -> None:
        """Run one control period with robot i delivering `motions[i]` throughout.

        The first physics step goes through `pymunk.Space.step`, which also settles what Python
        changed in the space since the last one (bodies added, queued removals, callbacks); the
        other N - 1 call `cpSpaceStep` directly: between them nothing but velocities changes,
        and the wrapper would do nothing else. (That holds while the world registers no
        collision callbacks, which could queue work for the wrapper: add one, and every step
        must go through `Space.step`.)
        """
        dt = self.physics_dt_s
        period = self.period_s
        rest = 1.0 / ((self.substeps - 1) * dt)
        cos, sin = math.cos, math.sin
        set_velocity, set_angular_velocity = _cp.cpBodySetVelocity, _cp.cpBodySetAngularVelocity
        halves: list[float] = []
        speeds: list[float] = []
        for control, motion, (_, _, th0, ux0, uy0, w0) in zip(
            self._control_ptrs, motions, self._kin, strict=True
        ):
            w = motion.w_radps
            half = 0.5 * w * period
            speed = motion.v_mps * sinc(half)  # chord length / period
            chord = speed * period
            set_velocity(
                control,
                (
                    (chord * cos(th0 + half) - ux0 * dt) * rest,
                    (chord * sin(th0 + half) - uy0 * dt) * rest,
                ),
            )
            set_angular_velocity(control, (w * period - w0 * dt) * rest)
            halves.append(half)
            speeds.append(speed)
        self.space.step(dt)
        space, space_step = self._space_ptr, _cp.cpSpaceStep
        for _ in range(self.substeps - 2):
            space_step(space, dt)
        get_angle, get_angular_velocity = _cp.cpBodyGetAngle, _cp.cpBodyGetAngularVelocity
        for body, control, motion, half, speed in zip(
            self._body_ptrs, self._control_ptrs, motions, halves, speeds, strict=True
        ):
            heading = get_angle(body) + get_angular_velocity(body) * dt + half
            set_velocity(control, (speed * cos(heading), speed * sin(heading)))
            set_angular_velocity(control, motion.w_radps)
        space_step(space, dt)
        self._read()

    def state(self, index: int) -> BodyState:
        """The chassis' pose and velocity now (at the end of the last control period).

        The forward speed is the velocity's component along the chord direction of the current
        turn (heading + w T / 2), divided by the chord factor sinc(w T / 2): in free motion it
        is exactly the delivered v.
        """
        cached = self._states[index]
        if cached is None:
            x, y, theta, _, _, w = self._kin[index]
            cached = self._states[index] = BodyState(x, y, theta, self.velocity(index)[0], w)
        return cached

    def velocity(self, index: int) -> tuple[float, float]:
        """(v, w) of `state(index)`, without building the state (once per robot and tick)."""
        _, _, theta, ux, uy, w = self._kin[index]
        half = 0.5 * w * self.period_s
        heading = theta + half
        return (ux * math.cos(heading) + uy * math.sin(heading)) / sinc(half), w

    def poses(self) -> list[tuple[float, float, float]]:
        """Every chassis' pose now, in scene order."""
        return [(x, y, theta) for x, y, theta, _, _, _ in self._kin]

    def pose(self, index: int) -> tuple[float, float, float]:
        x, y, theta, _, _, _ = self._kin[index]
        return x, y, theta
