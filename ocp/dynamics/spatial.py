"""Spatial algebra on CasADi SX: rigid transforms, motions, forces and inertias.

Conventions are Pinocchio's:

* a motion (twist) is ``(linear, angular)``, a force (wrench) is ``(linear, angular)``;
  both are expressed in some frame ``F`` and taken at the origin of ``F``;
* a :class:`Transform` ``aMb`` maps coordinates in frame ``b`` to frame ``a``:
  ``x_a = R x_b + p`` (``R`` rotation, ``p`` translation in m, both expressed in ``a``);
* a spatial inertia is stored linearly as mass ``m`` (kg), first moment ``h = m c`` (kg m) and the
  rotational inertia about the frame origin ``I_o`` (kg m^2), so that massless bodies and sums of
  inertias need no division.

Every function accepts SX (or numeric casadi) 3x1 vectors and 3x3 matrices and returns SX.
Structural zeros are kept, so constant placements with zero entries cost nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def constant(array: np.ndarray) -> ca.SX:
    """A numeric array as SX with its exact zeros made structural (they then cost no operations)."""
    return ca.SX(ca.sparsify(ca.DM(np.asarray(array, dtype=float))))


def skew(x: ca.SX) -> ca.SX:
    """Skew-symmetric matrix ``[x]`` with ``[x] y = x × y``."""
    out = ca.SX(3, 3)
    out[0, 1] = -x[2]
    out[0, 2] = x[1]
    out[1, 0] = x[2]
    out[1, 2] = -x[0]
    out[2, 0] = -x[1]
    out[2, 1] = x[0]
    return out


def cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """Cross product of two 3x1 vectors, written element-wise (cheaper than a matrix product)."""
    return ca.vertcat(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def dot(a: ca.SX, b: ca.SX) -> ca.SX:
    """Dot product of two 3x1 vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _scaled(coefficient: float, x: ca.SX) -> ca.SX:
    if coefficient == 1.0:
        return x
    if coefficient == -1.0:
        return -x
    return coefficient * x


def axis_rotation(axis: np.ndarray, cosine: ca.SX, sine: ca.SX) -> ca.SX:
    """Rotation about a constant unit ``axis`` given ``cos`` and ``sin`` of the angle (Rodrigues).

    The numeric coefficients are folded in at build time, so a principal axis yields the exact
    sparse matrix (e.g. ``[[1, 0, 0], [0, c, -s], [0, s, c]]`` for x).
    """
    axis = np.asarray(axis, dtype=float)
    outer = np.outer(axis, axis)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    out = ca.SX(3, 3)
    for i in range(3):
        for j in range(3):
            terms = []
            c_coef = (1.0 if i == j else 0.0) - outer[i, j]
            if c_coef != 0.0:
                terms.append(_scaled(c_coef, cosine))
            if outer[i, j] != 0.0:
                terms.append(ca.SX(outer[i, j]))
            if k[i, j] != 0.0:
                terms.append(_scaled(k[i, j], sine))
            if terms:
                entry = terms[0]
                for term in terms[1:]:
                    entry = entry + term
                out[i, j] = entry
    return out


def quaternion_matrix(quaternion: ca.SX) -> ca.SX:
    """Rotation matrix of a quaternion ``(x, y, z, w)`` (Eigen's formula, exact for unit quaternions)."""
    x, y, z, w = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return ca.vertcat(
        ca.horzcat(1 - (tyy + tzz), txy - twz, txz + twy),
        ca.horzcat(txy + twz, 1 - (txx + tzz), tyz - twx),
        ca.horzcat(txz - twy, tyz + twx, 1 - (txx + tyy)),
    )


@dataclass(frozen=True)
class Motion:
    """A spatial motion vector: ``linear`` (m/s or m/s^2) and ``angular`` (rad/s or rad/s^2), 3x1 SX."""

    linear: ca.SX
    angular: ca.SX

    @staticmethod
    def zero() -> Motion:
        return Motion(ca.SX(3, 1), ca.SX(3, 1))

    def __add__(self, other: Motion) -> Motion:
        return Motion(self.linear + other.linear, self.angular + other.angular)

    def cross(self, other: Motion) -> Motion:
        """Motion cross product ``self × other`` (the Lie bracket used in acceleration terms)."""
        return Motion(
            cross(self.angular, other.linear) + cross(self.linear, other.angular),
            cross(self.angular, other.angular),
        )

    def cross_force(self, force: Force) -> Force:
        """Dual cross product ``self ×* force``."""
        return Force(
            cross(self.angular, force.linear),
            cross(self.angular, force.angular) + cross(self.linear, force.linear),
        )

    def dot_force(self, force: Force) -> ca.SX:
        """Power ``self · force`` (W when velocity and wrench)."""
        return dot(self.linear, force.linear) + dot(self.angular, force.angular)


