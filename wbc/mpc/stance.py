"""What a stance leg allows the trunk: the kinematic rows of the feet's Jacobians without joint columns.

A stance foot stays where it is: ``J_root v_root + J_joints qdot = 0`` (translational, world axes).
Where the leg's joint columns ``J_joints`` (3 x n_joints) do not span the three directions, each
direction ``n`` of their left null space (``n^T J_joints = 0``) leaves a row on the trunk alone:
``n^T (v_c + omega x r) = 0`` with ``v_c`` the CoM's velocity, ``omega`` the trunk's angular velocity
(world) and ``r`` the foot's contact point relative to the CoM (the legs' own motion lumped into
the body, as the single rigid body does). The pantograph's legs have no abduction: one row per
foot, ``n`` the trunk's sideways axis, ``v_y + h w_x +- d w_z = 0`` at the standing pose; a leg
with abduction (solo12) spans all three and gives none.

:func:`leg_null_directions` finds the directions from the robot's foot Jacobians at the current
configuration (in the trunk frame, so that a step's rows turn with its reference attitude);
:func:`stance_twist_rows` makes them rows on the predicted states of each stance step, weighted:
the horizon problem adds ``sum_k |K_k x_{k+1}|^2`` to its cost (:mod:`wbc.mpc.condensed`).
"""

from __future__ import annotations

import numpy as np

#: a singular value of a leg's joint columns below this (m/rad) is a missing direction: only
#: structural zeros (a leg's singular stretched pose keeps some 1e-3)
NULL_TOLERANCE_M = 1e-7


def leg_null_directions(J_feet: np.ndarray, n_root_v: int, trunk_rotation: np.ndarray) -> np.ndarray:
    """(n_feet, n_rows, 3): per foot the unit directions (trunk frame) in which its joints cannot
    move it, the left null space of its translational Jacobian's joint columns (``J_feet``:
    (n_feet, 3, nv), world axes; columns from ``n_root_v`` on are the joints'). ``n_rows`` is the
    smallest count over the feet (0 for legs that span the three directions)."""
    J = np.asarray(J_feet, dtype=float)[:, :, n_root_v:]
    U, sigma, _ = np.linalg.svd(J)  # U (n_feet, 3, 3), sigma (n_feet, min(3, n_joints))
    rank = (sigma > NULL_TOLERANCE_M).sum(axis=1) if sigma.size else np.zeros(len(J), dtype=int)
    n_rows = int(3 - rank.max()) if len(J) else 0
    if n_rows <= 0:
        return np.zeros((len(J), 0, 3))
    world = U[:, :, 3 - n_rows :].transpose(0, 2, 1)  # (n_feet, n_rows, 3): the last left singular vectors
    return world @ np.asarray(trunk_rotation, dtype=float)  # rows n^T R: the directions in the trunk frame


def twist_row(direction_world: np.ndarray, point_m: np.ndarray) -> np.ndarray:
    """The row ``[n, r x n]`` on ``(v_c, omega)`` (world) of a foot at ``point_m`` from the CoM that
    cannot move along ``n``: ``n . (v_c + omega x r) = n . v_c + (r x n) . omega``."""
    n, r = np.asarray(direction_world, dtype=float), np.asarray(point_m, dtype=float)
    n, r = np.broadcast_arrays(n, r)
    out = np.empty((*n.shape[:-1], 6))
    out[..., :3] = n
    # r x n by components (np.cross is a third of the rows' cost)
    out[..., 3] = r[..., 1] * n[..., 2] - r[..., 2] * n[..., 1]
    out[..., 4] = r[..., 2] * n[..., 0] - r[..., 0] * n[..., 2]
    out[..., 5] = r[..., 0] * n[..., 1] - r[..., 1] * n[..., 0]
    return out


def stance_twist_rows(
    model,
    plan,
    reference: np.ndarray,
    directions: np.ndarray,
    weight: float,
) -> np.ndarray | None:
    """(N, n_feet * n_rows, nx): the weighted rows on ``x_{k+1}`` of every foot in stance at step k
    (zero rows for feet in swing); None when the legs leave no direction or the model has none of
    the rows' axes.

    ``directions`` (n_feet, n_rows, 3) in the trunk frame (:func:`leg_null_directions`), turned with
    step k+1's reference attitude; the contact point is the plan's foothold relative to the
    reference CoM of step k+1; ``weight`` (per (m/s)^2) multiplies the squared row."""
    from wbc.mpc.model import rotation_zyx

    directions = np.asarray(directions, dtype=float)
    if directions.shape[1] == 0:
        return None
    N, nf = plan.stance.shape
    p_ref, euler, _, _ = model.unpack(reference)
    # the plan's points are relative to the CoM of step k (row 0: the measured one, the reference's row 0)
    points = plan.contact_points_m - (p_ref[1:] - p_ref[:-1])[:, None, :]
    R = rotation_zyx(euler[1:].T).transpose(2, 0, 1)  # (N, 3, 3)
    world = np.einsum("kij,fsj->kfsi", R, directions)  # (N, n_feet, n_rows, 3)
    rows3 = twist_row(world, points[:, :, None, :])  # (N, n_feet, n_rows, 6): on (v, omega) 3-D
    rows3 *= (np.sqrt(weight) * plan.stance)[:, :, None, None]
    t, r = list(model.axes.translation), list(model.axes.rotation)
    out = np.zeros((N, nf * directions.shape[1], model.nx))
    flat = rows3.reshape(N, -1, 6)
    out[:, :, model.velocity] = flat[:, :, t]
    out[:, :, model.angular_velocity] = flat[:, :, [3 + i for i in r]]
    # on rails the rows lie on axes the model does not have: rounding's leftovers, dropped
    out[np.linalg.norm(out, axis=2) <= 1e-9 * np.sqrt(weight)] = 0.0
    return out if out.any() else None
