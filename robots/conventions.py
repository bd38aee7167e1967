"""The one place where Pinocchio's and MuJoCo's state conventions meet.

Pinocchio (what the OCP and the WBC compute in):
  planar root: q = [x, z, pitch, joints], v = [xd, zd, pitchd, joint rates] (composite PX, PZ, RY);
  free root:   q = [p_world (3), quaternion (x, y, z, w), joints],
               v = [linear velocity in the trunk frame, angular velocity in the trunk frame, rates].
MuJoCo (what the simulator integrates):
  planar root: slide x, slide z, hinge y on the trunk body -> same numbers as Pinocchio;
               (the root kinds, their coordinates and joint names: :mod:`robots.roots`)
  free root:   qpos = [p_world, quaternion (w, x, y, z), joints],
               qvel = [linear velocity in the world frame, angular velocity in the trunk frame, rates].
Joint order may differ between the two; joints are matched by name.

With ``qvel = T(q) v``:
  accelerations     qacc  = T a + Tdot v   (Tdot v = [R (omega x v_lin), 0] for a free root),
  generalised force tau_pin = T^T tau_mj,
  mass matrix       M_pin = T^T M_mj T,
  bias forces       h_pin = T^T (qfrc_bias + M_mj Tdot v)   -- not T^T qfrc_bias.
Pitch is the right-handed rotation about +y (world y points left): positive pitch is nose down.
"""

from __future__ import annotations

import math

import numpy as np

