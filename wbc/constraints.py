"""Constraints of the whole-body QP.

One contract: an equality fills ``A x = b``; an inequality fills ``l <= C x <= u`` (rows over the
unscaled variables x = [a, f, u]). Row counts are fixed at construction, so the QP's dimensions do
not change across ticks: a swing foot keeps its rows, made trivially satisfied (0 = 0, f = 0).
``symbolic(T, R)`` returns the same (A, b) or (C, l, u) on CasADi SX stand-ins for the compiled
assembly (:mod:`wbc.compiled_qp`); tests check the two agree.
"""

from __future__ import annotations

import numpy as np

from wbc.context import TickTerms
from wbc.layout import Layout
from wbc.reference import WbcReference
from wbc.tasks import ca_repeat3

INF = 1e20


class Equality:
    def __init__(self, layout: Layout, rows: int) -> None:
        self.layout = layout
        self.A = np.zeros((rows, layout.n))
        self.b = np.zeros(rows)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        raise NotImplementedError


class Inequality:
    #: C does not change across ticks (only the bounds do)
    constant_matrix = False

    def __init__(self, layout: Layout, rows: int) -> None:
        self.layout = layout
        self.C = np.zeros((rows, layout.n))
        self.l = np.full(rows, -INF)
        self.u = np.full(rows, INF)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        raise NotImplementedError


class Dynamics(Equality):
    """Floating-base dynamics M a + h = B u + sum_i J_i^T f_i."""

    def __init__(self, layout: Layout) -> None:
        super().__init__(layout, layout.nv)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        L = self.layout
        self.A[:, L.a] = terms.M
        for i in range(L.nf):
            self.A[:, L.foot(i)] = -terms.J_feet[i].T
        self.A[:, L.u] = -terms.B
        self.b[:] = -terms.h

    def symbolic(self, T, R):
        import casadi as ca

        return ca.horzcat(T.M, -T.J_feet.T, -T.B), -T.h


class ContactState(Equality):
    """Three rows per foot. Stance: the foot does not accelerate, J a + Jdot v = -kd v_foot (drift
    correction). Swing: its force is zero. A direction in which the foot cannot move at all (a
    structurally zero Jacobian row, e.g. sideways on rails) takes the force row instead, so no row is
    empty."""

    def __init__(
        self, layout: Layout, kd: float = 50.0, fixed_directions: np.ndarray | None = None, rank_deficient: bool = False
    ) -> None:
        super().__init__(layout, 3 * layout.nf)
        self.kd = kd
        #: (nf, 3) bool: world directions in which a foot cannot move (zero Jacobian row)
        self.fixed = np.zeros((layout.nf, 3), dtype=bool) if fixed_directions is None else fixed_directions
        #: stance Jacobians that can lose rank (legs without abduction): project the right-hand side
        self.rank_deficient = rank_deficient
        self._contact = None

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        L = self.layout
        A, b = self.A, self.b
        contact = ref.contact
        if self._contact is None or np.any(contact != self._contact):  # structure changes at events only
            A[:] = 0.0
            for i in range(L.nf):
                r0, f0 = 3 * i, L.nv + 3 * i
                for k in range(3):
                    if not contact[i] or self.fixed[i, k]:
                        A[r0 + k, f0 + k] = 1.0
            self._contact = contact.copy()
            self._rows = np.array(
                [3 * i + k for i in range(L.nf) for k in range(3) if contact[i] and not self.fixed[i, k]], dtype=int
            )
            self._feet = np.array([i for i in range(L.nf) if contact[i]], dtype=int)
        b[:] = 0.0
        rows = self._rows
        if rows.size == 0:
            return
        J = terms.J_feet.reshape(-1, L.nv)[rows]
        rhs = (-terms.dJv_feet - self.kd * terms.v_feet).reshape(-1)[rows]
        if self.rank_deficient:
            # A measured velocity with a little slip makes rank-deficient rows inconsistent; keep the
            # part of the right-hand side that J can produce (damped least-squares projection).
            G = J @ J.T
            G[np.diag_indices_from(G)] += 1e-9 * (1.0 + np.trace(G))
            rhs = J @ (J.T @ np.linalg.solve(G, rhs))
        A[rows, L.a] = J
        b[rows] = rhs

    def symbolic(self, T, R):
        """Every row at once: c_r (J_r a = rhs_r) + (1 - c_r) (f_r = 0), with c_r = 1 for a stance
        foot's free direction. The projection over the stance rows equals the one above: swing rows
        are zeroed, so they decouple in G and project to zero."""
        import casadi as ca

        L = self.layout
        c = ca_repeat3(R.contact) * ca.DM((~self.fixed).reshape(-1).astype(float))
        J = T.J_feet * ca.repmat(c, 1, L.nv)
        rhs = c * (-T.dJv_feet - self.kd * T.v_feet)
        if self.rank_deficient:
            G = ca.mtimes(J, J.T)
            G = G + (1e-9 * (1.0 + ca.trace(G)) + (1.0 - c) * 1.0) * ca.DM.eye(3 * L.nf)
            rhs = ca.mtimes(J, ca.mtimes(J.T, ca.solve(G, rhs)))
        forces = ca.diag(1.0 - c)
        return ca.horzcat(J, forces, ca.DM.zeros(3 * L.nf, L.nu)), rhs


