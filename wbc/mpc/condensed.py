"""The horizon problem condensed onto the forces: the states eliminated through the dynamics.

With ``x_{k+1} = A_k x_k + B_k f_k + c_k`` from ``x0``, the stacked states are
``X = G U + h`` (``G`` block lower triangular, ``h`` the free response), so the problem becomes a
dense QP over the stance forces ``U`` alone (MIT Cheetah 3's formulation):

    min 1/2 U^T H U + g^T U   s.t.  l <= C U <= u,  U_lo <= U <= U_hi
    H = 2 (G^T Q G + R),  g = 2 (G^T Q (h - X_ref) - R U_nom)

The rows are block diagonal (each stance foot's pyramid faces and actuator rows on its own forces).
For the solvers the variables are scaled to the robot's weight (``U = m g U_hat``) and each row to
unit norm, so that every entry is of order one.

``G``, ``h``, ``G^T Q G`` and ``G^T Q (h - X_ref)`` come from ``condense.c`` (a backward recursion
over the steps, compiled once with the system C compiler and cached, loaded with ctypes) when it
can be built; the numpy products below are the readable reference (``compiled=False``), and
``tests/test_mpc.py`` checks that the two agree.
"""

from __future__ import annotations

import ctypes
import functools
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbc.mpc.horizon import HorizonProblem

log = logging.getLogger("cursorial.wbc")

