"""Solving the horizon problem: one interface, several QP back ends, warm-started.

* ``proxsuite`` -- the condensed dense QP (:mod:`wbc.mpc.condensed`) in ProxSuite's dense solver, one
  persistent workspace per problem size (a new contact pattern with the same number of stance
  forces reuses it), warm-started with the previous solution's forces and multipliers moved to
  the steps they now fall on.
* ``proxsuite-exact`` -- the same QP solved exactly first by the whole-body QP's C solver
  (:class:`ExactDense`: the free optimum, else the dual active-set method), ProxSuite where that
  fails: the solve 0.54-0.63x of ProxSuite's CPU time in the closed loop, ProxSuite's optimum at
  eps_abs 1e-9 to 1.7e-8 N median; not the default: the free-root 3 m/s bound fell in 8 of 32 runs
  under it, with or without a plan-to-plan force term (ProxSuite: none of 30; docs/mpc.md, "Plan
  time: session 7").
* ``hpipm`` -- the sparse stage-wise problem (states and forces of every step) in HPIPM, a
  Riccati-based interior-point QP, through ``casadi.conic`` with the stage structure (``N``, ``nx``,
  ``nu``, ``ng``; ``nx[0] = 0`` with ``x0`` folded into the first dynamics rows); one solver per
  contact pattern (cached), warm-started with the previous primal solution.
* ``daqp``, ``osqp`` -- the condensed QP through ``casadi.conic`` (DAQP cold, OSQP with a primal warm
  start), for comparison. (qpOASES through CasADi took 1.6-1.9 ms cold on the same problem, 94
  iterations, and prints its banner on stdout, which would spoil the benchmark's JSON: left out.)

Measured on this project's 2-core machine with other jobs on it (load 3), ``cursorial bench mpc``: the
pantograph's free-root bound, one stride of 15 steps of 20 ms (54-66 force variables, 108-132 rows),
re-planned every step along a closed loop, median / p99 in us:

    back end    QP solve      iterations   update (build + setup + solve)
    proxsuite    142 / 4452   1 / 2        1329 / 5903
    hpipm       1520 / 6280   4 / 6        4035 / 17165  (setup: a new solver per contact pattern)
    daqp        1635 / 6006   cold         3313 / 8190
    osqp        5957 / 11007  warm primal  9748 / 14664

Warm-started from the shifted plan, ProxSuite's dense solver needs one iteration; HPIPM's
interior point needs four to six whatever its start, each ~0.3 ms through CasADi's interface. The
update's time is the work around the solver (the horizon's arrays, the generated linearisation
and zero-order hold), not the QP. Condensing is a compiled backward recursion
(:mod:`wbc.mpc.condensed`): on recorded closed-loop plans of three robot/root cases ProxSuite with
it took 210-320 us a plan against HPIPM's 1010-1800 (six iterations), same session (docs/mpc.md).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from wbc.mpc.condensed import CondensedQp, condense, solve_exact
from wbc.mpc.horizon import HorizonProblem

#: large finite bound standing for "unbounded" where a solver needs numbers
BIG = 1e20


@dataclass(frozen=True, eq=False)
class MpcSolution:
    """The planned forces and states of one horizon problem."""

    problem: HorizonProblem
    #: stacked stance forces (N; the problem's :attr:`~HorizonProblem.variables` order)
    u: np.ndarray
    #: "solved", or the back end's word for why not
    status: str
    iterations: int
    backend: str
    #: time spent turning the problem into the back end's form (condensing, assembly), us
    setup_us: float
    #: time in the back end's solve call, us
    solve_us: float
    #: the back end's multipliers for its warm start (its own layout)
    duals: tuple = field(default=(), repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "solved"

    @property
    def forces_n(self) -> np.ndarray:
        """(N, n_feet, 3) planned ground forces (world, N; zero in swing)."""
        return self.problem.forces(self.u)

    @property
    def first_forces_n(self) -> np.ndarray:
        """(n_feet, 3): the forces of the first step (what the whole-body QP tracks)."""
        return self.forces_n[0]

    @property
    def states(self) -> np.ndarray:
        """(N + 1, nx) predicted states (the linear model)."""
        return self.problem.rollout(self.u)

    def first_accelerations(self) -> np.ndarray:
        """[CoM acceleration; angular acceleration] (world, m/s^2 and rad/s^2) at ``x0`` under the
        first forces, from the nonlinear single-rigid-body model."""
        p = self.problem
        f = p.full(self.u).reshape(p.steps, -1)[0]
        return p.model.accelerations(p.x0, f, p.plan.contact_points_m[0])


_BLOCK_MAPS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def block_map(new: np.ndarray, old: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each stance block of the plan ``new`` (stance (N, n_feet), blocks in step-then-foot
    order: the order of :attr:`HorizonProblem.variables` and of the condensed rows) was in the plan
    ``old`` ``shift`` steps ago: the block of (step k, foot i) is old's (k + shift, i). Returns the
    blocks of ``new`` that have one (bool mask) and their indices among old's blocks. Cached per pair
    of patterns: a periodic gait cycles through a few."""
    key = (new.shape, new.tobytes(), old.shape, old.tobytes(), shift)
    hit = _BLOCK_MAPS.get(key)
    if hit is None:
        if len(_BLOCK_MAPS) > 1024:
            _BLOCK_MAPS.clear()
        steps, feet = np.nonzero(new)
        index = np.full(old.shape, -1)
        index[old] = np.arange(int(old.sum()))
        src = np.full(len(steps), -1)
        inside = steps + shift < old.shape[0]
        src[inside] = index[steps[inside] + shift, feet[inside]]
        found = src >= 0
        hit = (found, src[found])
        for arr in hit:
            arr.setflags(write=False)
        _BLOCK_MAPS[key] = hit
    return hit


