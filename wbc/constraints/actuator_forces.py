"""Actuator commands within their envelope."""

from __future__ import annotations

import numpy as np

from wbc.constraints.base import Inequality, InequalityRows
from wbc.layout import Layout


class ActuatorForces(Inequality):
    """Actuator force limits, for cylinders the force-velocity envelope at the measured rod speed
    (the tick terms ``force_lo``, ``force_hi``)."""

    def __init__(self, layout: Layout) -> None:
        super().__init__(layout, layout.nu)

    @classmethod
    def from_setup(cls, setup) -> ActuatorForces:
        return cls(setup.layout)

    def symbolic(self, T, R) -> InequalityRows:
        import casadi as ca

        L = self.layout
        C = np.zeros((L.nu, L.n))
        C[:, L.u] = np.eye(L.nu)
        return InequalityRows(ca.DM(C), T.force_lo, T.force_hi)
