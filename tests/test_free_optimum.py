"""The QP's free optimum and active-set method (wbc/free_optimum.c) against ProxSuite and the KKT
conditions.

When no inequality row binds at the optimum under the equalities, that point is the strictly convex
QP's optimum: ``fo_solve`` must then give it (the KKT system solved by numpy to 1e-10 relative,
ProxSuite's solution to its tolerance), must refuse (0) when a row is violated and (-1) when H is
not positive definite or the data are not finite. Where rows bind, the dual active-set method must
reach ProxSuite's optimum (tight tolerance) and report an infeasible problem as failed; in the
closed loop every tick it solves must be ProxSuite's optimum of the same problem."""

import numpy as np
import pytest

from wbc import free_optimum

pytestmark = pytest.mark.skipif(free_optimum.library() is None, reason="no C compiler")


def _problem(rng, n, ne, ni, width):
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    g = rng.standard_normal(n)
    A, b = rng.standard_normal((ne, n)), rng.standard_normal(ne)
    C = rng.standard_normal((ni, n))
    # the optimum under the equalities, from the KKT system
    K = np.block([[H, A.T], [A, np.zeros((ne, ne))]])
    z = np.linalg.solve(K, np.concatenate([-g, b]))[:n]
    r = C @ z
    return [H, g, A, b, C, r - width, r + width], z


def _proxsuite(problem):
    import proxsuite

    H, g, A, b, C, lo, hi = problem
    qp = proxsuite.proxqp.dense.QP(H.shape[0], A.shape[0], C.shape[0])
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.verbose = 1e-12, 0.0, False
    qp.settings.max_iter = 2000
    qp.init(H, g, A if A.size else None, b if b.size else None, C, lo, hi)
    qp.solve()
    return qp.results


@pytest.mark.parametrize("ne", [0, 3])
def test_inside_every_row_it_is_the_optimum_and_outside_it_refuses(ne):
    rng = np.random.default_rng(ne)
    for _ in range(20):
        problem, z_kkt = _problem(rng, 8, ne, 36, width=0.05)
        fo = free_optimum.FreeOptimum.of(tuple(np.ascontiguousarray(a) for a in problem), active_set=False)
        assert fo() == free_optimum.OPTIMUM
        scale = np.abs(z_kkt).max()
        assert np.abs(fo.z - z_kkt).max() <= 1e-10 * scale
        res = _proxsuite(problem)
        assert np.abs(fo.z - res.x).max() <= 1e-7 * scale and np.abs(res.z).max() <= 1e-9
        # one row moved past the point: ProxSuite's optimum now has that row active, and fo refuses
        H, g, A, b, C, lo, hi = problem
        lo[5] = C[5] @ z_kkt + 0.01
        hi[5] = lo[5] + 1.0
        assert fo() == free_optimum.ROW_VIOLATED
        res = _proxsuite(problem)
        assert abs(C[5] @ res.x - lo[5]) <= 1e-8 and res.z[5] < 0.0


def test_not_positive_definite_or_not_finite_is_refused():
    rng = np.random.default_rng(7)
    problem, _ = _problem(rng, 6, 2, 10, width=1.0)
    arrays = tuple(np.ascontiguousarray(a) for a in problem)
    fo = free_optimum.FreeOptimum.of(arrays, active_set=False)
    assert fo() == free_optimum.OPTIMUM
    H, g, A = arrays[0], arrays[1], arrays[2]
    keep = H.copy()
    H[0, 0] = -1.0
    assert fo() == free_optimum.NOT_DEFINITE
    H[...] = keep
    A[1] = 2.0 * A[0]  # dependent equalities: the Schur complement is singular
    assert fo() == free_optimum.DEPENDENT_EQUALITIES
    A[1] = 0.5
    g[2] = np.nan
    assert fo() == free_optimum.NOT_DEFINITE


