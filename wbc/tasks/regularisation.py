"""Small weights on every variable so that the QP is strictly convex."""

from __future__ import annotations

import numpy as np

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task, constant


class RegularisationTask(Task):
    """x = 0 with small weights, scaled to the variables' magnitudes."""

    def __init__(self, layout: Layout, weights: np.ndarray) -> None:
        super().__init__(layout, layout.n)
        self.weights = np.asarray(weights, dtype=float)

    @classmethod
    def from_setup(cls, setup) -> RegularisationTask:
        return cls(setup.layout, setup.config.regularisation / setup.scales)

    def symbolic(self, T, R) -> Residual:
        import casadi as ca

        return Residual(None, ca.DM.zeros(self.rows), constant(self.weights, self.rows))
