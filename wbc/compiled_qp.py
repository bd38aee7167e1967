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

from wbc.compiled_terms import aligned_zeros, cached_function, flat_views, source_digest
from wbc.symbolic import SymbolicTick, structural_zeros


def _fingerprint(qp, zeros: dict[str, np.ndarray]) -> str:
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
    for name in sorted(zeros):
        h.update(name.encode() + np.packbits(zeros[name]).tobytes())
    el = qp.elimination
    if el is None:
        h.update(b"full")
    else:
        for arr in (el.free_forces, el.kept_equalities, el.actuation_pattern, el.actuation_constant):
            h.update(b"-" if arr is None else arr.tobytes())
        for rows, joints in el.legs or ():
            h.update(rows.tobytes() + b"/" + joints.tobytes())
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
        parts = _eliminate(qp, T, R, parts)
    flat = ca.densify(ca.vertcat(*[ca.vec(ca.SX(p).T) for p in parts]))
    return ca.Function("cursorial_qp_assembly", sym.inputs, [flat], {"cse": True})


def _eliminate(qp, T, R, parts):
    """The problem over the solver's variables z, x_hat = T z + t (scaled): z = [a, f_free] with
    u = B_j^{-1} (M_j a + h_j - J_j^T f) and, with the contacts eliminated, the legs' and the root's
    accelerations and the forces from the contact rows and the root's dynamics
    (:class:`wbc.qp.Elimination`). Returns the reduced (H, g, A, b, C, l, u) followed by the T
    and t of x = T z + t (SI units)."""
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
    stages = [(Tm, t)]
    if el.legs is not None:  # x_hat = T1 (T2 z2 + t2) + t1, z2 = T3 z + t3: two more stages
        stages = _eliminate_contacts(qp, R, A, b, Tm, t)
    H, A, C = ca.sparsify(H), ca.sparsify(A), ca.sparsify(C)
    keep = el.kept_equalities.tolist()
    # the problem over the first stage's variables, then each next stage's: the first maps are
    # sparse and the last one small, cheaper than the products with the full (dense) map
    Tm, t = stages[0]
    Ak = A[keep, :]
    Hz = _symmetric_product(Tm, ca.mtimes(H, Tm))
    gz = ca.mtimes(Tm.T, ca.mtimes(H, t) + g)
    Az, bz, Cz = ca.mtimes(Ak, Tm), b[keep] - ca.mtimes(Ak, t), ca.mtimes(C, Tm)
    Ct = ca.mtimes(C, t)
    lo, hi = lo - Ct, hi - Ct
    for Ts, ts in stages[1:]:
        gz = ca.mtimes(Ts.T, ca.mtimes(Hz, ts) + gz)
        Hz = _symmetric_product(Ts, ca.mtimes(Hz, Ts))
        bz = bz - ca.mtimes(Az, ts)
        Ct = ca.mtimes(Cz, ts)
        lo, hi = lo - Ct, hi - Ct
        Az, Cz = ca.mtimes(Az, Ts), ca.mtimes(Cz, Ts)
        Tm, t = ca.mtimes(Tm, Ts), ca.mtimes(Tm, ts) + t
    if el.legs is not None:
        # z = diag(s) z', s = diag(H_z)^(-1/2): a stance leg's forces move the root through its
        # dynamics (curvatures ~1e4 where a swing leg's accelerations have ~1), and ProxSuite's
        # absolute tolerance applies to the problem as given, not as it preconditions it
        s = 1.0 / ca.sqrt(ca.diag(Hz))
        Hz, gz = Hz * ca.mtimes(s, s.T), gz * s
        Az, Cz, Tm = (M * ca.repmat(s.T, M.shape[0], 1) for M in (Az, Cz, Tm))
        # inequality rows of unit length (an actuator's ~200 against a friction face's ~1, and zero
        # for a swing foot's): without it a warm-started solve now and then takes 50-4000 iterations
        Cz, lo, hi = _unit_rows(Cz, lo, hi)
    return [
        Hz,
        gz,
        Az,
        bz,
        Cz,
        lo,
        hi,
        Tm * ca.repmat(ca.DM(qp.D), 1, Tm.shape[1]),  # x = D x_hat in SI units: T and t give x itself
        t * ca.DM(qp.D),
    ]


def _unit_rows(C, lo, hi):
    """``l <= C z <= u`` with every non-zero row of C scaled to unit length (absent bounds, beyond
    +-INF / 10, stay as they are)."""
    import casadi as ca

    from wbc.constraints import INF

    norm = ca.sqrt(ca.sum2(C * C))
    norm = ca.if_else(norm > 0.0, norm, 1.0)
    lo = ca.if_else(lo > -0.1 * INF, lo / norm, lo)
    hi = ca.if_else(hi < 0.1 * INF, hi / norm, hi)
    return C / ca.repmat(norm, 1, C.shape[1]), lo, hi


def _symmetric_product(T, HT):
    """T^T (H T) for a symmetric H: the upper triangle's dot products, mirrored."""
    import casadi as ca

    nz = T.shape[1]
    out = ca.SX.zeros(nz, nz)
    for i in range(nz):
        for j in range(i, nz):
            out[i, j] = out[j, i] = ca.dot(T[:, i], HT[:, j])
    return out


