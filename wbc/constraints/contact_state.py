"""Stance feet do not accelerate, swing feet exert no force."""

from __future__ import annotations

import numpy as np

from wbc.constraints.base import Equality, EqualityRows
from wbc.layout import Layout
from wbc.tasks.base import ca_repeat3


class ContactState(Equality):
    """Three rows per foot. Stance: the foot does not accelerate, J a + Jdot v = -kd v_foot (drift
    correction). Swing: its force is zero. A direction in which the foot cannot move at all (a
    structurally zero Jacobian row, e.g. sideways on rails) takes the force row instead, so no row is
    empty.

    Every row at once: c_r (J_r a = rhs_r) + (1 - c_r) (f_r = 0), with c_r = 1 for a stance foot's
    free direction. When the stance Jacobian can lose rank (legs without abduction), a measured
    velocity with a little slip makes its rows inconsistent: the right-hand side is projected on what
    J can produce (damped least squares); swing rows are zeroed, so they decouple in J J^T and
    project to zero."""

    def __init__(
        self, layout: Layout, kd: float = 50.0, fixed_directions: np.ndarray | None = None, rank_deficient: bool = False
    ) -> None:
        super().__init__(layout, 3 * layout.nf)
        self.kd = kd
        #: (nf, 3) bool: world directions in which a foot cannot move (zero Jacobian row)
        self.fixed = np.zeros((layout.nf, 3), dtype=bool) if fixed_directions is None else fixed_directions
        #: stance Jacobians that can lose rank (legs without abduction): project the right-hand side
        self.rank_deficient = rank_deficient

    @classmethod
    def from_setup(cls, setup) -> ContactState | None:
        if setup.config.soft_contacts:  # the soft QP has the stance feet as a cost (StanceFootTask)
            return None
        return cls(setup.layout, setup.config.stance_drift_kd, setup.fixed_directions, setup.rank_deficient)

    def symbolic(self, T, R) -> EqualityRows:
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
        return EqualityRows(ca.horzcat(J, forces, ca.DM.zeros(3 * L.nf, L.nu)), rhs)
