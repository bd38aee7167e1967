"""Symbolic (CasADi SX) actuation for the OCP: ``tau = B(q) u``, actuator rates, limits and effort.

One class per actuation kind of :mod:`robots.actuation`, chosen by ``robot.actuation.kind`` through
:data:`SYMBOLIC_ACTUATION` (the builder never asks which robot it is):

* :class:`CylinderSX` -- hydraulic cylinders. Strokes ``s = axis . R_trunk^T (p_F - p_O) / n``
  (``CylinderUnit.axis``: ``+x`` for the ``_h`` unit, ``-z`` for ``_v``) from the SX frame kinematics of
  :mod:`ocp.dynamics`; ``B = (ds/dq)^T`` in the tangent space, differentiated through
  ``integrate(q, dv)`` at ``dv = 0``, so it holds for planar and free roots. Path constraints:
  stroke range, rod-speed range and the force-velocity envelope, effort: a hydraulic-power proxy.
* :class:`JointTorqueSX` -- electric joints: constant selection matrix ``B``, joint-speed limits.

Force-velocity envelope (``robots.hydraulics.force_envelope``): ``F <= F_push (1 - (s_dot+/s_dot_max)^2)``
and ``-F <= F_pull (1 - (s_dot-/s_dot_max)^2)`` with ``s_dot+ = max(s_dot, 0)``,
``s_dot- = max(-s_dot, 0)``. Both constraints hold for every sign of ``s_dot`` (against the motion the
full force remains). ``max(., 0)`` is replaced by the smooth ``(x + sqrt(x^2 + eps^2)) / 2``, which is
never below ``max(x, 0)``: the smooth envelope lies inside the true one.

Limit margin (``ProblemOptions.limit_margin``, m in (0, 1]): the one place the OCP's actuator limits
are scaled. Its force (torque) bounds are m times the robot's and its envelope is m times the one
above (``F <= m F_push (1 - ...)``); the supplies' stall force, the effort's normalisation and the
rod and joint speed limits stay the robot's.

Stroke margin (``ProblemOptions.stroke_margin``, f in [0, 0.5)): the OCP's cylinders keep f of their
stroke range free at each end (a plan that rests a leg on a cylinder's end stop leaves the closed
loop no travel to absorb a touch-down); joint motors have no strokes.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp import OcpError
from robots.actuation import ActuationKind
from robots.errors import choices_message

#: smoothing of max(s_dot, 0) in the force-velocity envelope (m/s)
ENVELOPE_SMOOTHING_M_S = 0.01

#: what an actuator's power costs (:meth:`CylinderSX.cost_power`): ``positive`` mechanical work
#: ``max(0, u sdot)``; a ``constant_pressure`` supply (cylinders: stall force on the side u pushes x
#: |sdot|, p_s A |sdot|); a ``load_sensing`` supply (cylinders: |u sdot|). Joint motors pay positive
#: work plus Joule losses (``(tau / K_m)^2``) for either supply.
POWER_MODELS = ("positive", "constant_pressure", "load_sensing")
#: smoothing of the stall force's switch between pull and push at u = 0, in units of the pull force
STALL_SWITCH_SMOOTHING = 0.01


@dataclass
class PathConstraint:
    """``lower <= expr <= upper`` at every node (expr: SX column, bounds: arrays of its size).

    ``velocity_bound`` (``v_index``, ``v_lower``, ``v_upper``, SI), when given, is the same constraint as
    bounds on single velocity components, ``v_lower <= v[v_index] <= v_upper``: the OCP then takes it as
    bounds on its velocity variables, not as rows (``PeriodicGaitProblem._path_velocity_bounds``).
    """

    name: str
    expr: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    velocity_bound: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def smooth_positive(x: ca.SX, eps: float) -> ca.SX:
    """``(x + sqrt(x^2 + eps^2)) / 2``: smooth, above ``max(x, 0)`` by at most ``eps / 2`` (at 0)."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def smooth_abs(x: ca.SX, eps: float) -> ca.SX:
    """``sqrt(x^2 + eps^2)``: smooth, above ``|x|`` by at most ``eps`` (at 0); ``2 smooth_positive(x) - x``."""
    return ca.sqrt(x * x + eps * eps)


