"""Cylinder strokes stay in range over a short horizon."""

from __future__ import annotations

import numpy as np

from wbc.constraints.base import Inequality, InequalityRows
from wbc.layout import Layout


class StrokeLimits(Inequality):
    """s + s_dot T + s_ddot T^2 / 2 in [s_min, s_max] over a horizon T, with s_ddot = (ds/dq) a +
    drift: a bound on the accelerations (only for actuators with strokes)."""

    def __init__(
        self,
        layout: Layout,
        stroke_min: np.ndarray,
        stroke_max: np.ndarray,
        horizon_s: float = 0.02,
        max_recovery_m_s2: float = 30.0,
    ):
        super().__init__(layout, layout.nu)
        self.s_min, self.s_max, self.T = stroke_min, stroke_max, horizon_s
        #: a stroke already past (or about to pass) its limit is asked to come back at most this hard,
        #: so that the bound never demands more than the cylinder can give (which would be infeasible)
        self.a_cap = max_recovery_m_s2

    @classmethod
    def from_setup(cls, setup) -> StrokeLimits | None:
        lim, cfg = setup.robot.limits, setup.config
        if lim.stroke_min_m is None:
            return None
        s_min, s_max = lim.stroke_min_m, lim.stroke_max_m
        if cfg.stroke_range_m is not None:
            s_min = np.maximum(s_min, np.asarray(cfg.stroke_range_m[0], dtype=float))
            s_max = np.minimum(s_max, np.asarray(cfg.stroke_range_m[1], dtype=float))
        return cls(setup.layout, s_min, s_max, cfg.stroke_horizon_s)

    def symbolic(self, T, R) -> InequalityRows:
        import casadi as ca

        L, Tz = self.layout, self.T
        pred = T.strokes + T.actuator_rates * Tz
        k = 2.0 / Tz**2
        lo = ca.fmin(k * (ca.DM(self.s_min) - pred), self.a_cap)
        hi = ca.fmax(k * (ca.DM(self.s_max) - pred), -self.a_cap)
        C = ca.horzcat(T.B.T, ca.DM.zeros(L.nu, 3 * L.nf + L.nu))
        return InequalityRows(C, lo - T.stroke_drift, hi - T.stroke_drift)
