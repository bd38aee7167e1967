"""Event detection: touch-down, lift-off, deepest compression (bottom) and the apex section.

Every leg has three event values ``(a, b, c)``; an event is one of them going from > 0 to <= 0:

* swing: ``a`` the foot height (touch-down), ``b = c = 1``;
* stance: ``a`` the axial force (lift-off when the leg would pull), ``b`` the maximum length minus the
  length (lift-off at full extension), ``c`` minus the length rate until the deepest compression
  (bottom), then 1.

A step that makes values cross is searched for its first event: the step length to an event is the
root of ``value(step(s, h))`` on the step map itself (:func:`illinois`, to :data:`TOL_H`), so events
are exact to integrator precision, not to the control tick. The apex section (``vz = 0`` falling in a
flight) is located in closed form (:func:`apex_step`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..controller import BOTTOM, LIFTOFF, TOUCHDOWN, LegCommand, LegMeasurement
from .state import Contacts, LegConstants, State, leg_force, measure_stance_leg, measure_swing_leg

#: the event root's bracket width (s)
TOL_H = 1e-13
#: the kind of the apex-section event
SECTION = "section"
#: which of the three event values crossed
FOOT_OR_FORCE, FULL_EXTENSION, DEEPEST = 0, 1, 2
#: values that cannot cross: a swing foot far above the ground, or a leg that just had its event
FAR = (1.0, 1.0, 1.0)
JUST_LEFT_GROUND = (0.0, 1.0, 1.0)
#: a swing foot more than this above the ground at a step's start cannot land in the step (m)
FAR_FOOT_M = 0.05

EventValues = tuple[float, float, float]
#: per leg, for :func:`step_end_values`: (index, foot x or None, hip bx, hip bz, its measurement,
#: None in swing or (k, c, rest, thrust, max length, bottomed) in stance)
LegEventData = tuple[int, float | None, float, float, LegMeasurement, tuple | None]


def leg_event_data(
    legs: Sequence[LegConstants],
    contacts: Contacts,
    cmds: Sequence[LegCommand],
    mlegs: Sequence[LegMeasurement],
) -> tuple[LegEventData, ...]:
    """What :func:`step_end_values` needs of each leg, for the stance set of now."""
    out = []
    for i, (leg, px, lm) in enumerate(zip(legs, contacts.feet, mlegs, strict=True)):
        stance = None
        if px is not None:
            stance = (
                leg.stiffness_n_per_m,
                leg.damping_n_s_per_m,
                contacts.rest[i],
                cmds[i].thrust_n,
                leg.max_length_m,
                contacts.bottomed[i],
            )
        out.append((i, px, leg.hip_x_m, leg.hip_z_m, lm, stance))
    return tuple(out)


def event_values(
    st: State, legs: Sequence[LegConstants], contacts: Contacts, cmds: Sequence[LegCommand]
) -> list[EventValues]:
    """Every leg's event values at ``st`` (see the module docstring)."""
    x, z, th, vx, vz, w = st
    c = math.cos(th)
    sn = math.sin(th)
    feet, rest, bottomed, cphi = contacts.feet, contacts.rest, contacts.bottomed, contacts.cos_phi_held
    out = []
    for i, (bx, bz, k, cd, _, lmx) in enumerate(legs):
        rx = bx * c + bz * sn
        rz = bz * c - bx * sn
        px = feet[i]
        cm = cmds[i]
        if px is None:
            out.append((z + rz - cm.length_m * cphi[i], 1.0, 1.0))
        else:
            dx = x + rx - px
            dz = z + rz
            l = math.sqrt(dx * dx + dz * dz)
            ld = (dx * (vx + w * rz) + dz * (vz - w * rx)) / l
            f = k * (rest[i] - l) - cd * ld + cm.thrust_n
            out.append((f, lmx - l, 1.0 if bottomed[i] else -ld))
    return out


def event_value(
    st: State, i: int, which: int, legs: Sequence[LegConstants], contacts: Contacts, cmds: Sequence[LegCommand]
) -> float:
    """``event_values(st, ...)[i][which]`` (same arithmetic), for leg ``i`` only."""
    x, z, th, vx, vz, w = st
    c = math.cos(th)
    sn = math.sin(th)
    bx, bz, k, cd, _, lmx = legs[i]
    rx = bx * c + bz * sn
    rz = bz * c - bx * sn
    px = contacts.feet[i]
    if px is None:
        return z + rz - cmds[i].length_m * contacts.cos_phi_held[i] if which == FOOT_OR_FORCE else 1.0
    dx = x + rx - px
    dz = z + rz
    l = math.sqrt(dx * dx + dz * dz)
    if which == FULL_EXTENSION:
        return lmx - l
    if which == DEEPEST and contacts.bottomed[i]:
        return 1.0
    ld = (dx * (vx + w * rz) + dz * (vz - w * rx)) / l
    if which == DEEPEST:
        return -ld
    return k * (contacts.rest[i] - l) - cd * ld + cmds[i].thrust_n


