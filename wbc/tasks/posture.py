"""Joint accelerations toward a posture (weak; holds joints the other tasks leave free)."""

from __future__ import annotations

import numpy as np

from wbc.layout import Layout
from wbc.tasks.base import Residual, Task


class PostureTask(Task):
    """a_j = kp (q_ref - q_j) + kd (v_ref - v_j) + a_ref on the joints below the root. Absent
    feed-forwards are zero, an absent weight scale one; no posture target turns the weight off."""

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

    @classmethod
    def from_setup(cls, setup) -> PostureTask:
        cfg, robot = setup.config, setup.robot
        return cls(
            setup.layout,
            robot.state_map.n_root_v,
            weight=cfg.posture_weight,
            stance_weight=cfg.posture_stance_weight,
            foot_joints=robot.foot_joint_mask(),
        )

    def symbolic(self, T, R) -> Residual:
        import casadi as ca

        qj, vj = T.q[T.q.shape[0] - (T.nv - self.n_root_v) :], T.v[self.n_root_v :]
        b = self.kp * (R.joint_positions - qj) - self.kd * vj + self.kd * R.joint_velocities + R.joint_accelerations
        # 1 on a joint that moves a stance foot: min(1, sum over feet of contact_i * moves_ij)
        on_stance = ca.fmin(1.0, ca.mtimes(ca.DM(self.foot_joints.T.astype(float)), R.contact))
        w = self.weight + (self.stance_weight - self.weight) * on_stance
        return Residual(None, b, R.posture_on * w * R.joint_weight_scale)