def shifted_forces(problem: HorizonProblem, previous: MpcSolution | None, shift: int = 1) -> np.ndarray:
    """A guess of ``problem``'s stacked forces: ``previous``'s plan ``shift`` steps on (a foot's
    force at step k is the previous plan's at step k + shift where that foot was in stance there),
    the nominal forces elsewhere."""
    nc = problem.model.nc
    guess = problem.u_nom.ravel()[problem.variables]
    if previous is not None:
        found, src = block_map(problem.plan.stance, previous.problem.plan.stance, shift)
        guess.reshape(-1, nc)[found] = previous.u.reshape(-1, nc)[src]
    return guess


class MpcSolver(ABC):
    """A QP back end for :class:`HorizonProblem`; ``solve`` may keep state for its warm start."""

    name: ClassVar[str]

    @abstractmethod
    def solve(self, problem: HorizonProblem, previous: MpcSolution | None = None, shift: int = 1) -> MpcSolution:
        """Solve ``problem``, warm-started from ``previous`` moved ``shift`` steps on (None: cold)."""


def _map_rows(new: CondensedQp, old: CondensedQp, values: np.ndarray, width: int, shift: int) -> np.ndarray:
    """``values`` laid out per stance block of ``old`` (``width`` entries per block) moved onto the
    blocks of ``new`` (:func:`block_map`), zero where a block has no counterpart."""
    found, src = block_map(new.stance, old.stance, shift)
    out = np.zeros((len(found), width))
    out[found] = values.reshape(-1, width)[src]
    return out.ravel()


