"""The horizon problem condensed onto the forces: the states eliminated through the dynamics.

With ``x_{k+1} = A_k x_k + B_k f_k + c_k`` from ``x0``, the stacked states are
``X = G U + h`` (``G`` block lower triangular, ``h`` the free response), so the problem becomes a
dense QP over the stance forces ``U`` alone (MIT Cheetah 3's formulation):

    min 1/2 U^T H U + g^T U   s.t.  l <= C U <= u,  U_lo <= U <= U_hi
    H = 2 (G^T Q G + R),  g = 2 (G^T Q (h - X_ref) - R U_nom)

The rows are block diagonal (each stance foot's pyramid faces and actuator rows on its own forces).
For the solvers the variables are scaled to the robot's weight (``U = m g U_hat``) and each row to
unit norm, so that every entry is of order one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc.mpc.horizon import HorizonProblem


@dataclass(frozen=True, eq=False)
class CondensedQp:
    """The dense QP of one horizon problem in scaled variables ``U_hat = U / scale``."""

    H: np.ndarray
    g: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    #: force scale (N): the robot's weight
    scale: float
    #: (n_stance, 2): the step and the foot of each block of ``nc`` variables (and of each block of rows)
    keys: np.ndarray
    #: rows per stance foot
    rows_per_foot: int
    #: the prediction ``X = G U + h`` (unscaled): (N * nx, n) and (N * nx)
    G: np.ndarray
    h: np.ndarray

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def m(self) -> int:
        return self.C.shape[0]


def condense(problem: HorizonProblem) -> CondensedQp:
    """The condensed, scaled QP of ``problem`` (see the module docstring)."""
    model, plan = problem.model, problem.plan
    N, nx, nc = problem.steps, model.nx, model.nc
    nuf = model.n_feet * nc
    n = problem.n_forces
    var = problem.variables
    ends = np.concatenate([[0], np.cumsum(plan.stance.sum(axis=1) * nc)])
    A, B, c = problem.dynamics.A, problem.dynamics.B, problem.dynamics.c
    Bs = B.transpose(1, 0, 2).reshape(nx, N * nuf)[:, var]  # (nx, n): each step's stance columns
    G = np.zeros((N, nx, n))
    h = np.zeros((N, nx))
    x = problem.x0
    for k in range(N):
        lo, hi = ends[k], ends[k + 1]
        if k:
            G[k, :, :lo] = A[k] @ G[k - 1, :, :lo]
        G[k, :, lo:hi] = Bs[:, lo:hi]
        x = A[k] @ x + c[k]
        h[k] = x
    G = G.reshape(N * nx, n)
    h = h.ravel()
    s = model.weight_n
    GQ = G.T * np.tile(problem.q, N)
    H = 2.0 * (GQ @ G)
    H[np.diag_indices(n)] += 2.0 * problem.r
    u_nom = problem.u_nom.ravel()[var]
    g = 2.0 * (GQ @ (h - problem.x_ref.ravel()) - problem.r * u_nom)

    steps, feet = np.nonzero(plan.stance)
    count = len(steps)
    blocks = [np.broadcast_to(problem.pyramid, (count, *problem.pyramid.shape))]
    lower = [np.full((count, problem.pyramid.shape[0]), -np.inf)]
    upper = [np.zeros((count, problem.pyramid.shape[0]))]
    if problem.actuator_matrix is not None:
        blocks.append(problem.actuator_matrix[steps, feet])
        lower.append(problem.actuator_lower[steps, feet])
        upper.append(problem.actuator_upper[steps, feet])
    blocks = np.concatenate(blocks, axis=1) * s  # (count, rows, nc), scaled variables
    lower = np.concatenate(lower, axis=1)
    upper = np.concatenate(upper, axis=1)
    norms = np.linalg.norm(blocks, axis=2)
    blocks = blocks / norms[:, :, None]
    rpf = blocks.shape[1]
    C = np.zeros((count * rpf, n))
    rows = np.arange(count)[:, None, None] * rpf + np.arange(rpf)[None, :, None]
    cols = np.arange(count)[:, None, None] * nc + np.arange(nc)[None, None, :]
    C[np.broadcast_to(rows, blocks.shape).ravel(), np.broadcast_to(cols, blocks.shape).ravel()] = blocks.ravel()
    u_lo = np.full(nc, -np.inf)
    u_hi = np.full(nc, np.inf)
    u_lo[-1], u_hi[-1] = problem.normal_min_n / s, problem.normal_max_n / s
    return CondensedQp(
        H=H * (s * s),
        g=g * s,
        C=C,
        lower=(lower / norms).ravel(),
        upper=(upper / norms).ravel(),
        u_lower=np.tile(u_lo, count),
        u_upper=np.tile(u_hi, count),
        scale=s,
        keys=np.stack([steps, feet], axis=1),
        rows_per_foot=rpf,
        G=G,
        h=h,
    )
