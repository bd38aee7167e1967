"""The whole-body QP: built once as an object with fixed dimensions, updated and solved every tick
by ProxSuite (dense, warm-started from the previous tick).

    min_x  sum_tasks |W (A x - b)|^2
    s.t.   M a + h = B u + sum J^T f,  stance feet do not accelerate,            (equalities)
           friction pyramid, normal-force bounds, actuator envelope, stroke limits (inequalities)

The tasks (:data:`wbc.tasks.TASKS`) and constraints (:data:`wbc.constraints.CONSTRAINTS`) each give
their rows as CasADi expressions of the tick's terms and the reference (``symbolic()``, the one
contract); :mod:`wbc.compiled_qp` composes them into one generated function that fills the
problem ProxSuite reads (compiled C, or CasADi's virtual machine without a C compiler).

Variables are scaled internally (forces by m g, actuator commands by their largest limit) so that
the problem is well conditioned; :class:`WbcSolution` returns them in SI units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from robots.robot import Robot
from wbc.compiled_terms import CompiledTickTerms
from wbc.constraints import CONSTRAINTS, Constraint, ContactState, Dynamics, Equality, Inequality
from wbc.layout import Layout
from wbc.reference import WbcReference
from wbc.setup import QpSetup
from wbc.tasks import TASKS, Task, TrunkGains

#: where the generated functions run: compiled C (CasADi's virtual machine when there is no working
#: C compiler), or CasADi's virtual machine always (no compile: slower, same numbers)
BACKENDS = ("compiled", "casadi-vm")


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
    #: swing-foot PD gains (1/s^2, 1/s), tuned on the pantograph's 0.6 m leg
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    #: None: :attr:`swing_kp`, :attr:`swing_kd` on every robot; a leg length (m): they are that leg's and
    #: a robot's own are them in Froude units of its leg (:meth:`swing_gains`; the MPC sets 0.6). The
    #: QP alone keeps None: with Froude gains its gait-mode runs on the six example-robot-data robots
    #: lost speed or fell (docs/robots.md), its speed loop being tuned with the SI gains
    swing_reference_leg_m: float | None = None
    swing_weight: float = 3.0
    #: None: :attr:`swing_weight` on every robot; a leg's mass fraction (``Robot.leg_mass_fraction``):
    #: the weight is tuned on legs that light, and a robot whose legs are heavier gets it times its
    #: own fraction over this one (:meth:`swing_task_weight`; the MPC sets 0.02, the pantograph's)
    swing_reference_leg_mass_fraction: float | None = None
    #: weight per newton of force-reference error, relative to 1 m/s^2 of trunk error: w = c / (m g)
    force_weight: float = 10.0
    posture_weight: float = 0.1
    #: posture weight on the joints of stance legs (None: ``posture_weight``)
    posture_stance_weight: float | None = None
    stance_drift_kd: float = 50.0
    stroke_horizon_s: float = 0.02
    #: stroke range the QP keeps the cylinders in, (min, max) arrays of length nu (m); None: the
    #: actuators' own. Gait mode narrows it to the gait's envelope (see ``wbc.sources.gait.gait_source``)
    stroke_range_m: tuple | None = None
    regularisation: float = 1e-3
    #: ProxSuite's absolute tolerance on the solved (scaled, possibly reduced) problem; the reduced
    #: problem has directions of curvature ~regularisation^2, where 1e-6 leaves errors of ~1 m/s^2
    eps_abs: float = 1e-9
    #: ProxSuite's outer iterations per solve. Its solves in the loop (they follow the direct and
    #: active-set methods' misses: paper profiles, latency and push runs, both roots) took at most
    #: 18 outer (72 inner) iterations when they converged; one that does not converge ran 200 outer
    #: iterations for 9-80 ms (docs/bench.md, "A failing QP's cost"), so the cap bounds a failing tick
    max_iter: int = 50
    #: ProxSuite's proximal parameter (its default 1e-6 is the size of the weakest curvatures here,
    #: the regularisation's squared, and slows the warm-started solves: see docs/bench.md)
    proximal_rho: float = 1e-9
    #: solve the problem directly when its optimum under the equalities alone satisfies every
    #: inequality row (then it is the QP's optimum, exactly; :mod:`wbc.free_optimum`), ProxSuite
    #: otherwise; False: ProxSuite on every tick (the reference)
    free_optimum: bool = True
    #: with ``free_optimum``, solve the problems where rows bind by the dual active-set method
    #: (Goldfarb-Idnani, :mod:`wbc.free_optimum`) from the free optimum, ProxSuite only when that
    #: fails (infeasible, dependent rows); False: ProxSuite on those
    active_set: bool = True
    #: stance feet as a weighted cost instead of equalities: always feasible (the fallback QP)
    soft_contacts: bool = False
    soft_contact_weight: float = 30.0
    #: a tick on which a stance foot's measured speed exceeds this (m/s) is solved by the soft-contact
    #: QP instead of the hard one (the controller's ``moving_soft`` count); None: never (the QP alone)
    soft_above_foot_speed_m_s: float | None = None
    #: the controller's trunk orientation: the measured one fused with the gyro by a complementary
    #: filter of this time constant (s, :class:`wbc.attitude.AttitudeFilter`); None: the measured one
    attitude_filter_s: float | None = None
    #: where the generated terms and assembly run (:data:`BACKENDS`)
    backend: str = "compiled"
    #: solve over [a, f] with u eliminated through the joint rows of the dynamics when every joint
    #: has one actuator (see :class:`Elimination`)
    eliminate_actuators: bool = True
    #: with the actuators eliminated, also eliminate the contact rows (a stance leg's joint
    #: accelerations, a swing foot's forces) and the root's dynamics (the root's accelerations)
    #: when every leg has as many joints as its foot has force directions (see :class:`Elimination`)
    eliminate_contacts: bool = True
    #: the task and constraint types the QP is built from, in order (each one's ``from_setup``)
    tasks: tuple[type[Task], ...] = TASKS
    constraints: tuple[type[Constraint], ...] = CONSTRAINTS

    def __post_init__(self) -> None:
        from wbc import WbcError

        if self.backend not in BACKENDS:
            from robots.errors import choices_message

            raise WbcError(choices_message("backend", self.backend, BACKENDS))
        for key, base in (("tasks", Task), ("constraints", Constraint)):
            for part in getattr(self, key):
                if not (isinstance(part, type) and issubclass(part, base)):
                    raise WbcError(f"{key} holds {part!r}, not a {base.__name__} type (see wbc.{key}.{key.upper()})")

    def swing_gains(self, robot: Robot) -> tuple[float, float]:
        """``(kp, kd)`` of ``robot``'s swing feet: :attr:`swing_kp` and :attr:`swing_kd`, or, with a
        :attr:`swing_reference_leg_m` ``l_ref``, them in Froude units of its leg ``l`` (``kp`` times
        ``l_ref / l``, ``kd`` times ``sqrt(l_ref / l)``: the same natural frequency in ``sqrt(g / l)``
        and damping ratio).

        With the SI gains of the 0.6 m leg, solo12's swing feet (0.23 m legs, 1 m/s free-root bound
        from its gait file: 0.13 s swings 18 mm high) fell 4-12 mm short of their targets under the
        MPC: touch-downs came up to 0.1 stride off the plan, the next stances were cut short and it
        fell at 1.37 s; with the scaled gains it ran the 10 s at 1.00 m/s (docs/robots.md)."""
        if self.swing_reference_leg_m is None:
            return self.swing_kp, self.swing_kd
        ratio = self.swing_reference_leg_m / robot.leg_rest_length_m
        return self.swing_kp * ratio, self.swing_kd * math.sqrt(ratio)

    def swing_task_weight(self, robot: Robot) -> float:
        """The swing task's weight on ``robot``: :attr:`swing_weight`, or, with a
        :attr:`swing_reference_leg_mass_fraction` ``mu_ref``, it times ``max(1, mu / mu_ref)`` for a
        leg carrying ``mu`` of the robot's mass.

        A swing foot's acceleration ``a`` takes a force of about ``mu m a`` from the trunk, which the
        QP must find in the stance feet's forces (weighed ``force_weight / (m g)`` per newton) or the
        trunk's accelerations; the swing residual is weighed per m/s^2. Its share against those grows
        with ``mu``: on solo12 (legs 54 % of the mass, 0.13 a leg, against the pantograph's 0.02) under
        the MPC at ``force_weight`` 30, the hind feet peaked at a median 11 of their 18 mm in the 1.5 m/s
        free-root bound, touched down on the hover that followed at a phase that changed by up to 0.15
        from one stride to the next, and the run fell at 1.95 s; with the weight scaled (x 6.7) it ran the 20 s with the
        issue's noise in 4 seeds of 4 (docs/robots.md)."""
        if self.swing_reference_leg_mass_fraction is None:
            return self.swing_weight
        return self.swing_weight * max(1.0, robot.leg_mass_fraction / self.swing_reference_leg_mass_fraction)


@dataclass(frozen=True)
class Elimination:
    """Which variables and rows the generated assembly eliminates (:func:`wbc.compiled_qp._eliminate`).

    Actuators: when every joint has one actuator (B_j square and invertible: solo12's motors, the
    pantograph's two cylinders per leg), the joint rows of the dynamics give
    u = B_j^{-1} (M_j a + h_j - J_j^T f), and forces along directions a foot cannot move in are
    zero: z1 = [a, f_free].

    Contacts (``legs``): when, besides, each foot's free force directions are as many as the joints
    that move it (solo12's three, the planar pantograph's two; legs without abduction on a free root
    have fewer and keep the contact rows), the contact rows of foot i fix either its leg's joint
    accelerations (stance: a_leg = J_leg^{-1} (rhs - J_rest a)) or its forces (swing: f = 0). Each
    leg keeps one variable per direction, y_i: the foot's (scaled) forces in stance, the leg's joint
    accelerations in swing (the contact flag chooses, so the dimensions never change). Then the
    root's dynamics fix the root's accelerations: ProxSuite solves over
    z = [other joints' accelerations, y] with no equality at all.

    Each step restricts the same strictly convex problem to the affine set the dropped rows define,
    so the optimum is the same; the dropped rows hold to round-off by construction."""

    n_root_v: int
    free_forces: np.ndarray  # indices into the stacked forces (3 per foot) that are kept
    kept_equalities: np.ndarray  # rows of the full equality system that stay
    nz: int
    #: (nj, nu) structural pattern of B_j (entries that are ever non-zero), as 0/1 floats
    actuation_pattern: np.ndarray
    #: B_j itself when it does not depend on q (joint motors), else None
    actuation_constant: np.ndarray | None
    #: per foot: (its free force directions as rows of the stacked 3 nf, its leg's joints as
    #: velocity indices), both in increasing order; None: the contact rows and the root's dynamics
    #: are kept as equalities
    legs: tuple[tuple[np.ndarray, np.ndarray], ...] | None = None

    @staticmethod
    def build(
        robot: Robot,
        layout: Layout,
        fixed: np.ndarray,
        soft_contacts: bool,
        n_eq: int,
        contacts: bool = True,
        samples: int = 3,
    ):
        """The elimination for ``robot`` (None when a joint has no actuator of its own): B_j must be
        square and invertible at the standing pose; its structural pattern and, if it does not
        change, its value come from the standing pose and ``samples`` perturbed ones. ``contacts``:
        eliminate the contact rows and the root's dynamics too where the legs allow it (see the
        class); the equalities must be the dynamics' nv rows, then the contact rows (3 per foot)."""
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
        legs = _legs(robot, fixed) if contacts and not soft_contacts else None
        nz = layout.nv + free.size
        if legs is not None:  # every contact row and the root's dynamics go; the root's accelerations too
            dropped = list(range(n_eq))
            nz -= sum(rows.size for rows, _ in legs) + nrv
        kept = np.setdiff1d(np.arange(n_eq), dropped)
        return Elimination(nrv, free, kept, nz, pattern, constant, legs)


def _legs(robot: Robot, fixed: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...] | None:
    """Per foot (its free force rows, its leg's joints) when every foot has as many free directions
    as joints that move it, no joint moves two feet, and each leg's Jacobian (free rows, its joints)
    is well conditioned at the standing pose; else None."""
    import pinocchio as pin

    nrv = robot.state_map.n_root_v
    mask = robot.foot_joint_mask()
    if np.any(mask.sum(axis=0) > 1):
        return None
    data = robot.model.createData()
    robot.update_kinematics(robot.q_standing, data)
    legs = []
    for i, fid in enumerate(robot.foot_frame_ids):
        rows = np.nonzero(~fixed[i])[0]
        joints = nrv + np.nonzero(mask[i])[0]
        if rows.size != joints.size or rows.size == 0:
            return None
        J = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        if not np.linalg.cond(J[np.ix_(rows, joints)]) < 1e6:
            return None
        legs.append((3 * i + rows, joints))
    return tuple(legs)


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
        J = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in robot.foot_frame_ids])
        moving |= np.abs(J).max(axis=2) > 1e-12
        rows = J.reshape(-1, model.nv)[moving.reshape(-1)]
        deficient |= np.linalg.matrix_rank(rows) < rows.shape[0]
    return ~moving, bool(deficient)


