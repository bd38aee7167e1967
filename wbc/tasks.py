"""Cost terms of the whole-body QP.

One contract: a task fills ``A`` (rows over the unscaled variables x = [a, f, u]) and ``b`` so that
its cost is ``|W (A x - b)|^2`` with the per-row weights ``W``; :class:`~wbc.qp.WholeBodyQP` adds
``A^T W^2 A`` and ``-A^T W^2 b`` to the Hessian and the gradient. A task at its target with zero
error asks for zero correction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc.context import TickTerms
from wbc.layout import Layout
from wbc.reference import WbcReference


def rotation_error(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """World-frame rotation vector of R R_ref^T (log map), zero when R == R_ref."""
    E = (R @ R_ref.T).tolist()
    cos = min(1.0, max(-1.0, 0.5 * (E[0][0] + E[1][1] + E[2][2] - 1.0)))
    angle = math.acos(cos)
    scale = 0.5 if angle < 1e-9 else 0.5 * angle / math.sin(angle)
    return np.array([E[2][1] - E[1][2], E[0][2] - E[2][0], E[1][0] - E[0][1]]) * scale


def rotation_error_sx(R, R_ref):
    """:func:`rotation_error` on CasADi SX matrices (the compiled assembly, :mod:`wbc.compiled_qp`)."""
    import casadi as ca

    E = ca.mtimes(R, R_ref.T)
    cos = ca.fmin(1.0, ca.fmax(-1.0, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)))
    angle = ca.fmax(ca.acos(cos), 1e-9)  # angle / sin(angle) -> 1 at zero, without 0 / 0
    scale = 0.5 * angle / ca.sin(angle)
    return ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) * scale


class Task:
    """Base: ``self.A``, ``self.b``, ``self.w`` are buffers that ``update`` fills each tick.

    ``A`` spans only the columns ``self.cols`` (a slice of x); a task whose A is the identity on its
    columns sets ``diagonal = True`` and leaves ``A`` empty (its cost is added to the diagonal).

    ``symbolic(T, R) -> (A, b, w)`` is the same computation on CasADi SX stand-ins for the terms and
    the reference (:class:`wbc.compiled_qp.SymbolicTick`; ``A`` is None for diagonal tasks), from
    which :mod:`wbc.compiled_qp` generates the compiled assembly. Tests check the two agree."""

    diagonal = False

    def __init__(self, layout: Layout, rows: int, cols: slice | None = None) -> None:
        self.layout = layout
        self.cols = cols if cols is not None else slice(0, layout.n)
        width = self.cols.stop - self.cols.start
        self.A = np.zeros((0 if self.diagonal else rows, width))
        self.b = np.zeros(rows)
        self.w = np.ones(rows)

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        raise NotImplementedError


@dataclass(frozen=True)
class TrunkGains:
    """Per-axis gains and weights of the trunk task, order [x, y, z, roll, pitch, yaw] (world)."""

    kp: tuple[float, ...] = (0.0, 100.0, 100.0, 200.0, 200.0, 100.0)  # 1/s^2 (x: speed only)
    kd: tuple[float, ...] = (10.0, 20.0, 20.0, 30.0, 30.0, 20.0)  # 1/s
    weight: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)


class TrunkTask(Task):
    """Trunk accelerations (world-aligned linear and angular) = reference + PD feedback."""

    def __init__(self, layout: Layout, gains: TrunkGains, planar: bool) -> None:
        super().__init__(layout, 6, layout.a)
        self.kp = np.array(gains.kp)
        self.kd = np.array(gains.kd)
        w = np.array(gains.weight, dtype=float)
        if planar:  # the rails hold y, roll and yaw
            w[[1, 3, 5]] = 0.0
        self.w0 = w
        self.w[:] = w

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        e = np.empty(6)
        e[:3] = ref.trunk_position_m - terms.trunk_position
        e[3:] = -rotation_error(terms.trunk_rotation, ref.trunk_rotation)
        de = ref.trunk_velocity - terms.trunk_velocity
        self.w[:] = self.w0 * ref.trunk_weight_scale
        self.A[:] = terms.J_trunk
        self.b[:] = ref.trunk_acceleration + self.kp * e + self.kd * de - terms.dJv_trunk

    def symbolic(self, T, R):
        import casadi as ca

        e = ca.vertcat(R.trunk_position - T.trunk_position, -rotation_error_sx(T.trunk_rotation, R.trunk_rotation))
        de = R.trunk_velocity - T.trunk_velocity
        b = R.trunk_acceleration + ca.DM(self.kp) * e + ca.DM(self.kd) * de - T.dJv_trunk
        return T.J_trunk, b, ca.DM(self.w0) * R.trunk_weight_scale


class SwingFootTask(Task):
    """Swing feet follow their targets: J a + Jdot v = a_ref + kp (p_ref - p) + kd (v_ref - v)."""

    def __init__(self, layout: Layout, kp: float = 400.0, kd: float = 40.0, weight: float = 3.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.a)
        self.kp, self.kd, self.weight = kp, kd, weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.w[:] = np.repeat(np.where(ref.contact, 0.0, self.weight), 3)
        self.A[:] = terms.J_feet.reshape(-1, self.layout.nv)
        self.b[:] = (
            ref.feet_acceleration
            + self.kp * (ref.feet_position_m - terms.p_feet)
            + self.kd * (ref.feet_velocity - terms.v_feet)
            - terms.dJv_feet
        ).reshape(-1)

    def symbolic(self, T, R):
        w = ca_repeat3((1.0 - R.contact) * self.weight)
        b = R.feet_acceleration + self.kp * (R.feet_position - T.p_feet) + self.kd * (R.feet_velocity - T.v_feet)
        return T.J_feet, b - T.dJv_feet, w


class ContactForceTask(Task):
    """Stance forces follow the reference forces (template or OCP)."""

    diagonal = True

    def __init__(self, layout: Layout, weight: float = 1.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.f)
        self.w[:] = weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.b[:] = ref.forces_n.reshape(-1)

    def symbolic(self, T, R):
        import casadi as ca

        return None, R.forces, ca.DM(self.w)


class PostureTask(Task):
    diagonal = True

    """Joint accelerations toward a posture (weak; holds joints the other tasks leave free)."""

    def __init__(
        self,
        layout: Layout,
        n_root_v: int,
        kp: float = 100.0,
        kd: float = 20.0,
        weight: float = 0.1,
        stance_weight: float | None = None,
        foot_joints: np.ndarray | None = None,
    ):
        nj = layout.nv - n_root_v
        super().__init__(layout, nj, slice(n_root_v, layout.nv))
        self.n_root_v = n_root_v
        self.kp, self.kd, self.weight = kp, kd, weight
        #: weight on the joints of legs in stance (None: ``weight``). There the foot constraint and
        #: the trunk motion already fix the joint accelerations, and a posture pull only bends the
        #: ground forces away from their reference
        self.stance_weight = weight if stance_weight is None else stance_weight
        #: (feet, joints) bool, which joints move which foot (:meth:`robots.robot.Robot.foot_joint_mask`);
        #: needed when ``stance_weight`` differs from ``weight``
        self.foot_joints = np.zeros((layout.nf, nj), dtype=bool) if foot_joints is None else foot_joints

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        if ref.joint_positions is None:
            self.w[:] = 0.0
            return
        self.w[:] = self.weight
        if self.stance_weight != self.weight and ref.contact.any():
            self.w[self.foot_joints[ref.contact].any(axis=0)] = self.stance_weight
        if ref.joint_weight_scale is not None:
            self.w *= ref.joint_weight_scale
        nq_root = terms.model.nq - (terms.nv - self.n_root_v)
        qj = terms.q[nq_root:]
        vj = terms.v[self.n_root_v :]
        self.b[:] = self.kp * (ref.joint_positions - qj) - self.kd * vj
        if ref.joint_velocities is not None:
            self.b += self.kd * ref.joint_velocities
        if ref.joint_accelerations is not None:
            self.b += ref.joint_accelerations

    def symbolic(self, T, R):
        """Absent feed-forwards are zeros in ``R``, an absent weight scale ones; no posture target
        turns the weight off."""
        qj, vj = T.q[T.q.shape[0] - (T.nv - self.n_root_v) :], T.v[self.n_root_v :]
        b = self.kp * (R.joint_positions - qj) - self.kd * vj + self.kd * R.joint_velocities + R.joint_accelerations
        import casadi as ca

        # 1 on a joint that moves a stance foot: min(1, sum over feet of contact_i * moves_ij)
        on_stance = ca.fmin(1.0, ca.mtimes(ca.DM(self.foot_joints.T.astype(float)), R.contact))
        w = self.weight + (self.stance_weight - self.weight) * on_stance
        return None, b, R.posture_on * w * R.joint_weight_scale


class RegularisationTask(Task):
    """Small weights on every variable (scaled to their magnitudes) so the QP is strictly convex."""

    diagonal = True

    def __init__(self, layout: Layout, weights: np.ndarray) -> None:
        super().__init__(layout, layout.n)
        self.w[:] = weights

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        pass

    def symbolic(self, T, R):
        import casadi as ca

        return None, ca.DM.zeros(self.layout.n), ca.DM(self.w)


class StanceFootTask(Task):
    """Soft version of the stance constraint (fallback QP): stance feet do not accelerate,
    J a + Jdot v = -kd v_foot, as a heavily weighted cost, so that the QP is always feasible."""

    def __init__(self, layout: Layout, kd: float = 50.0, weight: float = 30.0) -> None:
        super().__init__(layout, 3 * layout.nf, layout.a)
        self.kd, self.weight = kd, weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.w[:] = np.repeat(np.where(ref.contact, self.weight, 0.0), 3)
        self.A[:] = terms.J_feet.reshape(-1, self.layout.nv)
        self.b[:] = (-terms.dJv_feet - self.kd * terms.v_feet).reshape(-1)

    def symbolic(self, T, R):
        return T.J_feet, -T.dJv_feet - self.kd * T.v_feet, ca_repeat3(R.contact * self.weight)


def ca_repeat3(x):
    """Each entry of the column ``x`` three times (per-foot weights to per-component weights)."""
    import casadi as ca

    return ca.vec(ca.repmat(x.T, 3, 1))
