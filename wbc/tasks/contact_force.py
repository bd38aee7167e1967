"""Stance forces follow the reference forces (template or OCP)."""

from __future__ import annotations

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task, constant


class ContactForceTask(Task):
    """f = f_ref on every force variable (swing forces are held at zero by the constraints)."""

    def __init__(self, layout: Layout, weight: float = 1.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.f)
        #: weight per newton of force error (1/N, relative to 1 m/s^2 of trunk error)
        self.weight = weight

    @classmethod
    def from_setup(cls, setup) -> ContactForceTask:
        return cls(setup.layout, setup.config.force_weight / setup.weight_n)

    def symbolic(self, T, R) -> Residual:
        return Residual(None, R.forces, constant(self.weight, self.rows))
