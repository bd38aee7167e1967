"""The tests' reference for the whole-body QP: the same QP as :class:`wbc.qp.WholeBodyQP`, written
out readably in numpy from the Pinocchio terms of ``reference_terms.py``.

The controller generates its problem from each task's and constraint's ``symbolic()`` form
(:mod:`wbc.compiled_qp`). Here every task and constraint of the library has a numpy twin that fills
its rows from the terms and the reference, the QP sums and scales them and, when the controller
eliminates the actuators, eliminates them the same way: :class:`ReferenceQP` builds THE SAME
problem (same variables, rows, scaling and handling of an absent posture), so the tests can compare
the two entry by entry and solve both. The parameters (gains, weights, bounds) are read from the
controller's own parts, so the two differ only in how they compute.

``python tests/reference_wbc.py [--full]`` prints, as JSON, what a tick costs here against the
generated code (what ``cursorial bench wbc`` reported as ``compiled_vs_reference_us``).
"""

from __future__ import annotations

import math

import numpy as np
from reference_terms import TickTerms

from wbc.constraints import INF, ActuatorForces, ContactState, Dynamics, FrictionPyramid, StrokeLimits
from wbc.tasks import ContactForceTask, PostureTask, RegularisationTask, StanceFootTask, SwingFootTask, TrunkTask


def rotation_error(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """World-frame rotation vector of R R_ref^T (log map), zero when R == R_ref."""
    E = (R @ R_ref.T).tolist()
    cos = min(1.0, max(-1.0, 0.5 * (E[0][0] + E[1][1] + E[2][2] - 1.0)))
    angle = math.acos(cos)
    scale = 0.5 if angle < 1e-9 else 0.5 * angle / math.sin(angle)
    return np.array([E[2][1] - E[1][2], E[0][2] - E[2][0], E[1][0] - E[0][1]]) * scale


# -- tasks: each fills A (rows over the task's columns; empty for a diagonal task), b and w --


class _Task:
    diagonal = False

    def __init__(self, task) -> None:
        self.task = task
        self.cols = task.cols
        width = task.cols.stop - task.cols.start
        self.A = np.zeros((0 if self.diagonal else task.rows, width))
        self.b = np.zeros(task.rows)
        self.w = np.ones(task.rows)


class _Trunk(_Task):
    def update(self, terms, ref) -> None:
        t = self.task
        e = np.empty(6)
        e[:3] = ref.trunk_position_m - terms.trunk_position
        e[3:] = -rotation_error(terms.trunk_rotation, ref.trunk_rotation)
        de = ref.trunk_velocity - terms.trunk_velocity
        # rows along the heading frame's axes: Rz(psi)^T on the linear and the angular half
        c, s = math.cos(ref.trunk_heading_rad), math.sin(ref.trunk_heading_rad)
        H = np.kron(np.eye(2), np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]))
        self.w[:] = t.w0 * ref.trunk_weight_scale
        self.A[:] = H @ terms.J_trunk
        self.b[:] = H @ (ref.trunk_acceleration - terms.dJv_trunk) + t.kp * (H @ e) + t.kd * (H @ de)


class _SwingFoot(_Task):
    def update(self, terms, ref) -> None:
        t = self.task
        self.w[:] = np.repeat(np.where(ref.contact, 0.0, t.weight), 3)
        self.A[:] = terms.J_feet.reshape(-1, terms.nv)
        self.b[:] = (
            ref.feet_acceleration
            + t.kp * (ref.feet_position_m - terms.p_feet)
            + t.kd * (ref.feet_velocity - terms.v_feet)
            - terms.dJv_feet
        ).reshape(-1)


class _ContactForce(_Task):
    diagonal = True

    def update(self, terms, ref) -> None:
        self.w[:] = self.task.weight
        self.b[:] = ref.forces_n.reshape(-1)


