"""The whole-body QP's assembly as one generated, compiled CasADi function.

:meth:`wbc.qp.WholeBodyQP.assemble` is the readable reference: every task and constraint fills its
numpy buffers and the QP sums them, about a hundred small numpy operations per tick. Here the
same tasks and constraints give their ``symbolic(T, R)`` forms on SX stand-ins for the tick terms
(``T``) and the reference (``R``); the QP composes them exactly as ``assemble`` does, including the
variable scaling, and the result ``(q, v, terms, reference) -> (H, g, A, b, C, l, u)`` is
compiled once (cached on disk like :mod:`wbc.compiled_terms`) and called through CasADi's buffer
interface into fixed numpy arrays that ProxSuite reads. Tests check it against ``assemble``.

Used when the tick terms are the compiled ones and every task and constraint has ``symbolic``.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from wbc.compiled_terms import cached_function, flat_views, source_digest, term_layout


class _Namespace:
    pass


#: per-foot (or per-hip) vectors, read as one stacked column (3 per foot)
_STACKED = frozenset({"dJv_feet", "p_feet", "v_feet", "p_hips"})


def _rows(seg, shape):
    """SX column ``seg`` holding a row-major array of ``shape`` as an SX matrix (3-D: stacked rows)."""
    import casadi as ca

    if len(shape) == 1:
        return seg
    if len(shape) == 2:
        return ca.reshape(seg, shape[1], shape[0]).T
    return ca.reshape(seg, shape[2], shape[0] * shape[1]).T


class SymbolicTick:
    """SX stand-ins ``T`` (terms) and ``R`` (reference) with the attributes the ``symbolic`` methods read.

    Terms: arrays of :class:`~wbc.context.TickTerms` as matrices (``J_feet`` stacked to 3 nf x nv,
    per-foot vectors stacked to 3 nf), plus ``q``, ``v``, ``nv``. Reference: ``contact`` (0/1 per
    foot), ``forces``, feet targets stacked to 3 nf, trunk targets, joint targets with zeros for the
    absent feed-forwards (ones for an absent joint weight scale), ``posture_on`` and
    ``trunk_weight_scale``."""

    def __init__(self, robot) -> None:
        import casadi as ca

        nf = len(robot.feet)
        nj = robot.nv - robot.state_map.n_root_v
        self.q = ca.SX.sym("q", robot.nq)
        self.v = ca.SX.sym("v", robot.nv)
        layout = term_layout(robot)
        self.n_terms = sum(int(np.prod(s)) for _, s in layout)
        self.terms = ca.SX.sym("terms", self.n_terms)
        T = self.T = _Namespace()
        r = 0
        for name, shape in layout:
            k = int(np.prod(shape))
            seg = self.terms[r : r + k]
            setattr(T, name, seg if name in _STACKED else _rows(seg, shape))
            r += k
        T.B = T.stroke_jacobian.T
        T.q, T.v, T.nv = self.q, self.v, robot.nv
        #: reference vector layout: (name, size); :meth:`pack` fills it from a WbcReference
        self.ref_layout = [
            ("contact", nf),
            ("forces", 3 * nf),
            ("trunk_position", 3),
            ("trunk_rotation", 9),
            ("trunk_velocity", 6),
            ("trunk_acceleration", 6),
            ("feet_position", 3 * nf),
            ("feet_velocity", 3 * nf),
            ("feet_acceleration", 3 * nf),
            ("joint_positions", nj),
            ("joint_velocities", nj),
            ("joint_accelerations", nj),
            ("joint_weight_scale", nj),
            ("posture_on", 1),
            ("trunk_weight_scale", 1),
        ]
        self.n_ref = sum(k for _, k in self.ref_layout)
        self.ref = ca.SX.sym("ref", self.n_ref)
        R = self.R = _Namespace()
        self._slices = {}
        r = 0
        for name, k in self.ref_layout:
            setattr(R, name, self.ref[r : r + k])
            self._slices[name] = slice(r, r + k)
            r += k
        R.trunk_rotation = _rows(R.trunk_rotation, (3, 3))
        R.posture_on, R.trunk_weight_scale = R.posture_on[0], R.trunk_weight_scale[0]

    def pack(self, ref, out: np.ndarray) -> None:
        """Write ``ref`` (a :class:`~wbc.reference.WbcReference`) into the reference vector ``out``."""
        s = self._slices
        out[s["contact"]] = ref.contact
        out[s["forces"]] = ref.forces_n.reshape(-1)
        out[s["trunk_position"]] = ref.trunk_position_m
        out[s["trunk_rotation"]] = ref.trunk_rotation.reshape(-1)
        out[s["trunk_velocity"]] = ref.trunk_velocity
        out[s["trunk_acceleration"]] = ref.trunk_acceleration
        out[s["feet_position"]] = ref.feet_position_m.reshape(-1)
        out[s["feet_velocity"]] = ref.feet_velocity.reshape(-1)
        out[s["feet_acceleration"]] = ref.feet_acceleration.reshape(-1)
        on = ref.joint_positions is not None
        out[s["joint_positions"]] = ref.joint_positions if on else 0.0
        out[s["joint_velocities"]] = ref.joint_velocities if ref.joint_velocities is not None else 0.0
        out[s["joint_accelerations"]] = ref.joint_accelerations if ref.joint_accelerations is not None else 0.0
        out[s["joint_weight_scale"]] = ref.joint_weight_scale if ref.joint_weight_scale is not None else 1.0
        out[s["posture_on"]] = 1.0 if on else 0.0
        out[s["trunk_weight_scale"]] = ref.trunk_weight_scale


def supported(qp) -> bool:
    """Whether ``qp`` (a :class:`~wbc.qp.WholeBodyQP`) can use the compiled assembly."""
    parts = [*qp.tasks, *qp.equalities, *qp.inequalities]
    return hasattr(qp.terms, "buffers") and all(hasattr(p, "symbolic") for p in parts)


def _fingerprint(qp) -> str:
    """Robot terms plus every task's and constraint's parameters (their buffers as built)."""
    h = hashlib.sha256()
    h.update(qp.terms.fingerprint.encode())
    parts = [*qp.tasks, *qp.equalities, *qp.inequalities]
    h.update(source_digest(sys.modules[__name__], *{type(p) for p in parts}))
    h.update(qp.D.tobytes())
    el = qp.elimination
    if el is None:
        h.update(b"full")
    else:
        for arr in (el.free_forces, el.kept_equalities, el.actuation_pattern, el.actuation_constant):
            h.update(b"-" if arr is None else arr.tobytes())
    for part in [*qp.tasks, "|", *qp.equalities, "|", *qp.inequalities]:
        if isinstance(part, str):
            h.update(part.encode())
            continue
        h.update(type(part).__name__.encode())
        for key, val in sorted(vars(part).items()):
            h.update(key.encode())
            h.update(val.tobytes() if isinstance(val, np.ndarray) else repr(val).encode())
    return h.hexdigest()[:24]


def _build(qp, sym: SymbolicTick):
    """The SX function of the scaled problem, composed exactly as ``WholeBodyQP.assemble`` does."""
    import casadi as ca

    T, R, D = sym.T, sym.R, ca.DM(qp.D)
    n = qp.n
    H = ca.SX.zeros(n, n)
    g = ca.SX.zeros(n, 1)
    for task in qp.tasks:
        A, b, w = task.symbolic(T, R)
        c = task.cols
        w2 = w * w
        if task.diagonal:
            H[c, c] += ca.diag(w2)
            g[c] -= w2 * b
        else:
            WA = A * ca.repmat(w2, 1, A.shape[1])
            H[c, c] += ca.mtimes(A.T, WA)
            g[c] -= ca.mtimes(WA.T, b)
    H = H * ca.DM(qp._DD)
    g = g * D

    def scaled(M):  # columns times D
        return M * ca.repmat(D.T, M.shape[0], 1)

    eqs = [c.symbolic(T, R) for c in qp.equalities]
    A = ca.vertcat(*[scaled(ca.SX(a)) for a, _ in eqs])
    b = ca.vertcat(*[ca.SX(bb) for _, bb in eqs])
    ins = [c.symbolic(T, R) for c in qp.inequalities]
    C = ca.vertcat(*[scaled(ca.SX(cc)) for cc, _, _ in ins])
    lo = ca.vertcat(*[ca.SX(x) for _, x, _ in ins])
    hi = ca.vertcat(*[ca.SX(x) for _, _, x in ins])
    parts = [H, g, A, b, C, lo, hi]
    if qp.elimination is not None:
        parts = _eliminate(qp, T, parts)
    flat = ca.densify(ca.vertcat(*[ca.vec(ca.SX(p).T) for p in parts]))
    return ca.Function("cursorial_qp_assembly", [sym.q, sym.v, sym.terms, sym.ref], [flat], {"cse": True})


def _eliminate(qp, T, parts):
    """The problem over z = [a, f_free] with u = B_j^{-1} (M_j a + h_j - J_j^T f): x_hat = T z + t
    (scaled). Returns the reduced (H, g, A, b, C, l, u) followed by T and t."""
    import casadi as ca

    H, g, A, b, C, lo, hi = parts
    el = qp.elimination
    L, nrv = qp.layout, el.n_root_v
    free = el.free_forces
    nz = L.nv + free.size
    f_scale, u_scale = float(qp.D[L.f][0]), float(qp.D[L.u][0])
    Jt = T.J_feet[free.tolist(), nrv:].T  # (nj, n_free)
    rhs = ca.horzcat(T.M[nrv:, :], -f_scale * Jt, T.h[nrv:])
    # B_j with its structural zeros (one leg's actuators move one leg's joints) or, for motors, its
    # constant value: the generated solve is then per leg instead of a dense nj x nj one
    if el.actuation_constant is not None:
        Bj = ca.DM(el.actuation_constant)
    else:
        Bj = T.B[nrv:, :] * ca.DM(el.actuation_pattern)
    X = ca.solve(Bj, rhs) / u_scale
    Tm = ca.SX.zeros(L.n, nz)
    Tm[: L.nv, : L.nv] = ca.DM.eye(L.nv)
    for k, i in enumerate(free):
        Tm[L.nv + int(i), L.nv + k] = 1.0
    Tm[L.u, :] = X[:, :nz]
    t = ca.SX.zeros(L.n, 1)
    t[L.u] = X[:, nz]
    keep = el.kept_equalities.tolist()
    Ak = A[keep, :]
    Ct = ca.mtimes(C, t)
    return [
        ca.mtimes(Tm.T, ca.mtimes(H, Tm)),
        ca.mtimes(Tm.T, ca.mtimes(H, t) + g),
        ca.mtimes(Ak, Tm),
        b[keep] - ca.mtimes(Ak, t),
        ca.mtimes(C, Tm),
        lo - Ct,
        hi - Ct,
        Tm,
        t,
    ]


class CompiledAssembly:
    """Fills the scaled problem of ``qp`` with one compiled call per tick.

    ``problem``: the (H, g, A, b, C, l, u) views ProxSuite reads, shapes as in ``WholeBodyQP``."""

    def __init__(self, qp) -> None:
        self.qp = qp
        self.sym = SymbolicTick(qp.robot)
        fn = cached_function(_fingerprint(qp), "qp", "cursorial_qp_assembly", lambda: _build(qp, self.sym))
        self.function = fn
        n, ne, ni = qp.n, qp.n_eq, qp.n_in
        el = qp.elimination
        nz, nze = (n, ne) if el is None else (el.nz, el.kept_equalities.size)
        shapes = [(nz, nz), (nz,), (nze, nz), (nze,), (ni, nz), (ni,), (ni,)]
        if el is not None:
            shapes += [(n, nz), (n,)]
        self._out, views = flat_views(shapes)
        self.problem = tuple(views[:7])
        #: x_hat = T z + t when the actuator commands are eliminated (None otherwise)
        self.T, self.t = (views[7], views[8]) if el is not None else (None, None)
        self._ref = np.zeros(self.sym.n_ref)
        buf, self._eval = fn.buffer()
        q_buf, v_buf, t_buf = qp.terms.buffers
        for i, arr in enumerate((q_buf, v_buf, t_buf, self._ref)):
            buf.set_arg(i, memoryview(arr))
        buf.set_res(0, memoryview(self._out))
        self._buffer = buf  # keeps the bindings alive

    def expand(self, z: np.ndarray) -> np.ndarray:
        """The full scaled variables x_hat from the solver's z."""
        return z if self.T is None else self.T @ z + self.t

    def assemble(self, ref) -> None:
        self.sym.pack(ref, self._ref)
        self._eval()
