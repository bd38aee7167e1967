"""The trunk follows its reference: world-aligned linear and angular accelerations = reference + PD,
per axis of the reference's heading frame (its yaw ``trunk_heading_rad``; 0: the world's axes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task


@dataclass(frozen=True)
class TrunkGains:
    """Per-axis gains and weights of the trunk task, order [x, y, z, roll, pitch, yaw] (axes of the
    heading frame: the world's turned by the reference's ``trunk_heading_rad`` about z; x forward)."""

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


def heading_rows_sx(heading, x):
    """``Rz(psi)^T`` applied to the linear and angular halves of the 6-row ``x`` (an SX vector or
    matrix), ``heading`` = (cos psi, sin psi): world axes into the heading frame's."""
    import casadi as ca

    c, s = heading[0], heading[1]
    H = ca.vertcat(ca.horzcat(c, s, 0), ca.horzcat(-s, c, 0), ca.horzcat(0, 0, 1))
    return ca.vertcat(ca.mtimes(H, x[0:3, :]), ca.mtimes(H, x[3:6, :]))


class TrunkTask(Task):
    """J_trunk a + Jdot v = a_ref + kp e + kd de, with e the position and orientation error (world),
    the rows turned into the heading frame (``Rz(psi)^T``, psi the reference's ``trunk_heading_rad``)
    so that the per-axis gains and weights are forward, sideways, roll and pitch of the run; weights
    times the reference's ``trunk_weight_scale``."""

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
        e, de = heading_rows_sx(R.trunk_heading, e), heading_rows_sx(R.trunk_heading, de)
        a = heading_rows_sx(R.trunk_heading, R.trunk_acceleration - T.dJv_trunk)
        b = a + ca.DM(self.kp) * e + ca.DM(self.kd) * de
        return Residual(heading_rows_sx(R.trunk_heading, T.J_trunk), b, ca.DM(self.w0) * R.trunk_weight_scale)
