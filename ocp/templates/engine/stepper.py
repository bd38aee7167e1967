"""The step map: the body's state ``h`` seconds on with the stance legs' forces held.

Airborne the step is the closed-form ballistic flight. In stance it is one classical RK4 step of the
body under gravity and the stance legs: each pushes the body at its hip with ``F u + (tau / l) n``
plus the couple ``-tau`` (virtual work, see :mod:`..conventions`), ``F = k (r - l) - c dl + thrust``,
``u`` the unit vector foot -> hip, ``r`` the stance rest length, thrust and hip torque ``tau`` held.

The stance legs are :data:`StanceSet`: per hip (legs that share a hip point share its kinematics)
``(hip bx, hip bz, ((k, c, rest, foot x, thrust, tau), ...))``, only the legs in stance, hips
without one left out. :func:`compile_step` returns the step for one stance set: the RK4 step with the
acceleration unrolled four times, generated once per *shape* of the set (which hips, how many legs,
which with a hip torque) and compiled, the set's numbers bound as closure cells. It is the readable
RK4 of ``tests/reference_template_stepper.py`` with the same floating-point operations in the same
order, so it returns bit-identical states (``tests/test_templates_stepper.py`` checks that with
``==`` for every template's stance sets). With the readable step a whole template run takes 11-15 %
more instructions (callgrind, 15 s of the paper profile: slip, bound, gallop): the generated one has
no loop over the legs, no tuple unpacking and no four calls per step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from ..controller import LegCommand
from .state import Contacts, LegConstants, State

#: ``((hip bx, hip bz, ((k, c, rest, foot x, thrust, tau), ...)), ...)`` (see the module docstring)
StanceSet = tuple[tuple[float, float, tuple[tuple[float, float, float, float, float, float], ...]], ...]
Step = Callable[[State, float], State]
#: per hip of a stance set, one flag per stance leg: the leg has a non-zero hip torque
Shape = tuple[tuple[bool, ...], ...]

_FACTORIES: dict[Shape, Callable[..., Step]] = {}


def hip_groups(legs: Sequence[LegConstants]) -> tuple[tuple[float, float, tuple[int, ...]], ...]:
    """``(hip bx, hip bz, leg indices)`` per distinct hip point, in order of first appearance."""
    hips: dict[tuple[float, float], list[int]] = {}
    for i, leg in enumerate(legs):
        hips.setdefault((leg.hip_x_m, leg.hip_z_m), []).append(i)
    return tuple((bx, bz, tuple(idx)) for (bx, bz), idx in hips.items())


def stance_set(
    hips: tuple[tuple[float, float, tuple[int, ...]], ...],
    legs: Sequence[LegConstants],
    contacts: Contacts,
    cmds: Sequence[LegCommand],
) -> StanceSet:
    """The stance legs now, with their held thrust and hip torque."""
    feet, rest = contacts.feet, contacts.rest
    out = []
    for bx, bz, idx in hips:
        group = tuple(
            (
                legs[i].stiffness_n_per_m,
                legs[i].damping_n_s_per_m,
                rest[i],
                feet[i],
                cmds[i].thrust_n,
                cmds[i].hip_torque_nm,
            )
            for i in idx
            if feet[i] is not None
        )
        if group:
            out.append((bx, bz, group))
    return tuple(out)


def shape_of(act: StanceSet) -> Shape:
    return tuple(tuple(bool(leg[5]) for leg in group) for _, _, group in act)


def compile_step(act: StanceSet, gravity_m_s2: float, inv_mass: float, inv_pitch_inertia: float) -> Step:
    """The step ``(s, h) -> s'`` with the stance legs ``act`` held (see the module docstring)."""
    flat: list[float] = [gravity_m_s2, inv_mass, inv_pitch_inertia]
    for bx, bz, group in act:
        flat += (bx, bz)
        for leg in group:
            flat += leg
    return _factory(shape_of(act))(*flat)


def _factory(shape: Shape) -> Callable[..., Step]:
    fn = _FACTORIES.get(shape)
    if fn is None:
        ns = {"cos": math.cos, "sin": math.sin, "sqrt": math.sqrt}
        exec(compile(stepper_source(shape), f"<template stepper {shape}>", "exec"), ns)  # noqa: S102
        fn = _FACTORIES[shape] = ns["factory"]
    return fn