class _Posture(_Task):
    diagonal = True

    def update(self, terms, ref) -> None:
        t = self.task
        if ref.joint_positions is None:  # no posture target: the task is off
            self.w[:] = 0.0
            self.b[:] = 0.0
            return
        self.w[:] = t.weight
        if t.stance_weight != t.weight and ref.contact.any():
            self.w[t.foot_joints[ref.contact].any(axis=0)] = t.stance_weight
        if ref.joint_weight_scale is not None:
            self.w *= ref.joint_weight_scale
        nq_root = terms.model.nq - (terms.nv - t.n_root_v)
        qj = terms.q[nq_root:]
        vj = terms.v[t.n_root_v :]
        self.b[:] = t.kp * (ref.joint_positions - qj) - t.kd * vj
        if ref.joint_velocities is not None:
            self.b += t.kd * ref.joint_velocities
        if ref.joint_accelerations is not None:
            self.b += ref.joint_accelerations


class _Regularisation(_Task):
    diagonal = True

    def update(self, terms, ref) -> None:
        self.w[:] = self.task.weights
        self.b[:] = 0.0


class _StanceFoot(_Task):
    def update(self, terms, ref) -> None:
        t = self.task
        self.w[:] = np.repeat(np.where(ref.contact, t.weight, 0.0), 3)
        self.A[:] = terms.J_feet.reshape(-1, terms.nv)
        self.b[:] = (-terms.dJv_feet - t.kd * terms.v_feet).reshape(-1)


# -- constraints: an equality fills A x = b, an inequality l <= C x <= u (full width of x) --


class _Equality:
    def __init__(self, part) -> None:
        self.part = part
        L = part.layout
        self.A = np.zeros((part.rows, L.n))
        self.b = np.zeros(part.rows)


class _Inequality:
    def __init__(self, part) -> None:
        self.part = part
        L = part.layout
        self.C = np.zeros((part.rows, L.n))
        self.l = np.full(part.rows, -INF)
        self.u = np.full(part.rows, INF)


class _Dynamics(_Equality):
    def update(self, terms, ref) -> None:
        L = self.part.layout
        self.A[:, L.a] = terms.M
        for i in range(L.nf):
            self.A[:, L.foot(i)] = -terms.J_feet[i].T
        self.A[:, L.u] = -terms.B
        self.b[:] = -terms.h


class _ContactState(_Equality):
    """Stance rows J a = -Jdot v - kd v_foot, swing (and fixed-direction) rows f = 0; with a rank
    deficient stance Jacobian the right-hand side is projected on J's range (damped least squares)."""

    def update(self, terms, ref) -> None:
        part, L = self.part, self.part.layout
        A, b = self.A, self.b
        A[:] = 0.0
        b[:] = 0.0
        rows = []
        for i in range(L.nf):
            for k in range(3):
                r = 3 * i + k
                if ref.contact[i] and not part.fixed[i, k]:
                    rows.append(r)
                else:
                    A[r, L.nv + r] = 1.0
        if not rows:
            return
        J = terms.J_feet.reshape(-1, L.nv)[rows]
        rhs = (-terms.dJv_feet - part.kd * terms.v_feet).reshape(-1)[rows]
        if part.rank_deficient:
            G = J @ J.T
            G[np.diag_indices_from(G)] += 1e-9 * (1.0 + np.trace(G))
            rhs = J @ (J.T @ np.linalg.solve(G, rhs))
        A[rows, L.a] = J
        b[rows] = rhs


class _FrictionPyramid(_Inequality):
    def __init__(self, part) -> None:
        super().__init__(part)
        L, mu = part.layout, part.mu
        for i in range(L.nf):
            fx, fy, fz = (L.nv + 3 * i + k for k in range(3))
            r = 5 * i
            self.C[r, [fx, fz]] = [1.0, -mu]
            self.C[r + 1, [fx, fz]] = [-1.0, -mu]
            self.C[r + 2, [fy, fz]] = [1.0, -mu]
            self.C[r + 3, [fy, fz]] = [-1.0, -mu]
            self.C[r + 4, fz] = 1.0
            self.u[r : r + 4] = 0.0

    def update(self, terms, ref) -> None:
        part = self.part
        for i in range(part.layout.nf):
            r = 5 * i + 4
            self.l[r] = part.f_min if ref.contact[i] else 0.0
            self.u[r] = part.f_max if (ref.contact[i] or not part.zero_in_swing) else 0.0


