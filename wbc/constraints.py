"""Constraints of the whole-body QP.

One contract: an equality fills ``A x = b``; an inequality fills ``l <= C x <= u`` (rows over the
unscaled variables x = [a, f, u]). Row counts are fixed at construction, so the QP's dimensions do
not change across ticks: a swing foot keeps its rows, made trivially satisfied (0 = 0, f = 0).
"""

from __future__ import annotations

import numpy as np

from wbc.context import TickTerms
from wbc.layout import Layout
from wbc.reference import WbcReference

INF = 1e20


class Equality:
    def __init__(self, layout: Layout, rows: int) -> None:
        self.layout = layout
        self.A = np.zeros((rows, layout.n))
        self.b = np.zeros(rows)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        raise NotImplementedError


class Inequality:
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


class ContactState(Equality):
    """Three rows per foot. Stance: the foot does not accelerate, J a + Jdot v = -kd v_foot (drift
    correction). Swing: its force is zero. A direction in which the foot cannot move at all (a
    zero Jacobian row, e.g. sideways on rails) takes the force row instead, so no row is empty."""

    def __init__(self, layout: Layout, kd: float = 50.0) -> None:
        super().__init__(layout, 3 * layout.nf)
        self.kd = kd

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        L = self.layout
        A, b = self.A, self.b
        A[:] = 0.0
        for i in range(L.nf):
            r0 = 3 * i
            f0 = L.nv + 3 * i
            if ref.contact[i]:
                J = terms.J_feet[i]
                b[r0 : r0 + 3] = -terms.dJv_feet[i] - self.kd * terms.v_feet[i]
                for k in range(3):
                    if np.abs(J[k]).max() > 1e-12:
                        A[r0 + k, L.a] = J[k]
                    else:
                        A[r0 + k, f0 + k] = 1.0
                        b[r0 + k] = 0.0
            else:
                A[r0 : r0 + 3, f0 : f0 + 3] = np.eye(3)
                b[r0 : r0 + 3] = 0.0
        # Stance Jacobians can be rank deficient (legs without abduction: the feet's lateral motion
        # is the trunk's, 4 rows on 3 trunk DoF). A measured velocity with a little slip then makes the
        # rows inconsistent; keep only the part of the right-hand side that J can produce.
        rows = np.flatnonzero(np.any(A[:, L.a] != 0.0, axis=1))
        if rows.size:
            Jc = A[rows, L.a]
            sol, *_ = np.linalg.lstsq(Jc, b[rows], rcond=1e-10)
            b[rows] = Jc @ sol


class FrictionPyramid(Inequality):
    """|f_x|, |f_y| <= mu f_z (4 rows per foot) and f_min <= f_z <= f_max in stance (swing forces are
    held at zero by :class:`ContactState`)."""

    def __init__(self, layout: Layout, mu: float, f_min_n: float, f_max_n: float) -> None:
        super().__init__(layout, 5 * layout.nf)
        self.mu, self.f_min, self.f_max = mu, f_min_n, f_max_n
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
            self.u[r] = self.f_max


class ActuatorForces(Inequality):
    """Actuator force limits, for cylinders the force-velocity envelope at the measured rod speed."""

    def __init__(self, layout: Layout) -> None:
        super().__init__(layout, layout.nu)
        self.C[:, layout.u] = np.eye(layout.nu)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.l[:] = terms.force_lo
        self.u[:] = terms.force_hi


class StrokeLimits(Inequality):
    """Cylinder strokes stay in range over a short horizon T: s + s_dot T + s_ddot T^2 / 2 in
    [s_min, s_max], with s_ddot = (ds/dq) a + drift -- a bound on the accelerations."""

    def __init__(self, layout: Layout, stroke_min: np.ndarray, stroke_max: np.ndarray, horizon_s: float = 0.02):
        super().__init__(layout, layout.nu)
        self.s_min, self.s_max, self.T = stroke_min, stroke_max, horizon_s

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        T = self.T
        self.C[:, self.layout.a] = terms.B.T  # ds/dq
        pred = terms.strokes + terms.actuator_rates * T
        k = 2.0 / T**2
        self.l[:] = k * (self.s_min - pred) - terms.stroke_drift
        self.u[:] = k * (self.s_max - pred) - terms.stroke_drift