class FrictionPyramid(Inequality):
    """|f_x|, |f_y| <= mu f_z (4 rows per foot) and f_min <= f_z <= f_max in stance (swing forces are
    held at zero by :class:`ContactState`)."""

    constant_matrix = True

    def __init__(self, layout: Layout, mu: float, f_min_n: float, f_max_n: float, zero_in_swing: bool = False):
        super().__init__(layout, 5 * layout.nf)
        self.mu, self.f_min, self.f_max = mu, f_min_n, f_max_n
        #: bound swing normal forces to zero here (when no :class:`ContactState` rows do it)
        self.zero_in_swing = zero_in_swing
        for i in range(layout.nf):
            fx, fy, fz = (layout.nv + 3 * i + k for k in range(3))
            r = 5 * i
            self.C[r, [fx, fz]] = [1.0, -mu]
            self.C[r + 1, [fx, fz]] = [-1.0, -mu]
            self.C[r + 2, [fy, fz]] = [1.0, -mu]
            self.C[r + 3, [fy, fz]] = [-1.0, -mu]
            self.C[r + 4, fz] = 1.0
            self.u[r : r + 4] = 0.0

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        for i in range(self.layout.nf):
            r = 5 * i + 4
            self.l[r] = self.f_min if ref.contact[i] else 0.0
            self.u[r] = self.f_max if (ref.contact[i] or not self.zero_in_swing) else 0.0

    def symbolic(self, T, R):
        import casadi as ca

        lo, hi = [], []
        for i in range(self.layout.nf):
            c = R.contact[i]
            lo += [-INF] * 4 + [c * self.f_min]
            hi += [0.0] * 4 + [c * self.f_max if self.zero_in_swing else self.f_max]
        return ca.DM(self.C), ca.vertcat(*lo), ca.vertcat(*hi)


class ActuatorForces(Inequality):
    """Actuator force limits, for cylinders the force-velocity envelope at the measured rod speed."""

    constant_matrix = True

    def __init__(self, layout: Layout) -> None:
        super().__init__(layout, layout.nu)
        self.C[:, layout.u] = np.eye(layout.nu)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.l[:] = terms.force_lo
        self.u[:] = terms.force_hi

    def symbolic(self, T, R):
        import casadi as ca

        return ca.DM(self.C), T.force_lo, T.force_hi


class StrokeLimits(Inequality):
    """Cylinder strokes stay in range over a short horizon T: s + s_dot T + s_ddot T^2 / 2 in
    [s_min, s_max], with s_ddot = (ds/dq) a + drift -- a bound on the accelerations."""

    def __init__(
        self,
        layout: Layout,
        stroke_min: np.ndarray,
        stroke_max: np.ndarray,
        horizon_s: float = 0.02,
        max_recovery_m_s2: float = 30.0,
    ):
        super().__init__(layout, layout.nu)
        self.s_min, self.s_max, self.T = stroke_min, stroke_max, horizon_s
        #: a stroke already past (or about to pass) its limit is asked to come back at most this hard,
        #: so that the bound never demands more than the cylinder can give (which would be infeasible)
        self.a_cap = max_recovery_m_s2

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        T = self.T
        self.C[:, self.layout.a] = terms.B.T  # ds/dq
        pred = terms.strokes + terms.actuator_rates * T
        k = 2.0 / T**2
        lo = k * (self.s_min - pred)
        hi = k * (self.s_max - pred)
        np.minimum(lo, self.a_cap, out=lo)
        np.maximum(hi, -self.a_cap, out=hi)
        self.l[:] = lo - terms.stroke_drift
        self.u[:] = hi - terms.stroke_drift

    def symbolic(self, T, R):
        import casadi as ca

        L, Tz = self.layout, self.T
        pred = T.strokes + T.actuator_rates * Tz
        k = 2.0 / Tz**2
        lo = ca.fmin(k * (ca.DM(self.s_min) - pred), self.a_cap)
        hi = ca.fmax(k * (ca.DM(self.s_max) - pred), -self.a_cap)
        C = ca.horzcat(T.B.T, ca.DM.zeros(L.nu, 3 * L.nf + L.nu))
        return C, lo - T.stroke_drift, hi - T.stroke_drift