@pytest.mark.parametrize("ne", [0, 3])
def test_where_rows_bind_the_active_set_method_reaches_proxsuites_optimum(ne):
    """Feasible problems (a point y inside every row by construction) whose free optimum violates 1-9
    rows; then rows that no point satisfies."""
    rng = np.random.default_rng(10 + ne)
    for trial in range(30):
        n = (8, 12, 5)[trial % 3]
        problem, z_free = _problem(rng, n, ne, 36, width=0.05)
        H, g, A, b, C, lo, hi = problem
        basis = np.linalg.svd(A)[2][ne:].T if ne else np.eye(n)  # moves that keep the equalities
        y = z_free + basis @ rng.normal(scale=0.3, size=basis.shape[1])
        cz, cy = C @ z_free, C @ y
        lo[:], hi[:] = np.minimum(cz, cy) - 0.05, np.maximum(cz, cy) + 0.05
        for r in rng.choice(36, size=rng.integers(1, 10), replace=False):  # exclude z_free, keep y
            mid = 0.5 * (cz[r] + cy[r])
            lo[r], hi[r] = (mid, cy[r] + 1.0) if cy[r] > cz[r] else (cy[r] - 1.0, mid)
        arrays = tuple(np.ascontiguousarray(a) for a in problem)
        fo = free_optimum.FreeOptimum.of(arrays)
        assert fo() == free_optimum.ACTIVE_SET_OPTIMUM
        res = _proxsuite(arrays)
        assert np.abs(fo.z - res.x).max() <= 1e-8 * max(1.0, np.abs(res.x).max())
        assert np.all(C @ fo.z >= lo - 1e-9) and np.all(C @ fo.z <= hi + 1e-9)
        if ne:
            assert np.abs(A @ fo.z - b).max() <= 1e-9 * (1 + np.abs(b).max())
    if ne:  # a redundant equality (a combination of the others, consistent): the same optimum
        A2 = np.vstack([A, A[0] + 2.0 * A[1]])
        b2 = np.concatenate([b, [b[0] + 2.0 * b[1]]])
        redundant = free_optimum.FreeOptimum.of((H, g, A2, b2, C, lo, hi))
        assert redundant() == free_optimum.ACTIVE_SET_OPTIMUM
        assert np.abs(redundant.z - fo.z).max() <= 1e-8 * max(1.0, np.abs(fo.z).max())
    lo[0], hi[0] = 1.0, 2.0  # two rows with the same normal and disjoint ranges: infeasible
    C[1], lo[1], hi[1] = C[0], -2.0, -1.0
    assert fo() == free_optimum.ACTIVE_SET_FAILED


def test_closed_loop_free_ticks_are_proxsuites_optimum():
    """0.3 s of the planar in-place bound: most ticks' optimum binds no row (the reason for the
    shortcut), the others' rows bind; on each tick a fresh ProxSuite solve of the same problem
    agrees, and the solution's [a, f, u] is the assembly's expansion of it."""
    from wbc.sim.run import SimRequest, build

    robot, controller, sim, *_ = build(SimRequest(gait="bound", root="planar", profile="paper", duration_s=0.3))
    qp = controller.qp
    solve, checked = qp.solve, []

    def checked_solve(warm_start=True):
        sol = solve(warm_start)
        if sol.status in ("FREE_OPTIMUM", "ACTIVE_SET_OPTIMUM"):
            ref = qp._new_solver(warm_start=False)
            ref.solve()
            z, x = qp._free.z, ref.results.x
            checked.append(np.abs(z - x).max() / np.abs(x).max())
            # its expansion to [a, f, u] is the assembly's (x = T z + t), to rounding
            expanded = qp._assembly.expand(z)
            assert np.abs(qp._free.x - expanded).max() <= 1e-12 * np.abs(expanded).max()
            assert np.array_equal(np.concatenate([sol.a, sol.f.ravel(), sol.u]), qp._free.x)
        return sol

    qp.solve = checked_solve
    slog = sim.run()
    assert slog.status == "completed"
    assert len(checked) == qp.free_solves > 0.9 * len(slog.t) and qp.active_set_solves > 0
    assert max(checked) < 1e-6


def test_closed_loops_repeat_bit_for_bit_without_proxsuite():
    """Every tick of the planar bound solved in the C code (compiled without alignment-dependent
    reductions): a second run in the same process, with the heap shifted, logs the same bytes
    (ProxSuite's warm-started solves did not: their rounding follows where the heap puts the
    workspace, README "Using the Python API for closed loops")."""
    from wbc.sim.run import SimRequest, build

    logs = []
    for shift in (0, 1001):
        held = [np.zeros(shift + 1) for _ in range(7)]  # allocations that move the later ones
        robot, controller, sim, *_ = build(SimRequest(gait="bound", root="planar", profile="paper", duration_s=0.3))
        slog = sim.run()
        assert slog.status == "completed" and controller.qp.free_solves == controller.ticks
        logs.append(slog.arrays())
        del held
    assert all(logs[0][k].tobytes() == logs[1][k].tobytes() for k in logs[0])
