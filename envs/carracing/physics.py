"""The CarRacing car on pymunk: a hull, four wheels on revolute joints with steering motors.

A port of gymnasium's ``car_dynamics.Car``: rear-wheel drive with gradual gas, wheel
inertia, a friction limit (0.6 of it on grass), ±0.4 rad steering joints driven by motors,
brakes.

pymunk (Chipmunk) and Box2D order a step differently, and that decides whether a port
matches, so we keep Box2D's order: pymunk solves only velocities (joints without error
bias, each body's ``position_func`` a no-op); ``Car.integrate`` then clamps the motion as
Box2D does, moves the bodies with the velocities just solved, and runs Box2D's position
solver for the revolute joints (Gauss–Seidel, up to 60 iterations, stopping at 0.005 units
of error). Wheels start at the hull's *unrotated* offsets, as gymnasium creates them, so
the first step snaps them onto their joints and turns the hull a little, as Box2D does.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pymunk
from pymunk._chipmunk_cffi import lib as _cp  # the C calls behind pymunk's body properties

from roadside.envs.carracing.constants import (
    BRAKE_FORCE,
    ENGINE_POWER,
    FRICTION_LIMIT,
    GRASS_FRICTION,
    HULL_POLYS,
    MAX_MOTOR_TORQUE,
    MAX_ROTATION,
    MAX_TRANSLATION,
    MUD_COLOR,
    SIZE,
    STEER_JOINT_LIMIT,
    TYRE_STIFFNESS,
    WHEEL_COLOR,
    WHEEL_MOMENT_OF_INERTIA,
    WHEEL_POLY,
    WHEEL_R,
    WHEELPOS,
)

SOLVER_ITERATIONS = 60
POSITION_ITERATIONS = 60  # Box2D's position iterations in CarRacing (2 * 30)
LINEAR_SLOP = 0.005  # [world units] Box2D's b2_linearSlop: the position solver stops below it
# Fraction of a joint's error left after one second: 1 = no velocity bias; positions are
# corrected by the Box2D-style position solver instead.
JOINT_ERROR_BIAS = 1.0
# Chipmunk treats a rotary limit with zero bias as inactive (``if(!joint->bias) return``), so
# the limits get a bias just short of none: they stop the joint like Box2D's velocity-level
# limit, and Box2D's slop lets the joint rest slightly past ±0.4 rad, as here.
LIMIT_ERROR_BIAS = 1.0 - 1e-9

# The hot loops below read and write bodies through Chipmunk's C calls on ``body._body``,
# exactly what pymunk's ``Body.position`` / ``.angle`` / ``.velocity`` properties do (the same
# doubles in and out) without building a ``Vec2d`` and going through ``__setattr__`` each time.
_get_pos = _cp.cpBodyGetPosition
_set_pos = _cp.cpBodySetPosition
_get_vel = _cp.cpBodyGetVelocity
_set_vel = _cp.cpBodySetVelocity
_get_angle = _cp.cpBodyGetAngle
_set_angle = _cp.cpBodySetAngle
_get_avel = _cp.cpBodyGetAngularVelocity
_set_avel = _cp.cpBodySetAngularVelocity
_apply_force = _cp.cpBodyApplyForceAtWorldPoint
_set_rate = _cp.cpSimpleMotorSetRate

HULL_VERTS = [np.array(p, dtype=np.float64) * SIZE for p in HULL_POLYS]
WHEEL_VERTS = np.array(WHEEL_POLY, dtype=np.float64) * SIZE
# The car's shapes never collide with one another; they touch road tiles only (contacts.py).
_CAR_FILTER = pymunk.ShapeFilter(group=1, categories=0b01, mask=0b10)


def _hold_position(body: pymunk.Body, dt: float) -> None:
    """position_func: Chipmunk must not move bodies at the start of a step (see module doc)."""


@dataclass
class Particle:
    """A skid mark (drawn in rgb_array frames only)."""

    color: tuple[int, int, int]
    poly: list[tuple[float, float]]
    grass: bool


@dataclass
class Wheel:
    body: pymunk.Body
    joint_anchor: tuple[float, float]
    gas: float = 0.0
    brake: float = 0.0
    steer: float = 0.0
    phase: float = 0.0  # [rad] wheel rotation angle
    omega: float = 0.0  # [rad/s] wheel angular velocity
    tiles: set = field(default_factory=set)  # indices of road tiles touched
    skid_start: tuple[float, float] | None = None
    skid_particle: Particle | None = None
    motor: pymunk.SimpleMotor | None = None
    shape: pymunk.Poly | None = None
    wheel_rad: float = WHEEL_R * SIZE


class Car:
    """The car in its own pymunk space. Pose convention is Box2D's (faces local +y)."""

    def __init__(self, init_angle: float, init_x: float, init_y: float, wheels_on_joints: bool = False):
        """``wheels_on_joints=False`` creates the wheels at the hull's unrotated offsets, as
        gymnasium does (the first step snaps them on and turns the hull slightly); ``True``
        puts them on their joints, so the car rests exactly at the pose."""
        self.space = pymunk.Space()
        self.space.iterations = SOLVER_ITERATIONS
        self.hull = pymunk.Body()
        self.hull.position = (init_x, init_y)
        self.hull.angle = init_angle
        self.hull.position_func = _hold_position
        self.space.add(self.hull)
        self.hull_shapes: list[pymunk.Poly] = []
        for verts in HULL_VERTS:
            shape = pymunk.Poly(self.hull, [tuple(v) for v in verts])
            shape.density = 1.0
            shape.filter = _CAR_FILTER
            self.space.add(shape)
            self.hull_shapes.append(shape)
        self.wheels: list[Wheel] = []
        self.fuel_spent = 0.0
        self.particles: deque[Particle] = deque(maxlen=30)
        for wx, wy in WHEELPOS:
            ax, ay = wx * SIZE, wy * SIZE
            body = pymunk.Body()
            if wheels_on_joints:
                c, s = math.cos(init_angle), math.sin(init_angle)
                body.position = (init_x + c * ax - s * ay, init_y + s * ax + c * ay)
            else:
                body.position = (init_x + ax, init_y + ay)
            body.angle = init_angle
            body.position_func = _hold_position
            shape = pymunk.Poly(body, [tuple(v) for v in WHEEL_VERTS])
            shape.density = 0.1
            shape.filter = _CAR_FILTER
            self.space.add(body, shape)
            pivot = pymunk.PivotJoint(self.hull, body, (ax, ay), (0, 0))
            limit = pymunk.RotaryLimitJoint(self.hull, body, -STEER_JOINT_LIMIT, STEER_JOINT_LIMIT)
            motor = pymunk.SimpleMotor(self.hull, body, 0.0)
            motor.max_force = MAX_MOTOR_TORQUE
            # Box2D solves a revolute joint's motor, then its limit, then its point
            # constraint; Chipmunk solves constraints in the order they were added.
            for joint in (motor, limit, pivot):
                joint.error_bias = JOINT_ERROR_BIAS
                self.space.add(joint)
            limit.error_bias = LIMIT_ERROR_BIAS
            self.wheels.append(Wheel(body=body, joint_anchor=(ax, ay), motor=motor, shape=shape))
        self.bodies = [self.hull] + [w.body for w in self.wheels]
        self._hull_cog = tuple(self.hull.center_of_gravity)
        self._inv_mass = [1.0 / b.mass for b in self.bodies]
        self._inv_moment = [1.0 / b.moment for b in self.bodies]

    # Controls -----------------------------------------------------------------------
    def gas(self, gas: float) -> None:
        """Rear-wheel drive; gas rises by at most 0.1 a step but drops at once."""
        gas = min(max(gas, 0.0), 1.0)
        for w in self.wheels[2:4]:
            diff = gas - w.gas
            if diff > 0.1:
                diff = 0.1
            w.gas += diff

    def brake(self, b: float) -> None:
        """Brake in [0, 1]; 0.9 or more locks the wheels."""
        for w in self.wheels:
            w.brake = b

    def steer(self, s: float) -> None:
        """Target steering joint position in [-1, 1] (clamped by the ±0.4 rad joint limit)."""
        self.wheels[0].steer = s
        self.wheels[1].steer = s

    def joint_angle(self, w: Wheel) -> float:
        return w.body.angle - self.hull.angle

    # Dynamics -----------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Tyre forces for one step (gymnasium's ``Car.step``), applied at the wheel centres."""
        hull_angle = _get_angle(self.hull._body)
        for w in self.wheels:
            body = w.body
            h = body._body
            a = _get_angle(h)
            err = w.steer - (a - hull_angle)  # the steering joint's angle (joint_angle)
            speed = min(50.0 * abs(err), 3.0)
            _set_rate(w.motor._constraint, -math.copysign(speed, err) if err != 0 else 0.0)

            grass = not w.tiles
            friction_limit = FRICTION_LIMIT * (GRASS_FRICTION if grass else 1.0)
            ca, sa = math.cos(a), math.sin(a)
            forw = (-sa, ca)
            side = (ca, sa)
            v = _get_vel(h)
            vx, vy = v.x, v.y
            vf = forw[0] * vx + forw[1] * vy
            vs = side[0] * vx + side[1] * vy

            w.omega += dt * ENGINE_POWER * w.gas / WHEEL_MOMENT_OF_INERTIA / (abs(w.omega) + 5.0)
            self.fuel_spent += dt * ENGINE_POWER * w.gas
            if w.brake >= 0.9:
                w.omega = 0.0
            elif w.brake > 0:
                val = BRAKE_FORCE * w.brake
                if abs(val) > abs(w.omega):
                    val = abs(w.omega)
                w.omega += -math.copysign(val, w.omega) if w.omega != 0 else 0.0
            w.phase += w.omega * dt

            vr = w.omega * w.wheel_rad
            f_force = (-vf + vr) * TYRE_STIFFNESS
            p_force = -vs * TYRE_STIFFNESS
            force = math.sqrt(f_force * f_force + p_force * p_force)

            p = _get_pos(h)
            if force > 2.0 * friction_limit:
                pos = (p.x, p.y)
                if w.skid_particle and w.skid_particle.grass == grass and len(w.skid_particle.poly) < 30:
                    w.skid_particle.poly.append(pos)
                elif w.skid_start is None:
                    w.skid_start = pos
                else:
                    w.skid_particle = Particle(MUD_COLOR if grass else WHEEL_COLOR, [w.skid_start, pos], grass)
                    self.particles.append(w.skid_particle)
                    w.skid_start = None
            else:
                w.skid_start = None
                w.skid_particle = None

            if force > friction_limit:
                f_force *= friction_limit / force
                p_force *= friction_limit / force

            w.omega -= dt * f_force * w.wheel_rad / WHEEL_MOMENT_OF_INERTIA
            _apply_force(h, (p_force * side[0] + f_force * forw[0], p_force * side[1] + f_force * forw[1]), p)

    def integrate(self, dt: float) -> None:
        """Solve velocities (pymunk), clamp them as Box2D does, then move the bodies."""
        self.space.step(dt)
        for body in self.bodies:
            h = body._body
            v = _get_vel(h)
            vx, vy = v.x, v.y
            tx, ty = vx * dt, vy * dt
            t2 = tx * tx + ty * ty
            if t2 > MAX_TRANSLATION * MAX_TRANSLATION:
                k = MAX_TRANSLATION / math.sqrt(t2)
                vx, vy = vx * k, vy * k
                _set_vel(h, (vx, vy))
            w = _get_avel(h)
            if abs(w * dt) > MAX_ROTATION:
                w = math.copysign(MAX_ROTATION / dt, w)
                _set_avel(h, w)
            p = _get_pos(h)
            _set_pos(h, (p.x + vx * dt, p.y + vy * dt))
            _set_angle(h, _get_angle(h) + w * dt)
        self._solve_positions()

    def _solve_positions(self) -> None:
        """Box2D's ``b2RevoluteJoint::SolvePositionConstraints`` (point part), Gauss–Seidel.

        Works on centres of mass; wheels have theirs at their origin.
        """
        hull = self.hull
        gx, gy = self._hull_cog
        a_a = _get_angle(hull._body)
        ca, sa = math.cos(a_a), math.sin(a_a)
        p = _get_pos(hull._body)
        px, py = p.x, p.y
        cax, cay = px + ca * gx - sa * gy, py + sa * gx + ca * gy  # hull centre of mass
        m_a, i_a = self._inv_mass[0], self._inv_moment[0]
        wheels = []
        for w in self.wheels:
            h = w.body._body
            p = _get_pos(h)
            wheels.append([p.x, p.y, _get_angle(h)])
        anchors = [(w.joint_anchor[0] - gx, w.joint_anchor[1] - gy) for w in self.wheels]
        moved = False
        for _ in range(POSITION_ITERATIONS):
            worst = 0.0
            for k, (lx, ly) in enumerate(anchors):
                cbx, cby, a_b = wheels[k]
                m_b = self._inv_mass[k + 1]  # rB = 0: the wheel's rotation takes no correction
                ca, sa = math.cos(a_a), math.sin(a_a)
                rax, ray = ca * lx - sa * ly, sa * lx + ca * ly
                cx_, cy_ = cbx - cax - rax, cby - cay - ray  # rB = 0 at the wheel's centre
                err = math.hypot(cx_, cy_)
                worst = max(worst, err)
                if err == 0.0:
                    continue
                k11 = m_a + m_b + i_a * ray * ray
                k12 = -i_a * rax * ray
                k22 = m_a + m_b + i_a * rax * rax
                det = k11 * k22 - k12 * k12
                if det == 0.0:
                    continue
                det = 1.0 / det
                ix = -det * (k22 * cx_ - k12 * cy_)
                iy = -det * (k11 * cy_ - k12 * cx_)
                cax -= m_a * ix
                cay -= m_a * iy
                a_a -= i_a * (rax * iy - ray * ix)
                wheels[k][0] = cbx + m_b * ix
                wheels[k][1] = cby + m_b * iy
                moved = True
            if worst <= LINEAR_SLOP:
                break
        if not moved:
            return
        ca, sa = math.cos(a_a), math.sin(a_a)
        _set_angle(hull._body, a_a)
        _set_pos(hull._body, (cax - (ca * gx - sa * gy), cay - (sa * gx + ca * gy)))
        for w, (x, y, _) in zip(self.wheels, wheels):
            _set_pos(w.body._body, (x, y))