class _ActuatorForces(_Inequality):
    def __init__(self, part) -> None:
        super().__init__(part)
        self.C[:, part.layout.u] = np.eye(part.layout.nu)

    def update(self, terms, ref) -> None:
        self.l[:] = terms.force_lo
        self.u[:] = terms.force_hi


class _StrokeLimits(_Inequality):
    def update(self, terms, ref) -> None:
        part = self.part
        T = part.T
        self.C[:, part.layout.a] = terms.B.T  # ds/dq
        pred = terms.strokes + terms.actuator_rates * T
        k = 2.0 / T**2
        lo = np.minimum(k * (part.s_min - pred), part.a_cap)
        hi = np.maximum(k * (part.s_max - pred), -part.a_cap)
        self.l[:] = lo - terms.stroke_drift
        self.u[:] = hi - terms.stroke_drift


#: the numpy twin of each task and constraint of the library
TWINS = {
    TrunkTask: _Trunk,
    SwingFootTask: _SwingFoot,
    ContactForceTask: _ContactForce,
    PostureTask: _Posture,
    RegularisationTask: _Regularisation,
    StanceFootTask: _StanceFoot,
    Dynamics: _Dynamics,
    ContactState: _ContactState,
    FrictionPyramid: _FrictionPyramid,
    ActuatorForces: _ActuatorForces,
    StrokeLimits: _StrokeLimits,
}


def twin(part):
    """The numpy twin of the controller's task or constraint ``part``."""
    if type(part) not in TWINS:
        raise KeyError(
            f"no numpy reference for {type(part).__name__}; the reference covers {sorted(c.__name__ for c in TWINS)}"
        )
    return TWINS[type(part)](part)