def _eliminate_contacts(qp, R, A, b, T1, t1):
    """x_hat = T1 z1 + t1 over z1 = [a, f_free] to x_hat = T12 z2 + t12 over z2 = [root, other
    joints, y] and z2 = T3 z + t3 over z = [other joints, y], returned as [(T12, t12), (T3, t3)]: the
    contact rows of each foot (rows nv + 3 i + k of the scaled equalities A x_hat = b) fix its
    leg's joint accelerations in stance, its forces in swing; y_i is the other of the two. Then the
    root's dynamics (rows 0..n_root_v) fix the root's accelerations."""
    import casadi as ca

    el, L = qp.elimination, qp.layout
    nrv, nz1 = el.n_root_v, T1.shape[1]
    force_col = {int(r): L.nv + k for k, r in enumerate(el.free_forces)}  # stacked force row -> z1 column
    leg_joints = {int(j) for _, joints in el.legs for j in joints}
    kept = [j for j in range(L.nv) if j not in leg_joints]  # the root, then joints of no leg
    nz2 = len(kept) + sum(rows.size for rows, _ in el.legs)
    cs = slice(L.nv, L.nv + 3 * L.nf)
    E = ca.mtimes(A[cs, :], T1)  # the contact rows over z1
    e = b[cs] - ca.mtimes(A[cs, :], t1)
    T2 = ca.SX.zeros(nz1, nz2)
    t2 = ca.SX.zeros(nz1, 1)
    for k, j in enumerate(kept):
        T2[j, k] = 1.0
    col = len(kept)
    for i, (rows, joints) in enumerate(el.legs):
        r, lj, fc = rows.tolist(), joints.tolist(), [force_col[int(x)] for x in rows]
        # stance: J_leg a_leg = rhs - J_kept a_kept (no other leg's joint moves this foot); swing:
        # m g f_hat = 0. Only one of the two blocks is non-zero, so their sum is the pivot block
        G = E[r, lj] + E[r, fc]
        d = ca.solve(G, ca.horzcat(-E[r, kept], e[r]))  # the pivot variables, affine in z_kept
        c, y = R.contact[i], ca.DM.eye(len(r))
        T2[lj, : len(kept)] = c * d[:, : len(kept)]
        T2[fc, : len(kept)] = (1.0 - c) * d[:, : len(kept)]
        T2[lj, col : col + len(r)] = (1.0 - c) * y
        T2[fc, col : col + len(r)] = c * y
        t2[lj] = c * d[:, -1]
        t2[fc] = (1.0 - c) * d[:, -1]
        col += len(r)
    T12, t12 = ca.mtimes(T1, T2), ca.mtimes(T1, t2) + t1
    # the root's dynamics over z2 = [a_root, rest]: a_root = -A_root^{-1} (A_rest z_rest - b)
    Ar = ca.mtimes(A[:nrv, :], T12)
    br = b[:nrv] - ca.mtimes(A[:nrv, :], t12)
    sol = ca.solve(Ar[:, :nrv], ca.horzcat(-Ar[:, nrv:], br))
    T3 = ca.vertcat(sol[:, :-1], ca.DM.eye(nz2 - nrv))
    t3 = ca.vertcat(sol[:, -1], ca.DM.zeros(nz2 - nrv, 1))
    return [(T12, t12), (T3, t3)]


class CompiledAssembly:
    """Fills the scaled problem of ``qp`` with one compiled call per tick.

    ``problem``: the (H, g, A, b, C, l, u) views ProxSuite reads, shapes as in ``WholeBodyQP``."""

    def __init__(self, qp) -> None:
        self.qp = qp
        #: entries of the tick terms that are structurally zero: the generated code skips them
        self.zeros = structural_zeros(qp.terms)
        self.sym = SymbolicTick(qp.robot, self.zeros)
        compiled = qp.config.backend == "compiled"
        fn = cached_function(
            _fingerprint(qp, self.zeros), "qp", "cursorial_qp_assembly", lambda: _build(qp, self.sym), compiled
        )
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
        #: x = T z + t (SI units) when variables are eliminated (None otherwise: x = D z)
        self.T, self.t = (views[7], views[8]) if el is not None else (None, None)
        self._ref = np.zeros(self.sym.n_ref)
        self._x = aligned_zeros(qp.n)
        buf, self._eval = fn.buffer()
        q_buf, v_buf, t_buf = qp.terms.buffers
        for i, arr in enumerate((q_buf, v_buf, t_buf, self._ref)):
            buf.set_arg(i, memoryview(arr))
        buf.set_res(0, memoryview(self._out))
        self._buffer = buf  # keeps the bindings alive

    def expand(self, z: np.ndarray) -> np.ndarray:
        """The variables x = [a, f, u] (SI units, a new array) from the solver's z. Computed in a
        buffer at a fixed alignment (:func:`wbc.compiled_terms.aligned_zeros`: a vectorised product's
        rounding depends on where its output sits, and a fresh array's place depends on every other
        allocation of the tick), then copied."""
        x = self._x
        if self.T is None:
            np.multiply(z, self.qp.D, out=x)
        else:
            np.matmul(self.T, z, out=x)
            np.add(x, self.t, out=x)
        return x.copy()

    def assemble(self, ref) -> None:
        self.sym.pack(ref, self._ref)
        self._eval()