@dataclass(frozen=True)
class Force:
    """A spatial force vector: ``linear`` force (N) and ``angular`` moment (N m), 3x1 SX."""

    linear: ca.SX
    angular: ca.SX

    @staticmethod
    def zero() -> Force:
        return Force(ca.SX(3, 1), ca.SX(3, 1))

    def __add__(self, other: Force) -> Force:
        return Force(self.linear + other.linear, self.angular + other.angular)


@dataclass(frozen=True)
class Transform:
    """Rigid transform ``aMb``: ``rotation`` (3x3) and ``translation`` (3x1, m) of ``b`` in ``a``."""

    rotation: ca.SX
    translation: ca.SX

    @staticmethod
    def identity() -> Transform:
        return Transform(ca.SX.eye(3), ca.SX(3, 1))

    @staticmethod
    def from_numeric(rotation: np.ndarray, translation: np.ndarray) -> Transform:
        """A constant transform (e.g. a joint or frame placement) with structural zeros."""
        return Transform(constant(rotation), constant(np.reshape(translation, (3, 1))))

    def compose(self, other: Transform) -> Transform:
        """``aMc = aMb * bMc``."""
        return Transform(
            ca.mtimes(self.rotation, other.rotation),
            ca.mtimes(self.rotation, other.translation) + self.translation,
        )

    def act_point(self, point: ca.SX) -> ca.SX:
        """Coordinates in ``a`` of a point given in ``b``."""
        return ca.mtimes(self.rotation, point) + self.translation

    def act_motion(self, motion: Motion) -> Motion:
        """A motion given in ``b`` expressed in ``a``."""
        angular = ca.mtimes(self.rotation, motion.angular)
        linear = ca.mtimes(self.rotation, motion.linear) + cross(self.translation, angular)
        return Motion(linear, angular)

    def act_inv_motion(self, motion: Motion) -> Motion:
        """A motion given in ``a`` expressed in ``b``."""
        rt = self.rotation.T
        angular = ca.mtimes(rt, motion.angular)
        linear = ca.mtimes(rt, motion.linear - cross(self.translation, motion.angular))
        return Motion(linear, angular)

    def act_force(self, force: Force) -> Force:
        """A force given in ``b`` expressed in ``a``."""
        linear = ca.mtimes(self.rotation, force.linear)
        angular = ca.mtimes(self.rotation, force.angular) + cross(self.translation, linear)
        return Force(linear, angular)


@dataclass(frozen=True)
class Inertia:
    """Spatial inertia in linear form: ``mass`` (kg), ``first_moment = m c`` (kg m, 3x1) and
    ``rotational_origin`` = rotational inertia about the frame origin (kg m^2, 3x3)."""

    mass: ca.SX
    first_moment: ca.SX
    rotational_origin: ca.SX

    @staticmethod
    def from_numeric(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> Inertia:
        """From mass (kg), centre of mass (m) and rotational inertia about the centre of mass (kg m^2)."""
        com = np.reshape(np.asarray(com, dtype=float), 3)
        c_skew = np.array([[0.0, -com[2], com[1]], [com[2], 0.0, -com[0]], [-com[1], com[0], 0.0]])
        origin = np.asarray(inertia_com, dtype=float) - mass * c_skew @ c_skew
        return Inertia(ca.SX(mass), constant(np.reshape(mass * com, (3, 1))), constant(origin))

    @staticmethod
    def zero() -> Inertia:
        return Inertia(ca.SX(0.0), ca.SX(3, 1), ca.SX(3, 3))

    def __add__(self, other: Inertia) -> Inertia:
        return Inertia(
            self.mass + other.mass,
            self.first_moment + other.first_moment,
            self.rotational_origin + other.rotational_origin,
        )

    def apply(self, motion: Motion) -> Force:
        """Momentum (or force) ``I v``: ``f = m v - h × ω``, ``n = I_o ω + h × v``."""
        linear = self.mass * motion.linear - cross(self.first_moment, motion.angular)
        angular = ca.mtimes(self.rotational_origin, motion.angular) + cross(self.first_moment, motion.linear)
        return Force(linear, angular)

    def transformed(self, transform: Transform) -> Inertia:
        """This inertia (given in ``b``) expressed in ``a`` through ``aMb``."""
        rot = transform.rotation
        p = transform.translation
        h_rot = ca.mtimes(rot, self.first_moment)
        p_skew = skew(p)
        h_skew = skew(h_rot)
        rotational = (
            ca.mtimes(ca.mtimes(rot, self.rotational_origin), rot.T)
            - ca.mtimes(h_skew, p_skew)
            - ca.mtimes(p_skew, h_skew)
            - self.mass * ca.mtimes(p_skew, p_skew)
        )
        return Inertia(self.mass, h_rot + self.mass * p, rotational)
