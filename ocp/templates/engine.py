"""One hybrid-dynamics engine for every template (SLIP, D-SLIP, bound, gallop are data).

Body: planar rigid body (mass, pitch inertia), state ``(x, z, pitch, vx, vz, pitch_rate)`` with the
conventions of :mod:`.conventions`. Legs: massless; in swing a leg follows its commanded pose
exactly (ideal servo); in stance its foot is a pin on the ground (no slip) and it pushes the body at
the hip with ``F u + (tau / l) n`` plus the couple ``-tau`` (virtual work, see :mod:`.conventions`),
``F = k (l0 - l) - c dl + thrust_n`` (spring-damper continuous, thrust and torque held).

Integration: the controller runs at a fixed period ``dt`` (1 ms, zero-order hold) and at every event.
Between ticks, flight is integrated in closed form (ballistic), stance with one RK4 step over the
remaining interval. Events are located on that same step map: the step length ``h`` to an event is
the root of ``g(step(s, h))`` found by the Illinois method to ``1e-13`` s, so touch-down (foot height
``= 0`` falling) and lift-off (axial force ``= 0`` or leg at its maximum length) are exact to
integrator precision, not to the tick. A leg that touches down shorter than its rest length (not yet
re-extended) starts its stance with that length as the spring's rest length (no energy appears from
a pre-loaded spring). A swing foot that a new command places below the ground in
its late swing (``LegCommand.expect_contact``) touches down at once, at the ground point along the
commanded leg direction (then quantised to the tick; rare, see the ``on-grid`` count in tests). Between ticks
a swing leg holds its commanded *world* angle (the body-relative command converted with the pitch of
the tick), so a pitching body does not sweep the foot through the ground between two ticks.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .controller import BOTTOM, LIFTOFF, TOUCHDOWN, LegMeasurement, MeasuredState, PhaseEvent, TemplateController
from .params import TemplateModel

State = tuple[float, float, float, float, float, float]

_TOL_H = 1e-13


_STEPPERS: dict[tuple, Callable] = {}


def _stepper_factory(shape: tuple[tuple[bool, ...], ...]) -> Callable:
    """Compile (once per ``shape``) a factory of RK4 steps specialised to the stance legs ``act``.

    ``shape`` holds, per hip group of ``act``, one flag per stance leg (hip torque non-zero). The
    generated code is :meth:`TemplateEngine._acc` unrolled four times inside :meth:`TemplateEngine.step`
    with the same floating-point operations in the same order, so it returns bit-identical states;
    the per-leg constants are closure cells instead of tuples unpacked at every evaluation.
    """
    fn = _STEPPERS.get(shape)
    if fn is not None:
        return fn
    args = ["g", "inv_m", "inv_J"]
    for gi, legs in enumerate(shape):
        args += [f"bx{gi}", f"bz{gi}"]
        for li in range(len(legs)):
            args += [f"{n}{gi}_{li}" for n in ("k", "cd", "l0", "px", "ex", "tau")]
    src = [f"def factory({', '.join(args)}):", "    def step(s, h):", "        x, z, th, vx, vz, w = s"]
    if not shape:
        src.append("        return (x + vx * h, z + vz * h - 0.5 * g * h * h, th + w * h, vx, vz - g * h, w)")
    else:
        src.append("        h2 = 0.5 * h")

        def acc(X, Z, TH, VX, VZ, W, out):
            o = [f"        c = cos({TH})", f"        sn = sin({TH})"]
            mom_set = False  # mom starts at 0.0: its first update is an assignment (exact)
            for gi, legs in enumerate(shape):
                o += [
                    f"        rx = bx{gi} * c + bz{gi} * sn",
                    f"        rz = bz{gi} * c - bx{gi} * sn",
                    f"        hx = {X} + rx",
                    f"        hz = {Z} + rz",
                    f"        hvx = {VX} + {W} * rz",
                    f"        hvz = {VZ} - {W} * rx",
                ]
                if len(legs) > 1:
                    o.append("        hz2 = hz * hz")
                for li, has_tau in enumerate(legs):
                    sfx = f"{gi}_{li}"
                    o += [
                        f"        dx = hx - px{sfx}",
                        "        l = sqrt(dx * dx + hz2)" if len(legs) > 1 else "        l = sqrt(dx * dx + hz * hz)",
                        "        ux = dx / l",
                        "        uz = hz / l",
                        f"        f = k{sfx} * (l0{sfx} - l) - cd{sfx} * (ux * hvx + uz * hvz) + ex{sfx}",
                    ]
                    op = "=" if li == 0 else "+="
                    if has_tau:
                        o += [
                            f"        tl = tau{sfx} / l",
                            f"        fxh {op} f * ux + tl * uz",
                            f"        fzh {op} f * uz - tl * ux",
                            f"        mom -= tau{sfx}" if mom_set else f"        mom = -tau{sfx}",
                        ]
                        mom_set = True
                    else:
                        o += [f"        fxh {op} f * ux", f"        fzh {op} f * uz"]
                if gi == 0:
                    o += ["        fxs = fxh", "        fzs = fzh"]
                else:
                    o += ["        fxs += fxh", "        fzs += fzh"]
                o.append(f"        mom {'+=' if mom_set else '='} rz * fxh - rx * fzh")
                mom_set = True
            a, b, cc = out
            o += [f"        {a} = fxs * inv_m", f"        {b} = fzs * inv_m - g", f"        {cc} = mom * inv_J"]
            return o

        src += acc("x", "z", "th", "vx", "vz", "w", ("a1", "b1", "c1"))
        src += ["        vx2 = vx + h2 * a1", "        vz2 = vz + h2 * b1", "        w2 = w + h2 * c1"]
        src += acc("x + h2 * vx", "z + h2 * vz", "th + h2 * w", "vx2", "vz2", "w2", ("a2", "b2", "c2"))
        src += ["        vx3 = vx + h2 * a2", "        vz3 = vz + h2 * b2", "        w3 = w + h2 * c2"]
        src += acc("x + h2 * vx2", "z + h2 * vz2", "th + h2 * w2", "vx3", "vz3", "w3", ("a3", "b3", "c3"))
        src += ["        vx4 = vx + h * a3", "        vz4 = vz + h * b3", "        w4 = w + h * c3"]
        src += acc("x + h * vx3", "z + h * vz3", "th + h * w3", "vx4", "vz4", "w4", ("a4", "b4", "c4"))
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
    ns = {"cos": math.cos, "sin": math.sin, "sqrt": math.sqrt}
    exec(compile("\n".join(src), f"<template stepper {shape}>", "exec"), ns)  # noqa: S102
    fn = _STEPPERS[shape] = ns["factory"]
    return fn


@dataclass
class SimResult:
    """What a run returns; ``log`` holds 1 kHz arrays (see :meth:`TemplateEngine.simulate`)."""

    state: State
    t: float
    fell: bool
    reason: str
    events: list[tuple[float, int, str]] = field(default_factory=list)
    log: dict[str, np.ndarray] | None = None
    stopped_at_section: bool = False


class TemplateEngine:
    """Simulate a :class:`~.params.TemplateModel` under a :class:`~.controller.TemplateController`."""

    def __init__(self, model: TemplateModel, dt_s: float = 1e-3) -> None:
        self.model = model
        self.dt = dt_s
        self._m = model.body.mass_kg
        self._J = model.body.pitch_inertia_kg_m2
        self._g = model.body.gravity_m_s2
        self._inv_m = 1.0 / self._m
        self._inv_J = 1.0 / self._J
        self._leg = [
            (
                leg.hip_x_m,
                leg.hip_z_m,
                leg.stiffness_n_per_m,
                leg.damping_n_s_per_m,
                leg.rest_length_m,
                leg.max_length_m,
            )
            for leg in model.legs
        ]

    # ------------------------------------------------------------------ dynamics
    def _acc(self, x, z, th, vx, vz, w, act, cos=math.cos, sin=math.sin, sqrt=math.sqrt):
        """Body accelerations; ``act`` = ((hip bx, hip bz, ((k, c, rest, foot x, thrust, tau), ...)), ...)."""
        c = cos(th)
        sn = sin(th)
        fx_sum = 0.0
        fz_sum = 0.0
        mom = 0.0
        for bx, bz, legs in act:
            rx = bx * c + bz * sn
            rz = bz * c - bx * sn
            hx = x + rx
            hz = z + rz
            hvx = vx + w * rz
            hvz = vz - w * rx
            fxh = 0.0
            fzh = 0.0
            for k, cd, l0, px, extra, tau in legs:
                dx = hx - px
                l = sqrt(dx * dx + hz * hz)
                ux = dx / l
                uz = hz / l
                f = k * (l0 - l) - cd * (ux * hvx + uz * hvz) + extra
                if tau:
                    tl = tau / l
                    fxh += f * ux + tl * uz
                    fzh += f * uz - tl * ux
                    mom -= tau
                else:
                    fxh += f * ux
                    fzh += f * uz
            fx_sum += fxh
            fz_sum += fzh
            mom += rz * fxh - rx * fzh
        return fx_sum * self._inv_m, fz_sum * self._inv_m - self._g, mom * self._inv_J

    def step(self, s: State, h: float, act) -> State:
        """Advance ``s`` by ``h`` with the stance legs ``act`` held (closed form when airborne)."""
        x, z, th, vx, vz, w = s
        if not act:
            return (x + vx * h, z + vz * h - 0.5 * self._g * h * h, th + w * h, vx, vz - self._g * h, w)
        acc = self._acc
        h2 = 0.5 * h
        a1, b1, c1 = acc(x, z, th, vx, vz, w, act)
        vx2, vz2, w2 = vx + h2 * a1, vz + h2 * b1, w + h2 * c1
        a2, b2, c2 = acc(x + h2 * vx, z + h2 * vz, th + h2 * w, vx2, vz2, w2, act)
        vx3, vz3, w3 = vx + h2 * a2, vz + h2 * b2, w + h2 * c2
        a3, b3, c3 = acc(x + h2 * vx2, z + h2 * vz2, th + h2 * w2, vx3, vz3, w3, act)
        vx4, vz4, w4 = vx + h * a3, vz + h * b3, w + h * c3
        a4, b4, c4 = acc(x + h * vx3, z + h * vz3, th + h * w3, vx4, vz4, w4, act)
        h6 = h / 6.0
        return (
            x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4),
            z + h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4),
            th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4),
            vx + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            vz + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            w + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4),
        )

    def leg_force(self, s: State, i: int, foot_x: float, thrust_n: float, tau_nm: float, rest_m=None):
        """Axial force, length and world ground-reaction force ``(fx, fz)`` of stance leg ``i``."""
        bx, bz, k, cd, l0, _ = self._leg[i]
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

    def energy(self, s: State, feet: dict[int, float]) -> float:
        """Mechanical energy: kinetic + gravity + leg springs of the stance legs ``{leg: foot_x}``."""
        x, z, th, vx, vz, w = s
        e = 0.5 * self._m * (vx * vx + vz * vz) + 0.5 * self._J * w * w + self._m * self._g * z
        for i, px in feet.items():
            _, l, _, _, _ = self.leg_force(s, i, px, 0.0, 0.0)
            e += 0.5 * self._leg[i][2] * (self._leg[i][4] - l) ** 2
        return e

    def _foot_z(self, s: State, i: int, angle_body: float, length: float) -> float:
        bx, bz = self._leg[i][0], self._leg[i][1]
        th = s[2]
        hz = s[1] - bx * math.sin(th) + bz * math.cos(th)
        return hz - length * math.cos(angle_body - th)

    # ------------------------------------------------------------------ measurement
    def measure(
        self, t: float, s: State, feet: list[float | None], cmds, meas: MeasuredState, swing_pose: bool = False
    ) -> MeasuredState:
        """Fill ``meas``; swing legs report their commanded pose (refreshed when ``swing_pose``)."""
        x, z, th, vx, vz, w = s
        meas.t, meas.x, meas.z, meas.pitch, meas.vx, meas.vz, meas.pitch_rate = t, x, z, th, vx, vz, w
        c, sn = math.cos(th), math.sin(th)
        for i, lm in enumerate(meas.legs):
            px = feet[i]
            if px is None:
                if lm.contact or swing_pose:
                    lm.contact = False
                    lm.length_m = cmds[i].length_m
                    lm.angle_body_rad = cmds[i].angle_body_rad
                    lm.length_rate_m_s = 0.0
                    lm.angle_rate_rad_s = 0.0
                continue
            bx, bz = self._leg[i][0], self._leg[i][1]
            rx = bx * c + bz * sn
            rz = -bx * sn + bz * c
            hvx, hvz = vx + w * rz, vz - w * rx
            ex = px - x - rx  # foot ahead of hip
            hz = z + rz
            l2 = ex * ex + hz * hz
            l = math.sqrt(l2)
            lm.contact = True
            lm.length_m = l
            lm.length_rate_m_s = (-ex * hvx + hz * hvz) / l
            phi = math.atan2(ex, hz)
            lm.angle_body_rad = phi + th
            lm.angle_rate_rad_s = (-hvx * hz - ex * hvz) / l2 + w
        return meas

    # ------------------------------------------------------------------ simulation
    def simulate(
        self,
        controller: TemplateController,
        state0: State,
        duration_s: float,
        speed_profile: Callable[[float], float] = lambda t: 0.0,
        log: bool = True,
        stop_at_section: bool = False,
        min_section_time_s: float = 0.0,
        feet0: list[float | None] | None = None,
        progress: Callable[[float], None] | None = None,
        reset: bool = True,
    ) -> SimResult:
        """Run from ``state0`` at t = 0 for ``duration_s`` (or to the Poincare section).

        The section (``stop_at_section``) is the apex (``vz = 0`` falling) of a flight while the state
        machine is in the last state of the schedule, after ``min_section_time_s``.
        ``log`` arrays (one row per tick): ``t, x, z, pitch, vx, vz, pitch_rate, speed_setpoint,
        state``, ``contact[:, leg]``, ``force_x[:, leg]``, ``force_z[:, leg]`` (world ground reaction on
        the robot, N).
        """
        n_leg = len(self._leg)
        dt = self.dt
        s = tuple(float(v) for v in state0)
        feet: list[float | None] = list(feet0) if feet0 is not None else [None] * n_leg
        meas = MeasuredState(0.0, *s, legs=[LegMeasurement() for _ in range(n_leg)])
        self.measure(0.0, s, feet, controller.commands, meas)
        if reset:
            controller.reset(meas)
        vd = speed_profile(0.0)
        cmds = controller.update(meas, (), vd)
        # swing legs hold their commanded world angle between control ticks (the servo's set-point is
        # converted with the pitch measured at the tick)
        phi_held = [c.angle_body_rad - s[2] for c in cmds]
        cphi = [math.cos(p) for p in phi_held]  # cos(phi_held[i]), refreshed with phi_held
        n_sec_state = len(self.model.schedule)
        events: list[tuple[float, int, str]] = []
        leg_range = range(n_leg)
        legc = self._leg
        fell = False
        reason = ""
        at_section = False
        n_ticks = int(round(duration_s / dt))
        t = 0.0
        g = self._g
        z_fall = 0.35 * min(p[4] for p in legc)
        cos, sin, sqrt = math.cos, math.sin, math.sqrt
        nan = math.nan

        rest = [p[4] for p in legc]  # stance rest length: min(l0, length at touch-down)

        hips: dict[tuple[float, float], list[int]] = {}
        for i in leg_range:
            hips.setdefault((legc[i][0], legc[i][1]), []).append(i)
        hip_groups = [(bx, bz, tuple(idx)) for (bx, bz), idx in hips.items()]
        mlegs = meas.legs
        leg_fast = tuple((i, p[0], p[1], p[2], p[3], p[5], mlegs[i]) for i, p in enumerate(legc))
        atan2 = math.atan2

        inv_m, inv_J = self._inv_m, self._inv_J

        def active():
            """The stance legs ``act`` (see :meth:`_acc`) and the RK4 step compiled for them."""
            out = []
            shape = []
            flat = [g, inv_m, inv_J]
            for bx, bz, idx in hip_groups:
                legs = tuple(
                    (legc[i][2], legc[i][3], rest[i], feet[i], cmds[i].thrust_n, cmds[i].hip_torque_nm)
                    for i in idx
                    if feet[i] is not None
                )
                if legs:
                    out.append((bx, bz, legs))
                    shape.append(tuple(bool(lg[5]) for lg in legs))
                    flat += (bx, bz)
                    for lg in legs:
                        flat += lg
            # per leg, for evals_next: (i, foot x, hip bx, bz, meas, stance) with foot x and stance
            # None in swing, stance = (k, c, rest, thrust, max length, bottomed)
            legs_ev = tuple(
                (i, px, bx, bz, lm, None if px is None else (k, cd, rest[i], cmds[i].thrust_n, lmx, bottomed[i]))
                for (i, bx, bz, k, cd, lmx, lm), px in zip(leg_fast, feet, strict=True)
            )
            swing = tuple(lh for lh in leg_hips if feet[lh[0]] is None)
            return tuple(out), _stepper_factory(tuple(shape))(*flat), legs_ev, swing

        def evals_next(st, prev):
            """:func:`evals` at the end of a step; swing feet more than 5 cm up cannot land in it.

            Returns the values and whether any of them may have crossed from > 0 to <= 0 since
            ``prev``. Also fills ``meas`` for the stance legs at ``st`` as :meth:`measure` does (same
            arithmetic), so a tick that ends on ``st`` need not measure them again."""
            x, z, th, vx, vz, w = st
            c = cos(th)
            sn = sin(th)
            out = []
            crossed = False
            for i, px, bx, bz, lm, sp in legs_ev:
                if px is None:
                    if lm.contact:
                        cm = cmds[i]
                        lm.contact = False
                        lm.length_m = cm.length_m
                        lm.angle_body_rad = cm.angle_body_rad
                        lm.length_rate_m_s = 0.0
                        lm.angle_rate_rad_s = 0.0
                    if prev[i][0] > 0.05:
                        out.append(far)
                        continue
                    a1 = z + bz * c - bx * sn - cmds[i].length_m * cphi[i]
                    out.append((a1, 1.0, 1.0))
                    if a1 <= 0.0:
                        crossed = True  # maybe: the caller checks exactly
                else:
                    k, cd, l0, thr, lmx, btm = sp
                    rx = bx * c + bz * sn
                    rz = bz * c - bx * sn
                    hvx = vx + w * rz
                    hvz = vz - w * rx
                    dx = x + rx - px
                    dz = z + rz
                    l = sqrt(dx * dx + dz * dz)
                    ld = (dx * hvx + dz * hvz) / l
                    f = k * (l0 - l) - cd * ld + thr
                    b1 = lmx - l
                    c1 = 1.0 if btm else -ld
                    out.append((f, b1, c1))
                    if f <= 0.0 or b1 <= 0.0 or c1 <= 0.0:
                        crossed = True
                    # measurement (``measure``; -bx sn + bz c == bz c - bx sn exactly)
                    ex = px - x - rx
                    l2 = ex * ex + dz * dz
                    lm_ = sqrt(l2)
                    lm.contact = True
                    lm.length_m = lm_
                    lm.length_rate_m_s = (-ex * hvx + dz * hvz) / lm_
                    lm.angle_body_rad = atan2(ex, dz) + th
                    lm.angle_rate_rad_s = (-hvx * dz - ex * hvz) / l2 + w
            return out, crossed

        far = (1.0, 1.0, 1.0)

        def evals(st):
            """Per leg (a, b, c); an event when one goes from > 0 to <= 0.

            swing: (foot height, 1, 1); stance: (axial force, max length - length, -length rate until
            the deepest compression, then 1)."""
            x, z, th, vx, vz, w = st
            c = cos(th)
            sn = sin(th)
            out = []
            for i in leg_range:
                bx, bz, k, cd, l0, lmx = legc[i]
                rx = bx * c + bz * sn
                rz = bz * c - bx * sn
                px = feet[i]
                cm = cmds[i]
                if px is None:
                    out.append((z + rz - cm.length_m * cphi[i], 1.0, 1.0))
                else:
                    dx = x + rx - px
                    dz = z + rz
                    l = sqrt(dx * dx + dz * dz)
                    ld = (dx * (vx + w * rz) + dz * (vz - w * rx)) / l
                    f = k * (rest[i] - l) - cd * ld + cm.thrust_n
                    out.append((f, lmx - l, 1.0 if bottomed[i] else -ld))
            return out

        def ev1(st, i, which):
            """``evals(st)[i][which]`` (same arithmetic), for leg ``i`` only."""
            x, z, th, vx, vz, w = st
            c = cos(th)
            sn = sin(th)
            bx, bz, k, cd, l0, lmx = legc[i]
            rx = bx * c + bz * sn
            rz = bz * c - bx * sn
            px = feet[i]
            if px is None:
                return z + rz - cmds[i].length_m * cphi[i] if which == 0 else 1.0
            dx = x + rx - px
            dz = z + rz
            l = sqrt(dx * dx + dz * dz)
            if which == 1:
                return lmx - l
            if which == 2 and bottomed[i]:
                return 1.0
            ld = (dx * (vx + w * rz) + dz * (vz - w * rx)) / l
            if which == 2:
                return -ld
            return k * (rest[i] - l) - cd * ld + cmds[i].thrust_n

        def locate(s0, h1, stp, i, which):
            """Illinois root of event ``(i, which)`` on ``h -> stp(s0, h)`` in ``[0, h1]``."""
            a, b = 0.0, h1
            fa = ev1(s0, i, which)
            fb = ev1(stp(s0, b), i, which)
            side = 0
            for _ in range(200):
                if b - a < _TOL_H:
                    break
                cpt = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
                if not (a < cpt < b):
                    cpt = 0.5 * (a + b)
                fc = ev1(stp(s0, cpt), i, which)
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

        def try_touchdown(st, i, project: bool) -> bool:
            bx, bz = legc[i][0], legc[i][1]
            th = st[2]
            hx = st[0] + bx * cos(th) + bz * sin(th)
            hz = st[1] - bx * sin(th) + bz * cos(th)
            phi = phi_held[i]
            cphi = cos(phi)
            if project:
                if hz <= 0.0 or cphi < 0.2:
                    return False
                length = hz / cphi
            else:
                length = cmds[i].length_m
            px = hx + length * sin(phi)
            rest_i = min(legc[i][4], length)
            f, _, ld, _, _ = self.leg_force(st, i, px, 0.0, 0.0, rest_i)
            if f < 0.0 or (f <= 1e-9 and ld >= 0.0) or length >= legc[i][5]:
                return False  # the leg would pull, or not compress: a graze
            feet[i] = px
            rest[i] = rest_i
            return True

        leg_meas = tuple(zip(leg_range, mlegs, [(p[0], p[1]) for p in legc], strict=True))

        def measure_tick(t, s):
            """:meth:`measure` (same arithmetic) with ``swing_pose`` false."""
            x, z, th, vx, vz, w = s
            meas.t, meas.x, meas.z, meas.pitch, meas.vx, meas.vz, meas.pitch_rate = t, x, z, th, vx, vz, w
            c, sn = cos(th), sin(th)
            for i, lm, (bx, bz) in leg_meas:
                px = feet[i]
                if px is None:
                    if lm.contact:
                        cm = cmds[i]
                        lm.contact = False
                        lm.length_m = cm.length_m
                        lm.angle_body_rad = cm.angle_body_rad
                        lm.length_rate_m_s = 0.0
                        lm.angle_rate_rad_s = 0.0
                    continue
                rx = bx * c + bz * sn
                rz = -bx * sn + bz * c
                hvx, hvz = vx + w * rz, vz - w * rx
                ex = px - x - rx  # foot ahead of hip
                hz = z + rz
                l2 = ex * ex + hz * hz
                l = sqrt(l2)
                lm.contact = True
                lm.length_m = l
                lm.length_rate_m_s = (-ex * hvx + hz * hvz) / l
                lm.angle_body_rad = atan2(ex, hz) + th
                lm.angle_rate_rad_s = (-hvx * hz - ex * hvz) / l2 + w

        bottomed = [False] * n_leg
        v_end = evals(s)
        ver_log = -1
        n_ev = -1
        # log rows in one flat buffer, _LOG_COLS values per tick: t, the 6 state values, speed
        # set-point, state-machine state, index into legrows (integers are exact as doubles)
        rows = array("d")
        legrows: list[tuple] = []
        add_row = rows.extend
        i_legrow = -1
        isfinite = math.isfinite
        leg_hips = tuple((i, p[0], p[1]) for i, p in enumerate(legc))
        act, stp, legs_ev, swing_hips = active()
        s_meas = None
        ver_act = -1
        n_ev_act = 0
        for tick in range(n_ticks):
            t_end = (tick + 1) * dt
            if n_ev_act != len(events) or controller.version != ver_act:
                act, stp, legs_ev, swing_hips = active()
                ver_act = controller.version
                n_ev_act = len(events)
            v0 = v_end
            while True:
                h = t_end - t
                if h <= 0.0:
                    break
                s1 = stp(s, h)
                v1, crossed = evals_next(s1, v0)
                s_meas = s1
                if not crossed and not stop_at_section:
                    s = s1
                    t = t_end
                    v0 = v1
                    break
                hit = None
                if stop_at_section and not act and controller.mem.state == n_sec_state and t >= min_section_time_s:
                    vz = s[4]
                    if vz > 0.0 and vz - g * h <= 0.0:
                        hit = (vz / g, -1, "section")
                for i, (a0, b0, c0), (a1, b1, c1) in zip(leg_range, v0, v1, strict=True):
                    if a0 > 0.0 and a1 <= 0.0:
                        which = 0
                    elif b0 > 0.0 and b1 <= 0.0:
                        which = 1
                    elif c0 > 0.0 and c1 <= 0.0:
                        which = 2
                    else:
                        continue
                    hs = locate(s, h, stp, i, which)
                    if hit is None or hs < hit[0]:
                        kind = TOUCHDOWN if feet[i] is None else (BOTTOM if which == 2 else LIFTOFF)
                        hit = (hs, i, kind)
                if hit is None:
                    s = s1
                    t = t_end
                    v0 = v1
                    break
                hs, i, kind = hit
                s = stp(s, hs)
                t = t + hs
                if kind == "section":
                    at_section = True
                    break
                if kind == TOUCHDOWN:
                    if not try_touchdown(s, i, project=False):
                        v0 = evals(s)
                        v0[i] = (0.0, 1.0, 1.0)  # a graze (the leg would pull): keep swinging
                        continue
                    evs = (PhaseEvent(t, i, TOUCHDOWN),)
                    self.measure(t, s, feet, cmds, meas)
                    bottomed[i] = meas.legs[i].length_rate_m_s >= 0.0
                elif kind == BOTTOM:
                    bottomed[i] = True
                    evs = (PhaseEvent(t, i, BOTTOM),)
                    self.measure(t, s, feet, cmds, meas)
                else:
                    self.measure(t, s, feet, cmds, meas)
                    evs = (PhaseEvent(t, i, LIFTOFF),)
                    feet[i] = None
                    meas.legs[i].contact = False
                events.append((t, i, kind))
                cmds = controller.update(meas, evs, vd)
                for j in leg_range:
                    phi_held[j] = p = cmds[j].angle_body_rad - s[2]
                    cphi[j] = cos(p)
                act, stp, legs_ev, swing_hips = active()
                v0 = evals(s)
                if kind == LIFTOFF:
                    v0[i] = (0.0, 1.0, 1.0)  # the foot leaves from the ground
                elif kind == BOTTOM:
                    a_, b_, _ = v0[i]
                    v0[i] = (a_, b_, 1.0)
            if at_section:
                break
            # control tick
            vd = speed_profile(t)
            if s is s_meas:  # the legs were measured at s by evals_next
                meas.t, meas.x, meas.z, meas.pitch, meas.vx, meas.vz, meas.pitch_rate = t, *s
            else:
                measure_tick(t, s)
            ver_before = controller.version
            cmds = controller.update(meas, (), vd)
            # event values after the new commands: swing feet moved; stance values change only
            # when the held thrust changed
            z_, th_ = s[1], s[2]
            sth = sin(th_)
            cth = cos(th_)
            v_end = v0
            fresh = False
            # stance legs only matter here when the commands' version changed
            for i, bx, bz in swing_hips if controller.version == ver_before else leg_hips:
                cm = cmds[i]
                if feet[i] is None:
                    if not fresh:
                        v_end = list(v0)
                        fresh = True
                    phi_held[i] = p = cm.angle_body_rad - th_
                    cphi[i] = cp = cos(p)
                    fz = z_ - bx * sth + bz * cth - cm.length_m * cp
                    v_end[i] = (fz, 1.0, 1.0)
                    if fz <= 0.0 and cm.expect_contact and try_touchdown(s, i, project=True):
                        events.append((t, i, TOUCHDOWN))
                        self.measure(t, s, feet, cmds, meas)
                        bottomed[i] = meas.legs[i].length_rate_m_s >= 0.0
                        cmds = controller.update(meas, (PhaseEvent(t, i, TOUCHDOWN),), vd)
                        for j in leg_range:
                            phi_held[j] = p = cmds[j].angle_body_rad - th_
                            cphi[j] = cos(p)
                        v_end = evals(s)
                        break
                elif controller.version != ver_before:
                    v_end = evals(s)
                    break
            if log:
                if controller.version != ver_log or n_ev != len(events):
                    legrows.append(
                        tuple(nan if px is None else px for px in feet)
                        + tuple(c.thrust_n for c in cmds)
                        + tuple(c.hip_torque_nm for c in cmds)
                        + tuple(rest)
                    )
                    ver_log = controller.version
                    n_ev = len(events)
                    i_legrow = len(legrows) - 1
                add_row((t, *s, vd, controller.mem.state, i_legrow))
            if progress is not None and tick % 1000 == 0:
                progress(t)
            z = s[1]
            if z < z_fall or abs(s[2]) > 1.2 or not isfinite(z):
                fell = True
                reason = f"body fell at t = {t:.3f} s (z = {z:.3f} m, pitch = {s[2]:.3f} rad)"
                break
        out = self._log_arrays(rows, legrows, n_leg) if log and rows else None
        return SimResult(state=s, t=t, fell=fell, reason=reason, events=events, log=out, stopped_at_section=at_section)

    def _log_arrays(self, rows, legrows, n_leg: int) -> dict[str, np.ndarray]:
        tab = np.array(rows, dtype=float).reshape(-1, 10)  # see simulate: t, state (6), v_d, state, row
        t = tab[:, 0].copy()
        x, z, th, vx, vz, w = (tab[:, 1 + j] for j in range(6))
        sv = tab[:, 7:9]
        legs = np.asarray(legrows, dtype=float)[tab[:, 9].astype(np.intp)]
        feet = legs[:, 0:n_leg]
        thrust = legs[:, n_leg : 2 * n_leg]
        tau = legs[:, 2 * n_leg : 3 * n_leg]
        rest = legs[:, 3 * n_leg : 4 * n_leg]
        contact = np.isfinite(feet)
        fxs = np.zeros_like(feet)
        fzs = np.zeros_like(feet)
        lengths = np.full_like(feet, np.nan)
        c, sn = np.cos(th), np.sin(th)
        for i, (bx, bz, k, cd, _, _) in enumerate(self._leg):
            rx = bx * c + bz * sn
            rz = bz * c - bx * sn
            dx = x + rx - np.where(contact[:, i], feet[:, i], 0.0)
            dz = z + rz
            l = np.hypot(dx, dz)
            ux, uz = dx / l, dz / l
            ld = ux * (vx + w * rz) + uz * (vz - w * rx)
            f = k * (rest[:, i] - l) - cd * ld + thrust[:, i]
            tl = tau[:, i] / l
            fxs[:, i] = np.where(contact[:, i], f * ux + tl * uz, 0.0)
            fzs[:, i] = np.where(contact[:, i], f * uz - tl * ux, 0.0)
            lengths[:, i] = np.where(contact[:, i], l, np.nan)
        return {
            "t": t,
            "x": x,
            "z": z,
            "pitch": th,
            "vx": vx,
            "vz": vz,
            "pitch_rate": w,
            "speed_setpoint": sv[:, 0],
            "state": sv[:, 1],
            "contact": contact.astype(float),
            "foot_x": feet,
            "force_x": fxs,
            "force_z": fzs,
            "leg_length": lengths,
            "thrust": thrust,
            "hip_torque": tau,
            "rest_length": rest,
        }
