"""The whole-body QP: built once as an object with fixed dimensions, updated and solved every tick
by ProxSuite (dense, warm-started from the previous tick).

    min_x  sum_tasks |W (A x - b)|^2
    s.t.   M a + h = B u + sum J^T f,  stance feet do not accelerate,            (equalities)
           friction pyramid, normal-force bounds, actuator envelope, stroke limits (inequalities)

Variables are scaled internally (forces by m g, actuator commands by their largest limit) so that
the problem is well conditioned; :class:`WbcSolution` returns them in SI units.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.constraints import ActuatorForces, ContactState, Dynamics, FrictionPyramid, StrokeLimits
from wbc.context import TickTerms
from wbc.layout import Layout
from wbc.reference import WbcReference
from wbc.tasks import (
    ContactForceTask,
    PostureTask,
    RegularisationTask,
    StanceFootTask,
    SwingFootTask,
    TrunkGains,
    TrunkTask,
)


@dataclass(frozen=True)
class WbcConfig:
    """Weights and gains of the whole-body QP (SI units)."""

    friction: float | None = None  # None: the robot's (0.8)
    #: friction pyramid inscribed in the cone: mu_pyramid = mu / sqrt(2) keeps forces inside the cone
    inscribe_pyramid: bool = True
    normal_force_min_n: float = 0.0
    normal_force_max_fraction_of_weight: float = 3.0
    trunk: TrunkGains = field(default_factory=TrunkGains)
    trunk_weight: float = 1.0
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    swing_weight: float = 3.0
    #: weight per newton of force-reference error, relative to 1 m/s^2 of trunk error: w = c / (m g)
    force_weight: float = 10.0
    posture_weight: float = 0.1
    #: posture weight on the joints of stance legs (None: ``posture_weight``)
    posture_stance_weight: float | None = None
    stance_drift_kd: float = 50.0
    stroke_horizon_s: float = 0.02
    regularisation: float = 1e-3
    eps_abs: float = 1e-6
    max_iter: int = 200
    #: stance feet as a weighted cost instead of equalities: always feasible (the fallback QP)
    soft_contacts: bool = False
    soft_contact_weight: float = 30.0


@dataclass
class WbcSolution:
    a: np.ndarray
    f: np.ndarray  # (nf, 3) world ground-reaction forces
    u: np.ndarray
    ok: bool
    status: str
    iterations: int
    solve_us: float
    assemble_us: float


def contact_structure(robot: Robot, samples: int = 3) -> tuple[np.ndarray, bool]:
    """Which world directions each foot can never move in (zero Jacobian rows at random states), and
    whether the four stance feet's Jacobian is rank deficient (e.g. legs without abduction)."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    moving = np.zeros((len(robot.feet), 3), dtype=bool)
    deficient = False
    for _ in range(samples):
        q = robot.q_standing.copy()
        nr = robot.state_map.n_root_q
        q[nr:] += rng.normal(scale=0.1, size=model.nq - nr)
        robot.update_kinematics(q, data)
        J = np.array(
            [pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3] for f in robot.feet]
        )
        moving |= np.abs(J).max(axis=2) > 1e-12
        rows = J.reshape(-1, model.nv)[moving.reshape(-1)]
        deficient |= np.linalg.matrix_rank(rows) < rows.shape[0]
    return ~moving, bool(deficient)


