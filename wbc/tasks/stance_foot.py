"""Soft stance feet: the fallback QP's stance constraint as a heavily weighted cost."""

from __future__ import annotations

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task, ca_repeat3


class StanceFootTask(Task):
    """Stance feet do not accelerate, J a + Jdot v = -kd v_foot, as a cost, so that the QP is always
    feasible (only in a QP with ``soft_contacts``; the hard one has :class:`~wbc.constraints.ContactState`)."""

    def __init__(self, layout: Layout, kd: float = 50.0, weight: float = 30.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.a)
        self.kd, self.weight = kd, weight

    @classmethod
    def from_setup(cls, setup) -> StanceFootTask | None:
        cfg = setup.config
        if not cfg.soft_contacts:
            return None
        return cls(setup.layout, cfg.stance_drift_kd, cfg.soft_contact_weight)

    def symbolic(self, T, R) -> Residual:
        return Residual(T.J_feet, -T.dJv_feet - self.kd * T.v_feet, ca_repeat3(R.contact * self.weight))
