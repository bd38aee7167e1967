"""The tests' reference for the controller's per-tick terms: everything the QP needs from
Pinocchio at one tick, written out readably (the controller generates them instead,
:mod:`wbc.compiled_terms`; the tests check the two agree entry by entry).

``TickTerms.update(q, v)`` runs one ``computeAllTerms`` (M, h, joint Jacobians), one
``forwardKinematics`` with zero acceleration (for the Jdot v drifts) and the frame placements; the
reference tasks and constraints (``reference_wbc.py``) only read the arrays it fills.
"""

from __future__ import annotations

import numpy as np

from robots.robot import Robot


class TickTerms:
    """Dynamics and kinematics of one robot at the current state (arrays reused across ticks)."""

    def __init__(self, robot: Robot) -> None:
        import pinocchio as pin

        self._pin = pin
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        nv = robot.nv
        self.nv, self.nu, self.nf = nv, robot.nu, len(robot.feet)
        self.foot_ids = [robot.model.getFrameId(f) for f in robot.feet]
        self.trunk_id = robot.model.getFrameId(robot.trunk_frame)
        self.hip_ids = [robot.model.getFrameId(f) for f in robot.hip_frames]
        self.M = np.zeros((nv, nv))
        self._lower = np.tril_indices(nv, -1)
        self._a0 = np.zeros(nv)  # zero acceleration: the drift terms Jdot v
        self.h = np.zeros(nv)
        self.B = np.zeros((nv, self.nu))
        self.J_feet = np.zeros((self.nf, 3, nv))  # world-aligned translational Jacobians
        self.dJv_feet = np.zeros((self.nf, 3))  # classical acceleration at a = 0
        self.p_feet = np.zeros((self.nf, 3))
        self.v_feet = np.zeros((self.nf, 3))
        self.J_trunk = np.zeros((6, nv))  # world-aligned: [linear; angular]
        self.dJv_trunk = np.zeros(6)
        self.trunk_rotation = np.eye(3)
        self.trunk_position = np.zeros(3)
        self.trunk_velocity = np.zeros(6)  # world-aligned [linear; angular]
        self.com = np.zeros(3)  # centre of mass (world, m) and its velocity (m/s)
        self.vcom = np.zeros(3)
        self.p_hips = np.zeros((len(self.hip_ids), 3))
        self.actuator_rates = np.zeros(self.nu)
        self.force_lo = np.zeros(self.nu)
        self.force_hi = np.zeros(self.nu)
        self.has_strokes = robot.actuation.has_strokes
        if self.has_strokes:
            robot.actuation.transmission.bind_feet(robot.model, tuple(robot.feet))
        self.strokes = np.zeros(self.nu)
        self.stroke_drift = np.zeros(self.nu)
        self.state_sum = np.zeros(1)  # sum of q and v: not finite when the state is not
        self.q = None
        self.v = None

    def update(self, q: np.ndarray, v: np.ndarray) -> TickTerms:
        pin = self._pin
        model, data = self.model, self.data
        self.q, self.v = q, v
        self.state_sum[0] = q.sum() + v.sum()
        pin.computeAllTerms(model, data, q, v)
        self.M[:] = data.M  # Pinocchio fills the upper triangle only
        self.M[self._lower] = self.M.T[self._lower]
        self.h[:] = data.nle
        self.com[:] = data.com[0]
        self.vcom[:] = data.vcom[0]
        pin.forwardKinematics(model, data, q, v, self._a0)
        pin.updateFramePlacements(model, data)
        lwa = pin.LOCAL_WORLD_ALIGNED
        for i, fid in enumerate(self.foot_ids):
            self.J_feet[i] = pin.getFrameJacobian(model, data, fid, lwa)[:3]
            self.dJv_feet[i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear
            self.p_feet[i] = data.oMf[fid].translation
        self.v_feet[:] = self.J_feet @ v
        tid = self.trunk_id
        self.J_trunk[:] = pin.getFrameJacobian(model, data, tid, lwa)
        acc = pin.getFrameClassicalAcceleration(model, data, tid, lwa)
        self.dJv_trunk[:3] = acc.linear
        self.dJv_trunk[3:] = acc.angular
        self.trunk_rotation[:] = data.oMf[tid].rotation
        self.trunk_position[:] = data.oMf[tid].translation
        self.trunk_velocity[:] = self.J_trunk @ v
        for i, fid in enumerate(self.hip_ids):
            self.p_hips[i] = data.oMf[fid].translation
        robot = self.robot
        act = robot.actuation
        if self.has_strokes:  # cylinders: from the foot and trunk kinematics above, all legs at once
            s, Js, drift = act.transmission.from_frames(
                self.trunk_rotation,
                self.trunk_position,
                self.trunk_velocity[3:],
                self.dJv_trunk[3:],
                self.J_trunk,
                self.p_feet,
                self.trunk_velocity[:3],
                self.dJv_trunk[:3],
                self.J_feet,
                self.v_feet,
                self.dJv_feet,
            )
            self.strokes[:] = s
            self.stroke_drift[:] = drift
            self.B[:] = Js.T
        else:
            self.B[:] = act.matrix(model, data, q)
        self.actuator_rates[:] = self.B.T @ v  # rod speeds / joint rates: tau^T v = u^T rates
        lo, hi = act.bounds_at_rates(self.actuator_rates)
        self.force_lo[:] = lo
        self.force_hi[:] = hi
        return self
