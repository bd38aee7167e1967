"""Solve a :class:`~ocp.problem.builder.PeriodicGaitProblem` with IPOPT: :func:`solve` -> :class:`GaitSolution`.

IPOPT runs with the exact Hessian, MUMPS, silent (``print_level 0``, ``sb yes``). The constraint
Jacobian and the Hessian of the Lagrangian come from
:meth:`~ocp.problem.builder.PeriodicGaitProblem.derivative_functions` (one node differentiated in
SX, mapped and scattered: built in about a second) or, with ``derivatives="expand"``, from CasADi
expanding the whole NLP to SX (same numbers, several times slower to build). IPOPT sees only the
constraint rows that bound something when it starts warm (``rows="active"``, see
:data:`WARM_START_LINEAR_OPTIONS`): a row with both bounds infinite (a touch-down velocity row away
from a touch-down, a friction row in swing: a quarter of the rows) constrains nothing but still costs
a slack and a row of every KKT system (``rows="all"``, the naive start's and the fallback's, keeps
them); the solution's ``lam_g`` has every row (zero on the left-out ones). Built solvers are
cached per problem structure and set of active rows, the derivative functions per structure, so every
further speed of a gait reuses them. Compiled derivatives (:mod:`ocp.problem.compiled_nlp`: generated as
C, compiled once and cached across processes; the same iterates, each call several times faster):
``compiled="auto"`` (the default) uses a library already in the cache for the problem's structure and
rows and CasADi's virtual machine otherwise, ``"always"`` compiles one when missing (tens of seconds
per structure: asked for, e.g. ``cursorial gait --compile-derivatives``, never implied), ``"never"``
keeps the virtual machine. The solution says which it used (:attr:`GaitSolution.derivatives`).
FATROP (CasADi's structure-exploiting interior-point solver) was measured on the stage-ordered form of
the same NLP (:mod:`ocp.problem.staged`) and not adopted: docs/bench.md.

``progress`` (a callable ``(iteration, objective, infeasibility)``) is called from IPOPT's
intermediate callback. A return status other than success raises :class:`SolveError` (an
:class:`ocp.OcpError`) naming the status (``Infeasible_Problem_Detected``,
``Maximum_Iterations_Exceeded``, ...); the last iterate is on the error as ``error.solution``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ocp import OcpError
from robots.errors import choices_message

#: how the NLP derivatives are built (see SolverSettings.derivatives)
DERIVATIVES = ("assembled", "expand")
#: which constraint rows IPOPT sees (see SolverSettings.rows)
ROWS = ("active", "all")
#: when the derivatives are compiled C (see SolverSettings.compiled; True and False mean "always", "never")
COMPILED = ("auto", "always", "never")
#: IPOPT statuses accepted as a solved problem
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class SolveError(OcpError):
    """IPOPT did not solve the problem; ``status`` is IPOPT's return status, ``solution`` the last point."""

    def __init__(self, message: str, status: str, solution: GaitSolution | None) -> None:
        super().__init__(message)
        self.status = status
        self.solution = solution


#: IPOPT options for a primal-dual warm start (a solved neighbour's point and multipliers): the barrier
#: starts where the neighbour's own solve ended. Measured from the 3 m/s bound to 3.25 and 3.5 m/s, from 1
#: to 1.25 and from 5 to 4.75 m/s: 8, 7, 6, 6 iterations with mu_init 1e-6, 4, 6, 6, 5 with 1e-8 (the
#: primal neighbour start 8, 7, 8, 7; the template start 8).
PRIMAL_DUAL_WARM_START_OPTIONS = {
    "mu_strategy": "monotone",
    "mu_init": 1e-8,
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
}