def step_end_values(
    st: State,
    prev: Sequence[EventValues],
    legs_ev: tuple[LegEventData, ...],
    cmds: Sequence[LegCommand],
    cos_phi_held: Sequence[float],
) -> tuple[list[EventValues], bool]:
    """:func:`event_values` at the end of a step, and whether any may have crossed since ``prev``.

    A swing foot more than :data:`FAR_FOOT_M` up at ``prev`` cannot land in the step (:data:`FAR`).
    The stance legs are measured at ``st`` on the way (:func:`.state.measure_stance_leg`, sharing
    the hip kinematics), swing legs that just lifted off report their swing pose, so a tick that ends
    on ``st`` need not measure its legs again."""
    x, z, th, vx, vz, w = st
    c = math.cos(th)
    sn = math.sin(th)
    out = []
    crossed = False
    for i, px, bx, bz, lm, sp in legs_ev:
        if px is None:
            if lm.contact:
                measure_swing_leg(lm, cmds[i])
            if prev[i][0] > FAR_FOOT_M:
                out.append(FAR)
                continue
            a1 = z + bz * c - bx * sn - cmds[i].length_m * cos_phi_held[i]
            out.append((a1, 1.0, 1.0))
            if a1 <= 0.0:
                crossed = True  # maybe: the caller checks exactly
            continue
        k, cd, l0, thr, lmx, btm = sp
        rx = bx * c + bz * sn
        rz = bz * c - bx * sn
        hvx = vx + w * rz
        hvz = vz - w * rx
        dx = x + rx - px
        dz = z + rz
        l = math.sqrt(dx * dx + dz * dz)
        ld = (dx * hvx + dz * hvz) / l
        f = k * (l0 - l) - cd * ld + thr
        b1 = lmx - l
        c1 = 1.0 if btm else -ld
        out.append((f, b1, c1))
        if f <= 0.0 or b1 <= 0.0 or c1 <= 0.0:
            crossed = True
        measure_stance_leg(lm, px - x - rx, dz, hvx, hvz, th, w)  # -bx sn + bz c == bz c - bx sn exactly
    return out, crossed


def crossing(before: EventValues, after: EventValues) -> int:
    """Which of a leg's event values went from > 0 to <= 0 (the first of them), or -1."""
    if before[0] > 0.0 and after[0] <= 0.0:
        return FOOT_OR_FORCE
    if before[1] > 0.0 and after[1] <= 0.0:
        return FULL_EXTENSION
    if before[2] > 0.0 and after[2] <= 0.0:
        return DEEPEST
    return -1


def event_kind(in_swing: bool, which: int) -> str:
    """The phase event of a crossing ``which`` of a leg in swing (touch-down) or stance."""
    if in_swing:
        return TOUCHDOWN
    return BOTTOM if which == DEEPEST else LIFTOFF


def illinois(
    value: Callable[[State], float], s0: State, h1: float, step: Callable[[State, float], State], tol: float = TOL_H
) -> float:
    """The step ``h`` in ``[0, h1]`` at which ``value(step(s0, h))`` reaches 0 from above.

    Illinois (modified regula falsi) on ``h``, ``value(s0) > 0 >= value(step(s0, h1))``; returns the
    bracket's right end once the bracket is narrower than ``tol`` (so ``value`` is <= 0 there)."""
    a, b = 0.0, h1
    fa = value(s0)
    fb = value(step(s0, b))
    side = 0
    for _ in range(200):
        if b - a < tol:
            break
        cpt = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < cpt < b):
            cpt = 0.5 * (a + b)
        fc = value(step(s0, cpt))
        if fc > 0.0:
            a, fa = cpt, fc
            if side == -1:
                fb *= 0.5
            side = -1
        elif fc < 0.0:
            b, fb = cpt, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            return cpt
    return b


def apex_step(vz: float, h: float, gravity_m_s2: float) -> float | None:
    """In a flight rising at ``vz``, the step to the apex if it lies within ``h``, else None."""
    if vz > 0.0 and vz - gravity_m_s2 * h <= 0.0:
        return vz / gravity_m_s2
    return None


def touchdown_point(st: State, leg: LegConstants, phi: float, length_m: float | None) -> tuple[float, float] | None:
    """Where a swing leg at world angle ``phi`` touches down at ``st``: its foot ``x`` and stance rest
    length, or None for a graze (the leg would pull, or not compress, or is at full extension).

    ``length_m`` None projects the foot onto the ground along the leg's direction (a late-swing
    command that puts the foot below the ground); otherwise the leg lands at ``length_m``."""
    bx, bz = leg.hip_x_m, leg.hip_z_m
    th = st[2]
    hx = st[0] + bx * math.cos(th) + bz * math.sin(th)
    hz = st[1] - bx * math.sin(th) + bz * math.cos(th)
    cphi = math.cos(phi)
    if length_m is None:
        if hz <= 0.0 or cphi < 0.2:
            return None
        length_m = hz / cphi
    px = hx + length_m * math.sin(phi)
    rest = min(leg.rest_length_m, length_m)
    f, _, ld, _, _ = leg_force(leg, st, px, 0.0, 0.0, rest)
    if f < 0.0 or (f <= 1e-9 and ld >= 0.0) or length_m >= leg.max_length_m:
        return None
    return px, rest
