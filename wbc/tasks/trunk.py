"""The trunk follows its reference: world-aligned linear and angular accelerations = reference + PD."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task


@dataclass(frozen=True)
class TrunkGains:
    """Per-axis gains and weights of the trunk task, order [x, y, z, roll, pitch, yaw] (world)."""

    kp: tuple[float, ...] = (0.0, 100.0, 100.0, 200.0, 200.0, 100.0)  # 1/s^2 (x: speed only)
    kd: tuple[float, ...] = (10.0, 20.0, 20.0, 30.0, 30.0, 20.0)  # 1/s
    weight: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def rotation_error_sx(R, R_ref):
    """World-frame rotation vector of R R_ref^T (log map), zero when R == R_ref, on CasADi SX matrices."""
    import casadi as ca

    E = ca.mtimes(R, R_ref.T)
    cos = ca.fmin(1.0, ca.fmax(-1.0, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)))
    angle = ca.fmax(ca.acos(cos), 1e-9)  # angle / sin(angle) -> 1 at zero, without 0 / 0
    scale = 0.5 * angle / ca.sin(angle)
    return ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) * scale


class TrunkTask(Task):
    """J_trunk a + Jdot v = a_ref + kp e + kd de, with e the position and orientation error (world);
    weights per axis times the reference's ``trunk_weight_scale``."""

    def __init__(self, layout: Layout, gains: TrunkGains, planar: bool, weight_scale: float = 1.0) -> None:
        super().__init__(layout, 6, layout.a)
        self.kp = np.array(gains.kp, dtype=float)
        self.kd = np.array(gains.kd, dtype=float)
        w = np.array(gains.weight, dtype=float)
        if planar:  # the rails hold y, roll and yaw
            w[[1, 3, 5]] = 0.0
        #: per-axis weights (the reference scales them each tick)
        self.w0 = w * weight_scale

    @classmethod
    def from_setup(cls, setup) -> TrunkTask:
        cfg = setup.config
        return cls(setup.layout, cfg.trunk, setup.planar, cfg.trunk_weight)

    def symbolic(self, T, R) -> Residual:
        import casadi as ca

        e = ca.vertcat(R.trunk_position - T.trunk_position, -rotation_error_sx(T.trunk_rotation, R.trunk_rotation))
        de = R.trunk_velocity - T.trunk_velocity
        b = R.trunk_acceleration + ca.DM(self.kp) * e + ca.DM(self.kd) * de - T.dJv_trunk
        return Residual(T.J_trunk, b, ca.DM(self.w0) * R.trunk_weight_scale)