#: IPOPT options for a primal warm start (the template guess, or a solved neighbour speed's point when
#: its multipliers do not fit the problem; a guess inside the inequality constraints): bound
#: multipliers from the barrier (``mu / slack``) instead of 1, a lower initial barrier, and Mehrotra's
#: predictor-corrector (the LOQO barrier oracle with the affine corrector step), which pays off most
#: from a start already near the optimum. Where the iterations went before the corrector: the feet ride the
#: clearance profile along arcs of active rows, and IPOPT's default oracle then spent 6-8 iterations of
#: linear convergence (the step halving each time, fraction-to-boundary steps of 0.87-0.99); without the
#: clearance rows the same start takes 6 iterations. Dropping the single weakly active row at the arc's
#: entry (slack 1.3e-6, multiplier 7.8e-6) saves only one.
#: Measured from the template start (impulse reference; before -> with the corrector and oracle):
#: planar bound 1, 3, 5 m/s 11, 12, 10 -> 8, 8, 8; gallop 1, 3, 5 m/s 14, 13, 13 -> 10, 10, 11; free-root
#: bound 3 m/s 11 -> 7; solo12 bound 1 m/s 13 -> 10. On the default (template orbit) reference, planar
#: bound and gallop over 1-5 m/s in 0.5 m/s steps 9-13 -> 7-9 and 12-19 -> 8-12, free-root bound (1, 3,
#: 5 m/s) and gallop (3 m/s) 10-16 -> 7-11, solo12 bound 0.5-2 m/s 13-15 -> 10-13; same optima. As the
#: primal start of a library step whose contact schedule changed (so the neighbour's multipliers do not
#: fit), bound 21, 13, 12, 13 -> 9, 8, 7, 8 and gallop 23, 18, 15, 24 -> 10, 13, 9, 14. Each iteration
#: costs more (the corrector's extra solve), so wall time falls less: the 3 m/s bound 0.23 -> about
#: 0.2 s. The counts do not move when the guess is perturbed by 1e-10 (12
#: perturbed guesses per case); solo12's did, from 10 to 98 with these options and 12 to 58 without,
#: until the joint accelerations were scaled by g / l0 (:class:`~ocp.problem.builder.PeriodicGaitProblem`),
#: since when its bound takes 11, 10, 10, 13 iterations at 0.5, 1, 1.5, 2 m/s whatever the perturbation
#: (the accelerations are no variables since session 7, the node reads ``(v_k+1 - v_k) / dt``; the
#: perturbation test at 1.5 m/s still holds).
#: The naive start (standing pose) gains from these options too -- 3 m/s bound 18 -> 16, gallop 25 -> 16,
#: free-root bound 16 -> 18, solo12 bound 34 -> 19 -- but stays on IPOPT's usual barrier as the baseline;
#: ``cursorial bench ocp`` reports the ratio both ways.
#: Measured on the 3 m/s bound and not adopted: the corrector alone (10), the probing oracle with it (8,
#: but solo12 33); the exact optimum as a primal start needs 10 with IPOPT's defaults, so the plain
#: options sat on that floor; least-squares multipliers at the guess (9-14), the optimum's own
#: multipliers at the guess (8-12), Gauss-Newton projection of the guess onto the equalities (12),
#: Newton-KKT steps on the optimum's own active set (7-8, an oracle, three IPOPT iterations' cost each);
#: the clearance profile imposed only near mid-swing (8-11, but the feet then skim the ground, under
#: 1 mm, for four nodes after lift-off); a ground bound at the swing nodes the profile leaves free
#: (keeps the optimum, slows only the naive start).
#: Since session 8 also no least-squares estimate of the equality multipliers at the start
#: (``constr_mult_init_max 0``: they start at zero; the estimate was one more KKT factorisation and
#: solve): the same iterations and optima (to 10 digits) on every case above (planar bound and
#: gallop at 1, 3, 5 m/s, free-root bound and gallop at 3, solo12's free bound at 0.5-2 m/s), each
#: under 1e-10 perturbations, except solo12's planar bound at 1 m/s, 17 -> 11 iterations
#: (docs/bench.md, "The OCP's solve, session 8").
PRIMAL_WARM_START_OPTIONS = {
    "bound_mult_init_method": "mu-based",
    "mu_init": 1e-2,
    "mu_oracle": "loqo",
    "corrector_type": "affine",
    "constr_mult_init_max": 0.0,
}