class WholeBodyQP:
    """The QP of ``robot`` under ``config``: its tasks and constraints (built from ``config.tasks``
    and ``config.constraints``), the generated assembly and the persistent ProxSuite solver.
    ``terms``: the tick terms to read (default: new ones; the fallback QP shares the primary's)."""

    def __init__(self, robot: Robot, config: WbcConfig | None = None, terms: CompiledTickTerms | None = None) -> None:
        import proxsuite

        self._proxsuite = proxsuite
        self.robot = robot
        self.config = cfg = config or WbcConfig()
        parts = build_parts(robot, cfg)
        self.setup = setup = parts.setup
        L = self.layout = setup.layout
        self.D = setup.scales
        self.f_scale = setup.weight_n
        self.u_scale = float(setup.scales[-1])
        self.tasks: list[Task] = parts.tasks
        self.equalities: list[Equality] = parts.equalities
        self.inequalities: list[Inequality] = parts.inequalities
        self.n = L.n
        self.n_eq = sum(c.rows for c in self.equalities)
        self.n_in = sum(c.rows for c in self.inequalities)
        self.terms = terms if terms is not None else CompiledTickTerms(robot, compiled=cfg.backend == "compiled")
        self.elimination: Elimination | None = None
        if cfg.eliminate_actuators:
            # the contact elimination reads the equalities as [Dynamics, ContactState] (a projected
            # right-hand side, for legs that can lose rank, is not a leg's own rows)
            contacts = cfg.eliminate_contacts and not setup.rank_deficient
            contacts &= [type(c) for c in self.equalities] == [Dynamics, ContactState]
            self.elimination = Elimination.build(
                robot, L, setup.fixed_directions, cfg.soft_contacts, self.n_eq, contacts
            )
        from wbc.compiled_qp import CompiledAssembly

        #: the generated assembly; its ``problem`` is what ProxSuite sees
        self._assembly = CompiledAssembly(self)
        from wbc.free_optimum import FreeOptimum

        #: the direct solve of a problem whose rows do not bind (None: ProxSuite on every tick)
        asm = self._assembly
        expansion = (asm.T, asm.t) if asm.T is not None else self.D
        self._free = FreeOptimum.of(asm.problem, expansion, cfg.active_set) if cfg.free_optimum else None
        self.free_solves = 0  # ticks solved by it (ProxSuite not called)
        self.active_set_solves = 0  # of those, by the active-set method
        #: the solver's variables z of the last solve (a view of its solver's array)
        self.z_solved: np.ndarray | None = None
        self._qp = None
        self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        self.retries = 0  # cold re-solves after a failed warm-started one
        self.last_solution: WbcSolution | None = None
        #: with the contacts eliminated a leg's variables are its forces in stance and its joint
        #: accelerations in swing, and the problem's scaling changes with the contacts: on a tick
        #: whose contacts changed, neither the previous solution nor the preconditioner fits (a
        #: warm-started solve then stops as "primal infeasible" after an iteration): a new solver
        self._contacts_key: bytes | None = None
        self._restart = False

    # -- build --
    def update(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> None:
        """The tick terms at (q, v), then the problem for ``ref``."""
        self.terms.update(q, v)
        self.assemble(ref)

    @property
    def problem(self) -> tuple[np.ndarray, ...]:
        """The scaled problem of the last :meth:`assemble`: (H, g, A, b, C, l, u) over the solver's
        variables z: x_hat = z, or with eliminations x_hat = T z + t (x = D x_hat; the assembly's
        ``T`` and ``t`` give x itself)."""
        return self._assembly.problem

    def assemble(self, ref: WbcReference) -> None:
        """The problem for ``ref`` at the terms' current state (one generated call)."""
        self._assembly.assemble(ref)
        if self.elimination is not None and self.elimination.legs is not None:
            key = ref.contact.tobytes()
            if key != self._contacts_key:
                self._contacts_key, self._restart = key, True

    # -- solve --
    def _new_solver(self, warm_start: bool):
        px = self._proxsuite.proxqp
        H, g, A, b, C, l, u = self.problem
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
        st.default_rho = self.config.proximal_rho
        st.initial_guess = (
            px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT if warm_start else px.InitialGuess.NO_INITIAL_GUESS
        )
        qp.init(H, g, A, b, C, l, u)
        return qp

    def _use(self, qp):
        """``qp`` becomes the persistent solver; its solution and info are read through its own
        views (the solver updates them in place)."""
        self._qp = qp
        res = qp.results
        self._z, self._info = res.x, res.info
        return qp

    def solve(self, warm_start: bool = True) -> WbcSolution:
        """The free optimum when no inequality row binds there (``WbcConfig.free_optimum``), else the
        dual active-set method's optimum (``WbcConfig.active_set``), both in :mod:`wbc.free_optimum`;
        when those cannot solve it, a warm-started update of the persistent ProxSuite solver (the
        preconditioner is kept: recomputing it costs ~20x a solve); a new solver when the contacts
        changed and the contacts are eliminated. If a warm update fails, one cold solve with a fresh
        preconditioner follows (not after a fresh solver's failure: it would repeat it)."""
        t0 = time.perf_counter()
        free = self._free
        answer = 0 if free is None else free()
        if answer > 0:  # 1: no row binds at the optimum under the equalities; 2: the active-set optimum
            solve_us = (time.perf_counter() - t0) * 1e6
            self.free_solves += 1
            self.active_set_solves += answer == 2
            # (ProxSuite's solver keeps its last problem and result: its next warm start is from there;
            # a pending restart stays pending)
            self.z_solved = free.z
            x = free.x.copy()  # x = T z + t (or D z), as CompiledAssembly.expand gives it (to rounding)
            a, f, u = self.layout.split(x)
            status = "FREE_OPTIMUM" if answer == 1 else "ACTIVE_SET_OPTIMUM"
            sol = self.last_solution = WbcSolution(a, f, u, True, status, 0, solve_us, 0.0)
            return sol
        qp = self._qp
        fresh = qp is None or not warm_start or self._restart
        if fresh:
            qp = self._use(self._new_solver(warm_start))
        else:
            qp.update(*self.problem)
        qp.solve()
        self._restart = False
        ok = self._ok()
        if not ok and not fresh:  # (a fresh solver's failure would only repeat: same problem, same start)
            self.retries += 1
            qp = self._use(self._new_solver(warm_start=True))
            qp.solve()
            ok = self._ok()
        solve_us = (time.perf_counter() - t0) * 1e6
        self.z_solved = self._z
        x = self._assembly.expand(self._z)  # SI units, a new array: the views below are not the solver's
        a, f, u = self.layout.split(x)
        status = "PROXQP_SOLVED" if ok else str(self._info.status).split(".")[-1]
        sol = WbcSolution(a, f, u, ok, status, self._info.iter, solve_us, 0.0)
        if not ok:
            self._qp = None  # the next tick starts cold
        self.last_solution = sol
        return sol

    @property
    def x_scaled(self) -> np.ndarray:
        """The last solution in the full scaled variables x_hat (x = D x_hat)."""
        sol = self.last_solution
        return np.concatenate([sol.a, sol.f.reshape(-1), sol.u]) / self.D

    def _ok(self) -> bool:
        """Solved, and finite (a NaN or inf anywhere shows in the dot product)."""
        z = self._z
        return self._info.status == self._solved and math.isfinite(z.dot(z))

    def step(self, q: np.ndarray, v: np.ndarray, ref: WbcReference) -> WbcSolution:
        t0 = time.perf_counter()
        self.update(q, v, ref)
        t1 = time.perf_counter()
        sol = self.solve()
        sol.assemble_us = (t1 - t0) * 1e6
        return sol


@dataclass(frozen=True)
class QpParts:
    """The tasks and constraints of a QP, built (and inspectable) before anything is generated."""

    setup: QpSetup
    tasks: list[Task]
    equalities: list[Equality]
    inequalities: list[Inequality]


def qp_setup(robot: Robot, config: WbcConfig) -> QpSetup:
    """What the tasks and constraints of ``robot``'s QP under ``config`` are built from."""
    cfg = config
    L = Layout(robot.nv, len(robot.feet), robot.nu)
    weight = robot.mass_kg * 9.81
    mu = cfg.friction if cfg.friction is not None else robot.friction
    if cfg.inscribe_pyramid:
        mu = mu / np.sqrt(2.0)
    lim = robot.limits
    u_scale = float(max(np.max(np.abs(lim.force_min)), np.max(np.abs(lim.force_max))))
    D = np.concatenate([np.ones(L.nv), np.full(3 * L.nf, weight), np.full(L.nu, u_scale)])
    planar = not robot.root_kind.lateral_axes  # the rails hold y, roll and yaw
    fixed, deficient = contact_structure(robot)
    return QpSetup(robot, cfg, L, D, weight, mu, fixed, deficient, planar)


def build_parts(robot: Robot, config: WbcConfig | None = None) -> QpParts:
    """Every type of ``config.tasks`` and ``config.constraints`` built by its ``from_setup`` (those
    that return None are left out), in order."""
    setup = qp_setup(robot, config or WbcConfig())
    cfg = setup.config
    tasks = _built(cfg.tasks, setup)
    constraints = _built(cfg.constraints, setup)
    return QpParts(
        setup,
        tasks,
        [c for c in constraints if isinstance(c, Equality)],
        [c for c in constraints if isinstance(c, Inequality)],
    )


def _built(types, setup: QpSetup) -> list:
    return [part for part in (cls.from_setup(setup) for cls in types) if part is not None]
