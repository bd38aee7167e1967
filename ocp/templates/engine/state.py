"""The engine's state, its legs, and the one measurement of a leg.

The body's state is ``(x, z, pitch, vx, vz, pitch_rate)`` (m, rad, m/s, rad/s; pitch about +y, nose
down positive, see :mod:`..conventions`). A leg is massless: its constants are :class:`LegConstants`
and what changes at its events lives in :class:`Contacts` (foot point, stance rest length, deepest
compression passed, the swing angle held between ticks).

:func:`measure` fills the controller's :class:`~..controller.MeasuredState` from the state. A stance
leg's length, angle and their rates are computed in one place, :func:`measure_stance_leg`, which the
event evaluation at the end of a step (:func:`.events.step_end_values`) calls as well, so a tick that
ends on that step need not measure its stance legs again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from ..controller import LegCommand, LegMeasurement, MeasuredState
from ..params import TemplateModel

State = tuple[float, float, float, float, float, float]


class LegConstants(NamedTuple):
    """One leg's constants: hip in the body frame (m), spring-damper, rest and maximum length (m)."""

    hip_x_m: float
    hip_z_m: float
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    rest_length_m: float
    max_length_m: float


def leg_constants(model: TemplateModel) -> tuple[LegConstants, ...]:
    """The constants of ``model.legs``, in that order."""
    return tuple(
        LegConstants(
            leg.hip_x_m,
            leg.hip_z_m,
            leg.stiffness_n_per_m,
            leg.damping_n_s_per_m,
            leg.rest_length_m,
            leg.max_length_m,
        )
        for leg in model.legs
    )


@dataclass(slots=True)
class Contacts:
    """Per leg, what its events change (lists indexed like ``model.legs``, updated in place).

    ``feet``: the ground point ``x`` (m) of a stance foot, ``None`` in swing. ``rest``: the stance
    spring's rest length, ``min(l0, length at touch-down)`` (m). ``bottomed``: the stance has passed
    its deepest compression (no more ``bottom`` event). ``phi_held``: a swing leg's world angle (rad),
    held between control ticks (the body-relative command converted with the pitch of the tick), and
    ``cos_phi_held`` its cosine.
    """

    feet: list[float | None]
    rest: list[float]
    bottomed: list[bool]
    phi_held: list[float]
    cos_phi_held: list[float]

    @classmethod
    def start(cls, legs: tuple[LegConstants, ...], feet0: list[float | None] | None) -> Contacts:
        n = len(legs)
        feet = list(feet0) if feet0 is not None else [None] * n
        return cls(feet, [leg.rest_length_m for leg in legs], [False] * n, [0.0] * n, [1.0] * n)

    def hold_swing_angles(self, cmds: list[LegCommand], pitch: float) -> None:
        """Every leg's held world angle from its command at the body pitch ``pitch``."""
        phi_held, cos_phi = self.phi_held, self.cos_phi_held
        for j, cm in enumerate(cmds):
            phi_held[j] = p = cm.angle_body_rad - pitch
            cos_phi[j] = math.cos(p)


def measure_swing_leg(lm: LegMeasurement, cmd: LegCommand) -> None:
    """A swing leg reports its commanded pose (ideal servo) and no rates."""
    lm.contact = False
    lm.length_m = cmd.length_m
    lm.angle_body_rad = cmd.angle_body_rad
    lm.length_rate_m_s = 0.0
    lm.angle_rate_rad_s = 0.0


def measure_stance_leg(
    lm: LegMeasurement,
    ahead_m: float,
    hip_z_m: float,
    hip_vx_m_s: float,
    hip_vz_m_s: float,
    pitch: float,
    pitch_rate: float,
) -> None:
    """A stance leg from its foot ``ahead_m`` of the hip, the hip height and the hip velocity (world)."""
    l2 = ahead_m * ahead_m + hip_z_m * hip_z_m
    l = math.sqrt(l2)
    lm.contact = True
    lm.length_m = l
    lm.length_rate_m_s = (-ahead_m * hip_vx_m_s + hip_z_m * hip_vz_m_s) / l
    lm.angle_body_rad = math.atan2(ahead_m, hip_z_m) + pitch
    lm.angle_rate_rad_s = (-hip_vx_m_s * hip_z_m - ahead_m * hip_vz_m_s) / l2 + pitch_rate


def set_body(meas: MeasuredState, t: float, s: State) -> None:
    """The body part of ``meas``: time and state."""
    meas.t, meas.x, meas.z, meas.pitch, meas.vx, meas.vz, meas.pitch_rate = t, *s


def measure(
    t: float,
    s: State,
    legs: tuple[LegConstants, ...],
    feet: list[float | None],
    cmds: list[LegCommand],
    meas: MeasuredState,
    swing_pose: bool = False,
) -> MeasuredState:
    """Fill ``meas``; a swing leg reports its commanded pose when it has just lifted off (or when
    ``swing_pose``), and keeps what it reported otherwise."""
    x, z, th, vx, vz, w = s
    set_body(meas, t, s)
    c, sn = math.cos(th), math.sin(th)
    for i, lm in enumerate(meas.legs):
        px = feet[i]
        if px is None:
            if lm.contact or swing_pose:
                measure_swing_leg(lm, cmds[i])
            continue
        bx, bz = legs[i].hip_x_m, legs[i].hip_z_m
        rx = bx * c + bz * sn
        rz = -bx * sn + bz * c
        measure_stance_leg(lm, px - x - rx, z + rz, vx + w * rz, vz - w * rx, th, w)
    return meas


def fresh_measurement(t: float, s: State, n_legs: int) -> MeasuredState:
    """A :class:`MeasuredState` of ``n_legs`` legs, body at ``s``."""
    return MeasuredState(t, *s, legs=[LegMeasurement() for _ in range(n_legs)])


def leg_force(
    leg: LegConstants, s: State, foot_x: float, thrust_n: float, tau_nm: float, rest_m: float | None = None
) -> tuple[float, float, float, float, float]:
    """Axial force, length, length rate and world ground-reaction force ``(fx, fz)`` of a stance leg."""
    bx, bz, k, cd, l0, _ = leg
    if rest_m is not None:
        l0 = rest_m
    x, z, th, vx, vz, w = s
    c, sn = math.cos(th), math.sin(th)
    rx = bx * c + bz * sn
    rz = -bx * sn + bz * c
    dx = x + rx - foot_x
    dz = z + rz
    l = math.sqrt(dx * dx + dz * dz)
    ux, uz = dx / l, dz / l
    ld = ux * (vx + w * rz) + uz * (vz - w * rx)
    f = k * (l0 - l) - cd * ld + thrust_n
    tl = tau_nm / l
    return f, l, ld, f * ux + tl * uz, f * uz - tl * ux
