"""The whole-body QP's assembly as one generated, compiled CasADi function.

Every task and constraint gives its rows as ``symbolic(T, R)`` on SX stand-ins for the tick terms
(``T``) and the reference (``R``, :class:`wbc.symbolic.SymbolicTick`); the task base turns a
residual into its Hessian and gradient blocks. Here they are summed, scaled (x = D x_hat) and,
when the actuators are eliminated, reduced to the solver's variables, and the result
``(q, v, terms, reference) -> (H, g, A, b, C, l, u)`` is compiled once (cached on disk like
:mod:`wbc.compiled_terms`) and called through CasADi's buffer interface into fixed numpy arrays
that ProxSuite reads. Without a C compiler (or with ``WbcConfig(backend="casadi-vm")``) the same
function runs in CasADi's virtual machine. The tests check it entry by entry against a readable
numpy assembly of the same QP from Pinocchio terms (``tests/reference_wbc.py``).
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from wbc.compiled_terms import cached_function, flat_views, source_digest
from wbc.symbolic import SymbolicTick


def _fingerprint(qp) -> str:
    """Robot terms, the code that generates the function, the scales, the elimination and every
    task's and constraint's parameters."""
    import wbc.constraints.base
    import wbc.symbolic
    import wbc.tasks.base

    h = hashlib.sha256()
    h.update(qp.terms.fingerprint.encode())
    parts = [*qp.tasks, *qp.equalities, *qp.inequalities]
    classes = {c for p in parts for c in type(p).__mro__ if c is not object}
    h.update(source_digest(sys.modules[__name__], wbc.symbolic, wbc.tasks.base, wbc.constraints.base, *classes))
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
    """The SX function of the scaled problem: every task's objective blocks summed on its columns,
    every constraint's rows stacked, scaled by D (and reduced when the actuators are eliminated)."""
    import casadi as ca

    T, R, D = sym.T, sym.R, ca.DM(qp.D)
    n = qp.n
    H = ca.SX.zeros(n, n)
    g = ca.SX.zeros(n, 1)
    for task in qp.tasks:
        Hc, gc = task.objective(T, R)
        c = task.cols
        H[c, c] += Hc
        g[c] += gc
    H = H * ca.DM(np.outer(qp.D, qp.D))
    g = g * D

    def scaled(M):  # columns times D
        return M * ca.repmat(D.T, M.shape[0], 1)

    eqs = [c.checked(T, R) for c in qp.equalities]
    A = ca.vertcat(*[scaled(a) for a, _ in eqs])
    b = ca.vertcat(*[bb for _, bb in eqs])
    ins = [c.checked(T, R) for c in qp.inequalities]
    C = ca.vertcat(*[scaled(cc) for cc, _, _ in ins])
    lo = ca.vertcat(*[x for _, x, _ in ins])
    hi = ca.vertcat(*[x for _, _, x in ins])
    parts = [H, g, A, b, C, lo, hi]
    if qp.elimination is not None:
        parts = _eliminate(qp, T, parts)
    flat = ca.densify(ca.vertcat(*[ca.vec(ca.SX(p).T) for p in parts]))
    return ca.Function("cursorial_qp_assembly", sym.inputs, [flat], {"cse": True})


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
        compiled = qp.config.backend == "compiled"
        fn = cached_function(_fingerprint(qp), "qp", "cursorial_qp_assembly", lambda: _build(qp, self.sym), compiled)
        self.function = fn
        n, ne, ni = qp.n, qp.n_eq, qp.n_in
        el = qp.elimination
        nz, nze = (n, ne) if el is None else (el.nz, el.kept_equalities.size)
        shapes = [(nz, nz), (nz,), (nze, nz), (nze,), (ni, nz), (ni,), (ni,)]
        if el is not None:
            shapes += [(n, nz), (n,)]
        self._out, views = flat_views(shapes)
        if self._out.size != fn.nnz_out(0):
            raise RuntimeError(f"QP assembly function writes {fn.nnz_out(0)} values, expected {self._out.size}")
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