from robots.errors import RobotError
from robots.roots import Root


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x, the matrix with [w]x v = w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class StateMap:
    """Maps configurations, velocities, accelerations and generalised forces between the
    Pinocchio model and the MuJoCo model of one robot (see the module docstring)."""

    def __init__(self, model, mj_model, root: Root) -> None:
        import mujoco

        #: the root kind (:mod:`robots.roots`)
        self.root = root
        self.nq, self.nv = model.nq, model.nv
        if (mj_model.nq, mj_model.nv) != (model.nq, model.nv):
            raise RobotError(
                f"Pinocchio model (nq={model.nq}, nv={model.nv}) and MuJoCo model "
                f"(nq={mj_model.nq}, nv={mj_model.nv}) differ in size"
            )
        self.n_root_q, self.n_root_v = root.nq, root.nv
        # root joints in MuJoCo, in the root's coordinate order
        J = mujoco.mjtJoint
        sizes = {int(J.mjJNT_FREE): (7, 6), int(J.mjJNT_BALL): (4, 3), int(J.mjJNT_SLIDE): (1, 1)}
        sizes[int(J.mjJNT_HINGE)] = (1, 1)
        root_q, root_v, free = [], [], False
        for name in root.mujoco_joints:
            jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise RobotError(f"MuJoCo model has no {root.name} root joint {name!r}")
            kind = int(mj_model.jnt_type[jid])
            nq_j, nv_j = sizes[kind]
            free |= kind == int(J.mjJNT_FREE)
            root_q += range(mj_model.jnt_qposadr[jid], mj_model.jnt_qposadr[jid] + nq_j)
            root_v += range(mj_model.jnt_dofadr[jid], mj_model.jnt_dofadr[jid] + nv_j)
        if (len(root_q), len(root_v)) != (root.nq, root.nv) or free != (root.quaternion is not None):
            raise RobotError(f"MuJoCo root joints {root.mujoco_joints} do not make a {root.name} root")
        #: MuJoCo's free joint: quaternion (w, x, y, z) and world-frame linear velocity; other root
        #: joints hold the same numbers as Pinocchio's
        self._free = free
        # the other joints, matched by name (1-dof joints)
        q_idx, v_idx = list(root_q), list(root_v)
        for jid in range(2, model.njoints):
            name = model.names[jid]
            j = model.joints[jid]
            if j.nq != 1 or j.nv != 1:
                raise RobotError(f"joint {name!r}: only 1-dof joints below the root are supported")
            mj_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise RobotError(f"joint {name!r} of the Pinocchio model is missing in the MuJoCo model")
            q_idx.append(mj_model.jnt_qposadr[mj_id])
            v_idx.append(mj_model.jnt_dofadr[mj_id])
        #: pin index i -> mujoco qpos index q_idx[i] (and likewise for velocities)
        self.q_idx = np.array(q_idx)
        self.v_idx = np.array(v_idx)

    # -- configurations and velocities --
    def base_rotation(self, q: np.ndarray) -> np.ndarray:
        """Rotation of the trunk in the world (3x3) from a Pinocchio configuration."""
        return self.root.rotation(q)

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qpos = np.empty(self.nq)
        qvel = np.empty(self.nv)
        if not self._free:
            qpos[self.q_idx] = q
            qvel[self.v_idx] = v
            return qpos, qvel
        qm = np.array(q, dtype=float)
        qm[3:7] = [q[6], q[3], q[4], q[5]]  # xyzw -> wxyz
        vm = np.array(v, dtype=float)
        vm[0:3] = self.base_rotation(q) @ v[0:3]  # local -> world linear velocity
        qpos[self.q_idx] = qm
        qvel[self.v_idx] = vm
        return qpos, qvel

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(qpos, dtype=float)[self.q_idx]  # fancy indexing: new arrays
        v = np.asarray(qvel, dtype=float)[self.v_idx]
        if not self._free:
            return q, v
        # scalar code: this runs every control tick (numpy's small-array calls cost ~10x more)
        w, x, y, z = q[3:7].tolist()
        n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        x, y, z, w = x * n, y * n, z * n, w * n
        q[3:7] = (x, y, z, w)
        vx, vy, vz = v[0:3].tolist()  # world -> local: R^T v, R of quat_to_matrix_xyzw
        v[0] = (1 - 2 * (y * y + z * z)) * vx + 2 * (x * y + z * w) * vy + 2 * (x * z - y * w) * vz
        v[1] = 2 * (x * y - z * w) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z + x * w) * vz
        v[2] = 2 * (x * z + y * w) * vx + 2 * (y * z - x * w) * vy + (1 - 2 * (x * x + y * y)) * vz
        return q, v

    def velocity_matrix(self, q: np.ndarray) -> np.ndarray:
        """T(q) with qvel = T v (mujoco dof order from pinocchio tangent order)."""
        T = np.zeros((self.nv, self.nv))
        T[self.v_idx, np.arange(self.nv)] = 1.0
        if self._free:
            r = self.v_idx[0:3]
            T[np.ix_(r, [0, 1, 2])] = self.base_rotation(q)
        return T

    def tdot_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Tdot(q, v) v in the mujoco dof order (zero for a planar root)."""
        out = np.zeros(self.nv)
        if self._free:
            out[self.v_idx[0:3]] = self.base_rotation(q) @ np.cross(v[3:6], v[0:3])
        return out

    # -- accelerations and generalised forces --
    def acc_to_mujoco(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        return self.velocity_matrix(q) @ a + self.tdot_v(q, v)

    def acc_from_mujoco(self, q: np.ndarray, v: np.ndarray, qacc: np.ndarray) -> np.ndarray:
        return self.velocity_matrix(q).T @ (qacc - self.tdot_v(q, v))

    def force_from_mujoco(self, q: np.ndarray, qfrc: np.ndarray) -> np.ndarray:
        """tau_pin = T^T tau_mj."""
        return self.velocity_matrix(q).T @ qfrc

    def force_to_mujoco(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """tau_mj = T^{-T} tau_pin = T tau_pin (T is orthogonal: a rotation and a permutation)."""
        return self.velocity_matrix(q) @ tau

    def mass_matrix_from_mujoco(self, q: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
        T = self.velocity_matrix(q)
        return T.T @ M_mj @ T

    def bias_from_mujoco(self, q: np.ndarray, v: np.ndarray, qfrc_bias: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
        """h_pin = T^T (qfrc_bias + M_mj Tdot v)."""
        return self.velocity_matrix(q).T @ (qfrc_bias + M_mj @ self.tdot_v(q, v))
