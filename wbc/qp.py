"""The whole-body QP: built once as an object with fixed dimensions, updated and solved every tick
by ProxSuite (dense, warm-started from the previous tick).

    min_x  sum_tasks |W (A x - b)|^2
    s.t.   M a + h = B u + sum J^T f,  stance feet do not accelerate,            (equalities)
           friction pyramid, normal-force bounds, actuator envelope, stroke limits (inequalities)

Variables are scaled internally (forces by m g, actuator commands by their largest limit) so that
the problem is well conditioned; :class:`WbcSolution` returns them in SI units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.constraints import ActuatorForces, ContactState, Dynamics, FrictionPyramid, StrokeLimits
from wbc.context import TERMS_BACKENDS, TickTerms, make_terms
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
    #: stroke range the QP keeps the cylinders in, (min, max) arrays of length nu (m); None: the
    #: actuators' own. Gait mode narrows it to the gait's envelope (see ``wbc.run.gait_source``)
    stroke_range_m: tuple | None = None
    regularisation: float = 1e-3
    #: ProxSuite's absolute tolerance on the solved (scaled, possibly reduced) problem; the reduced
    #: problem has directions of curvature ~regularisation^2, where 1e-6 leaves errors of ~1 m/s^2
    eps_abs: float = 1e-9
    max_iter: int = 200
    #: stance feet as a weighted cost instead of equalities: always feasible (the fallback QP)
    soft_contacts: bool = False
    soft_contact_weight: float = 30.0
    #: how the per-tick Pinocchio terms are computed (:data:`wbc.context.TERMS_BACKENDS`)
    terms_backend: str = "compiled"
    #: with the compiled assembly, solve over [a, f] with u eliminated through the joint rows of the
    #: dynamics when every joint has one actuator (see :class:`Elimination`)
    eliminate_actuators: bool = True

    def __post_init__(self) -> None:
        if self.terms_backend not in TERMS_BACKENDS:
            from robots.errors import choices_message
            from wbc import WbcError

            raise WbcError(choices_message("terms backend", self.terms_backend, TERMS_BACKENDS))


@dataclass(frozen=True)
class Elimination:
    """Which variables and rows the compiled assembly eliminates (:func:`wbc.compiled_qp._eliminate`).

    When every joint has one actuator (B_j square and invertible: solo12's motors, the pantograph's
    two cylinders per leg), the joint rows of the dynamics give u = B_j^{-1} (M_j a + h_j - J_j^T f),
    and forces along directions a foot cannot move in are zero: ProxSuite solves over
    z = [a, f_free], a much smaller KKT system, for the same optimum (the same strictly convex
    problem restricted to the affine set the dropped rows define). The joint dynamics then hold to
    round-off by construction."""

    n_root_v: int
    free_forces: np.ndarray  # indices into the stacked forces (3 per foot) that are kept
    kept_equalities: np.ndarray  # rows of the full equality system that stay
    nz: int
    #: (nj, nu) structural pattern of B_j (entries that are ever non-zero), as 0/1 floats
    actuation_pattern: np.ndarray
    #: B_j itself when it does not depend on q (joint motors), else None
    actuation_constant: np.ndarray | None

    @staticmethod
    def build(robot: Robot, layout: Layout, fixed: np.ndarray, soft_contacts: bool, n_eq: int, samples: int = 3):
        """The elimination for ``robot`` (None when a joint has no actuator of its own): B_j must be
        square and invertible at the standing pose; its structural pattern and, if it does not
        change, its value come from the standing pose and ``samples`` perturbed ones."""
        nrv, nr = robot.state_map.n_root_v, robot.state_map.n_root_q
        if robot.nv - nrv != robot.nu:
            return None
        mats = [robot.actuation_matrix(robot.q_standing)[nrv:]]
        if not np.linalg.cond(mats[0]) < 1e8:
            return None
        rng = np.random.default_rng(0)
        for _ in range(samples):
            q = robot.q_standing.copy()
            q[nr:] += rng.normal(scale=0.1, size=robot.nq - nr)
            mats.append(robot.actuation_matrix(q)[nrv:])
        pattern = (np.max(np.abs(mats), axis=0) > 1e-12).astype(float)
        constant = mats[0] if all(np.array_equal(mats[0], m) for m in mats[1:]) else None
        dropped = list(range(nrv, layout.nv))  # joint rows of the dynamics: they give u
        if not soft_contacts:  # zero-force rows of the directions a foot cannot move in
            dropped += [layout.nv + 3 * i + k for i, k in zip(*np.nonzero(fixed), strict=True)]
        free = np.nonzero(~fixed.reshape(-1))[0]
        kept = np.setdiff1d(np.arange(n_eq), dropped)
        return Elimination(nrv, free, kept, layout.nv + free.size, pattern, constant)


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
        trunk = TrunkTask(L, cfg.trunk, planar=not robot.root_kind.lateral_axes)
        trunk.w0 = trunk.w0 * cfg.trunk_weight
        self.tasks = [
            trunk,
            SwingFootTask(L, cfg.swing_kp, cfg.swing_kd, cfg.swing_weight),
            ContactForceTask(L, cfg.force_weight / weight),
            PostureTask(
                L,
                robot.state_map.n_root_v,
                weight=cfg.posture_weight,
                stance_weight=cfg.posture_stance_weight,
                foot_joints=robot.foot_joint_mask(),
            ),
            RegularisationTask(L, cfg.regularisation / self.D),
        ]
        fixed, deficient = contact_structure(robot)
        if cfg.soft_contacts:
            self.tasks.append(StanceFootTask(L, cfg.stance_drift_kd, cfg.soft_contact_weight))
            self.equalities = [Dynamics(L)]
        else:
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
            s_min, s_max = lim.stroke_min_m, lim.stroke_max_m
            if cfg.stroke_range_m is not None:
                s_min = np.maximum(s_min, np.asarray(cfg.stroke_range_m[0], dtype=float))
                s_max = np.minimum(s_max, np.asarray(cfg.stroke_range_m[1], dtype=float))
            self.inequalities.append(StrokeLimits(L, s_min, s_max, cfg.stroke_horizon_s))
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
        self.terms = terms if terms is not None else make_terms(robot, cfg.terms_backend)
        #: the problem ProxSuite sees, (H, g, A, b, C, l, u): the arrays above, or the compiled
        #: assembly's when every task and constraint has a symbolic form (:mod:`wbc.compiled_qp`)
        self._assembly = None
        self._problem = (self.H, self.g, self.A, self.b, self.C, self.l, self.u)
        self.elimination: Elimination | None = None
        if cfg.terms_backend == "compiled":
            from wbc import compiled_qp

            if compiled_qp.supported(self):
                if cfg.eliminate_actuators:
                    self.elimination = Elimination.build(robot, L, fixed, cfg.soft_contacts, self.n_eq)
                self._assembly = compiled_qp.CompiledAssembly(self)
                self._problem = self._assembly.problem
        self._qp = None
        self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        self.retries = 0  # cold re-solves after a failed warm-started one
        self.last_solution: WbcSolution | None = None

    # -- build --
    def update(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> None:
        """Pinocchio terms at (q, v), then every task and constraint, then the scaled matrices."""
        self.terms.update(q, v)
        self.assemble(ref)

    @property
    def problem(self) -> tuple[np.ndarray, ...]:
        """The scaled problem of the last :meth:`assemble`: (H, g, A, b, C, l, u), x = D x_hat."""
        return self._problem

    def assemble(self, ref: WbcReference) -> None:
        if self._assembly is not None:
            self._assembly.assemble(ref)
            return
        self.assemble_reference(ref)

    def assemble_reference(self, ref: WbcReference) -> None:
        """The readable assembly in numpy (always fills ``H, g, A, b, C, l, u``)."""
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
        H, g, A, b, C, l, u = self._problem
        qp = px.dense.QP(H.shape[0], A.shape[0], C.shape[0])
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
        qp.init(H, g, A, b, C, l, u)
        return qp

    def solve(self, warm_start: bool = True) -> WbcSolution:
        """Warm-started update of the persistent solver (the preconditioner is kept: recomputing it
        costs ~20x a solve). If that fails, one cold solve with a fresh preconditioner follows."""
        t0 = time.perf_counter()
        if self._qp is None or not warm_start:
            self._qp = self._new_solver(warm_start)
        else:
            self._qp.update(*self._problem)
        self._qp.solve()
        ok, status = self._status()
        if not ok and warm_start:
            self.retries += 1
            self._qp = self._new_solver(warm_start=True)
            self._qp.solve()
            ok, status = self._status()
        solve_us = (time.perf_counter() - t0) * 1e6
        res = self._qp.results
        #: the solution in the full scaled variables x_hat (x = D x_hat)
        self.x_scaled = res.x if self._assembly is None else self._assembly.expand(res.x)
        x = self.x_scaled * self.D  # a new array: the views below are not shared with the solver
        a, f, u = self.layout.split(x)
        sol = WbcSolution(a, f, u, ok, status, int(res.info.iter), solve_us, 0.0)
        if not ok:
            self._qp = None  # the next tick starts cold
        self.last_solution = sol
        return sol

    def _status(self) -> tuple[bool, str]:
        res = self._qp.results
        status = res.info.status
        if status == self._solved and math.isfinite(float(res.x.sum())):  # a NaN or inf anywhere shows in the sum
            return True, "PROXQP_SOLVED"
        return False, str(status).split(".")[-1]

    def step(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcSolution:
        t0 = time.perf_counter()
        self.update(q, v, ref)
        t1 = time.perf_counter()
        sol = self.solve()
        sol.assemble_us = (t1 - t0) * 1e6
        return sol
