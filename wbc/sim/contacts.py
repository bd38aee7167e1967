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
        self._lookup = {int(g): i for i, g in enumerate(self.foot_geoms)}
        #: a foot is in contact when the floor pushes it with more than this (N)
        self.threshold_n = threshold_n if threshold_n is not None else 0.01 * robot.mass_kg * 9.81
        self._f6 = np.zeros(6)
        self.forces = np.zeros((len(robot.feet), 3))

    def measure(self, mj_model, mj_data) -> np.ndarray:
        """(contact flags (4,), world ground-reaction forces on the feet (4, 3))."""
        self.forces[:] = 0.0
        for k in range(mj_data.ncon):
            c = mj_data.contact[k]
            i = self._lookup.get(int(c.geom1), self._lookup.get(int(c.geom2)))
            if i is None:
                continue
            self._mujoco.mj_contactForce(mj_model, mj_data, k, self._f6)
            frame = c.frame.reshape(3, 3)  # rows: contact normal and tangents, world
            f = frame.T @ self._f6[:3]  # force on geom2 from geom1... sign fixed below
            # the normal points from geom1 to geom2: the force on the foot is +f if the foot is geom2
            self.forces[i] += f if int(c.geom2) == int(self.foot_geoms[i]) else -f
        return self.forces[:, 2] > self.threshold_n, self.forces
