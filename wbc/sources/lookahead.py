"""The parts of a source's MPC horizon (:class:`wbc.sources.predictive.Horizon`) that do not depend
on the source: which feet are in stance along a stride clock, where the feet push, and a periodic
trunk motion under nominal forces. Gait mode (:mod:`wbc.sources.gait`) and template mode
(:mod:`wbc.sources.template`) build their horizons from these.

Times are steps of ``dt_s`` from now: step ``k`` spans ``[k dt, (k + 1) dt)``; a stance is judged at
the step's midpoint, as :meth:`ocp.schedule.ContactSchedule.stance_table` judges its nodes.
"""

from __future__ import annotations

import numpy as np


def stance_along(
    touchdown: np.ndarray,
    duty: np.ndarray,
    phase: float,
    period_s: float,
    dt_s: float,
    steps: int,
    contact_now: np.ndarray,
) -> np.ndarray:
    """(steps, n_feet) bool: foot ``i`` is in stance over step ``k`` when the stride phase at the
    step's midpoint, ``phase + (k + 1/2) dt / period``, is within ``duty[i]`` after its touch-down
    phase ``touchdown[i]`` (fractions of the stride); step 0 is the measured ``contact_now``."""
    mid = phase + (np.arange(steps) + 0.5) * dt_s / period_s
    stance = ((mid[:, None] - np.asarray(touchdown, dtype=float)[None]) % 1.0) < np.asarray(duty, dtype=float)[None]
    stance[0] = contact_now
    return stance


def ground_points(terms, foot_radius_m: float) -> np.ndarray:
    """The feet's ground contact points now (world, n_feet x 3, m): the foot centres one radius lower."""
    feet = np.asarray(terms.p_feet, dtype=float).copy()
    feet[:, 2] -= foot_radius_m
    return feet


def ground_height(points_m: np.ndarray, contact: np.ndarray) -> float:
    """The ground's height under the stance feet (their mean; 0 with none down)."""
    return float(points_m[contact, 2].mean()) if contact.any() else 0.0


def footholds_along(
    stance: np.ndarray, contact_now: np.ndarray, points_m: np.ndarray, landing_m: np.ndarray
) -> np.ndarray:
    """(steps, n_feet, 3): where each foot pushes over each step: a foot in stance now stays where it
    stands (``points_m``) until it lifts off; a stance to come is at ``landing_m[k, i]`` of the step
    ``k`` it begins at, and stays there (zero in swing)."""
    steps, n = stance.shape
    out = np.zeros((steps, n, 3))
    for i in range(n):
        current = points_m[i] if contact_now[i] else None
        for k in range(steps):
            if not stance[k, i]:
                current = None
                continue
            if current is None:
                current = landing_m[k, i]
            out[k, i] = current
    return out


def periodic_motion(acceleration: np.ndarray, dt_s: float, stride_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity offsets (N + 1 rows) of a motion under ``acceleration`` (N rows, held
    over each step) that returns to its start after ``stride_steps`` steps: the velocity's constant
    chosen so that the position does (a periodic motion's), both without their mean over that stride.
    Add the mean position and velocity one wants."""
    a = np.asarray(acceleration, dtype=float)
    n = a.shape[0]
    m = max(1, min(int(stride_steps), n))
    v = np.concatenate([np.zeros((1, *a.shape[1:])), np.cumsum(a, axis=0) * dt_s])
    dp = (v[:-1] + 0.5 * a * dt_s) * dt_s  # each step's travel
    v -= dp[:m].sum(axis=0) / (m * dt_s)  # no net travel over the stride
    dp = (v[:-1] + 0.5 * a * dt_s) * dt_s
    p = np.concatenate([np.zeros((1, *a.shape[1:])), np.cumsum(dp, axis=0)])
    return p - p[:m].mean(axis=0), v
