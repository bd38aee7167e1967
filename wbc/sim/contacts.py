"""Foot contacts measured in MuJoCo: which foot touches the floor and with what force."""

from __future__ import annotations

import numpy as np

from robots.robot import Robot


class FootContacts:
    def __init__(self, robot: Robot, threshold_n: float | None = None, model=None) -> None:
        """``model``: the plant's MuJoCo model (default the robot's own; terrain adds geoms)."""
        import mujoco

        self._mujoco = mujoco
        m = robot.mj_model if model is None else model
        self.robot = robot
        self.foot_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f) for f in robot.feet])
        if np.any(self.foot_geoms < 0):
            raise ValueError(f"MuJoCo model lacks foot geoms named {robot.feet}")
        #: foot index of each geom of the model (-1: not a foot)
        self._foot_of_geom = np.full(m.ngeom, -1, dtype=np.intp)
        self._foot_of_geom[self.foot_geoms] = np.arange(len(self.foot_geoms))
        self._foot_geom_list = self.foot_geoms.tolist()
        #: a foot is in contact when the floor pushes it with more than this (N)
        self.threshold_n = threshold_n if threshold_n is not None else 0.01 * robot.mass_kg * 9.81
        self._f6 = np.zeros(6)
        self.forces = np.zeros((len(robot.feet), 3))

    def measure(self, mj_model, mj_data) -> tuple[np.ndarray, np.ndarray]:
        """(contact flags (4,), world ground-reaction forces on the feet (4, 3)). The forces are
        this object's own array, overwritten by the next call.

        Every tick: the contacts' geom pairs are read once as an array (a contact struct per contact
        costs several microseconds through the bindings), and only the feet's contacts are visited,
        in MuJoCo's order (the same sums as visiting each contact)."""
        forces = self.forces
        forces[:] = 0.0
        if mj_data.ncon:
            contact = mj_data.contact
            geom = contact.geom  # (ncon, 2): geom1, geom2
            feet = self._foot_of_geom[geom]
            hits = np.flatnonzero((feet >= 0).any(axis=1))
            if hits.size:
                frames = contact.frame  # (ncon, 9): rows contact normal and tangents, world
                feet, geom2 = feet.tolist(), geom[:, 1].tolist()
                contact_force, f6, foot_geoms = self._mujoco.mj_contactForce, self._f6, self._foot_geom_list
                for k in hits.tolist():
                    i1, i2 = feet[k]
                    i = i1 if i1 >= 0 else i2
                    contact_force(mj_model, mj_data, k, f6)
                    f = frames[k].reshape(3, 3).T @ f6[:3]  # the force on geom2 from geom1 ...
                    # ... along the normal from geom1 to geom2: the force on the foot is +f if the foot is geom2
                    forces[i] += f if geom2[k] == foot_geoms[i] else -f
        return forces[:, 2] > self.threshold_n, forces