class ReferenceQP:
    """The problem of ``qp`` (a :class:`~wbc.qp.WholeBodyQP`) assembled in numpy from Pinocchio terms.

    ``full``: the scaled problem over x_hat = [a, f, u] / D. ``problem``: what the solver sees, the
    full one, or with the actuators eliminated (``qp.elimination``) the one over z = [a, f_free]
    with x_hat = T z + t, u from the joint rows of the dynamics, and with the contacts eliminated
    too (``qp.elimination.legs``) the one over z = [joints of no leg, y] without equalities."""

    def __init__(self, qp, terms: TickTerms | None = None) -> None:
        self.qp = qp
        self.terms = terms if terms is not None else TickTerms(qp.robot)
        self.tasks = [twin(t) for t in qp.tasks]
        self.equalities = [twin(c) for c in qp.equalities]
        self.inequalities = [twin(c) for c in qp.inequalities]
        n = qp.n
        self.H, self.g = np.zeros((n, n)), np.zeros(n)
        self.A, self.b = np.zeros((qp.n_eq, n)), np.zeros(qp.n_eq)
        self.C, self.l, self.u = np.zeros((qp.n_in, n)), np.zeros(qp.n_in), np.zeros(qp.n_in)
        self.T = self.t = None
        self.problem = self.full = (self.H, self.g, self.A, self.b, self.C, self.l, self.u)

    def update(self, q: np.ndarray, v: np.ndarray, ref) -> None:
        self.terms.update(q, v)
        self.assemble(ref)

    def assemble(self, ref) -> None:
        terms, D = self.terms, self.qp.D
        H, g = self.H, self.g
        H[:] = 0.0
        g[:] = 0.0
        diag = np.zeros(self.qp.n)
        for task in self.tasks:
            task.update(terms, ref)
            c = task.cols
            w2 = task.w * task.w
            if task.diagonal:
                diag[c] += w2
                g[c] -= w2 * task.b
            else:
                WA = task.A * w2[:, None]
                H[c, c] += task.A.T @ WA
                g[c] -= WA.T @ task.b
        H[np.diag_indices(self.qp.n)] += diag
        H *= np.outer(D, D)
        g *= D
        r = 0
        for c in self.equalities:
            c.update(terms, ref)
            k = c.A.shape[0]
            self.A[r : r + k] = c.A * D
            self.b[r : r + k] = c.b
            r += k
        r = 0
        for c in self.inequalities:
            c.update(terms, ref)
            k = c.C.shape[0]
            self.C[r : r + k] = c.C * D
            self.l[r : r + k] = c.l
            self.u[r : r + k] = c.u
            r += k
        if self.qp.elimination is not None:
            self._eliminate(ref)

    def _eliminate(self, ref) -> None:
        """u = B_j^{-1} (M_j a + h_j - J_j^T f) from the joint rows of the dynamics, forces only along
        the directions a foot can move in: x_hat = T z + t, z = [a, f_free] (scaled)."""
        qp, terms = self.qp, self.terms
        el, L = qp.elimination, qp.layout
        nrv, free = el.n_root_v, el.free_forces
        nz = L.nv + free.size  # z1 = [a, f_free]
        Jt = terms.J_feet.reshape(-1, L.nv)[free, nrv:].T
        rhs = np.hstack([terms.M[nrv:], -qp.f_scale * Jt, terms.h[nrv:, None]])
        X = np.linalg.solve(terms.B[nrv:], rhs) / qp.u_scale
        T = np.zeros((L.n, nz))
        T[: L.nv, : L.nv] = np.eye(L.nv)
        T[L.nv + free, L.nv + np.arange(free.size)] = 1.0
        T[L.u] = X[:, :nz]
        t = np.zeros(L.n)
        t[L.u] = X[:, nz]
        H, g, A, b, C, lo, hi = self.full
        if el.legs is not None:
            T, t = self._eliminate_contacts(ref, T, t)
        keep = el.kept_equalities
        Ct = C @ t
        if el.legs is not None:  # z = diag(s) z' with s = diag(T^T H T)^(-1/2): unit curvatures
            T = T / np.sqrt(np.diag(T.T @ H @ T))
        self.T, self.t = T, t
        Cz, lz, uz = C @ T, lo - Ct, hi - Ct
        if el.legs is not None:  # inequality rows of unit length, absent bounds left as they are
            norm = np.linalg.norm(Cz, axis=1)
            norm[norm == 0.0] = 1.0
            Cz = Cz / norm[:, None]
            lz = np.where(lz > -0.1 * INF, lz / norm, lz)
            uz = np.where(uz < 0.1 * INF, uz / norm, uz)
        self.problem = (
            T.T @ H @ T,
            T.T @ (H @ t + g),
            A[keep] @ T,
            b[keep] - A[keep] @ t,
            Cz,
            lz,
            uz,
        )

    def _eliminate_contacts(self, ref, T1: np.ndarray, t1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """From z1 = [a, f_free] to z = [joints of no leg, y]: per foot, its contact rows give its
        leg's joint accelerations in stance (a_leg = J_leg^{-1} (rhs - J_rest a_rest)) and its
        forces in swing (f = 0); y_i is the other of the two. Then the root's dynamics give the
        root's accelerations. Returns (T, t) of x_hat = T z + t."""
        qp = self.qp
        el, L = qp.elimination, qp.layout
        nrv = el.n_root_v
        _, _, A, b, *_ = self.full
        force_col = {int(r): L.nv + k for k, r in enumerate(el.free_forces)}
        leg_joints = {int(j) for _, joints in el.legs for j in joints}
        kept = [j for j in range(L.nv) if j not in leg_joints]
        nz2 = len(kept) + sum(rows.size for rows, _ in el.legs)
        cs = slice(L.nv, L.nv + 3 * L.nf)
        E, e = A[cs] @ T1, b[cs] - A[cs] @ t1
        T2, t2 = np.zeros((T1.shape[1], nz2)), np.zeros(T1.shape[1])
        T2[kept, np.arange(len(kept))] = 1.0
        col = len(kept)
        for i, (rows, joints) in enumerate(el.legs):
            fc = [force_col[int(r)] for r in rows]
            k = rows.size
            y = slice(col, col + k)
            if ref.contact[i]:  # J_leg a_leg = rhs - J_kept a_kept; y: the forces
                d = np.linalg.solve(E[np.ix_(rows, joints)], np.column_stack([-E[np.ix_(rows, kept)], e[rows]]))
                T2[joints, : len(kept)] = d[:, :-1]
                t2[joints] = d[:, -1]
                T2[fc, y] = np.eye(k)
            else:  # m g f_hat = 0; y: the leg's joint accelerations
                T2[joints, y] = np.eye(k)
            col += k
        T12, t12 = T1 @ T2, T1 @ t2 + t1
        Ar, br = A[:nrv] @ T12, b[:nrv] - A[:nrv] @ t12
        root = np.linalg.solve(Ar[:, :nrv], np.column_stack([-Ar[:, nrv:], br]))
        T3 = np.vstack([root[:, :-1], np.eye(nz2 - nrv)])
        t3 = np.concatenate([root[:, -1], np.zeros(nz2 - nrv)])
        return T12 @ T3, T12 @ t3 + t12

    def solve(self) -> tuple[bool, np.ndarray]:
        """ProxSuite on :attr:`problem` from a cold start, with the controller's settings: (solved,
        the full scaled variables x_hat)."""
        import proxsuite

        px = proxsuite.proxqp
        H, g, A, b, C, lo, hi = self.problem
        solver = px.dense.QP(H.shape[0], A.shape[0], C.shape[0])
        st = solver.settings
        st.eps_abs, st.eps_rel, st.max_iter, st.verbose = self.qp.config.eps_abs, 0.0, self.qp.config.max_iter, False
        st.eps_primal_inf = st.eps_dual_inf = 1e-9
        st.default_rho = self.qp.config.proximal_rho
        solver.init(H, g, A, b, C, lo, hi)
        solver.solve()
        z = solver.results.x.copy()
        ok = solver.results.info.status == px.QPSolverOutput.PROXQP_SOLVED and bool(np.isfinite(z).all())
        return ok, (z if self.T is None else self.T @ z + self.t)


def compiled_vs_reference_us(qp, q: np.ndarray, v: np.ndarray, ref, reps: int = 200) -> dict:
    """Same state, same reference, same process: the generated terms and assembly of ``qp`` against
    this reference (what a tick would cost without code generation), median microseconds."""
    from ocp.dynamics.benchmark import median_seconds

    slow = ReferenceQP(qp)
    slow.update(q, v, ref)
    qp.update(q, v, ref)
    out = {
        "terms_compiled": median_seconds(lambda: qp.terms.update(q, v), reps) * 1e6,
        "terms_pinocchio": median_seconds(lambda: slow.terms.update(q, v), reps) * 1e6,
        "assembly_compiled": median_seconds(lambda: qp.assemble(ref), reps) * 1e6,
        "assembly_numpy": median_seconds(lambda: slow.assemble(ref), reps) * 1e6,
    }
    out["terms_ratio"] = round(out["terms_compiled"] / out["terms_pinocchio"], 3)
    out["assembly_ratio"] = round(out["assembly_compiled"] / out["assembly_numpy"], 3)
    return out


def main(quick: bool = True) -> dict:
    """At the last tick of the pantograph's bound in place (as ``cursorial bench wbc``), per root."""
    from wbc.sim.run import SimRequest, build

    out = {}
    for root in ("planar",) if quick else ("planar", "free"):
        req = SimRequest(gait="bound", root=root, profile="paper", duration_s=2.0 if quick else 5.0)
        robot, controller, sim, *_ = build(req)
        sim.run()
        qp = controller.qp
        q, v = qp.terms.q.copy(), qp.terms.v.copy()
        out[f"pantograph_{root}_bound_in_place"] = compiled_vs_reference_us(
            qp, q, v, controller.last_reference, 100 if quick else 400
        )
    return out


if __name__ == "__main__":  # run with OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1, as the README says
    import json
    import sys

    print(json.dumps({"compiled_vs_reference_us": main(quick="--full" not in sys.argv)}, indent=2))
