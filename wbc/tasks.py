"""Cost terms of the whole-body QP.

One contract: a task fills ``A`` (rows over the unscaled variables x = [a, f, u]) and ``b`` so that
its cost is ``|W (A x - b)|^2`` with the per-row weights ``W``; :class:`~wbc.qp.WholeBodyQP` adds
``A^T W^2 A`` and ``-A^T W^2 b`` to the Hessian and the gradient. A task at its target with zero
error asks for zero correction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.context import TickTerms
from wbc.layout import Layout
from wbc.reference import WbcReference


def rotation_error(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """World-frame rotation vector of R R_ref^T (log map), zero when R == R_ref."""
    E = R @ R_ref.T
    cos = np.clip(0.5 * (np.trace(E) - 1.0), -1.0, 1.0)
    angle = np.arccos(cos)
    w = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    if angle < 1e-9:
        return w
    return w * angle / np.sin(angle)


class Task:
    """Base: ``self.A``, ``self.b``, ``self.w`` are buffers that ``update`` fills each tick."""

    def __init__(self, layout: Layout, rows: int) -> None:
        self.layout = layout
        self.A = np.zeros((rows, layout.n))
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
        super().__init__(layout, 6)
        self.kp = np.array(gains.kp)
        self.kd = np.array(gains.kd)
        w = np.array(gains.weight, dtype=float)
        if planar:  # the rails hold y, roll and yaw
            w[[1, 3, 5]] = 0.0
        self.w[:] = w

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        e = np.empty(6)
        e[:3] = ref.trunk_position_m - terms.trunk_position
        e[3:] = -rotation_error(terms.trunk_rotation, ref.trunk_rotation)
        de = ref.trunk_velocity - terms.trunk_velocity
        self.A[:, self.layout.a] = terms.J_trunk
        self.b[:] = ref.trunk_acceleration + self.kp * e + self.kd * de - terms.dJv_trunk


class SwingFootTask(Task):
    """Swing feet follow their targets: J a + Jdot v = a_ref + kp (p_ref - p) + kd (v_ref - v)."""

    def __init__(self, layout: Layout, kp: float = 400.0, kd: float = 40.0, weight: float = 3.0) -> None:
        super().__init__(layout, 3 * layout.nf)
        self.kp, self.kd, self.weight = kp, kd, weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        a = self.layout.a
        for i in range(self.layout.nf):
            r = slice(3 * i, 3 * i + 3)
            swing = not ref.contact[i]
            self.w[r] = self.weight if swing else 0.0
            self.A[r, a] = terms.J_feet[i]
            self.b[r] = (
                ref.feet_acceleration[i]
                + self.kp * (ref.feet_position_m[i] - terms.p_feet[i])
                + self.kd * (ref.feet_velocity[i] - terms.v_feet[i])
                - terms.dJv_feet[i]
            )


class ContactForceTask(Task):
    """Stance forces follow the reference forces (template or OCP)."""

    def __init__(self, layout: Layout, weight: float = 1.0) -> None:
        super().__init__(layout, 3 * layout.nf)
        self.A[:, layout.f] = np.eye(3 * layout.nf)
        self.w[:] = weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        self.b[:] = ref.forces_n.reshape(-1)


class PostureTask(Task):
    """Joint accelerations toward a posture (weak; holds joints the other tasks leave free)."""

    def __init__(self, layout: Layout, n_root_v: int, kp: float = 100.0, kd: float = 20.0, weight: float = 0.1):
        nj = layout.nv - n_root_v
        super().__init__(layout, nj)
        self.n_root_v = n_root_v
        self.A[:, n_root_v : layout.nv] = np.eye(nj)
        self.kp, self.kd, self.weight = kp, kd, weight

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        if ref.joint_positions is None:
            self.w[:] = 0.0
            return
        self.w[:] = self.weight
        nq_root = terms.model.nq - (terms.nv - self.n_root_v)
        qj = terms.q[nq_root:]
        vj = terms.v[self.n_root_v :]
        self.b[:] = self.kp * (ref.joint_positions - qj) - self.kd * vj


class RegularisationTask(Task):
    """Small weights on every variable (scaled to their magnitudes) so the QP is strictly convex."""

    def __init__(self, layout: Layout, weights: np.ndarray) -> None:
        super().__init__(layout, layout.n)
        self.A[:] = np.eye(layout.n)
        self.w[:] = weights

    def update(self, terms: TickTerms, ref: WbcReference) -> None:
        pass