#: iterations a primal warm start gets under :data:`PRIMAL_WARM_START_OPTIONS` before the solve is
#: repeated from the same start with IPOPT's defaults. Successful warm solves took 7-13 iterations in
#: every case measured above. The budget matters at a speed the robot cannot reach: there the LOQO
#: oracle never concludes (the planar bound at 12 m/s ran into the 300-iteration limit), while IPOPT's
#: defaults then report the infeasibility (Infeasible_Problem_Detected after 212 more iterations)
WARM_START_MAX_ITER = 60


#: what the warm starts (template, neighbour, neighbour+multipliers) solve with besides their barrier
#: options: IPOPT sees only the active rows (:func:`active_rows`) and MUMPS orders the KKT system with
#: METIS (``mumps_pivot_order`` 5; MUMPS's default 7 chooses an ordering itself). Measured interleaved in
#: one process (CPU time, median of 4 rounds, against every row with the default ordering): solo12
#: free-root bound 1 m/s 0.72x with both, 1.39x with the active rows alone (17 iterations instead of 11:
#: without METIS its count moved between 11 and 14 when the guess moved by 1e-10), 0.83x with METIS
#: alone; pantograph gallop 3 m/s 0.83x, 0.82x, 1.07x. Same optimum (1e-12 relative), same iterations
#: (11, 10; the pantograph bounds 8 and 7, solo12's planar bound 11, each under 1e-10 perturbations).
#: The naive start and the fallback keep IPOPT's defaults on every row: at an unreachable speed (the
#: planar bound at 12 m/s) they detect the infeasibility (212 iterations), where either change alone ran
#: into the 300-iteration limit.
#: Since session 8 the warm starts also skip the one iterative-refinement step IPOPT takes after every
#: KKT solve by default (``min_refinement_steps 0``; it still refines when a solve's residual is large):
#: the same iterations and optima to 10 digits on every case measured (the list at
#: :data:`PRIMAL_WARM_START_OPTIONS`, 1e-10 perturbations), 0.95x the instructions of solo12's solve
#: (docs/bench.md, "The OCP's solve, session 8").
#: Since session 9 a refinement step is taken only when a KKT solve's residual ratio exceeds 1e-6
#: (``residual_ratio_max``, IPOPT's default 1e-10, which refined 19 of the solo12 bound's 53 solves): the
#: same iterations and optima on every template-start case of that list and the library steps
#: (docs/bench.md, "The OCP's solve, session 9"), 0.91x the instructions of solo12's solve.
WARM_START_ROWS = "active"
WARM_START_LINEAR_OPTIONS = {"mumps_pivot_order": 5, "min_refinement_steps": 0, "residual_ratio_max": 1e-6}


@dataclass
class SolverSettings:
    """IPOPT settings that matter here (``extra`` goes to IPOPT as is)."""

    max_iter: int = 300
    tol: float = 1e-6
    constr_viol_tol: float = 1e-7
    max_wall_time_s: float = 600.0
    #: "assembled" (node derivatives mapped and scattered, fast to build) or "expand" (whole NLP in SX)
    derivatives: str = "assembled"
    #: "all" (every row of ``problem.g``) or "active" (the rows with a finite bound; the warm starts')
    rows: str = "all"
    #: the derivatives as compiled C (:mod:`ocp.problem.compiled_nlp`): "auto" when the cache holds them for
    #: this structure and rows (else CasADi's virtual machine), "always" (compiled when missing), "never"
    compiled: str | bool = "auto"
    extra: dict = field(default_factory=dict)
    #: settings to solve again with, from the same start, when this solve does not succeed
    fallback: SolverSettings | None = None

    @classmethod
    def for_start(cls, start: str, **kwargs) -> SolverSettings:
        """Settings for a start. The naive start keeps IPOPT's defaults; the template and the primal
        neighbour start add :data:`PRIMAL_WARM_START_OPTIONS` for at most
        :data:`WARM_START_MAX_ITER` iterations, then fall back to IPOPT's defaults; a primal-dual
        start (``"neighbour+multipliers"``) starts the barrier at 1e-8 with small pushes. The warm
        starts solve on the active rows with METIS (:data:`WARM_START_LINEAR_OPTIONS`), the fallback on
        every row."""
        settings = cls(**kwargs)
        warm = start in ("neighbour+multipliers", "template", "neighbour")
        if warm and "rows" not in kwargs:
            settings.rows = WARM_START_ROWS
        if start == "neighbour+multipliers":
            settings.extra = {**PRIMAL_DUAL_WARM_START_OPTIONS, **WARM_START_LINEAR_OPTIONS, **settings.extra}
        elif start in ("template", "neighbour"):
            settings.fallback = cls(**kwargs)
            settings.extra = {**PRIMAL_WARM_START_OPTIONS, **WARM_START_LINEAR_OPTIONS, **settings.extra}
            settings.max_iter = min(settings.max_iter, WARM_START_MAX_ITER)
        return settings

    def ipopt_options(self) -> dict:
        out = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": int(self.max_iter),
            "tol": float(self.tol),
            "constr_viol_tol": float(self.constr_viol_tol),
            "acceptable_iter": 0,
            "max_wall_time": float(self.max_wall_time_s),
            "mu_strategy": "adaptive",
            "linear_solver": "mumps",
            "nlp_scaling_method": "gradient-based",
            "bound_relax_factor": 0.0,
        }
        out.update(self.extra)
        return out


