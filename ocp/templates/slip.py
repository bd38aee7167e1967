"""Classic point-mass SLIP: the apex-to-apex map with a fixed angle of attack.

``apex_map(mass_kg, stiffness_n_per_m, rest_length_m, angle_of_attack_rad, apex_height_m, speed_m_s)``
returns the next apex (height, forward speed), the stance time and the peak leg force. The angle of
attack is measured **from the ground** (pi/2 = vertical leg), the foot placed ahead of the mass. The
stance (a linear massless spring, no damping, no thrust) is integrated by an adaptive 8th-order
Runge-Kutta scheme (``scipy.integrate.solve_ivp``, DOP853, rtol 1e-12) with lift-off located as the
event ``leg length = rest length`` while extending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ocp import OcpError

from .conventions import GRAVITY_M_S2


@dataclass(frozen=True)
class ApexResult:
    apex_height_m: float
    speed_m_s: float
    stance_time_s: float
    peak_leg_force_n: float


def _check(name: str, value: float, positive: bool = True) -> float:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or (positive and value <= 0):
        raise OcpError(f"{name} must be a {'positive ' if positive else ''}finite number, got {value!r}")
    return float(value)


def apex_map(
    mass_kg: float,
    stiffness_n_per_m: float,
    rest_length_m: float,
    angle_of_attack_rad: float,
    apex_height_m: float,
    speed_m_s: float,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> ApexResult:
    """One stride of the point-mass SLIP from an apex to the next (see the module docstring)."""
    m = _check("mass_kg", mass_kg)
    k = _check("stiffness_n_per_m", stiffness_n_per_m)
    l0 = _check("rest_length_m", rest_length_m)
    alpha = _check("angle_of_attack_rad", angle_of_attack_rad)
    h = _check("apex_height_m", apex_height_m)
    vx = _check("speed_m_s", speed_m_s, positive=False)
    g = _check("gravity_m_s2", gravity_m_s2)
    if not 0.0 < alpha < math.pi:
        raise OcpError(f"angle_of_attack_rad must lie in (0, pi) (from the ground), got {alpha!r}")
    y_td = l0 * math.sin(alpha)
    if h <= y_td:
        raise OcpError(
            f"the leg cannot touch down: apex height {h:.4g} m is not above the touch-down height "
            f"l0 sin(angle) = {y_td:.4g} m"
        )
    vy_td = -math.sqrt(2.0 * g * (h - y_td))
    # foot at the origin, mass at (-l0 cos a, l0 sin a)
    s0 = np.array([-l0 * math.cos(alpha), y_td, vx, vy_td])

    def rhs(_t, s):
        x, y, u, v = s
        l = math.hypot(x, y)
        f = k * (l0 - l) / (m * l)
        return [u, v, f * x, f * y - g]

    def liftoff(_t, s):
        return math.hypot(s[0], s[1]) - l0

    liftoff.terminal = True
    liftoff.direction = 1.0

    def ground(_t, s):
        return s[1]

    ground.terminal = True
    ground.direction = -1.0

    t_max = 20.0 * math.pi * math.sqrt(m / k) + 10.0
    sol = solve_ivp(
        rhs, (0.0, t_max), s0, method="DOP853", rtol=1e-12, atol=1e-12, events=(liftoff, ground), dense_output=True
    )
    if sol.t_events[1].size:
        raise OcpError("the mass reaches the ground during stance: the leg is too soft for this stride")
    if not sol.t_events[0].size:
        raise OcpError("the stance does not end: the leg never returns to its rest length")
    t_lo = float(sol.t_events[0][0])
    x, y, u, v = sol.y_events[0][0]
    ts = np.linspace(0.0, t_lo, 2001)
    pts = sol.sol(ts)
    peak = float(np.max(k * (l0 - np.hypot(pts[0], pts[1]))))
    if v <= 0.0:
        raise OcpError(f"the stance ends without a flight phase (vertical speed {v:.4g} m/s at lift-off): no next apex")
    return ApexResult(
        apex_height_m=float(y + v * v / (2.0 * g)),
        speed_m_s=float(u),
        stance_time_s=t_lo,
        peak_leg_force_n=peak,
    )