SOURCE = Path(__file__).with_name("condense.c")
#: tried in turn: for this machine's vector units, then portable
C_FLAGS = (("-O3", "-march=native"), ("-O2",))
_LIB: list = []  # the loaded library (or None), once per process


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
    #: rows per stance foot
    rows_per_foot: int
    #: (N, n_feet) bool: the contact pattern the blocks come from
    stance: np.ndarray
    #: ``C`` and below it one row per stance block picking its normal force (m + n / nc, n)
    C_normal: np.ndarray
    #: what it was condensed from
    problem: HorizonProblem
    #: the compiled buffers the arrays are views of (``condense(..., fresh=False)``), else None
    work: _Work | None = None

    @functools.cached_property
    def _prediction(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.problem
        s = p.model.weight_n
        lay = _layout(p.plan.stance, p.model.nc, p.rows_per_foot, p.normal_min_n / s, p.normal_max_n / s)
        return _products_numpy(p, lay)[:2]

    @property
    def G(self) -> np.ndarray:
        """The prediction ``X = G U + h`` (unscaled): (N * nx, n) (on demand, the numpy products)."""
        return self._prediction[0]

    @property
    def h(self) -> np.ndarray:
        """(N * nx): the free response of the prediction."""
        return self._prediction[1]

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def m(self) -> int:
        return self.C.shape[0]


@dataclass(frozen=True, eq=False)
class _Layout:
    """What the condensed QP's structure depends on, the contact pattern and the rows per foot,
    worked out once per pattern (a periodic gait cycles through a few): the stance blocks, where each
    block's rows go in ``C``, and the unscaled bound templates."""

    #: (N + 1): where step k's variables start and end
    ends: np.ndarray
    #: (n_stance,) each: the step and the foot of each stance block
    steps: np.ndarray
    feet: np.ndarray
    #: flat indices into ``C`` (count * rpf, n) of each block's (rpf, nc) entries
    scatter: np.ndarray
    #: (n,): index of each variable's column in the stacked all-feet B (N * n_feet * nc)
    columns: np.ndarray
    #: (n,): the same within its step's B (n_feet * nc), int64 (for ``condense.c``)
    step_columns: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray


_LAYOUTS: dict[tuple, _Layout] = {}


def _layout(stance: np.ndarray, nc: int, rpf: int, normal_min: float, normal_max: float) -> _Layout:
    key = (stance.shape, stance.tobytes(), nc, rpf, normal_min, normal_max)
    layout = _LAYOUTS.get(key)
    if layout is None:
        if len(_LAYOUTS) > 256:  # patterns of a few gaits; bounded for a long run of changing ones
            _LAYOUTS.clear()
        steps, feet = np.nonzero(stance)
        count, n = len(steps), len(steps) * nc
        rows = np.arange(count)[:, None, None] * rpf + np.arange(rpf)[None, :, None]
        cols = np.arange(count)[:, None, None] * nc + np.arange(nc)[None, None, :]
        u_lo = np.full(nc, -np.inf)
        u_hi = np.full(nc, np.inf)
        u_lo[-1], u_hi[-1] = normal_min, normal_max
        n_feet = stance.shape[1]
        layout = _Layout(
            ends=np.concatenate([[0], np.cumsum(stance.sum(axis=1) * nc)]).astype(np.int64),
            steps=steps.astype(np.int64),
            feet=feet.astype(np.int64),
            scatter=(rows * n + cols).ravel(),
            columns=((steps * n_feet + feet)[:, None] * nc + np.arange(nc)[None]).ravel(),
            step_columns=(feet[:, None] * nc + np.arange(nc)[None]).ravel().astype(np.int64),
            u_lower=np.tile(u_lo, count),
            u_upper=np.tile(u_hi, count),
        )
        for arr in vars(layout).values():
            arr.setflags(write=False)
        _LAYOUTS[key] = layout
    return layout


def condense(problem: HorizonProblem, compiled: bool = True, fresh: bool = True) -> CondensedQp:
    """The condensed, scaled QP of ``problem`` (see the module docstring); ``compiled`` False: the
    numpy products (the reference), as without a C compiler. ``fresh`` False: the compiled path's
    arrays are its buffers (no copies), valid until the next problem of the same shape is condensed,
    and :func:`solve_exact` solves them where they are."""
    model, plan = problem.model, problem.plan
    nc = model.nc
    s = model.weight_n
    rpf = problem.rows_per_foot
    lay = _layout(plan.stance, nc, rpf, problem.normal_min_n / s, problem.normal_max_n / s)
    lib = library() if compiled else None
    work = None
    if lib is not None:
        work = _work(problem, lay)
        H, g, C_normal, lower, upper, G, h = work(problem, lib, fresh)
    else:
        G, h, H, g = _products_numpy(problem, lay)
        C_normal, lower, upper = _rows_numpy(problem, lay)
    if problem.stance_rows is not None:
        _add_stance_rows(problem, G, h, H, g)

    count = len(lay.steps)
    m = count * rpf
    return CondensedQp(
        H=H,
        g=g,
        C=C_normal[:m],
        lower=lower,
        upper=upper,
        u_lower=lay.u_lower,
        u_upper=lay.u_upper,
        scale=s,
        rows_per_foot=rpf,
        stance=plan.stance,
        C_normal=C_normal,
        problem=problem,
        work=None if fresh else work,
    )


def solve_exact(cq: CondensedQp) -> np.ndarray | None:
    """The scaled optimum of ``cq`` with its rows two-sided (each stance foot's pyramid and actuator
    rows, then its normal force between its bounds) by the whole-body QP's C solver
    (:mod:`wbc.free_optimum`: the free optimum, else the dual active-set method), a fresh array;
    None where that fails or ``cq`` is not the compiled buffers of ``condense(..., fresh=False)``."""
    work = cq.work
    return None if work is None else work.exact()


def _add_stance_rows(problem: HorizonProblem, G: np.ndarray, h: np.ndarray, H: np.ndarray, g: np.ndarray) -> None:
    """Add the stance legs' kinematic rows ``sum_k |K_k x_{k+1}|^2`` (:mod:`wbc.mpc.stance`) to
    ``H`` and ``g`` in place (scaled variables, as the state cost): with ``K X = K G U + K h``,
    ``H += 2 s^2 (K G)^T K G``, ``g += 2 s (K G)^T K h``. In numpy after either path's products."""
    K = problem.stance_rows
    N, nx = problem.steps, problem.model.nx
    steps, rows = np.nonzero(np.any(K != 0.0, axis=2))  # the stance feet's rows only
    if len(steps) == 0:
        return
    Kr = K[steps, rows]  # (m, nx)
    G3 = G.reshape(N, nx, -1)
    KG = np.einsum("mi,min->mn", Kr, G3[steps])
    Kh = np.einsum("mi,mi->m", Kr, h.reshape(N, nx)[steps])
    s = problem.model.weight_n
    H += (2.0 * s * s) * (KG.T @ KG)
    g += (2.0 * s) * (KG.T @ Kh)


def compiled_library(source: Path, what: str, declare) -> ctypes.PyDLL | None:
    """One of the MPC's C files compiled and cached when missing (:func:`ocp.compiled.c_library`, keyed
    by its source, :data:`C_FLAGS` and the machine), its functions' signatures set by ``declare(lib)``;
    None when that is not possible (the caller's numpy path is used). ``ctypes.PyDLL`` keeps the GIL:
    a call of some 10 us."""
    from ocp.compiled import c_library
    from wbc.compiled_terms import host_isa

    lib = c_library(
        source, "mpc", C_FLAGS, what=what, fallback="numpy", args=(), key=host_isa().encode(), loader=ctypes.PyDLL
    )
    if lib is not None:
        declare(lib)
    return lib


def _declare_condense(lib) -> None:
    i, p = ctypes.c_int, ctypes.c_void_p
    d = ctypes.c_double
    lib.mpc_condense.argtypes = [i, i, i, i] + [p] * 5 + [ctypes.c_long] * 3 + [p] * 4 + [d, d] + [p] * 5
    lib.mpc_condense.restype = None
    lib.mpc_rows.argtypes = [i] * 6 + [p] * 6 + [d] * 2 + [p] * 3
    lib.mpc_rows.restype = None


def library() -> ctypes.PyDLL | None:
    """The compiled ``condense.c`` (:func:`compiled_library`), once per process; None when that is not
    possible."""
    if not _LIB:
        _LIB.append(compiled_library(SOURCE, "the MPC's compiled condensing", _declare_condense))
    return _LIB[0]


def _products_numpy(problem: HorizonProblem, lay: _Layout) -> tuple[np.ndarray, ...]:
    """(G, h, H, g) by the dense products: the readable reference."""
    N, nx = problem.steps, problem.model.nx
    n, ends = len(lay.columns), lay.ends
    A, B, c = problem.dynamics.A, problem.dynamics.B, problem.dynamics.c
    # (nx, n): each step's stance columns of B
    Bs = B.transpose(1, 0, 2).reshape(nx, -1)[:, lay.columns]
    # [G_k, h_k] = A_k [G_{k-1}, h_{k-1}] + [B_k's columns, c_k], from [0, x0]: one product a step
    # (the columns of later steps are zero until their step, and stay so)
    Gh = np.empty((N, nx, n + 1))
    prev = np.zeros((nx, n + 1))
    prev[:, n] = problem.x0
    for k in range(N):
        lo, hi = ends[k], ends[k + 1]
        out = Gh[k]
        np.matmul(A[k], prev, out=out)
        out[:, lo:hi] = Bs[:, lo:hi]
        out[:, n] += c[k]
        prev = out
    G = Gh[:, :, :n].reshape(N * nx, n)
    h = Gh[:, :, n].ravel()
    GQ = G.T * np.tile(problem.q, N)
    H = GQ @ G
    H[np.diag_indices(n)] += problem.r
    s = problem.model.weight_n
    H *= 2.0 * s * s
    u_nom = problem.u_nom.ravel()[lay.columns]
    g = (2.0 * s) * (GQ @ (h - problem.x_ref.ravel()) - problem.r * u_nom)
    return G, h, H, g


def _rows_numpy(problem: HorizonProblem, lay: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C with the normal-force rows below, lower, upper) of the scaled rows: the readable reference."""
    nc, s, rpf = problem.model.nc, problem.model.weight_n, problem.rows_per_foot
    count = len(lay.steps)
    n = count * nc
    pyr = problem.pyramid
    npyr = pyr.shape[0]
    blocks = np.empty((count, rpf, nc))
    blocks[:, :npyr] = pyr
    lower = np.empty((count, rpf))
    upper = np.empty((count, rpf))
    lower[:, :npyr] = -np.inf
    upper[:, :npyr] = 0.0
    if problem.actuator_matrix is not None:
        blocks[:, npyr:] = problem.actuator_matrix[lay.steps, lay.feet]
        lower[:, npyr:] = problem.actuator_lower[lay.steps, lay.feet]
        upper[:, npyr:] = problem.actuator_upper[lay.steps, lay.feet]
    # rows of unit norm in the scaled variables (the scale cancels in the norm)
    norms = np.sqrt(np.einsum("bij,bij->bi", blocks, blocks))
    blocks /= norms[:, :, None]
    C = np.zeros((count * rpf + count, n))
    C.ravel()[lay.scatter] = blocks.ravel()
    C[count * rpf + np.arange(count), np.arange(count) * nc + nc - 1] = 1.0
    return C, (lower / (s * norms)).ravel(), (upper / (s * norms)).ravel()


class _Work:
    """``condense.c``'s arrays for one problem shape (contact pattern, model, actuator rows), their
    addresses taken once (a numpy array's ``ctypes.data`` costs microseconds): the inputs are copied
    in, the outputs copied out."""

    def __init__(self, problem: HorizonProblem, lay: _Layout) -> None:
        model = problem.model
        N, nx, nc, nf = problem.steps, model.nx, model.nc, model.n_feet
        n, count, rpf = len(lay.columns), len(lay.steps), problem.rows_per_foot
        nu = nf * nc
        na = 0 if problem.actuator_matrix is None else problem.actuator_matrix.shape[2]
        z = np.zeros
        self.A, self.B, self.c = z((N, nx, nx)), z((N, nx, nu)), z((N, nx))
        self.x0, self.q, self.xref, self.unom = z(nx), z(nx), z((N, nx)), z((N, nu))
        # G's and C's entries that are zero for this layout are zeroed here only: condense.c writes
        # the others (the same ones every call)
        self.G, self.h, self.H, self.g = z((N * nx, n)), z(N * nx), z((n, n)), z(n)
        work = z(2 * nx * nx + 2 * nx + nx * n)
        self.pyr = z(problem.pyramid.shape)
        self.act, self.act_lo, self.act_hi = z((N, nf, max(na, 1), nc)), z((N, nf, max(na, 1))), z((N, nf, max(na, 1)))
        self.C = z((count * rpf + count, n))
        # two-sided bounds of C's rows: the pyramid's and actuators' (written by mpc_rows), then the
        # normal forces' (fixed by the layout)
        self.lower2, self.upper2 = z(count * rpf + count), z(count * rpf + count)
        self.lower2[count * rpf :], self.upper2[count * rpf :] = lay.u_lower[nc - 1 :: nc], lay.u_upper[nc - 1 :: nc]
        self.lower, self.upper = self.lower2[: count * rpf], self.upper2[: count * rpf]
        self.na = na
        #: the two-sided bounds with the infinite ones finite (:meth:`finite_bounds`), ProxSuite's
        #: multipliers' buffer (its warm start) and the layout's columns of the stance forces
        self._finite = (z(count * rpf + count), z(count * rpf + count))
        self.duals = z(count * rpf + count)
        self.columns = lay.columns
        self._exact: list = []  # the C solver bound to these buffers, made on first use
        self._keep = (lay, work, model)  # alive while cached: their ids stay theirs

        def at(*arrays):
            return [a.ctypes.data for a in arrays]

        self.condense_args = (
            [N, nx, n, nu]
            + at(lay.ends, lay.step_columns, self.A, self.B, self.c)
            + [nx * nx, nx * nu, nx]
            + at(self.x0, self.q, self.xref, self.unom)
            + [problem.r, model.weight_n]
            + at(self.G, self.h, self.H, self.g, work)
        )
        #: per generated zero-order hold (``DiscreteDynamics.source``): ``condense_args`` reading its
        #: buffer's rows (``_Linearise.rows``) instead of :attr:`A`, :attr:`B`, :attr:`c`
        self._in_place: dict[int, tuple] = {}
        self.rows_args = (
            [count, rpf, self.pyr.shape[0], nc, na, nf]
            + at(lay.steps, lay.feet, self.pyr, self.act, self.act_lo, self.act_hi)
            + [model.weight_n, -np.inf]
            + at(self.C, self.lower, self.upper)
        )

    def finite_bounds(self, big: float) -> tuple[np.ndarray, np.ndarray]:
        """The two-sided rows' bounds now (``lower2``, ``upper2``) clipped to ``[-big, big]``, in
        buffers of their own (overwritten by the next call)."""
        lo, hi = self._finite
        np.maximum(self.lower2, -big, out=lo)
        np.minimum(self.upper2, big, out=hi)
        return lo, hi

    def exact(self) -> np.ndarray | None:
        """:func:`solve_exact` of the problem in the buffers now."""
        if not self._exact:
            from wbc.free_optimum import FreeOptimum

            n = self.H.shape[0]
            problem = (self.H, self.g, np.zeros((0, n)), np.zeros(0), self.C, self.lower2, self.upper2)
            self._exact.append(FreeOptimum.of(problem))
        solver = self._exact[0]
        if solver is None:
            return None
        from wbc.free_optimum import ACTIVE_SET_OPTIMUM, OPTIMUM

        return solver.x.copy() if solver() in (OPTIMUM, ACTIVE_SET_OPTIMUM) else None

    def __call__(self, problem: HorizonProblem, lib, fresh: bool = True) -> tuple[np.ndarray, ...]:
        """(H, g, C with the normal rows, lower, upper) of ``problem`` (fresh arrays, or with
        ``fresh`` False the buffers), then G and h."""
        dyn = problem.dynamics
        args = self.condense_args
        src = dyn.source
        if src is not None and src.holds(dyn):
            # the generated zero-order hold's buffer still holds these dynamics: read where it wrote
            # them (its swing columns of B are not the problem's zeros, but condensing reads only the
            # stance columns, which the swing mask leaves as they are)
            hit = self._in_place.get(id(src))
            if hit is None or hit[0] is not src:
                args = list(args)
                args[6:12] = src.rows()
                hit = self._in_place[id(src)] = (src, args)
            args = hit[1]
        else:
            self.A[:], self.B[:], self.c[:] = dyn.A, dyn.B, dyn.c
        self.x0[:], self.q[:], self.xref[:], self.unom[:] = problem.x0, problem.q, problem.x_ref, problem.u_nom
        self.pyr[:] = problem.pyramid
        if self.na:
            self.act[:] = problem.actuator_matrix
            self.act_lo[:], self.act_hi[:] = problem.actuator_lower, problem.actuator_upper
        args[-7] = problem.r
        lib.mpc_condense(*args)
        lib.mpc_rows(*self.rows_args)
        # G and h as views (read at once by the stance rows, before the next call)
        out = (self.H, self.g, self.C, self.lower, self.upper)
        if fresh:
            out = tuple(a.copy() for a in out)
        return (*out, self.G, self.h)


_WORK: dict[tuple, _Work] = {}


def _work(problem: HorizonProblem, lay: _Layout) -> _Work:
    """``condense.c``'s buffers for ``problem``'s shape (module docstring), kept per shape."""
    model = problem.model
    na = 0 if problem.actuator_matrix is None else problem.actuator_matrix.shape[2]
    key = (id(lay), id(model), na)
    work = _WORK.get(key)
    if work is None or work._keep[0] is not lay or work._keep[2] is not model:
        if len(_WORK) > 64:
            _WORK.clear()
        work = _WORK[key] = _Work(problem, lay)
    return work
