"""Smooth SX exponential and logarithm maps used by the configuration integrators.

Quaternions are ``(x, y, z, w)`` (Pinocchio / Eigen order). Small angles switch to Taylor series
through ``casadi.if_else`` with a guarded argument in the exact branch, so values *and* derivatives
are finite at zero rotation (the OCP differentiates through these maps).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from ocp.dynamics.spatial import cross, dot

#: Squared angle (rad^2) below which the Taylor branches are used. With four terms the truncation
#: error is O(θ^8) < 1e-13 there, and the exact branches above it lose at most ~1e-12 to cancellation.
SMALL_ANGLE_SQUARED = 1e-3


def _smooth(
    theta_squared: ca.SX,
    exact: Callable[[ca.SX, ca.SX], ca.SX],
    taylor: tuple[float, float, float, float],
    threshold: float = SMALL_ANGLE_SQUARED,
) -> ca.SX:
    """``exact(θ, θ²)`` away from zero, ``Σ t_k θ^(2k)`` near zero; both branches stay finite."""
    small = theta_squared < threshold
    guarded = ca.if_else(small, 1.0, theta_squared)
    exact_value = exact(ca.sqrt(guarded), guarded)
    t2 = theta_squared
    series = taylor[0] + t2 * (taylor[1] + t2 * (taylor[2] + t2 * taylor[3]))
    return ca.if_else(small, series, exact_value)


def quaternion_product(a: ca.SX, b: ca.SX) -> ca.SX:
    """Hamilton product ``a ⊗ b`` of ``(x, y, z, w)`` quaternions."""
    va, wa = a[0:3], a[3]
    vb, wb = b[0:3], b[3]
    return ca.vertcat(wa * vb + wb * va + cross(va, vb), wa * wb - dot(va, vb))


def quaternion_conjugate(a: ca.SX) -> ca.SX:
    """Conjugate (the inverse of a unit quaternion)."""
    return ca.vertcat(-a[0:3], a[3])


def quaternion_exp(omega: ca.SX) -> ca.SX:
    """Unit quaternion of the rotation vector ``omega`` (rad), i.e. ``exp3`` as a quaternion."""
    theta2 = dot(omega, omega)
    half_sinc = _smooth(theta2, lambda t, t2: ca.sin(t / 2) / t, (0.5, -1.0 / 48.0, 1.0 / 3840.0, -1.0 / 645120.0))
    half_cos = _smooth(theta2, lambda t, t2: ca.cos(t / 2), (1.0, -1.0 / 8.0, 1.0 / 384.0, -1.0 / 46080.0))
    return ca.vertcat(half_sinc * omega, half_cos)


def quaternion_log(quaternion: ca.SX) -> ca.SX:
    """Rotation vector (rad) of a unit quaternion, angle in [0, π] (the sign of ``w`` is folded)."""
    sign = ca.if_else(quaternion[3] < 0, -1.0, 1.0)
    vec = sign * quaternion[0:3]
    w = sign * quaternion[3]
    s2 = dot(vec, vec)
    # θ/|vec| with θ = 2 atan2(|vec|, w); near zero 2/w (1 - r/3 + r²/5 - r³/7), r = |vec|²/w².
    small = s2 < 1e-6
    guarded = ca.if_else(small, 1.0, s2)
    s = ca.sqrt(guarded)
    exact = 2 * ca.atan2(s, w) / s
    r = s2 / (w * w)
    series = 2 / w * (1 - r * (1.0 / 3.0 - r * (1.0 / 5.0 - r / 7.0)))
    return ca.if_else(small, series, exact) * vec


def so3_left_jacobian_times(omega: ca.SX, vector: ca.SX) -> ca.SX:
    """``V(ω) x`` with ``V = I + (1-cos θ)/θ² [ω] + (θ-sin θ)/θ³ [ω]²`` (translation part of exp6)."""
    theta2 = dot(omega, omega)
    a1 = _smooth(
        theta2,
        lambda t, t2: 2 * ca.sin(t / 2) ** 2 / t2,
        (0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0),
    )
    a2 = _smooth(
        theta2,
        lambda t, t2: (t - ca.sin(t)) / (t2 * t),
        (1.0 / 6.0, -1.0 / 120.0, 1.0 / 5040.0, -1.0 / 362880.0),
    )
    w_x = cross(omega, vector)
    return vector + a1 * w_x + a2 * cross(omega, w_x)


def so3_left_jacobian_inverse_times(omega: ca.SX, vector: ca.SX) -> ca.SX:
    """``V(ω)⁻¹ x = x - ½ ω × x + b(θ) ω × (ω × x)``, ``b = (1 - (θ/2) cot(θ/2)) / θ²`` (log6)."""
    theta2 = dot(omega, omega)
    b = _smooth(
        theta2,
        lambda t, t2: (1 - (t / 2) * ca.cos(t / 2) / ca.sin(t / 2)) / t2,
        (1.0 / 12.0, 1.0 / 720.0, 1.0 / 30240.0, 1.0 / 1209600.0),
    )
    w_x = cross(omega, vector)
    return vector - 0.5 * w_x + b * cross(omega, w_x)


def first_order_normalize(x: ca.SX) -> ca.SX:
    """Pinocchio's cheap re-normalisation ``x (3 - |x|²) / 2`` of a nearly unit vector."""
    return x * (3 - ca.sumsqr(x)) / 2
