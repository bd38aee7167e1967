"""Hydraulic cylinders of the pantograph legs: the one module everyone uses for them.

Conventions (see ``../shared`` model sheet, mirrored in ``robots/pantograph/README.md``):

* Each leg has a horizontal and a vertical cylinder moving the pantograph's input point A, with
  F - O = n (A - O). Their *kinematic strokes* are ``s = (p_F - p_O)/n`` in the trunk frame:
  ``s_h = +x`` component, ``s_v = -z`` component (the vertical unit pushes the foot down).
  This is exactly MuJoCo's ``actuator_length`` for a site transmission (foot site, ``refsite`` at the
  hip pivot, gear 1/n along +x or -z).
* The *physical stroke* is ``s - offset`` (the offset puts zero at mid stroke).
* A positive force extends the cylinder (push, cap side, the strong side):
  ``F in [-F_pull, +F_push]``. Generalised forces follow from virtual work,
  ``tau = (ds/dq)^T F``, and the rod speed is ``s_dot = (ds/dq) v``.
* Force-velocity envelope: ``F_max(s_dot) = F0 (1 - (s_dot/s_dot_max)^2)`` when ``s_dot`` and ``F``
  have the same sign, ``F0`` otherwise (the valve's pressure drop grows with flow).
* Force dynamics: first-order lag with time constant ``force_time_constant_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.conventions import skew
from robots.errors import RobotError


@dataclass(frozen=True)
class CylinderSpec:
    """One hydraulic drive unit (both units of every leg use the same cylinder)."""

    bore_m: float = 0.025
    rod_m: float = 0.014
    supply_pressure_pa: float = 21.0e6
    #: the model sheet's 2.0 m/s, raised for the 5 m/s bound (see robots/pantograph/README.md)
    rod_speed_max_m_s: float = 2.5
    force_time_constant_s: float = 0.005
    #: kinematic stroke range of the horizontal unit, s_h = x_foot/n (m): foot +-0.42 m fore-aft
    #: (the model sheet's +-0.10 m gave +-0.30 m; see robots/pantograph/README.md for the reason)
    horizontal_range_m: tuple[float, float] = (-0.14, 0.14)
    #: kinematic stroke range of the vertical unit, s_v = -z_foot/n (m): foot 0.38-0.68 m below the hip
    vertical_range_m: tuple[float, float] = (0.38 / 3.0, 0.68 / 3.0)

    @property
    def push_force_n(self) -> float:
        return self.supply_pressure_pa * math.pi * self.bore_m**2 / 4.0

    @property
    def pull_force_n(self) -> float:
        return self.supply_pressure_pa * math.pi * (self.bore_m**2 - self.rod_m**2) / 4.0

    def stroke_range(self, unit: str) -> tuple[float, float]:
        if unit == "h":
            return self.horizontal_range_m
        if unit == "v":
            return self.vertical_range_m
        raise RobotError(f"unknown cylinder unit {unit!r}; valid choices: h, v")

    def stroke_offset(self, unit: str) -> float:
        """Constant between kinematic stroke s and physical stroke (zero at mid stroke), m."""
        lo, hi = self.stroke_range(unit)
        return 0.5 * (lo + hi)


def force_envelope(
    rod_speed_m_s: np.ndarray, push_n: np.ndarray, pull_n: np.ndarray, speed_max_m_s: np.ndarray, minimum=None
) -> tuple[np.ndarray, np.ndarray]:
    """Force bounds ``(lower, upper)`` at the given rod speeds (vectorised).

    Pushing (F > 0) while extending (s_dot > 0) loses force quadratically with speed, as does
    pulling while retracting; against the motion the full force is available.

    ``minimum``: None for numpy arrays; ``casadi.fmin`` evaluates the same formula on CasADi
    expressions (then pass the constants as ``casadi.DM``), as the generated controller tick does.
    """
    if minimum is None:
        rod_speed_m_s, minimum = np.asarray(rod_speed_m_s, dtype=float), np.minimum
    r = rod_speed_m_s / speed_max_m_s
    lost = minimum(r * r, 1.0)  # fraction of the force lost to the flow
    upper = push_n * (1.0 - lost * (r > 0.0))
    lower = pull_n * (lost * (r < 0.0) - 1.0)
    return lower, upper


def lag_step(force_n: np.ndarray, command_n: np.ndarray, dt_s: float, tau_s: float) -> np.ndarray:
    """Exact step of the first-order force lag ``tau dF/dt = F_cmd - F`` over ``dt_s``."""
    alpha = 1.0 - math.exp(-dt_s / tau_s)
    return force_n + alpha * (command_n - force_n)


#: the cylinder units of a leg and the trunk-frame axis each strokes along (with its sign):
#: ``h`` (horizontal) +x, ``v`` (vertical) -z, the vertical unit pushing the foot down
UNIT_AXES: dict[str, tuple[float, float, float]] = {"h": (1.0, 0.0, 0.0), "v": (0.0, 0.0, -1.0)}


@dataclass(frozen=True)
class CylinderUnit:
    """One actuator: which leg, which unit (``h`` or ``v``), its stroke limits."""

    name: str
    leg: str
    unit: str
    hip_frame: str
    foot_frame: str

    def __post_init__(self) -> None:
        if self.unit not in UNIT_AXES:
            raise RobotError(f"cylinder {self.name!r}: unknown unit {self.unit!r}; valid choices: h, v")

    @property
    def axis(self) -> tuple[float, float, float]:
        """Trunk-frame direction of the kinematic stroke: s = axis . R^T (p_F - p_O) / n."""
        return UNIT_AXES[self.unit]

    @property
    def fore_aft(self) -> bool:
        """True for the unit that moves the foot along the trunk's x."""
        return self.axis[0] != 0.0


