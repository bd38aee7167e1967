"""Reference source that holds a standing pose on all four feet (push recovery, start-up)."""

from __future__ import annotations

import numpy as np

from robots.robot import Robot
from robots.statics import static_actuator_forces
from wbc.controller import ReferenceSource
from wbc.reference import WbcReference


class StandingReference(ReferenceSource):
    def __init__(self, robot: Robot, q_stand: np.ndarray | None = None) -> None:
        self.robot = robot
        self.q_stand = robot.q_standing.copy() if q_stand is None else q_stand
        _, f = static_actuator_forces(robot, self.q_stand)
        self.ref = WbcReference(contact=np.ones(4, dtype=bool), forces_n=f)
        nr = robot.state_map.n_root_q
        self.ref.joint_positions = self.q_stand[nr:].copy()
        data = robot.model.createData()
        robot.update_kinematics(self.q_stand, data)
        tid = robot.trunk_frame_id
        self.ref.trunk_position_m = data.oMf[tid].translation.copy()
        self.ref.trunk_rotation = data.oMf[tid].rotation.copy()

    def reset(self, t, q, v) -> None:
        self.ref.feet_position_m = self.robot.foot_positions(q).copy()

    def reference(self, t, q, v, terms, contact) -> WbcReference:
        return self.ref