@dataclass
class GaitSolution:
    """A solved (or failed) stride: SI arrays, IPOPT's status, iterations and wall times."""

    problem: object
    x: np.ndarray
    status: str
    success: bool
    iterations: int
    wall_s: float
    build_s: float
    objective: float
    start: str
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    #: the first settings did not succeed and this is the fallback's result (counts and times are the sum)
    fell_back: bool = False
    #: how IPOPT evaluated the derivatives: "compiled" (C from the cache), "virtual machine" or "expand"
    derivatives: str = "virtual machine"

    def arrays(self) -> dict[str, np.ndarray]:
        return self.problem.unpack(self.x)

    def solver_meta(self) -> dict:
        return {
            "name": "ipopt",
            "status": self.status,
            "success": self.success,
            "iterations": int(self.iterations),
            "wall_s": round(float(self.wall_s), 4),
            "build_s": round(float(self.build_s), 4),
            "objective": float(self.objective),
            "start": self.start,
            "fell_back": self.fell_back,
            "derivatives": self.derivatives,
        }


class _Progress(ca.Callback):
    """IPOPT intermediate callback -> ``progress(iteration, objective, infeasibility)``."""

    def __init__(self, problem, progress: Callable[[int, float, float], None], rows: np.ndarray) -> None:
        ca.Callback.__init__(self)
        self._nx, self._ng = problem.nw, rows.size
        self._progress = progress
        self._lbg, self._ubg = problem.lbg[rows], problem.ubg[rows]
        self._iteration = 0
        self.construct("progress", {"enable_fd": False})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.array(arg[ca.nlpsol_out().index("g")]).ravel()
        infeasibility = float(np.max(np.maximum(self._lbg - g, 0) + np.maximum(g - self._ubg, 0), initial=0.0))
        self._progress(self._iteration, float(arg[ca.nlpsol_out().index("f")]), infeasibility)
        self._iteration += 1
        return [0]


#: built IPOPT solvers by problem structure, active rows and settings (one build serves every speed of a gait)
_SOLVERS: dict[tuple, tuple[ca.Function, np.ndarray]] = {}
#: the assembled derivative functions by problem structure (they do not depend on the bounds)
_DERIVATIVES: dict[tuple, tuple[ca.Function, ca.Function]] = {}
_CACHE_SIZE = 8


def active_rows(problem) -> np.ndarray:
    """Indices of ``problem.g``'s rows with a finite lower or upper bound."""
    return np.flatnonzero(np.isfinite(problem.lbg) | np.isfinite(problem.ubg))


def _remember(cache: dict, key, value) -> None:
    if len(cache) >= _CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = value


