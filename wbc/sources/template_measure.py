"""The template mode's per-tick measurement as one generated function (issue 17: the planar tick).

:meth:`wbc.sources.template.TemplateMode._measure` (the readable path, the tests' reference) reads the
template's state off the tick terms with a dozen small numpy products and a Python loop over the
template legs: about 40 us of the pantograph's 1 kHz tick. The same arithmetic as a CasADi SX function
of the tick terms' output vector (bound by memory, no copy), compiled and cached like the tick terms
(:func:`wbc.compiled_terms.cached_function`), is one call. It writes, in order:

* ``head``: heading cosine and sine, pitch (rad), CoM forward and height (m), their rates (m/s),
  pitch rate (rad/s);
* ``hip_p``, ``hip_v``: the hips' world positions (m) and velocities (m/s), (nf, 3);
* ``foot_rel_p``, ``foot_rel_v``: the feet relative to their hips, (nf, 3);
* ``legs``: per template leg its length (m), length rate (m/s), body angle (rad), angle rate (rad/s).

The hips in the trunk frame and the virtual legs' averaging matrix are inputs (the function's key is
only its dimensions and this module's source). The results equal the readable path's to rounding
(the tests check 1e-12 relative).
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from wbc.compiled_terms import cached_function, flat_views, term_layout

#: output arrays in order (row-major): see the module docstring
HEAD = 8


def _offsets(robot) -> dict[str, tuple[int, tuple[int, ...]]]:
    out, r = {}, 0
    for name, shape in term_layout(robot):
        out[name] = (r, shape)
        r += int(np.prod(shape))
    out["_n"] = (r, ())
    return out


def _build(robot, n_legs: int):
    import casadi as ca

    off = _offsets(robot)
    nf = len(robot.feet)
    terms = ca.SX.sym("terms", off["_n"][0])
    consts = ca.SX.sym("consts", 3 * nf + n_legs * nf)

    def arr(name):
        r, shape = off[name]
        k = int(np.prod(shape))
        seg = terms[r : r + k]
        return [seg[i] for i in range(k)], shape

    R, _ = arr("trunk_rotation")  # row-major
    R = [[R[3 * i + j] for j in range(3)] for i in range(3)]
    com, _ = arr("com")
    vcom, _ = arr("vcom")
    tv, _ = arr("trunk_velocity")
    tp, _ = arr("trunk_position")
    pf, _ = arr("p_feet")
    vf, _ = arr("v_feet")
    hips = [[consts[3 * i + j] for j in range(3)] for i in range(nf)]
    G = [[consts[3 * nf + nf * j + i] for i in range(nf)] for j in range(n_legs)]
    pitch = ca.asin(ca.fmax(-1.0, ca.fmin(1.0, -R[2][0])))
    hx, hy = R[0][0], R[1][0]
    n = ca.sqrt(hx * hx + hy * hy)
    c, s = hx / n, hy / n
    wx, wy, wz = tv[3], tv[4], tv[5]
    pitch_rate = c * wy - s * wx
    head = [c, s, pitch, c * com[0] + s * com[1], com[2], c * vcom[0] + s * vcom[1], vcom[2], pitch_rate]
    hip_p, hip_v, rel_p, rel_v = [], [], [], []
    for i in range(nf):
        # r = R hip (the readable path's hips @ R.T), the hip's velocity v + w x r
        r = [R[k][0] * hips[i][0] + R[k][1] * hips[i][1] + R[k][2] * hips[i][2] for k in range(3)]
        p = [tp[k] + r[k] for k in range(3)]
        wr = [wy * r[2] - wz * r[1], wz * r[0] - wx * r[2], wx * r[1] - wy * r[0]]
        vh = [tv[k] + wr[k] for k in range(3)]
        hip_p += p
        hip_v += vh
        rel_p += [pf[3 * i + k] - p[k] for k in range(3)]
        rel_v += [vf[3 * i + k] - vh[k] for k in range(3)]
    legs = []
    for j in range(n_legs):
        d = [sum(G[j][i] * rel_p[3 * i + k] for i in range(nf)) for k in range(3)]
        dd = [sum(G[j][i] * rel_v[3 * i + k] for i in range(nf)) for k in range(3)]
        dx, ddx = c * d[0] + s * d[1], c * dd[0] + s * dd[1]
        dz, ddz = d[2], dd[2]
        l2 = dx * dx + dz * dz
        length = ca.sqrt(l2)
        legs += [
            length,
            (dx * ddx + dz * ddz) / length,
            ca.atan2(dx, -dz) + pitch,
            (-dz * ddx + dx * ddz) / l2 + pitch_rate,
        ]
    out = ca.vertcat(*head, *hip_p, *hip_v, *rel_p, *rel_v, *legs)
    return ca.Function("cursorial_template_measure", [terms, consts], [out])


def _key(robot, n_legs: int) -> str:
    from robots.files import source_digest

    h = hashlib.sha256()
    h.update(source_digest(sys.modules[__name__]))
    h.update(repr(term_layout(robot)).encode() + f"-{n_legs}".encode())
    return h.hexdigest()[:20]


def _build_reference(robot, n_legs: int, groups: list[list[int]], lag_damping: list[float]):
    """The commands-to-reference step of :meth:`wbc.sources.template.TemplateMode._to_reference_readable`
    as an SX function of (terms, the measurement's output, per-tick inputs): per robot foot its
    contact, reference force, the template's force and its target position (row-major (nf, 3))."""
    import casadi as ca

    off = _offsets(robot)
    nf = len(robot.feet)
    terms = ca.SX.sym("terms", off["_n"][0])
    meas = ca.SX.sym("meas", HEAD + 4 * 3 * nf + 4 * n_legs)
    #: per tick: per template leg in stance, axial force, hip torque, commanded angle and length;
    #: per foot its contact
    tick = ca.SX.sym("tick", 5 * n_legs + nf)
    r0 = off["p_feet"][0]
    feet = [[terms[r0 + 3 * i + k] for k in range(3)] for i in range(nf)]
    c, s, pitch = meas[0], meas[1], meas[2]
    hips = [[meas[HEAD + 3 * i + k] for k in range(3)] for i in range(nf)]
    legs = HEAD + 12 * nf
    r_foot = robot.foot_radius_m
    held, forces, template, targets = [None] * nf, [None] * nf, [None] * nf, [None] * nf
    for j, group in enumerate(groups):
        stance, axial, torque, angle, length = (tick[5 * j + k] for k in range(5))
        contact = [tick[5 * n_legs + i] for i in group]
        l_meas, rate, a_meas = meas[legs + 4 * j], meas[legs + 4 * j + 1], meas[legs + 4 * j + 2]
        # stance: the template's force along and across the leg, shared by the feet down
        phi = a_meas - pitch
        ux, uz = -ca.sin(phi), ca.cos(phi)
        nx, nz = uz, -ux
        tau_l = torque / ca.fmax(l_meas, 1e-3)
        lead = -lag_damping[j] * rate
        fx = axial * ux + tau_l * nx
        fz = axial * uz + tau_l * nz
        k = 1.0 / ca.fmax(sum(contact[1:], contact[0]), 1.0)
        # swing: the commanded leg from the hip
        phi_c = angle - pitch
        reach = length * ca.sin(phi_c)
        for i, down in zip(group, contact, strict=True):
            on = stance * down
            hp, pf = hips[i], feet[i]
            gx = (fx + lead * ux) * k
            held[i] = on
            template[i] = [
                ca.if_else(on, c * fx * k, 0.0),
                ca.if_else(on, s * fx * k, 0.0),
                ca.if_else(on, fz * k, 0.0),
            ]
            forces[i] = [
                ca.if_else(on, c * gx, 0.0),
                ca.if_else(on, s * gx, 0.0),
                ca.if_else(on, (fz + lead * uz) * k, 0.0),
            ]
            side = c * (hp[1] - pf[1]) - s * (hp[0] - pf[0])
            landing = [pf[0] - s * side, pf[1] + c * side, r_foot]
            swing = [hp[0] + c * reach, hp[1] + s * reach, hp[2] - length * ca.cos(phi_c)]
            targets[i] = [ca.if_else(stance, ca.if_else(down, pf[k], landing[k]), swing[k]) for k in range(3)]
    out = ca.vertcat(*held, *[x for row in forces for x in row], *[x for row in template for x in row])
    out = ca.vertcat(out, *[x for row in targets for x in row])
    return ca.Function("cursorial_template_reference", [terms, meas, tick], [out])


class CompiledReference:
    """The generated commands-to-reference step bound to a :class:`CompiledMeasure`'s buffers;
    :meth:`__call__` writes the per-tick inputs and evaluates; ``held``, ``forces``, ``template``,
    ``targets`` are fixed views."""

    def __init__(self, robot, measure: CompiledMeasure, groups, lag_damping, compiled: bool = True):
        nf, nl = len(robot.feet), len(groups)
        h = hashlib.sha256(_key(robot, nl).encode())
        h.update(repr((groups, [float(x) for x in lag_damping], float(robot.foot_radius_m))).encode())
        key = "ref-" + h.hexdigest()[:20]
        build = lambda: _build_reference(robot, nl, groups, lag_damping)  # noqa: E731
        fn = cached_function(key, "template", "cursorial_template_reference", build, compiled)
        self.tick = np.zeros(5 * nl + nf)
        self._out, views = flat_views([(nf,), (nf, 3), (nf, 3), (nf, 3)])
        self.held, self.forces, self.template, self.targets = views
        buf, self._eval = fn.buffer()
        buf.set_arg(0, memoryview(measure.terms.buffers[2]))
        buf.set_arg(1, memoryview(measure._out))
        buf.set_arg(2, memoryview(self.tick))
        buf.set_res(0, memoryview(self._out))
        self._buffer = buf
        self.measure = measure

    def __call__(self, tick: list[float]) -> None:
        self.tick[:] = tick
        self._eval()


class CompiledMeasure:
    """The generated measurement bound to one terms object's output vector: :meth:`__call__`
    evaluates it in place; the arrays of the module docstring are fixed views."""

    def __init__(self, robot, terms, hips_in_trunk: np.ndarray, group_mean: np.ndarray, compiled: bool = True):
        nf, nl = len(robot.feet), group_mean.shape[0]
        fn = cached_function(
            _key(robot, nl), "template", "cursorial_template_measure", lambda: _build(robot, nl), compiled
        )
        self.terms = terms
        self._consts = np.concatenate(
            [np.asarray(hips_in_trunk, float).reshape(-1), np.asarray(group_mean, float).reshape(-1)]
        )
        self._out, views = flat_views([(HEAD,), (nf, 3), (nf, 3), (nf, 3), (nf, 3), (nl, 4)])
        self.head, self.hip_p, self.hip_v, self.foot_rel_p, self.foot_rel_v, self.legs = views
        buf, self._eval = fn.buffer()
        buf.set_arg(0, memoryview(terms.buffers[2]))
        buf.set_arg(1, memoryview(self._consts))
        buf.set_res(0, memoryview(self._out))
        self._buffer = buf  # keeps the bindings alive

    def __call__(self) -> None:
        self._eval()