def stepper_source(shape: Shape) -> str:
    """Python source of ``factory(g, inv_m, inv_J, <per hip: bx, bz, per leg: k, cd, l0, px, ex, tau>)``,
    which returns the step for a stance set of ``shape``."""
    args = ["g", "inv_m", "inv_J"]
    for gi, legs in enumerate(shape):
        args += [f"bx{gi}", f"bz{gi}"]
        for li in range(len(legs)):
            args += [f"{n}{gi}_{li}" for n in ("k", "cd", "l0", "px", "ex", "tau")]
    src = [f"def factory({', '.join(args)}):", "    def step(s, h):", "        x, z, th, vx, vz, w = s"]
    if not shape:
        src.append("        return (x + vx * h, z + vz * h - 0.5 * g * h * h, th + w * h, vx, vz - g * h, w)")
    else:
        src += ["        h2 = 0.5 * h"]
        src += _acceleration_lines(shape, ("x", "z", "th", "vx", "vz", "w"), ("a1", "b1", "c1"))
        src += ["        vx2 = vx + h2 * a1", "        vz2 = vz + h2 * b1", "        w2 = w + h2 * c1"]
        src += _acceleration_lines(
            shape, ("x + h2 * vx", "z + h2 * vz", "th + h2 * w", "vx2", "vz2", "w2"), ("a2", "b2", "c2")
        )
        src += ["        vx3 = vx + h2 * a2", "        vz3 = vz + h2 * b2", "        w3 = w + h2 * c2"]
        src += _acceleration_lines(
            shape, ("x + h2 * vx2", "z + h2 * vz2", "th + h2 * w2", "vx3", "vz3", "w3"), ("a3", "b3", "c3")
        )
        src += ["        vx4 = vx + h * a3", "        vz4 = vz + h * b3", "        w4 = w + h * c3"]
        src += _acceleration_lines(
            shape, ("x + h * vx3", "z + h * vz3", "th + h * w3", "vx4", "vz4", "w4"), ("a4", "b4", "c4")
        )
        src += [
            "        h6 = h / 6.0",
            "        return (",
            "            x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4),",
            "            z + h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4),",
            "            th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4),",
            "            vx + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),",
            "            vz + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),",
            "            w + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4),",
            "        )",
        ]
    src.append("    return step")
    return "\n".join(src)


def _acceleration_lines(shape: Shape, state: tuple[str, ...], out: tuple[str, str, str]) -> list[str]:
    """Lines assigning the body accelerations at the state expressions ``state`` to the names ``out``.

    The reference's sums start at 0.0 and add; here a sum's first term is an assignment (exact)."""
    x, z, th, vx, vz, w = state
    o = [f"        c = cos({th})", f"        sn = sin({th})"]
    mom_set = False
    for gi, legs in enumerate(shape):
        o += [
            f"        rx = bx{gi} * c + bz{gi} * sn",
            f"        rz = bz{gi} * c - bx{gi} * sn",
            f"        hx = {x} + rx",
            f"        hz = {z} + rz",
            f"        hvx = {vx} + {w} * rz",
            f"        hvz = {vz} - {w} * rx",
        ]
        if len(legs) > 1:
            o.append("        hz2 = hz * hz")
        for li, has_tau in enumerate(legs):
            o += _leg_lines(f"{gi}_{li}", first=li == 0, has_tau=has_tau, shared_hz2=len(legs) > 1, mom_set=mom_set)
            mom_set = mom_set or has_tau
        o += ["        fxs = fxh", "        fzs = fzh"] if gi == 0 else ["        fxs += fxh", "        fzs += fzh"]
        o.append(f"        mom {'+=' if mom_set else '='} rz * fxh - rx * fzh")
        mom_set = True
    a, b, cc = out
    o += [f"        {a} = fxs * inv_m", f"        {b} = fzs * inv_m - g", f"        {cc} = mom * inv_J"]
    return o


def _leg_lines(sfx: str, first: bool, has_tau: bool, shared_hz2: bool, mom_set: bool) -> list[str]:
    """One stance leg's force at its hip, added to the hip's ``fxh, fzh`` (and its couple to ``mom``)."""
    op = "=" if first else "+="
    o = [
        f"        dx = hx - px{sfx}",
        "        l = sqrt(dx * dx + hz2)" if shared_hz2 else "        l = sqrt(dx * dx + hz * hz)",
        "        ux = dx / l",
        "        uz = hz / l",
        f"        f = k{sfx} * (l0{sfx} - l) - cd{sfx} * (ux * hvx + uz * hvz) + ex{sfx}",
    ]
    if not has_tau:
        return o + [f"        fxh {op} f * ux", f"        fzh {op} f * uz"]
    return o + [
        f"        tl = tau{sfx} / l",
        f"        fxh {op} f * ux + tl * uz",
        f"        fzh {op} f * uz - tl * ux",
        f"        mom -= tau{sfx}" if mom_set else f"        mom = -tau{sfx}",
    ]
