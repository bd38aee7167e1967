"""Swing feet follow their targets."""

from __future__ import annotations

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task, ca_repeat3


class SwingFootTask(Task):
    """J a + Jdot v = a_ref + kp (p_ref - p) + kd (v_ref - v) for each foot in swing (weight 0 in stance)."""

    def __init__(self, layout: Layout, kp: float = 400.0, kd: float = 40.0, weight: float = 3.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.a)
        self.kp, self.kd, self.weight = kp, kd, weight

    @classmethod
    def from_setup(cls, setup) -> SwingFootTask:
        cfg = setup.config
        kp, kd = cfg.swing_gains(setup.robot)
        return cls(setup.layout, kp, kd, cfg.swing_task_weight(setup.robot))

    def symbolic(self, T, R) -> Residual:
        w = ca_repeat3((1.0 - R.contact) * self.weight)
        b = R.feet_acceleration + self.kp * (R.feet_position - T.p_feet) + self.kd * (R.feet_velocity - T.v_feet)
        return Residual(T.J_feet, b - T.dJv_feet, w)
