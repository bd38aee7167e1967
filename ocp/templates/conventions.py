"""Planar conventions of the templates (the one module that owns them).

Sagittal plane: x forward, z up, world y points LEFT. The body state is ``(x, z, pitch)`` and their
rates, with ``(x, z)`` the body's centre of mass.

Pitch is the right-handed rotation about +y, exactly as Pinocchio's RY joint and MuJoCo's hinge about
y: **positive pitch is nose down**. A point at body-frame ``(bx, bz)`` sits at world
``(x + bx cos(pitch) + bz sin(pitch), z - bx sin(pitch) + bz cos(pitch))``.

Moments about +y of a force ``(fx, fz)`` applied at world offset ``(rx, rz)`` from the centre of mass:
``M_y = rz fx - rx fz`` (an upward force ahead of the centre of mass pitches the nose up: M_y < 0).

Leg angles:

* ``phi`` (world leg angle): angle of the hip->foot vector from the downward vertical, **positive
  when the foot is ahead of the hip** (+x). Foot = hip + l (sin phi, -cos phi).
* ``a`` (leg angle relative to the body): the same angle measured from the body's downward axis;
  ``a = phi + pitch``. (A nose-down body, pitch > 0, tilts its downward axis backwards, so a leg at
  ``a = 0`` has its foot behind the hip in the world.)

The unit vector from foot to hip is ``u = (-sin phi, cos phi)``; ``n = (u_z, -u_x)`` is the direction
in which a hip torque ``tau`` (body on leg, about +y) pushes the hip: the body feels the force
``F u + (tau / l) n`` at the hip and the pure couple ``-tau``.
"""

from __future__ import annotations

import math

GRAVITY_M_S2 = 9.81

#: label for plots
PITCH_LABEL = "pitch about +y (nose-down +) [rad]"


def body_point(x: float, z: float, pitch: float, bx: float, bz: float) -> tuple[float, float]:
    """World position of the body-frame point ``(bx, bz)``."""
    c, s = math.cos(pitch), math.sin(pitch)
    return x + bx * c + bz * s, z - bx * s + bz * c


def leg_angle_world(rel_angle_rad: float, pitch_rad: float) -> float:
    """World leg angle ``phi`` from the body-relative angle ``a`` (``phi = a - pitch``)."""
    return rel_angle_rad - pitch_rad


def leg_angle_body(world_angle_rad: float, pitch_rad: float) -> float:
    """Body-relative leg angle ``a`` from the world angle ``phi`` (``a = phi + pitch``)."""
    return world_angle_rad + pitch_rad