def _check_power_model(model: str) -> None:
    if model not in POWER_MODELS:
        raise OcpError(choices_message("power model", model, POWER_MODELS))


def smooth_max(x: ca.SX, y: ca.SX, eps: float) -> ca.SX:
    """``(x + y) / 2 + sqrt(((x - y) / 2)^2 + eps^2)``: smooth, above ``max(x, y)`` by at most ``eps``."""
    half = 0.5 * (x - y)
    return 0.5 * (x + y) + ca.sqrt(half * half + eps * eps)


class CylinderSX:
    """Hydraulic cylinders of ``robot.actuation`` (a ``robots.actuation.CylinderActuation``)."""

    kind = ActuationKind.HYDRAULIC_CYLINDER

    def __init__(self, robot, dyn, margin: float = 1.0, stroke_margin: float = 0.0) -> None:
        act = robot.actuation
        t = act.transmission
        self.robot, self.dyn = robot, dyn
        self.margin = float(margin)
        self.stroke_margin = float(stroke_margin)
        self.nu = act.nu
        self.n = float(t.n)
        self.units = t.units
        self.limits = act.limits
        self.push_n = np.asarray(t.force_max_n, dtype=float)
        self.pull_n = -np.asarray(t.force_min_n, dtype=float)
        self.rod_speed_max = np.asarray(t.rod_speed_max_m_s, dtype=float)
        q = ca.SX.sym("q", dyn.nq)
        dv = ca.SX.sym("dv", dyn.nv)
        s = self._strokes(q)
        moved = self._strokes(dyn.expressions.integrate(q, dv))
        jac = ca.substitute(ca.jacobian(moved, dv), dv, ca.SX.zeros(dyn.nv))
        self.strokes = ca.Function("strokes", [q], [s], ["q"], ["s"])
        self.stroke_jacobian = ca.Function("stroke_jacobian", [q], [jac], ["q"], ["ds_dq"])

    def _strokes(self, q: ca.SX) -> ca.SX:
        e = self.dyn.expressions
        trunk = self.robot.trunk_frame
        rot = e.frame_rotation(trunk, q)
        out = []
        for unit in self.units:
            d = e.frame_position(unit.foot_frame, q) - e.frame_position(unit.hip_frame, q)
            r = ca.mtimes(rot.T, d) / self.n
            out.append(ca.dot(ca.DM(unit.axis), r))  # exactly r[0] or -r[2]: DM zeros drop out
        return ca.vertcat(*out)

    def matrix(self, q: ca.SX) -> ca.SX:
        """``B(q) = (ds/dq)^T`` (nv x nu)."""
        return self.stroke_jacobian(q).T

    def rates(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """Rod speeds ``s_dot = (ds/dq) v`` (m/s)."""
        return ca.mtimes(self.stroke_jacobian(q), v)

    def power(self, q: ca.SX, v: ca.SX, u: ca.SX) -> ca.SX:
        """Each cylinder's mechanical power ``F s_dot`` (W; positive: the cylinder does work)."""
        return u * self.rates(q, v)

    def displacements(self, q: ca.SX, q1: ca.SX, step: ca.SX, dt: ca.SX) -> ca.SX:
        """Each rod's travel over an interval from ``q`` to ``q1`` (m): the exact stroke change, which
        the rod-speed readings ``J(q) v dt`` match only to first order (the linkage's curvature)."""
        return self.strokes(q1) - self.strokes(q)

    def stall_force(self, u: ca.SX) -> ca.SX:
        """The force limit on the side ``u`` pushes (p_s times the chamber's area), the switch at u = 0
        smoothed over :data:`STALL_SWITCH_SMOOTHING` times the pull force (N)."""
        mean, half = 0.5 * (self.push_n + self.pull_n), 0.5 * (self.push_n - self.pull_n)
        width = STALL_SWITCH_SMOOTHING * self.pull_n
        return mean + half * u / ca.sqrt(u * u + width * width)

    def cost_power(self, model: str, u: ca.SX, rate: ca.SX, eps: float) -> ca.SX:
        """Each cylinder's costed power (W) at rod speeds ``rate``, by ``model`` (:data:`POWER_MODELS`):
        ``max(0, u sdot)``, ``F_stall(u) |sdot|`` or ``|u sdot|``, each smoothed within ``eps`` W."""
        _check_power_model(model)
        if model == "positive":
            return smooth_positive(u * rate, eps)
        if model == "constant_pressure":
            return smooth_abs(self.stall_force(u) * rate, eps)
        return smooth_abs(u * rate, eps)

    def force_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The OCP's force bounds (N): the limit margin times the robot's pull and push forces."""
        return -self.margin * self.pull_n, self.margin * self.push_n

    def path_constraints(self, q: ca.SX, v: ca.SX, u: ca.SX) -> list[PathConstraint]:
        s = self.strokes(q)
        sd = self.rates(q, v)
        eps = ENVELOPE_SMOOTHING_M_S
        pos = smooth_positive(sd, eps) / self.rod_speed_max
        neg = smooth_positive(-sd, eps) / self.rod_speed_max
        m = self.margin
        push = (u - m * self.push_n * (1.0 - pos * pos)) / self.push_n
        pull = (-u - m * self.pull_n * (1.0 - neg * neg)) / self.pull_n
        inf = np.full(self.nu, np.inf)
        lo, hi = np.asarray(self.limits.stroke_min_m, dtype=float), np.asarray(self.limits.stroke_max_m, dtype=float)
        keep = self.stroke_margin * (hi - lo)
        return [
            PathConstraint("stroke", s, lo + keep, hi - keep),
            PathConstraint("rod_speed", sd / self.rod_speed_max, -np.ones(self.nu), np.ones(self.nu)),
            PathConstraint("push_envelope", push, -inf, np.zeros(self.nu)),
            PathConstraint("pull_envelope", pull, -inf, np.zeros(self.nu)),
        ]

    def effort(self, q: ca.SX, v: ca.SX, u: ca.SX, power_weight: float, force_weight: float) -> ca.SX:
        """Hydraulic-power proxy ``sum (u s_dot / (F0 s_dot_max))^2`` plus ``sum (u / F0)^2``."""
        sd = self.rates(q, v)
        power = u * sd / (self.push_n * self.rod_speed_max)
        return power_weight * ca.sumsqr(power) + force_weight * ca.sumsqr(u / self.push_n)


class JointTorqueSX:
    """Joint-torque actuation (``robots.actuation.JointTorqueActuation``): ``B`` constant."""

    kind = ActuationKind.JOINT_TORQUE

    def __init__(self, robot, dyn, margin: float = 1.0, stroke_margin: float = 0.0) -> None:
        act = robot.actuation
        self.margin = float(margin)  # stroke_margin: joint motors have no strokes
        self.nu = act.nu
        self.B = np.asarray(act.B, dtype=float)
        self.v_index = np.asarray(act.v_index, dtype=int)
        self.limits = act.limits
        self.torque_max = np.maximum(np.abs(act.limits.force_min), np.abs(act.limits.force_max))
        self.robot_name = robot.name
        km = act.motor_constant_n_m_per_sqrt_w
        self.motor_constant = None if km is None else np.asarray(km, dtype=float)

    def matrix(self, q: ca.SX) -> ca.SX:
        return ca.DM(self.B)

    def rates(self, q: ca.SX, v: ca.SX) -> ca.SX:
        return ca.mtimes(ca.DM(self.B.T), v)

    def power(self, q: ca.SX, v: ca.SX, u: ca.SX) -> ca.SX:
        """Each motor's shaft power ``tau omega`` (W; positive: the motor does work)."""
        return u * self.rates(q, v)

    def displacements(self, q: ca.SX, q1: ca.SX, step: ca.SX, dt: ca.SX) -> ca.SX:
        """Each joint's travel over an interval (rad): ``dt B^T step``, exact for the integrator
        ``q1 = integrate(q, dt step)`` on the actuated (Euclidean) joints."""
        return dt * self.rates(q, step)

    def cost_power(self, model: str, u: ca.SX, rate: ca.SX, eps: float) -> ca.SX:
        """Each motor's costed power (W) at joint speeds ``rate``: ``max(0, tau omega)`` (smoothed
        within ``eps`` W), plus, for either supply (:data:`POWER_MODELS`), the Joule losses
        ``(tau / K_m)^2`` (the robot's motor constant; :class:`OcpError` without one)."""
        _check_power_model(model)
        out = smooth_positive(u * rate, eps)
        if model == "positive":
            return out
        if self.motor_constant is None:
            raise OcpError(
                f"robot {self.robot_name!r} states no motor constant, so its Joule losses are unknown; "
                "valid objectives for it: smooth, energy"
            )
        return out + (u / self.motor_constant) ** 2

    def force_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The OCP's torque bounds (N m): the limit margin times the robot's."""
        lo, hi = np.asarray(self.limits.force_min, float), np.asarray(self.limits.force_max, float)
        return self.margin * lo, self.margin * hi

    def path_constraints(self, q: ca.SX, v: ca.SX, u: ca.SX) -> list[PathConstraint]:
        """The joint-speed limits ``|B^T v| <= v_max``; with ``B`` a selection (one nonzero ``b`` per
        column) each is ``|v_i| <= v_max / |b|`` on one velocity component (its ``velocity_bound``)."""
        if self.limits.velocity_max is None:
            return []
        vmax = np.asarray(self.limits.velocity_max, dtype=float)
        return [
            PathConstraint(
                "joint_speed", self.rates(q, v) / vmax, -np.ones(self.nu), np.ones(self.nu), self._speed_bound(vmax)
            )
        ]

    def _speed_bound(self, vmax: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``|B^T v| <= vmax`` as bounds on single velocity components, or None when a column of ``B``
        has more than one nonzero (then it stays a row)."""
        index, limit = [], []
        for j in range(self.nu):
            nonzero = np.flatnonzero(self.B[:, j])
            if nonzero.size != 1:
                return None
            index.append(int(nonzero[0]))
            limit.append(vmax[j] / abs(self.B[nonzero[0], j]))
        if len(set(index)) != len(index):
            return None
        limit = np.asarray(limit)
        return np.asarray(index), -limit, limit

    def effort(self, q: ca.SX, v: ca.SX, u: ca.SX, power_weight: float, force_weight: float) -> ca.SX:
        """``sum (u / tau_max)^2`` (times ``force_weight + power_weight``: no hydraulics)."""
        return (force_weight + power_weight) * ca.sumsqr(u / self.torque_max)


#: actuation kind (``robot.actuation.kind``) -> symbolic model
SYMBOLIC_ACTUATION = {CylinderSX.kind: CylinderSX, JointTorqueSX.kind: JointTorqueSX}


def symbolic_actuation(robot, dyn, margin: float = 1.0, stroke_margin: float = 0.0) -> CylinderSX | JointTorqueSX:
    """The symbolic actuation model of ``robot`` (by its actuation kind), its limits scaled by ``margin``,
    ``stroke_margin`` of each cylinder's stroke range kept free at each end."""
    kind = robot.actuation.kind
    if kind not in SYMBOLIC_ACTUATION:
        raise OcpError(choices_message("actuation kind", kind, sorted(SYMBOLIC_ACTUATION)))
    return SYMBOLIC_ACTUATION[kind](robot, dyn, margin, stroke_margin)