class WholeBodyQP:
    def __init__(self, robot: Robot, config: WbcConfig | None = None, terms: TickTerms | None = None) -> None:
        import proxsuite

        self._proxsuite = proxsuite
        self.robot = robot
        self.config = cfg = config or WbcConfig()
        L = self.layout = Layout(robot.nv, len(robot.feet), robot.nu)
        weight = robot.mass_kg * 9.81
        mu = cfg.friction if cfg.friction is not None else robot.friction
        if cfg.inscribe_pyramid:
            mu = mu / np.sqrt(2.0)
        lim = robot.limits
        self.u_scale = float(max(np.max(np.abs(lim.force_min)), np.max(np.abs(lim.force_max))))
        self.f_scale = weight
        self.D = np.concatenate([np.ones(L.nv), np.full(3 * L.nf, self.f_scale), np.full(L.nu, self.u_scale)])
        planar = robot.root == "planar"
        trunk = TrunkTask(L, cfg.trunk, planar)
        trunk.w0 = trunk.w0 * cfg.trunk_weight
        self.tasks = [
            trunk,
            SwingFootTask(L, cfg.swing_kp, cfg.swing_kd, cfg.swing_weight),
            ContactForceTask(L, cfg.force_weight / weight),
            PostureTask(
                L, robot.state_map.n_root_v, weight=cfg.posture_weight, stance_weight=cfg.posture_stance_weight
            ),
            RegularisationTask(L, cfg.regularisation / self.D),
        ]
        if cfg.soft_contacts:
            self.tasks.append(StanceFootTask(L, cfg.stance_drift_kd, cfg.soft_contact_weight))
            self.equalities = [Dynamics(L)]
        else:
            fixed, deficient = contact_structure(robot)
            self.equalities = [Dynamics(L), ContactState(L, cfg.stance_drift_kd, fixed, deficient)]
        self.inequalities = [
            FrictionPyramid(
                L,
                mu,
                cfg.normal_force_min_n,
                cfg.normal_force_max_fraction_of_weight * weight,
                zero_in_swing=cfg.soft_contacts,
            ),
            ActuatorForces(L),
        ]
        if lim.stroke_min_m is not None:
            self.inequalities.append(StrokeLimits(L, lim.stroke_min_m, lim.stroke_max_m, cfg.stroke_horizon_s))
        self.n = L.n
        self.n_eq = sum(c.A.shape[0] for c in self.equalities)
        self.n_in = sum(c.C.shape[0] for c in self.inequalities)
        self.H = np.zeros((self.n, self.n))
        self.g = np.zeros(self.n)
        self.A = np.zeros((self.n_eq, self.n))
        self.b = np.zeros(self.n_eq)
        self.C = np.zeros((self.n_in, self.n))
        self.l = np.zeros(self.n_in)
        self.u = np.zeros(self.n_in)
        r = 0
        for c in self.inequalities:  # constant rows are scaled once
            k = c.C.shape[0]
            self.C[r : r + k] = c.C * self.D
            r += k
        self._diag = np.zeros(self.n)
        self._di = np.diag_indices(self.n)
        self._DD = np.outer(self.D, self.D)
        self.terms = terms if terms is not None else TickTerms(robot)
        self._qp = None
        self.retries = 0  # cold re-solves after a failed warm-started one
        self.last_solution: WbcSolution | None = None

    # -- build --
    def update(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> None:
        """Pinocchio terms at (q, v), then every task and constraint, then the scaled matrices."""
        self.terms.update(q, v)
        self.assemble(ref)

    def assemble(self, ref: WbcReference) -> None:
        terms, D = self.terms, self.D
        H, g = self.H, self.g
        H[:] = 0.0
        g[:] = 0.0
        diag = self._diag
        diag[:] = 0.0
        for task in self.tasks:
            task.update(terms, ref)
            c = task.cols
            w2 = task.w * task.w
            if task.diagonal:
                diag[c] += w2
                g[c] -= w2 * task.b
            else:
                WA = task.A * w2[:, None]
                H[c, c] += task.A.T @ WA
                g[c] -= WA.T @ task.b
        H[self._di] += diag
        H *= self._DD
        g *= D
        r = 0
        for c in self.equalities:
            c.update(terms, ref)
            k = c.A.shape[0]
            np.multiply(c.A, D, out=self.A[r : r + k])
            self.b[r : r + k] = c.b
            r += k
        r = 0
        for c in self.inequalities:
            c.update(terms, ref)
            k = c.C.shape[0]
            if not c.constant_matrix:
                np.multiply(c.C, D, out=self.C[r : r + k])
            self.l[r : r + k] = c.l
            self.u[r : r + k] = c.u
            r += k

    # -- solve --
    def _new_solver(self, warm_start: bool):
        px = self._proxsuite.proxqp
        qp = px.dense.QP(self.n, self.n_eq, self.n_in)
        st = qp.settings
        st.eps_abs = self.config.eps_abs
        st.eps_rel = 0.0
        st.max_iter = self.config.max_iter
        st.verbose = False
        # the default infeasibility thresholds (1e-4) give false "primal infeasible" verdicts on
        # these well-scaled but degenerate (swing feet: many active bounds) problems
        st.eps_primal_inf = 1e-9
        st.eps_dual_inf = 1e-9
        st.initial_guess = (
            px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT if warm_start else px.InitialGuess.NO_INITIAL_GUESS
        )
        qp.init(self.H, self.g, self.A, self.b, self.C, self.l, self.u)
        return qp

    def solve(self, warm_start: bool = True) -> WbcSolution:
        """Warm-started update of the persistent solver (the preconditioner is kept: recomputing it
        costs ~20x a solve). If that fails, one cold solve with a fresh preconditioner follows."""
        t0 = time.perf_counter()
        if self._qp is None or not warm_start:
            self._qp = self._new_solver(warm_start)
        else:
            self._qp.update(self.H, self.g, self.A, self.b, self.C, self.l, self.u)
        self._qp.solve()
        ok, status = self._status()
        if not ok and warm_start:
            self.retries += 1
            self._qp = self._new_solver(warm_start=True)
            self._qp.solve()
            ok, status = self._status()
        solve_us = (time.perf_counter() - t0) * 1e6
        res = self._qp.results
        x = res.x * self.D
        a, f, u = self.layout.split(x)
        sol = WbcSolution(a.copy(), f.copy(), u.copy(), ok, status, int(res.info.iter), solve_us, 0.0)
        if not ok:
            self._qp = None  # the next tick starts cold
        self.last_solution = sol
        return sol

    def _status(self) -> tuple[bool, str]:
        res = self._qp.results
        status = str(res.info.status).split(".")[-1]
        return status == "PROXQP_SOLVED" and bool(np.all(np.isfinite(res.x))), status

    def step(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcSolution:
        t0 = time.perf_counter()
        self.update(q, v, ref)
        t1 = time.perf_counter()
        sol = self.solve()
        sol.assemble_us = (t1 - t0) * 1e6
        return sol