class CylinderTransmission:
    """Strokes, rod speeds, ds/dq and the force<->torque maps of all cylinders of a robot.

    Works on a Pinocchio model whose legs are chains hanging from the trunk joint: the hip frame is
    fixed on the trunk, so ``p_F - p_O`` in the trunk frame depends on the leg's joints only.
    """

    def __init__(
        self,
        model,
        units: tuple[CylinderUnit, ...],
        spec: CylinderSpec,
        magnification: float,
        trunk_frame: str,
    ) -> None:
        import pinocchio as pin

        self.units = units
        self.spec = spec
        self.n = float(magnification)
        self._pin = pin
        self._trunk = _frame_id(model, trunk_frame, "BODY")
        self._hip = [_frame_id(model, u.hip_frame, "JOINT") for u in units]
        self._foot = [_frame_id(model, u.foot_frame, "BODY") for u in units]
        # axis in the trunk frame and sign: h -> +x, v -> -z
        self._axis = np.array([u.axis for u in units])
        self.nu = len(units)
        self.nv = model.nv
        ranges = np.array([spec.stroke_range(u.unit) for u in units])
        self.stroke_min_m = ranges[:, 0]
        self.stroke_max_m = ranges[:, 1]
        self.stroke_offset_m = ranges.mean(axis=1)
        self.force_min_n = np.full(self.nu, -spec.pull_force_n)
        self.force_max_n = np.full(self.nu, spec.push_force_n)
        self.rod_speed_max_m_s = np.full(self.nu, spec.rod_speed_max_m_s)

    # -- kinematics (data must hold forward kinematics, frame placements and joint Jacobians) --
    # Per leg: r = R^T (p_F - p_O) / n in the trunk frame; a unit picks the row of its axis
    # (h: +x, v: -z). Everything is computed once per leg, never per unit.
    def _legs(self):
        if not hasattr(self, "_leg_rows"):
            legs: dict[tuple[int, int], list[int]] = {}
            for i in range(self.nu):
                legs.setdefault((self._hip[i], self._foot[i]), []).append(i)
            self._leg_rows = list(legs.items())
        return self._leg_rows

    def strokes(self, data) -> np.ndarray:
        """Kinematic strokes s (m), from ``data`` after ``framesForwardKinematics``."""
        R = data.oMf[self._trunk].rotation
        out = np.empty(self.nu)
        for (hip, foot), units in self._legs():
            r = R.T @ (data.oMf[foot].translation - data.oMf[hip].translation)
            for i in units:
                out[i] = self._axis[i] @ r / self.n
        return out

    def stroke_jacobian(self, model, data) -> np.ndarray:
        """ds/dq (nu x nv) from ``data`` after ``computeJointJacobians`` + ``updateFramePlacements``."""
        pin = self._pin
        lwa = pin.LOCAL_WORLD_ALIGNED
        R = data.oMf[self._trunk].rotation
        Jw = pin.getFrameJacobian(model, data, self._trunk, lwa)[3:]
        out = np.empty((self.nu, self.nv))
        for (hip, foot), units in self._legs():
            Jf = pin.getFrameJacobian(model, data, foot, lwa)[:3]
            Jo = pin.getFrameJacobian(model, data, hip, lwa)[:3]
            d = data.oMf[foot].translation - data.oMf[hip].translation
            # d/dt (R^T d) = R^T (d_dot - omega x d) = R^T (d_dot + [d]x omega)
            rel = R.T @ (Jf - Jo + skew(d) @ Jw)
            for i in units:
                out[i] = self._axis[i] @ rel / self.n
        return out

    def stroke_drift(self, model, data, v: np.ndarray) -> np.ndarray:
        """The velocity-product part of the stroke acceleration, s_ddot = (ds/dq) a + drift.

        Needs ``data`` after ``forwardKinematics(q, v, 0)`` and ``updateFramePlacements``. With
        r = R^T d, d = p_F - p_O: r_ddot = R^T (d_ddot - alpha x d - 2 w x d_dot + w x (w x d)).
        """
        pin = self._pin
        lwa = pin.LOCAL_WORLD_ALIGNED
        R = data.oMf[self._trunk].rotation
        w = pin.getFrameVelocity(model, data, self._trunk, lwa).angular
        alpha = pin.getFrameClassicalAcceleration(model, data, self._trunk, lwa).angular
        out = np.empty(self.nu)
        for (hip, foot), units in self._legs():
            d = data.oMf[foot].translation - data.oMf[hip].translation
            dd = (
                pin.getFrameVelocity(model, data, foot, lwa).linear - pin.getFrameVelocity(model, data, hip, lwa).linear
            )
            ddd = (
                pin.getFrameClassicalAcceleration(model, data, foot, lwa).linear
                - pin.getFrameClassicalAcceleration(model, data, hip, lwa).linear
            )
            r_dd = R.T @ (ddd - _cross(alpha, d) - 2.0 * _cross(w, dd) + _cross(w, _cross(w, d)))
            for i in units:
                out[i] = self._axis[i] @ r_dd / self.n
        return out

    def bind_feet(self, model, feet: tuple[str, ...]) -> None:
        """Prepare :meth:`from_frames` for a robot whose feet (in this order) are ``feet``."""
        import pinocchio as pin

        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        oMt = data.oMf[self._trunk]
        nf = len(feet)
        unit_foot = [feet.index(model.frames[f].name) for f in self._foot]
        hips = np.array([(oMt.inverse() * data.oMf[h]).translation for h in self._hip])
        # s = S^T vec(R^T (p_F - p_T)) + s0: S picks each unit's foot and axis, divided by n
        self._S = np.zeros((3 * nf, self.nu))
        for i, k in enumerate(unit_foot):
            self._S[3 * k : 3 * k + 3, i] = self._axis[i] / self.n
        self._s0 = -np.einsum("ij,ij->i", self._axis, hips) / self.n
        self._nf = nf

    def from_frames(
        self, R, p_trunk, w_trunk, alpha0_trunk, J_trunk, p_feet, v_trunk_lin, acc0_trunk_lin, J_feet, v_feet, acc0_feet
    ):
        """Strokes, ds/dq and stroke drift of all units at once from trunk and foot kinematics that a
        controller has already computed (world-aligned; ``acc0`` = classical accelerations at a = 0).

        The hip pivot is fixed on the trunk, so with e = p_F - p_T: r = R^T e - c_O,
        dr/dt = R^T (e_dot - w x e) = R^T (J_F - J_T + [e]x J_w) v, and the drift of r_ddot is
        R^T (e_ddot0 - alpha0 x e - 2 w x e_dot + w x (w x e)). Call :meth:`bind_feet` once first.
        Every foot is handled at once (a few batched array operations, no per-unit loop).
        """
        S = self._S
        e = p_feet - p_trunk  # (nf, 3)
        s = (e @ R).reshape(-1) @ S + self._s0
        # [e_i]x as a (nf, 3, 3) stack
        ex = np.zeros((self._nf, 3, 3))
        ex[:, 0, 1], ex[:, 0, 2], ex[:, 1, 2] = -e[:, 2], e[:, 1], -e[:, 0]
        ex[:, 1, 0], ex[:, 2, 0], ex[:, 2, 1] = e[:, 2], -e[:, 1], e[:, 0]
        rel = R.T @ (J_feet - J_trunk[:3] + ex @ J_trunk[3:])  # (nf, 3, nv)
        J = S.T @ rel.reshape(3 * self._nf, -1)
        Wt = skew(w_trunk).T  # rows: x @ [w]x^T = w x x
        e_dot = v_feet - v_trunk_lin
        drift_vec = acc0_feet - acc0_trunk_lin - e @ skew(alpha0_trunk).T - 2.0 * (e_dot @ Wt) + (e @ Wt) @ Wt
        drift = (drift_vec @ R).reshape(-1) @ S
        return s, J, drift

    def rod_speeds(self, model, data, v: np.ndarray) -> np.ndarray:
        return self.stroke_jacobian(model, data) @ v

    # -- statics --
    @staticmethod
    def torques(ds_dq: np.ndarray, forces_n: np.ndarray) -> np.ndarray:
        """Generalised forces tau = (ds/dq)^T F (virtual work)."""
        return ds_dq.T @ forces_n

    @staticmethod
    def forces(ds_dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Cylinder forces that produce the actuated part of ``tau`` (least squares on the
        actuated joints; exact when tau lies in the range of (ds/dq)^T)."""
        F, *_ = np.linalg.lstsq(ds_dq.T, tau, rcond=None)
        return F

    def force_bounds(self, rod_speed_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force-velocity envelope at the measured rod speeds."""
        return force_envelope(rod_speed_m_s, self.force_max_n, -self.force_min_n, self.rod_speed_max_m_s)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~10x more for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two (k, 3) arrays."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _frame_id(model, name: str, kind: str) -> int:
    """The frame ``name`` of Pinocchio type ``kind`` ("BODY": a link, "JOINT": a joint)."""
    import pinocchio as pin

    ftype = getattr(pin.FrameType, kind)
    if not model.existFrame(name, ftype):
        raise RobotError(f"frame {name!r} ({'link' if kind == 'BODY' else 'joint'}) not in the model")
    return model.getFrameId(name, ftype)
