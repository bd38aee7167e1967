"""A moving stance foot's tick goes to the soft-contact QP (under the MPC: ``MpcSettings``
``qp_soft_above_foot_speed_m_s``; the QP alone never): a foot landing at 0.3-1.0 m/s is not held by
the hard stance rows, which asked it for 10-50 m/s^2 and put its pair's load on one foot
(docs/robustness.md, "The flat MPC run's falls")."""

import numpy as np
import pinocchio as pin
from conftest import standing_config

from robots.statics import static_actuator_forces
from wbc.controller import ReferenceSource, WholeBodyController
from wbc.qp import WbcConfig
from wbc.reference import WbcReference
from wbc.sources.predictive import MpcSettings


class Standing(ReferenceSource):
    """Four feet in stance where they are, the standing forces."""

    def __init__(self, robot, q) -> None:
        self.ref = WbcReference(contact=np.ones(4, dtype=bool))
        _, f0 = static_actuator_forces(robot, robot.q_standing)
        self.ref.forces_n = np.array(f0, dtype=float)
        self.ref.feet_position_m = robot.foot_positions(q).copy()
        self.ref.trunk_position_m = robot.foot_positions(q).mean(axis=0) + [0, 0, 0.5 * robot.leg_rest_length_m]
        self.ref.joint_positions = robot.q_standing[robot.state_map.n_root_q :]

    def reference(self, t, q, v, terms, contact):
        return self.ref


def _foot_velocity_state(robot, foot: int, v_foot: np.ndarray):
    q = robot.q_standing.copy()
    robot.update_kinematics(q)
    J = pin.getFrameJacobian(robot.model, robot.data, robot.model.getFrameId(robot.feet[foot]), pin.LOCAL_WORLD_ALIGNED)
    return q, np.linalg.pinv(J[:3]) @ v_foot


def test_a_moving_stance_foot_gets_the_soft_qp_and_a_still_one_the_hard(load_robot):
    robot = load_robot("pantograph", "free")
    assert WbcConfig().soft_above_foot_speed_m_s is None  # the QP alone: never
    vmax = MpcSettings().qp_soft_above_foot_speed_m_s
    assert vmax is not None and vmax > 0.0
    config = MpcSettings().qp_config(standing_config())
    q, v_still = _foot_velocity_state(robot, 0, np.zeros(3))
    _, v_moving = _foot_velocity_state(robot, 0, np.array([0.0, 0.0, -3.0 * vmax]))
    _, v_slow = _foot_velocity_state(robot, 0, np.array([0.0, 0.0, -0.5 * vmax]))
    ctl = WholeBodyController(robot, Standing(robot, q), config)
    alone = WholeBodyController(robot, Standing(robot, q), standing_config())
    for v, soft in ((v_still, False), (v_slow, False), (v_moving, True)):
        before = ctl.moving_soft
        u = ctl.step(0.0, q, v, np.ones(4, dtype=bool))
        assert ctl.moving_soft - before == int(soft)
        # the same tick through each QP: the command is the soft one's exactly when the foot moves
        ref = ctl.last_reference
        ctl.qp.assemble(ref)
        u_hard = ctl.qp.solve(warm_start=False).u.copy()
        ctl.fallback_qp.assemble(ref)
        u_soft = ctl.fallback_qp.solve(warm_start=False).u.copy()
        if soft:  # the two QPs part on a moving foot (by ~0.2 N of ~1 kN here: far above the solver tolerance)
            assert np.abs(u_hard - u_soft).max() > 1e-5 * (1.0 + np.abs(u_hard).max()), (u_hard, u_soft)
        picked, other = (u_soft, u_hard) if soft else (u_hard, u_soft)
        assert np.abs(u - picked).max() < 1e-2 * np.abs(u - other).max(), (soft, u, u_hard, u_soft)
        alone.step(0.0, q, v, np.ones(4, dtype=bool))
        assert alone.moving_soft == 0