class ProxSuiteDense(MpcSolver):
    """The condensed QP in ProxSuite's dense solver (persistent workspace per size, warm start); with
    ``active_set``, solved exactly first (:class:`ExactDense`), ProxSuite only where that fails.

    The normal-force bounds are rows of ``C`` here, not ProxSuite's box constraints: ProxSuite 0.8
    takes no warm start of the box's multipliers, and warm-started from forces alone with boxes it
    did not converge (200 outer iterations, dual residual stuck at 2 on a bound problem that solves
    cold in 9).

    A new number of stance blocks (the horizon sliding over a stride: a third of the plans of a
    bound) took a new workspace, 0.3-0.4 ms more than an update (ProxSuite's ``init`` allocates and
    equilibrates); the workspaces are kept per size now and a size met again is updated with a new
    equilibration (the same forces as a new workspace's to 1e-10 N on 150 plans of the free-root
    bound). Keeping the largest size instead, with the unused blocks as free variables, made
    every other plan 50 us slower (a larger dense QP, larger arrays to build): the same on average
    (measured, 150 plans of the free-root bound)."""

    name = "proxsuite"
    #: workspaces kept (least recently used dropped)
    WORKSPACES: ClassVar[int] = 8

    def __init__(
        self,
        eps_abs: float = 1e-6,
        max_iter: int = 200,
        compiled: bool = True,
        active_set: bool = False,
        reequilibrate: bool = True,
    ) -> None:
        import proxsuite

        self.eps_abs, self.max_iter = eps_abs, max_iter
        #: a kept workspace met again after another size is equilibrated anew (False: it keeps the
        #: equilibration of its first problem, as it does from one plan to the next of the same size:
        #: 0.2 ms less on those plans, a third of a bound's, but one plan of 150 was 54 N from the
        #: optimum, against 0.4-1.7 N at most re-equilibrated; docs/mpc.md, "Plan time: session 8")
        self.reequilibrate = reequilibrate
        #: condense with the compiled recursion (False: the numpy products, the reference)
        self.compiled = compiled
        #: solve exactly first (:class:`ExactDense`, the whole-body QP's free optimum and dual active
        #: set), ProxSuite only where that fails (or without a C compiler)
        self.exact = ExactDense() if active_set else None
        #: plans solved by the exact method, and by ProxSuite
        self.exact_solves = self.proxsuite_solves = 0
        self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        #: one workspace per problem size (the horizon sliding over a stride cycles through a few)
        self._qps: OrderedDict[tuple[int, int], object] = OrderedDict()
        self._dims: tuple[int, int] | None = None

    def _new(self, n: int, m: int):
        import proxsuite

        qp = proxsuite.proxqp.dense.QP(n, 0, m, False)
        qp.settings.eps_abs = self.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.max_iter
        qp.settings.verbose = False
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        return qp

    def solve(self, problem: HorizonProblem, previous: MpcSolution | None = None, shift: int = 1) -> MpcSolution:
        t0 = time.perf_counter()
        # the compiled buffers themselves, not copies: ProxSuite copies what it takes, and the QP kept
        # with the duals below is read for its structure only
        cq = condense(problem, self.compiled, fresh=False)
        add_force_rate(cq, previous, shift)
        n, m, nc, rpf = cq.n, cq.m, problem.model.nc, cq.rows_per_foot
        count = n // nc
        if self.exact is not None:
            t1 = time.perf_counter()
            u = self.exact.solve(cq)
            if u is not None:
                self.exact_solves += 1
                t2 = time.perf_counter()
                return MpcSolution(problem, u * cq.scale, "solved", 0, self.name, (t1 - t0) * 1e6, (t2 - t1) * 1e6)
        self.proxsuite_solves += 1
        if cq.work is not None:
            C, lo, hi, x, z = _warm_start_buffers(cq, previous, shift, self.name)
        else:
            C, lo, hi = _two_sided_rows(cq)
            x = shifted_forces(problem, previous, shift) / cq.scale
            z = np.zeros(m + count)
            if previous is not None and previous.backend == self.name and previous.duals:
                old, last = previous.duals  # ProxSuite's multipliers and the QP they belong to
                z[:m] = _map_rows(cq, last, old[: last.m], rpf, shift)
                z[m:] = _map_rows(cq, last, old[last.m :], 1, shift)
        t1 = time.perf_counter()
        dims = (n, m + count)
        qp = self._qps.get(dims)
        if qp is None:
            qp = self._qps[dims] = self._new(*dims)
            qp.init(cq.H, cq.g, None, None, C, lo, hi)
            if len(self._qps) > self.WORKSPACES:
                self._qps.popitem(last=False)
        else:
            # a size again after another: equilibrated anew, as a new workspace would be
            self._qps.move_to_end(dims)
            qp.update(H=cq.H, g=cq.g, C=C, l=lo, u=hi, update_preconditioner=self.reequilibrate and self._dims != dims)
        self._dims = dims
        qp.solve(x, None, z)
        t2 = time.perf_counter()
        res = qp.results
        solved = res.info.status == self._solved
        return MpcSolution(
            problem,
            np.array(res.x) * cq.scale,
            "solved" if solved else str(res.info.status).rsplit(".", 1)[-1],
            int(res.info.iter),
            self.name,
            (t1 - t0) * 1e6,
            (t2 - t1) * 1e6,
            (np.array(res.z), cq),
        )


