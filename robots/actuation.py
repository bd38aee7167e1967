"""Actuation models: tau = B(q) u for the actuator command u.

Two kinds share one interface (``names``, ``matrix``, ``force_bounds``, ``limits``):

* :class:`JointTorqueActuation` -- electric joints, B is a constant selection matrix, u in N m;
* :class:`CylinderActuation` -- the pantograph's hydraulic cylinders, B = (ds/dq)^T, u in N, with
  stroke and rod-speed limits and the force-velocity envelope (see :mod:`robots.hydraulics`).

``matrix``/``force_bounds`` take a Pinocchio ``data`` on which ``computeJointJacobians(q)`` and
``updateFramePlacements`` have run, so that a 1 kHz controller pays for kinematics once per tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robots.errors import RobotError
from robots.hydraulics import CylinderSpec, CylinderTransmission, CylinderUnit


@dataclass(frozen=True)
class ActuatorLimits:
    """Static limits of all actuators (arrays of length nu). ``unit`` is "N" or "N m"."""

    force_min: np.ndarray
    force_max: np.ndarray
    unit: str
    stroke_min_m: np.ndarray | None = None
    stroke_max_m: np.ndarray | None = None
    rod_speed_max_m_s: np.ndarray | None = None
    velocity_max: np.ndarray | None = None  # joint speed limit (rad/s) for joint actuators

    def as_dict(self) -> dict:
        out = {"unit": self.unit, "force_min": self.force_min.tolist(), "force_max": self.force_max.tolist()}
        for key in ("stroke_min_m", "stroke_max_m", "rod_speed_max_m_s", "velocity_max"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value.tolist()
        return out


class JointTorqueActuation:
    kind = "joint_torque"
    #: time constant of the actuator's force response (s); electric joints: taken as immediate
    force_lag_s = 0.0

    def __init__(self, model, joint_names: tuple[str, ...], torque_limit_n_m: float, velocity_limit_rad_s: float):
        self.names = tuple(joint_names)
        self.nu = len(self.names)
        self.B = np.zeros((model.nv, self.nu))
        self.v_index = np.empty(self.nu, dtype=int)
        for i, name in enumerate(self.names):
            if not model.existJointName(name):
                raise RobotError(f"actuated joint {name!r} not in the model")
            jid = model.getJointId(name)
            self.v_index[i] = model.idx_vs[jid]
            self.B[self.v_index[i], i] = 1.0
        lim = np.full(self.nu, float(torque_limit_n_m))
        self.limits = ActuatorLimits(
            force_min=-lim,
            force_max=lim.copy(),
            unit="N m",
            velocity_max=np.full(self.nu, velocity_limit_rad_s),
        )

    def matrix(self, model, data, q: np.ndarray) -> np.ndarray:
        return self.B

    def rates(self, model, data, v: np.ndarray) -> np.ndarray:
        return v[self.v_index]

    def force_bounds(self, model, data, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.limits.force_min, self.limits.force_max

    def bounds_at_rates(self, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force bounds at the given actuator rates (constant for joint motors)."""
        return self.limits.force_min, self.limits.force_max


class CylinderActuation:
    kind = "hydraulic_cylinder"

    def __init__(
        self,
        model,
        units: tuple[CylinderUnit, ...],
        spec: CylinderSpec,
        magnification: float,
        trunk_frame: str,
    ):
        self.transmission = CylinderTransmission(model, units, spec, magnification, trunk_frame)
        #: time constant of the cylinders' first-order force lag (s)
        self.force_lag_s = float(spec.force_time_constant_s)
        self.names = tuple(u.name for u in units)
        self.nu = len(units)
        t = self.transmission
        self.limits = ActuatorLimits(
            force_min=t.force_min_n,
            force_max=t.force_max_n,
            unit="N",
            stroke_min_m=t.stroke_min_m,
            stroke_max_m=t.stroke_max_m,
            rod_speed_max_m_s=t.rod_speed_max_m_s,
        )

    def matrix(self, model, data, q: np.ndarray) -> np.ndarray:
        return self.transmission.stroke_jacobian(model, data).T

    def rates(self, model, data, v: np.ndarray) -> np.ndarray:
        """Rod speeds s_dot (m/s)."""
        return self.transmission.stroke_jacobian(model, data) @ v

    def force_bounds(self, model, data, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.transmission.force_bounds(self.rates(model, data, v))

    def bounds_at_rates(self, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force-velocity envelope at the given rod speeds (actuator rates are B^T v)."""
        return self.transmission.force_bounds(rates)

    def strokes(self, data) -> np.ndarray:
        return self.transmission.strokes(data)
