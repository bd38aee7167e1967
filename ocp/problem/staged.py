"""The periodic gait OCP in stage order, for FATROP: :class:`StagedNLP` of a :class:`PeriodicGaitProblem`.

FATROP (an interior-point method whose Newton step is a Riccati recursion over the stages) needs the
NLP as ``x_0, u_0, x_1, u_1, ..., x_N`` with, per stage ``k``, first the gap-closing rows
``x_k+1 - F(x_k, u_k)`` (``x_k+1`` with an identity Jacobian) and then stage ``k``'s own rows, which
may depend on ``x_k`` and ``u_k`` only. The problem's transcription is rewritten into that form,
with the same feasible set and the same cost on it:

* state ``x_k = (q_k, v_k, c_k)``, control ``u_k = (a_k, u_k, f_k)``: only the components whose bounds
  differ (a swing foot's force, a planar root's lateral force, node 0's fixed coordinates are
  constants, so the stage sizes vary with the contact schedule); the accelerations ``a_k`` (scaled by
  ``g`` for the root, ``g / l0`` for the joints) are this form's own variables: the problem's ``w``
  has none (its nodes read ``(v_k+1 - v_k) / dt``, equal to ``a_k`` here);
* the integrator is the gap-closing map: ``v_k+1 = v_k + dt a_k``, ``q_k+1 = integrate(q_k, dt
  v_k+1)`` (semi-implicit Euler; trapezoidal ``dt (v_k + v_k+1) / 2``) with ``v_k+1`` written out, so
  a node's rows that read node ``k+1`` (a stance foot's fixed x, y, the chord power) read that map
  instead: equal wherever the gaps are closed;
* the periodic coupling of node N to node 0 is carried by constant states ``c_k = (q_0 without the
  quaternion's w, v_0)``: ``c_1 = (q_0, v_0)``, ``c_k+1 = c_k``, and node N's rows ``q_N - c
  (x shifted by the stride) = 0``, ``v_N - c = 0``; node 0's rows add the unit quaternion.

Inactive rows (both bounds infinite) are left out. :meth:`StagedNLP.to_w` and :meth:`from_w` map a
point between the stage order and the problem's ``w`` (scaled, as :meth:`PeriodicGaitProblem.unpack`
reads it). What it does not carry (yet): a free period, a fixed boundary (transitions), the
cyclic force-rate limit; :func:`unsupported` names what a problem has of those.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

#: the node rows the gap-closing map replaces
_INTEGRATOR_ROWS = ("integrator_v", "integrator_q")


def unsupported(problem) -> str | None:
    """Why ``problem`` cannot be solved in stage order (None: it can)."""
    if problem.boundary is not None:
        return "a fixed boundary (transition)"
    if problem.free_period:
        return "a free period"
    if problem.options.force_rise_s is not None:
        return "a force-rise limit (cyclic in the controls)"
    return None


class StagedNLP:
    """The stage-ordered NLP of ``problem`` (module docstring): ``nlp`` (``x``, ``p``, ``f``, ``g``),
    its bounds ``lbz/ubz/lbg/ubg``, the structure ``N, nx, nu, ng`` FATROP is told."""

    def __init__(self, problem) -> None:
        reason = unsupported(problem)
        if reason is not None:
            raise ValueError(f"no stage-ordered NLP for {reason}")
        self.problem = pb = problem
        n, nq, nv, nu, nf = pb.N, pb.nq, pb.nv, pb.nu, pb.nf
        keep = [i for i in range(nq) if not (pb.lateral_forces and i == pb.n_root_q - 1)]
        self.nc = nc = len(keep) + nv
        free = pb.lbw < pb.ubw
        # ---- the stage variables: indices into w of each stage's free components (c_k has none)
        blocks = pb.blocks

        def idx(name: str, k: int, width: int) -> np.ndarray:
            start = blocks[name].start + k * width
            return np.arange(start, start + width)

        z_of_w = []  # per stage: (w indices of the state part, of the control part without a_k)
        for k in range(n + 1):
            xs = np.concatenate([idx("q", k, nq), idx("v", k, nv)])
            us = np.concatenate([idx("u", k, nu), idx("f", k, 3 * nf)]) if k < n else np.arange(0)
            if k > 0 and not free[xs].all():
                raise ValueError(f"node {k} has fixed state components: not a stage-ordered NLP")
            z_of_w.append((xs[free[xs]], us[free[us]]))
        self.nx = [len(z_of_w[0][0])] + [nq + nv + nc] * n
        self.nu = [(nv if k < n else 0) + len(u) for k, (_, u) in enumerate(z_of_w)]
        self.N = n
        # z layout: x_0, u_0 (a_0, then u, f), x_1 (q, v, c), u_1, ..., x_N
        w_index = np.full(sum(self.nx) + sum(self.nu), -1)
        offsets, a_offsets, pos = [], [], 0
        for k, (xs, us) in enumerate(z_of_w):
            offsets.append(pos)
            w_index[pos : pos + len(xs)] = xs
            pos += len(xs) + (nc if k > 0 else 0)
            if k < n:
                a_offsets.append(pos)
                pos += nv
            w_index[pos : pos + len(us)] = us
            pos += len(us)
        self.nz = pos
        self.w_index = w_index  # -1: a constant state c_k or an acceleration a_k
        self._x_offsets = offsets
        self._a_offsets = a_offsets
        #: the accelerations' scale (SI per unit of z): g for the root, g / l0 for the joints
        self.a_scale = np.full(nv, pb.gravity)
        self.a_scale[pb.robot.state_map.n_root_v :] = pb.joint_acceleration_unit
        self._keep = keep
        # ---- symbols
        z = ca.MX.sym("z", self.nz)
        par = pb.p
        placed = np.flatnonzero(w_index >= 0)
        select = ca.DM(ca.Sparsity.triplet(pb.nw, self.nz, w_index[placed].tolist(), placed.tolist()), 1.0)
        fixed = np.where(free, 0.0, pb.lbw)
        wp = (ca.mtimes(select, z) + ca.DM(fixed)) * ca.DM(pb.scale)  # the problem's w, in SI

        def matrix(name: str) -> ca.MX:
            rows, cols = pb._shape(name)
            b = blocks[name]
            return ca.reshape(wp[b.start : b.start + b.size], cols, rows)

        Q, V, U, F = (matrix(x) for x in ("q", "v", "u", "f"))
        A = ca.horzcat(*[z[o : o + nv] for o in a_offsets]) * ca.DM(self.a_scale)
        C = ca.horzcat(*[z[offsets[k] + nq + nv : offsets[k] + nq + nv + nc] for k in range(1, n + 1)])
        R = ca.reshape(par[2:], -1, n)
        dt = par[0]
        # ---- one stage in SX: the gap-closing map and the node's rows and cost with node k+1 written out
        nfun = pb.node_function
        q, v, a = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
        u, f = ca.SX.sym("u", nu), ca.SX.sym("f", 3 * nf)
        ref, h = ca.SX.sym("ref", nfun.sparsity_in(6).shape[0]), ca.SX.sym("dt")
        v1 = v + h * a
        q1 = pb.dyn.expressions.integrate(q, h * (0.5 * (v + v1) if pb.trapezoidal else v1))
        g_node, cost = nfun(q, v, u, f, q1, v1, ref, h)
        layout = pb._node_layout
        rows = np.concatenate(
            [np.arange(off, off + size) for name, off, size in layout if name not in _INTEGRATOR_ROWS]
        )
        stage = ca.Function("stage", [q, v, a, u, f, ref, h], ca.cse([ca.vertcat(q1, v1), g_node[rows.tolist()], cost]))
        gaps, path, costs = stage.map(n)(Q[:, :n], V[:, :n], A, U, F, R, dt)
        # ---- rows per stage: gap (x_k+1), then the node's active rows
        lo = pb.lbg[: n * pb.ng_node].reshape(n, pb.ng_node)[:, rows]
        hi = pb.ubg[: n * pb.ng_node].reshape(n, pb.ng_node)[:, rows]
        g, lbg, ubg, ng = [], [], [], []
        c0 = ca.vertcat(Q[keep, 0], V[:, 0])
        for k in range(n):
            c_prev = c0 if k == 0 else C[:, k - 1]
            g += [ca.vertcat(Q[:, k + 1], V[:, k + 1]) - gaps[:, k], C[:, k] - c_prev]
            lbg.append(np.zeros(nq + nv + nc))
            ubg.append(np.zeros(nq + nv + nc))
            active = np.flatnonzero(np.isfinite(lo[k]) | np.isfinite(hi[k]))
            g.append(path[active.tolist(), k])
            lbg.append(lo[k, active])
            ubg.append(hi[k, active])
            count = len(active)
            if k == 0 and pb.lateral_forces:  # the unit quaternion (node 0)
                g.append(ca.sumsqr(Q[3:7, 0]) - 1.0)
                lbg.append(np.zeros(1))
                ubg.append(np.zeros(1))
                count += 1
            ng.append(count)
        # node N: periodic, x shifted by the stride
        cq, cv = C[: len(keep), n - 1], C[len(keep) :, n - 1]
        shift = ca.DM.zeros(len(keep))
        shift[0] = 1.0
        g += [Q[keep, n] - cq - shift * par[1], V[:, n] - cv]
        lbg.append(np.zeros(nc))
        ubg.append(np.zeros(nc))
        ng.append(nc)
        self.ng = ng
        self.z = z
        self.nlp = {"x": z, "p": par, "f": ca.sum2(costs), "g": ca.vertcat(*g)}
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.lbz = self.from_w(pb.lbw, constants=-np.inf)
        self.ubz = self.from_w(pb.ubw, constants=np.inf)

    def from_w(self, w: np.ndarray, constants: float | None = None) -> np.ndarray:
        """The stage-ordered point of the problem's scaled ``w`` (the constant states: node 0's values, or
        ``constants`` for bounds; the accelerations: the velocities' differences, or ``constants``)."""
        w = np.asarray(w, dtype=float).ravel()
        out = np.zeros(self.nz)
        placed = self.w_index >= 0
        out[placed] = w[self.w_index[placed]]
        pb = self.problem
        a = pb.unpack(w)["a"] / self.a_scale if constants is None else np.full((self.N, pb.nv), constants)
        for k, start in enumerate(self._a_offsets):
            out[start : start + pb.nv] = a[k]
        q0 = w[pb.blocks["q"].start : pb.blocks["q"].start + pb.nq]
        v0 = w[pb.blocks["v"].start : pb.blocks["v"].start + pb.nv]
        c0 = np.concatenate([q0[self._keep], v0]) if constants is None else np.full(self.nc, constants)
        for k in range(1, self.N + 1):
            start = self._x_offsets[k] + pb.nq + pb.nv
            out[start : start + self.nc] = c0
        return out

    def to_w(self, z: np.ndarray) -> np.ndarray:
        """The problem's scaled ``w`` of a stage-ordered point (fixed components at their bound)."""
        pb = self.problem
        w = np.where(pb.lbw < pb.ubw, 0.0, pb.lbw)
        placed = self.w_index >= 0
        w[self.w_index[placed]] = np.asarray(z, dtype=float).ravel()[placed]
        return w

    def fatrop_options(self) -> dict:
        """The structure (manual detection) for ``ca.nlpsol(..., "fatrop", nlp, opts)``."""
        return {"structure_detection": "manual", "N": self.N, "nx": self.nx, "nu": self.nu, "ng": self.ng}