def add_force_rate(cq: CondensedQp, previous: MpcSolution | None, shift: int = 1) -> None:
    """Add the problem's plan-to-plan term ``r_rate |U - U_last|^2`` to ``cq``'s ``H`` and ``g`` in
    place (scaled variables), ``U_last`` the last plan moved ``shift`` steps on (:func:`shifted_forces`);
    nothing without a last plan or with ``r_rate`` 0."""
    p = cq.problem
    if previous is None or p.r_rate == 0.0:
        return
    w = 2.0 * p.r_rate * cq.scale * cq.scale
    cq.H[np.diag_indices(cq.n)] += w
    cq.g[:] -= (w / cq.scale) * shifted_forces(p, previous, shift)


def _warm_start_buffers(
    cq: CondensedQp, previous: MpcSolution | None, shift: int, backend: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ProxSuite's (C, lower, upper, scaled guess, multipliers) of ``cq`` condensed into the compiled
    buffers (``condense(..., fresh=False)``): the arithmetic of :func:`_two_sided_rows`,
    :func:`shifted_forces` and :func:`_map_rows` (their readable references) with the bounds written
    into the buffers' own arrays, the guess read by the layout's columns and the blocks mapped once.
    ``previous``: the last plan (None: cold); its multipliers are used if it is ``backend``'s."""
    work, p = cq.work, cq.problem
    nc, rpf = p.model.nc, cq.rows_per_foot
    lo, hi = work.finite_bounds(BIG)
    x = p.u_nom.ravel()[work.columns] / cq.scale
    z = work.duals
    if previous is not None:
        found, src = block_map(cq.stance, previous.problem.plan.stance, shift)
        x.reshape(-1, nc)[found] = previous.u.reshape(-1, nc)[src] / cq.scale
        z[:] = 0.0
        if previous.backend == backend and previous.duals:
            old, last = previous.duals  # ProxSuite's multipliers and the QP they belong to
            m, count = cq.m, len(found)
            z[:m].reshape(count, rpf)[found] = old[: last.m].reshape(-1, rpf)[src]
            z[m:][found] = old[last.m :][src]
    else:
        z[:] = 0.0
    return cq.C_normal, lo, hi, x, z


def _two_sided_rows(cq: CondensedQp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C, lower, upper) of the condensed QP as two-sided rows only: each stance foot's pyramid and
    actuator rows, then one row per stance block picking its normal force (finite bounds: ``BIG``
    for none)."""
    nc = cq.problem.model.nc
    lo = np.maximum(np.concatenate([cq.lower, cq.u_lower[nc - 1 :: nc]]), -BIG)
    hi = np.minimum(np.concatenate([cq.upper, cq.u_upper[nc - 1 :: nc]]), BIG)
    return cq.C_normal, lo, hi


class ExactDense:
    """The condensed QP solved exactly by the whole-body QP's C solver (:mod:`wbc.free_optimum`): the
    optimum without rows (Cholesky of ``H``) where every row holds there, else the dual active-set
    method from it. The condensed Hessian is positive definite (its smallest eigenvalue is the force
    weight's ``2 r s^2``, along the forces the single rigid body does not see, such as two stance
    feet pushing against each other), so the optimum is unique: ProxSuite converges to the same one
    (docs/mpc.md, "Plan time: session 7"). One bound problem per size (its arrays copied in)."""

    #: problem sizes kept (least recently used dropped)
    SIZES: ClassVar[int] = 8

    def __init__(self) -> None:
        self._bound: OrderedDict[tuple[int, int], tuple[tuple[np.ndarray, ...], object]] = OrderedDict()

    def solve(self, cq: CondensedQp) -> np.ndarray | None:
        """The scaled optimum of ``cq`` with its rows two-sided (:func:`_two_sided_rows`; a fresh
        array), or None where the method fails (an infeasible or degenerate active set, no C
        compiler). The compiled condensing's buffers (``condense(..., fresh=False)``) are solved
        where they are (:func:`wbc.mpc.condensed.solve_exact`), other QPs copied in."""
        from wbc.free_optimum import ACTIVE_SET_OPTIMUM, OPTIMUM, FreeOptimum

        if cq.work is not None:
            return solve_exact(cq)
        C, lo, hi = _two_sided_rows(cq)
        n, m = cq.n, C.shape[0]
        key = (n, m)
        hit = self._bound.get(key)
        if hit is None:
            z = np.zeros
            arrays = (z((n, n)), z(n), z((0, n)), z(0), z((m, n)), z(m), z(m))
            hit = self._bound[key] = (arrays, FreeOptimum.of(arrays))
            if len(self._bound) > self.SIZES:
                self._bound.popitem(last=False)
        else:
            self._bound.move_to_end(key)
        arrays, solver = hit
        if solver is None:
            return None
        H, g, _, _, Cb, lb, ub = arrays
        H[:], g[:], Cb[:], lb[:], ub[:] = cq.H, cq.g, C, lo, hi
        return solver.x.copy() if solver() in (OPTIMUM, ACTIVE_SET_OPTIMUM) else None


class CasadiDense(MpcSolver):
    """The condensed QP through ``casadi.conic`` with one of CasADi's dense-capable plugins."""

    OPTIONS: ClassVar[dict[str, dict]] = {
        "daqp": {},
        "osqp": {
            "osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "polish": False},
            "warm_start_primal": True,
        },
    }

    def __init__(self, plugin: str) -> None:
        self.name = plugin
        self._solvers: OrderedDict[tuple[int, int], object] = OrderedDict()

    def _solver(self, n: int, m: int):
        import casadi as ca

        key = (n, m)
        if key not in self._solvers:
            sparsity = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
            opts = {**self.OPTIONS[self.name], "error_on_fail": False}
            self._solvers[key] = ca.conic(f"mpc_{self.name}", self.name, sparsity, opts)
            if len(self._solvers) > 16:
                self._solvers.popitem(last=False)
        return self._solvers[key]

    def solve(self, problem: HorizonProblem, previous: MpcSolution | None = None, shift: int = 1) -> MpcSolution:
        t0 = time.perf_counter()
        cq = condense(problem)
        solver = self._solver(cq.n, cq.m)
        x0 = shifted_forces(problem, previous, shift) / cq.scale
        t1 = time.perf_counter()
        out = solver(h=cq.H, g=cq.g, a=cq.C, lba=cq.lower, uba=cq.upper, lbx=cq.u_lower, ubx=cq.u_upper, x0=x0)
        t2 = time.perf_counter()
        stats = solver.stats()
        status = "solved" if stats.get("success") else str(stats.get("return_status"))
        iterations = int(stats.get("iter_count", -1)) if isinstance(stats.get("iter_count"), (int, float)) else -1
        return MpcSolution(
            problem,
            np.asarray(out["x"]).ravel() * cq.scale,
            status,
            iterations,
            self.name,
            (t1 - t0) * 1e6,
            (t2 - t1) * 1e6,
        )


@dataclass(frozen=True, eq=False)
class _StageLayout:
    """The sparse stage-wise QP of one contact pattern: variables ``[u_0, x_1, u_1, ..., x_N]``, rows
    per step ``[dynamics (nx), pyramid and actuator rows]``; where each block's entries go among the
    nonzeros of ``A`` (CSC order of its sparsity)."""

    solver: object
    a_sparsity: object
    n_var: int
    n_row: int
    u_cols: np.ndarray  # (n_forces,) column of each stacked force
    x_cols: np.ndarray  # (N, nx) columns of x_1 .. x_N
    dyn_rows: np.ndarray  # (N, nx)
    con_rows: np.ndarray  # (n_stance * rows_per_foot,)
    a_order: np.ndarray  # permutation: triplet values -> CSC nonzeros of A
    h_index: np.ndarray  # CSC nonzeros of H (diagonal) in variable order


class HpipmStages(MpcSolver):
    """The sparse stage-wise problem in HPIPM through ``casadi.conic`` (one solver per contact pattern)."""

    name = "hpipm"

    def __init__(self, mode: str = "speed", iter_max: int = 50, cache: int = 64) -> None:
        self.mode, self.iter_max, self.cache = mode, iter_max, cache
        self._layouts: OrderedDict[tuple, _StageLayout] = OrderedDict()

    def _layout(self, problem: HorizonProblem) -> _StageLayout:
        import casadi as ca
        import scipy.sparse as sp

        key = (problem.pattern, problem.rows_per_foot, problem.model.nx, problem.model.nc)
        if key in self._layouts:
            self._layouts.move_to_end(key)
            return self._layouts[key]
        N, nx, nc = problem.steps, problem.model.nx, problem.model.nc
        stance = problem.plan.stance
        nus = stance.sum(axis=1) * nc
        rpf = problem.rows_per_foot
        ngs = stance.sum(axis=1) * rpf
        u_cols, x_cols, dyn_rows, con_rows = [], np.zeros((N, nx), dtype=int), np.zeros((N, nx), dtype=int), []
        col = row = 0
        for k in range(N):
            u_cols.append(col + np.arange(nus[k]))
            col += nus[k]
            x_cols[k] = col + np.arange(nx)
            col += nx
            dyn_rows[k] = row + np.arange(nx)
            row += nx
            con_rows.append(row + np.arange(ngs[k]))
            row += ngs[k]
        u_cols = np.concatenate(u_cols).astype(int)
        con_rows = np.concatenate(con_rows).astype(int)
        n_var, n_row = col, row
        rows, cols = self._triplets(problem, u_cols, x_cols, dyn_rows, con_rows)
        A = sp.csc_matrix((np.arange(len(rows)) + 1.0, (rows, cols)), shape=(n_row, n_var))
        A.sort_indices()
        a_order = (A.data - 1).astype(int)
        Asp = ca.Sparsity(n_row, n_var, A.indptr.tolist(), A.indices.tolist())
        Hsp = ca.Sparsity.diag(n_var)
        struct = {
            "N": N,
            "nx": [0] + [nx] * N,
            "nu": [int(v) for v in nus] + [0],
            "ng": [int(v) for v in ngs] + [0],
        }
        opts = {**struct, "inf": 1e4, "hpipm": {"mode": self.mode, "iter_max": self.iter_max, "warm_start": 1}}
        solver = ca.conic("mpc_hpipm", "hpipm", {"h": Hsp, "a": Asp}, {**opts, "error_on_fail": False})
        layout = _StageLayout(solver, Asp, n_var, n_row, u_cols, x_cols, dyn_rows, con_rows, a_order, np.arange(n_var))
        self._layouts[key] = layout
        if len(self._layouts) > self.cache:
            self._layouts.popitem(last=False)
        return layout

    @staticmethod
    def _triplets(problem, u_cols, x_cols, dyn_rows, con_rows):
        """Rows and columns of A's entries in the order :meth:`_values` lists them."""
        N, nx, nc = problem.steps, problem.model.nx, problem.model.nc
        step_of = np.repeat(np.arange(N), problem.plan.stance.sum(axis=1) * nc)
        rows, cols = [], []
        # A_k (k >= 1): rows of step k, columns of x_k
        r = dyn_rows[1:, :, None].repeat(nx, axis=2)
        c = x_cols[:-1, None, :].repeat(nx, axis=1)
        rows.append(r.ravel())
        cols.append(c.ravel())
        # B_k: (nx, n) entries row-major: row of its step, column of its force
        rows.append((dyn_rows[step_of].T).ravel())
        cols.append(np.broadcast_to(u_cols, (nx, len(u_cols))).ravel())
        # -I on x_{k+1}
        rows.append(dyn_rows.ravel())
        cols.append(x_cols.ravel())
        # per stance foot: (rows_per_foot, nc) block
        rpf = problem.rows_per_foot
        count = len(u_cols) // nc
        rr = con_rows.reshape(count, rpf)[:, :, None].repeat(nc, axis=2)
        cc = u_cols.reshape(count, nc)[:, None, :].repeat(rpf, axis=1)
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        return np.concatenate(rows), np.concatenate(cols)

    def solve(self, problem: HorizonProblem, previous: MpcSolution | None = None, shift: int = 1) -> MpcSolution:
        t0 = time.perf_counter()
        L = self._layout(problem)
        model = problem.model
        N, nx, nc = problem.steps, model.nx, model.nc
        s = model.weight_n
        A, B, c = problem.dynamics.A, problem.dynamics.B, problem.dynamics.c
        var = problem.variables
        Bs = B.transpose(1, 0, 2).reshape(nx, -1)[:, var] * s
        steps, feet = np.nonzero(problem.plan.stance)
        blocks = [np.broadcast_to(problem.pyramid, (len(steps), *problem.pyramid.shape))]
        lo = [np.full((len(steps), problem.pyramid.shape[0]), -np.inf)]
        hi = [np.zeros((len(steps), problem.pyramid.shape[0]))]
        if problem.actuator_matrix is not None:
            blocks.append(problem.actuator_matrix[steps, feet])
            lo.append(problem.actuator_lower[steps, feet])
            hi.append(problem.actuator_upper[steps, feet])
        blocks = np.concatenate(blocks, axis=1) * s
        norms = np.linalg.norm(blocks, axis=2)
        blocks = blocks / norms[:, :, None]
        values = np.concatenate([A[1:].ravel(), Bs.ravel(), -np.ones(N * nx), blocks.ravel()])
        a_nz = values[L.a_order]
        # cost: x_k weighted 2 q, forces 2 r s^2 (scaled)
        h_diag = np.zeros(L.n_var)
        g = np.zeros(L.n_var)
        h_diag[L.x_cols] = 2.0 * problem.q
        g[L.x_cols] = -2.0 * problem.q * problem.x_ref
        u_nom = problem.u_nom.ravel()[var] / s
        h_diag[L.u_cols] = 2.0 * problem.r * s * s
        g[L.u_cols] = -2.0 * problem.r * s * s * u_nom
        lba = np.zeros(L.n_row)
        uba = np.zeros(L.n_row)
        b = -c.copy()
        b[0] -= A[0] @ problem.x0
        lba[L.dyn_rows] = b
        uba[L.dyn_rows] = b
        lba[L.con_rows] = (np.concatenate(lo, axis=1) / norms).ravel()
        uba[L.con_rows] = (np.concatenate(hi, axis=1) / norms).ravel()
        lbx = np.full(L.n_var, -np.inf)
        ubx = np.full(L.n_var, np.inf)
        fz = L.u_cols.reshape(-1, nc)[:, -1]
        lbx[fz] = problem.normal_min_n / s
        ubx[fz] = problem.normal_max_n / s
        x0 = np.zeros(L.n_var)
        u_guess = shifted_forces(problem, previous, shift)
        x0[L.u_cols] = u_guess / s
        x0[L.x_cols] = problem.rollout(u_guess)[1:]
        t1 = time.perf_counter()
        import casadi as ca

        h = ca.DM(ca.Sparsity.diag(L.n_var), h_diag)
        out = L.solver(h=h, g=g, a=ca.DM(L.a_sparsity, a_nz), lba=lba, uba=uba, lbx=lbx, ubx=ubx, x0=x0)
        t2 = time.perf_counter()
        stats = L.solver.stats()
        x = np.asarray(out["x"]).ravel()
        status = "solved" if stats.get("success") else str(stats.get("return_status"))
        return MpcSolution(
            problem,
            x[L.u_cols] * s,
            status,
            int(stats.get("iter_count", -1)),
            self.name,
            (t1 - t0) * 1e6,
            (t2 - t1) * 1e6,
        )


#: back end name -> factory
BACKENDS = {
    "proxsuite": ProxSuiteDense,
    "hpipm": HpipmStages,
    "daqp": lambda: CasadiDense("daqp"),
    "osqp": lambda: CasadiDense("osqp"),
    "proxsuite-exact": lambda: ProxSuiteDense(active_set=True),
}
#: the chosen back end: warm-started dense ProxSuite solves the one-stride bound in one iteration,
#: 142 us median against HPIPM's 1520 (see the module docstring)
DEFAULT_BACKEND = "proxsuite"


def make_solver(name: str = DEFAULT_BACKEND) -> MpcSolver:
    """A new solver of the back end ``name`` (one of :data:`BACKENDS`)."""
    from robots.errors import choices_message
    from wbc import WbcError

    if name not in BACKENDS:
        raise WbcError(choices_message("MPC backend", name, BACKENDS))
    return BACKENDS[name]()