def _derivatives(problem) -> tuple[ca.Function, ca.Function]:
    """``problem.derivative_functions()``, shared by every problem of the same structure."""
    key = problem.structure_key
    if key not in _DERIVATIVES:
        _remember(_DERIVATIVES, key, problem.derivative_functions())
    return _DERIVATIVES[key]


def _rows_of_g(problem, rows: np.ndarray) -> ca.MX:
    """``problem.g`` on the constraint rows ``rows``."""
    return problem.g if rows.size == problem.g.shape[0] else problem.g[rows.tolist()]


def _row_derivatives(problem, rows: np.ndarray) -> tuple[ca.Function, ca.Function]:
    """The virtual machine's ``jac_g`` and ``hess_lag`` of ``problem`` on the constraint rows ``rows``."""
    jac, hess = _derivatives(problem)
    ng = problem.g.shape[0]
    if rows.size == ng:
        return jac, hess
    sel = rows.tolist()
    w, p = problem.w, problem.p
    g, jac_g = jac(w, p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", rows.size)
    scatter = ca.DM(ca.Sparsity.triplet(ng, rows.size, sel, list(range(rows.size))), 1.0)
    return (
        ca.Function("jac_g", [w, p], [g[sel], jac_g[sel, :]], ["x", "p"], ["g", "jac_g_x"]),
        ca.Function(
            "hess_lag",
            [w, p, lam_f, lam_g],
            [hess(w, p, lam_f, ca.mtimes(scatter, lam_g))],
            ["x", "p", "lam_f", "lam_g"],
            ["hess"],
        ),
    )


def compile_derivatives(problem, start: str = "template") -> bool:
    """Compile ``problem``'s derivatives on the rows a solve from ``start`` sees into the cache
    (:mod:`ocp.problem.compiled_nlp`; tens of seconds, once per structure and rows): every later default
    solve (``compiled="auto"``) of a problem of that structure, in any process, uses them. False when
    that is not possible (no C compiler, compiling failed, the cache cannot be written)."""
    from ocp.problem import compiled_nlp

    settings = SolverSettings.for_start(start)
    rows = active_rows(problem) if settings.rows == "active" else np.arange(problem.g.shape[0])
    return compiled_nlp.compiled_derivatives(problem, rows, lambda: _row_derivatives(problem, rows)) is not None


def compiled_mode(settings: SolverSettings) -> str:
    """``settings.compiled`` as one of :data:`COMPILED` (True is "always", False "never")."""
    mode = {True: "always", False: "never"}.get(settings.compiled, settings.compiled)
    if mode not in COMPILED:
        raise OcpError(choices_message("compiled", settings.compiled, COMPILED))
    return mode


def _solver(problem, settings: SolverSettings, progress) -> tuple[ca.Function, np.ndarray, str]:
    """The nlpsol of ``problem``'s structure, the ``problem.g`` rows it sees and how it evaluates the
    derivatives (cached; with a progress callback never cached)."""
    if settings.derivatives not in DERIVATIVES:
        raise OcpError(choices_message("derivatives", settings.derivatives, DERIVATIVES))
    if settings.rows not in ROWS:
        raise OcpError(choices_message("rows", settings.rows, ROWS))
    mode = compiled_mode(settings)
    rows = active_rows(problem) if settings.rows == "active" else np.arange(problem.g.shape[0])
    compiled = False
    if settings.derivatives == "assembled" and mode != "never":
        from ocp.problem import compiled_nlp

        compiled = mode == "always" or compiled_nlp.cached(problem, rows)
    # no multipliers of the parameters (calc_lam_p: one more gradient of the Lagrangian, in the virtual machine,
    # after every solve): nothing reads them
    opts = {"ipopt": settings.ipopt_options(), "print_time": False, "error_on_fail": False, "calc_lam_p": False}
    key = (
        problem.structure_key,
        settings.derivatives,
        settings.rows,
        compiled,
        hash(rows.tobytes()),
        repr(sorted(opts["ipopt"].items())),
    )
    if progress is None and key in _SOLVERS:
        return _SOLVERS[key]
    g = _rows_of_g(problem, rows)
    derivatives = "virtual machine"
    if settings.derivatives == "expand":
        opts["expand"] = True
        derivatives = "expand"
    else:
        loaded = None
        if compiled:  # the virtual machine's functions are built only to compile them or without a library
            loaded = compiled_nlp.compiled_derivatives(problem, rows, lambda: _row_derivatives(problem, rows))
        if loaded is not None:
            opts["jac_g"], opts["hess_lag"], opts["grad_f"] = loaded
            derivatives = "compiled"
        else:
            opts["jac_g"], opts["hess_lag"] = _row_derivatives(problem, rows)
    callback = None
    if progress is not None:
        callback = _Progress(problem, progress, rows)
        opts["iteration_callback"] = callback
    nlp = {"x": problem.w, "p": problem.p, "f": problem.cost, "g": g}
    solver = ca.nlpsol("gait", "ipopt", nlp, opts)
    solver.progress_callback = callback  # IPOPT calls it: it must live as long as the solver
    if progress is None:
        _remember(_SOLVERS, key, (solver, rows, derivatives))
    return solver, rows, derivatives


def solve(
    problem,
    x0: np.ndarray,
    settings: SolverSettings | None = None,
    progress: Callable[[int, float, float], None] | None = None,
    start: str = "given",
    multipliers: tuple[np.ndarray, np.ndarray] | None = None,
) -> GaitSolution:
    """Solve ``problem`` from the scaled point ``x0``; raise :class:`SolveError` unless IPOPT succeeds
    (with ``settings.fallback``, after solving again with it from ``x0``)."""
    settings = settings or SolverSettings.for_start(start)
    solution = _attempt(problem, x0, settings, progress, start, multipliers)
    retried = ""
    if not solution.success and settings.fallback is not None:
        first = solution
        shifted = None if progress is None else (lambda i, f, v: progress(first.iterations + 1 + i, f, v))
        solution = _attempt(problem, x0, settings.fallback, shifted, start, multipliers)
        retried = f", the last {solution.iterations} with IPOPT's defaults"
        solution.iterations += first.iterations
        solution.wall_s += first.wall_s
        solution.build_s += first.build_s
        solution.fell_back = True
    if not solution.success:
        raise SolveError(
            f"IPOPT did not solve the {problem.reference.gait} of {problem.robot.name} ({problem.robot.root} root) at "
            f"{problem.speed_m_s:g} m/s: status {solution.status} after {solution.iterations} iterations{retried} "
            f"({solution.wall_s:.1f} s); no gait written",
            solution.status,
            solution,
        )
    return solution


def _attempt(problem, x0, settings: SolverSettings, progress, start: str, multipliers) -> GaitSolution:
    """One IPOPT run with ``settings`` (its result, successful or not)."""
    t0 = time.perf_counter()
    solver, rows, derivatives = _solver(problem, settings, progress)
    build_s = time.perf_counter() - t0
    x0 = np.clip(np.asarray(x0, dtype=float), problem.lbw, problem.ubw)
    t1 = time.perf_counter()
    warm = {}
    if multipliers is not None:
        warm = {"lam_x0": multipliers[0], "lam_g0": np.asarray(multipliers[1], dtype=float)[rows]}
    res = solver(
        x0=x0,
        p=problem.parameters,
        lbx=problem.lbw,
        ubx=problem.ubw,
        lbg=problem.lbg[rows],
        ubg=problem.ubg[rows],
        **warm,
    )
    wall = time.perf_counter() - t1
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    return GaitSolution(
        problem=problem,
        x=np.array(res["x"]).ravel(),
        status=status,
        success=status in SUCCESS_STATUSES,
        iterations=int(stats.get("iter_count", -1)),
        wall_s=wall,
        build_s=build_s,
        objective=float(res["f"]),
        start=start,
        lam_x=np.array(res["lam_x"]).ravel(),
        lam_g=_full_rows(problem, rows, np.array(res["lam_g"]).ravel()),
        derivatives=derivatives,
    )


def _full_rows(problem, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` of the rows ``rows`` as a vector over every row of ``problem.g`` (zero elsewhere)."""
    out = np.zeros(problem.g.shape[0])
    out[rows] = values
    return out
