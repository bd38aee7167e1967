"""The tests' reference for the template engine's step map: the RK4 step written out readably.

:mod:`ocp.templates.engine.stepper` generates, per shape of stance set, an RK4 step with the body
acceleration unrolled four times. This is the same step as a loop over the stance legs with one
acceleration function, the floating-point operations in the same order: the generated step must
return bit-identical states (``tests/test_templates_stepper.py``).

``python tests/reference_template_stepper.py`` prints, as JSON, what a step costs here against the
generated code, for the stance sets of a gallop (the most legs).
"""

from __future__ import annotations

import math

from ocp.templates.engine.state import State
from ocp.templates.engine.stepper import StanceSet


def acceleration(
    x: float,
    z: float,
    th: float,
    vx: float,
    vz: float,
    w: float,
    act: StanceSet,
    gravity_m_s2: float,
    inv_mass: float,
    inv_pitch_inertia: float,
) -> tuple[float, float, float]:
    """Body accelerations ``(ax, az, pitch acc)``; ``act`` = ((hip bx, bz, ((k, c, rest, foot x, thrust,
    tau), ...)), ...): each leg pushes the hip with ``F u + (tau / l) n``, the body feels ``-tau``."""
    c = math.cos(th)
    sn = math.sin(th)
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
        for k, cd, l0, px, thrust, tau in legs:
            dx = hx - px
            l = math.sqrt(dx * dx + hz * hz)
            ux = dx / l
            uz = hz / l
            f = k * (l0 - l) - cd * (ux * hvx + uz * hvz) + thrust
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
    return fx_sum * inv_mass, fz_sum * inv_mass - gravity_m_s2, mom * inv_pitch_inertia


def rk4_step(
    s: State, h: float, act: StanceSet, gravity_m_s2: float, inv_mass: float, inv_pitch_inertia: float
) -> State:
    """Advance ``s`` by ``h`` with the stance legs ``act`` held (closed form when airborne)."""
    x, z, th, vx, vz, w = s
    g = gravity_m_s2
    if not act:
        return (x + vx * h, z + vz * h - 0.5 * g * h * h, th + w * h, vx, vz - g * h, w)
    consts = (g, inv_mass, inv_pitch_inertia)
    h2 = 0.5 * h
    a1, b1, c1 = acceleration(x, z, th, vx, vz, w, act, *consts)
    vx2, vz2, w2 = vx + h2 * a1, vz + h2 * b1, w + h2 * c1
    a2, b2, c2 = acceleration(x + h2 * vx, z + h2 * vz, th + h2 * w, vx2, vz2, w2, act, *consts)
    vx3, vz3, w3 = vx + h2 * a2, vz + h2 * b2, w + h2 * c2
    a3, b3, c3 = acceleration(x + h2 * vx2, z + h2 * vz2, th + h2 * w2, vx3, vz3, w3, act, *consts)
    vx4, vz4, w4 = vx + h * a3, vz + h * b3, w + h * c3
    a4, b4, c4 = acceleration(x + h * vx3, z + h * vz3, th + h * w3, vx4, vz4, w4, act, *consts)
    h6 = h / 6.0
    return (
        x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4),
        z + h6 * (vz + 2.0 * vz2 + 2.0 * vz3 + vz4),
        th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4),
        vx + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
        vz + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
        w + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4),
    )


def _bench() -> dict:
    """Microseconds per step, generated and reference, for every stance set of the gallop."""
    import itertools
    import timeit

    from ocp.templates import models
    from ocp.templates.engine.state import leg_constants
    from ocp.templates.engine.stepper import compile_step, hip_groups

    model = models.build("gallop")
    body = model.body
    consts = (body.gravity_m_s2, 1.0 / body.mass_kg, 1.0 / body.pitch_inertia_kg_m2)
    legs = model.legs
    s = (0.0, 0.55, 0.05, 3.0, -0.4, 0.3)
    out = {}
    for stance in itertools.product((False, True), repeat=len(legs)):
        act = tuple(
            (bx, bz, group)
            for bx, bz, idx in hip_groups(leg_constants(model))
            if (
                group := tuple(
                    (legs[i].stiffness_n_per_m, legs[i].damping_n_s_per_m, 0.6, bx + 0.05, 100.0, 0.0)
                    for i in idx
                    if stance[i]
                )
            )
        )
        fast = compile_step(act, *consts)
        n = 20000
        t_fast = min(timeit.repeat(lambda f=fast: f(s, 1e-3), number=n, repeat=5)) / n * 1e6
        t_ref = min(timeit.repeat(lambda a=act: rk4_step(s, 1e-3, a, *consts), number=n, repeat=5)) / n * 1e6
        out["".join(lp.name if on else "-" for lp, on in zip(legs, stance, strict=True))] = {
            "generated_us": round(t_fast, 3),
            "reference_us": round(t_ref, 3),
        }
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(_bench(), indent=1))
