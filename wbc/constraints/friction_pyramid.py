"""Ground forces inside the friction pyramid, normal forces within bounds."""

from __future__ import annotations

import numpy as np

from wbc.constraints.base import INF, Inequality, InequalityRows
from wbc.layout import Layout


class FrictionPyramid(Inequality):
    """|f_x|, |f_y| <= mu f_z (4 rows per foot) and f_min <= f_z <= f_max in stance (swing forces are
    held at zero by :class:`~wbc.constraints.ContactState`, or here when ``zero_in_swing``)."""

    def __init__(self, layout: Layout, mu: float, f_min_n: float, f_max_n: float, zero_in_swing: bool = False):
        super().__init__(layout, 5 * layout.nf)
        self.mu, self.f_min, self.f_max = mu, f_min_n, f_max_n
        #: bound swing normal forces to zero here (when no :class:`ContactState` rows do it)
        self.zero_in_swing = zero_in_swing
        #: the rows (constant): four pyramid faces and the normal force, per foot
        self.C = np.zeros((self.rows, layout.n))
        for i in range(layout.nf):
            fx, fy, fz = (layout.nv + 3 * i + k for k in range(3))
            r = 5 * i
            self.C[r, [fx, fz]] = [1.0, -mu]
            self.C[r + 1, [fx, fz]] = [-1.0, -mu]
            self.C[r + 2, [fy, fz]] = [1.0, -mu]
            self.C[r + 3, [fy, fz]] = [-1.0, -mu]
            self.C[r + 4, fz] = 1.0

    @classmethod
    def from_setup(cls, setup) -> FrictionPyramid:
        cfg = setup.config
        f_max = cfg.normal_force_max_fraction_of_weight * setup.weight_n
        return cls(setup.layout, setup.friction, cfg.normal_force_min_n, f_max, zero_in_swing=cfg.soft_contacts)

    def symbolic(self, T, R) -> InequalityRows:
        import casadi as ca

        lo, hi = [], []
        for i in range(self.layout.nf):
            c = R.contact[i]
            lo += [-INF] * 4 + [c * self.f_min]
            hi += [0.0] * 4 + [c * self.f_max if self.zero_in_swing else self.f_max]
        return InequalityRows(ca.DM(self.C), ca.vertcat(*lo), ca.vertcat(*hi))
