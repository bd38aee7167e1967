"""The whole-body QP: its solutions satisfy the physics and the limits, and an independent solver
(quadprog, active set) finds the same optimum."""

import numpy as np
import pinocchio as pin
import pytest
import quadprog
import scipy.linalg
from conftest import ROBOT_ROOTS

from robots.statics import static_actuator_forces
from wbc.qp import WholeBodyQP
from wbc.reference import WbcReference


def random_instance(robot, rng):
    """A state near standing and a reference with a random stance set and reference forces."""
    q = robot.q_standing.copy()
    nr = robot.state_map.n_root_q
    q[nr:] += rng.normal(scale=0.05, size=robot.nq - nr)
    if robot.root == "free":
        q[3:7] += rng.normal(scale=0.02, size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
    ref = WbcReference()
    ref.contact = rng.random(4) < 0.7
    if not ref.contact.any():
        ref.contact[rng.integers(4)] = True
    # a velocity that keeps the stance feet still, as on the ground
    robot.update_kinematics(q)
    Jc = np.vstack(
        [
            pin.getFrameJacobian(
                robot.model, robot.data, robot.model.getFrameId(robot.feet[i]), pin.LOCAL_WORLD_ALIGNED
            )[:3]
            for i in range(4)
            if ref.contact[i]
        ]
    )
    N = np.eye(robot.nv) - np.linalg.pinv(Jc) @ Jc
    v = N @ rng.normal(scale=0.3, size=robot.nv)
    _, f0 = static_actuator_forces(robot, robot.q_standing)
    ref.forces_n = f0 * ref.contact[:, None] * rng.uniform(0.5, 2.0)
    ref.trunk_position_m = robot.foot_positions(q).mean(axis=0) + [0, 0, 0.5 * robot.leg_rest_length_m]
    ref.feet_position_m = robot.foot_positions(q) + rng.normal(scale=0.02, size=(4, 3))
    ref.joint_positions = robot.q_standing[nr:]
    return q, v, ref


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_solution_satisfies_dynamics_friction_and_limits(load_robot, name, root):
    robot = load_robot(name, root)
    qp = WholeBodyQP(robot)
    rng = np.random.default_rng(11)
    mu = robot.friction
    solved = 0
    for _ in range(20):
        q, v, ref = random_instance(robot, rng)
        sol = qp.step(q, v, ref)
        if not sol.ok:  # random stance sets on one or two feet can be truly infeasible (see below)
            continue
        solved += 1
        t = qp.terms
        lhs = t.M @ sol.a + t.h
        rhs = t.B @ sol.u + sum(t.J_feet[i].T @ sol.f[i] for i in range(4))
        scale = max(np.abs(lhs).max(), np.abs(t.h).max(), 1.0)
        assert np.abs(lhs - rhs).max() < 1e-5 * scale, "dynamics residual"
        for i in range(4):
            f = sol.f[i]
            if ref.contact[i]:
                assert f[2] >= -1e-6 * scale
                assert np.hypot(f[0], f[1]) <= mu * f[2] + 1e-6 * scale, "outside the friction cone"
                acc = t.J_feet[i] @ sol.a + t.dJv_feet[i]
                assert np.allclose(acc, -qp.config.stance_drift_kd * t.v_feet[i], atol=1e-5 * (1 + np.abs(acc).max()))
            else:
                assert np.abs(f).max() < 1e-6 * scale, "swing foot pushes"
        tol = 1e-6 * qp.u_scale
        assert np.all(sol.u >= t.force_lo - tol) and np.all(sol.u <= t.force_hi + tol)
    assert solved >= 14, f"only {solved} of 20 instances solved"


def solve_with_quadprog(qp):
    """The same scaled problem through quadprog. Active-set solvers need linearly independent active
    constraints, so inequality rows on variables that equalities fix to zero (swing-foot forces,
    forces along rails) are dropped: they are redundant there."""
    H = qp.H
    g = qp.g
    # linearly dependent (consistent) equality rows, e.g. four feet on legs without abduction: keep
    # an independent subset (rank-revealing QR), as an active-set method requires
    _, R, piv = scipy.linalg.qr(qp.A.T, pivoting=True)
    rank = int(np.sum(np.abs(np.diag(R)) > 1e-9 * np.abs(R[0, 0])))
    eq = np.sort(piv[:rank])
    C_rows, b_rows = [qp.A[eq]], [qp.b[eq]]
    single = (np.count_nonzero(qp.A, axis=1) == 1) & (qp.b == 0)
    fixed = np.zeros(qp.n, dtype=bool)
    fixed[np.nonzero(qp.A[single])[1]] = True
    keep = ~np.all((qp.C == 0) | fixed[None, :], axis=1)
    fin_l = (qp.l > -1e19) & keep
    fin_u = (qp.u < 1e19) & keep
    C_rows += [qp.C[fin_l], -qp.C[fin_u]]
    b_rows += [qp.l[fin_l], -qp.u[fin_u]]
    Cq = np.vstack(C_rows)
    bq = np.concatenate(b_rows)
    x = quadprog.solve_qp(H, -g, Cq.T, bq, meq=rank)[0]
    return x


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_proxsuite_agrees_with_quadprog(load_robot, name, root):
    robot = load_robot(name, root)
    qp = WholeBodyQP(robot)
    rng = np.random.default_rng(12)
    agreed_solved = 0
    for _ in range(20):
        q, v, ref = random_instance(robot, rng)
        sol = qp.step(q, v, ref)
        if sol.ok:
            x_px = qp._qp.results.x
        else:
            # ProxSuite gave up: the active-set solver must find no feasible point either
            with pytest.raises(ValueError, match="inconsistent"):
                solve_with_quadprog(qp)
            continue
        x_qg = solve_with_quadprog(qp)
        obj = lambda x: 0.5 * x @ qp.H @ x + qp.g @ x  # noqa: E731
        # ProxSuite stops at eps_abs on unit-length rows; an active-set solution is exact
        assert abs(obj(x_px) - obj(x_qg)) <= 1e-4 * (1 + abs(obj(x_qg)))
        assert np.allclose(x_px, x_qg, rtol=1e-3, atol=1e-3 * (1 + np.abs(x_qg).max())), np.abs(x_px - x_qg).max()
        agreed_solved += 1
    assert agreed_solved >= 14
