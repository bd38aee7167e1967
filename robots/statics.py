"""Static equilibrium: actuator commands and foot forces that hold a pose on the ground."""

from __future__ import annotations

import numpy as np

from robots.robot import Robot


def static_actuator_forces(
    robot: Robot, q: np.ndarray, stance: tuple[bool, ...] = (True, True, True, True)
) -> tuple[np.ndarray, np.ndarray]:
    """(u, f): actuator commands (nu) and world-frame foot forces (4 x 3, zero off the ground) with
    g(q) = B(q) u + sum_i J_i(q)^T f_i, the foot forces as close as possible to an equal vertical
    share of the weight (weighted least-norm solution of the equality)."""
    import pinocchio as pin

    model, data = robot.model, robot.data
    robot.update_kinematics(q)
    g = pin.computeGeneralizedGravity(model, data, q)
    B = robot.actuation.matrix(model, data, q)
    legs = [i for i, s in enumerate(stance) if s]
    J = [pin.getFrameJacobian(model, data, robot.foot_frame_ids[i], pin.LOCAL_WORLD_ALIGNED)[:3] for i in legs]
    A = np.hstack([B, *[j.T for j in J]])
    weight = robot.mass_kg * 9.81
    x0 = np.concatenate([np.zeros(robot.nu), np.tile([0.0, 0.0, weight / len(legs)], len(legs))])
    # cost: forces at weight 1, commands at a small weight (they are fixed by the joint rows anyway)
    w2inv = np.concatenate([np.full(robot.nu, 1e6), np.ones(3 * len(legs))])
    AW = A * w2inv
    x = x0 + w2inv * (A.T @ np.linalg.solve(AW @ A.T + 1e-12 * np.eye(len(g)), g - A @ x0))
    u = x[: robot.nu]
    f = np.zeros((4, 3))
    f[legs] = x[robot.nu :].reshape(-1, 3)
    return u, f
