"""The whole-body QP: its solutions satisfy the physics and the limits, an independent solver
(quadprog, active set) finds the same optimum, and the readable numpy QP of the tests' reference
(``reference_wbc.py``) is the same problem with the same solution."""

import numpy as np
import pinocchio as pin
import pytest
import quadprog
import scipy.linalg
from conftest import ROBOT_ROOTS
from reference_wbc import ReferenceQP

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
    H, g, A, b, C, lo, hi = qp.problem
    # linearly dependent (consistent) equality rows, e.g. four feet on legs without abduction: keep
    # an independent subset (rank-revealing QR), as an active-set method requires
    rank = 0
    if A.shape[0]:  # none when the contacts are eliminated
        _, R, piv = scipy.linalg.qr(A.T, pivoting=True)
        rank = int(np.sum(np.abs(np.diag(R)) > 1e-9 * np.abs(R[0, 0])))
    else:
        piv = np.zeros(0, dtype=int)
    eq = np.sort(piv[:rank])
    C_rows, b_rows = [A[eq]], [b[eq]]
    single = (np.count_nonzero(A, axis=1) == 1) & (b == 0)
    fixed = np.zeros(H.shape[0], dtype=bool)
    fixed[np.nonzero(A[single])[1]] = True
    keep = ~np.all((C == 0) | fixed[None, :], axis=1)
    fin_l = (lo > -1e19) & keep
    fin_u = (hi < 1e19) & keep
    C_rows += [C[fin_l], -C[fin_u]]
    b_rows += [lo[fin_l], -hi[fin_u]]
    Cq = np.vstack(C_rows)
    bq = np.concatenate(b_rows)
    x = quadprog.solve_qp(H, -g, Cq.T, bq, meq=rank)[0]
    return x


@pytest.mark.parametrize("free", [False, True], ids=["proxsuite", "free-optimum"])
@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_proxsuite_agrees_with_quadprog(load_robot, name, root, free):
    """ProxSuite alone, and with the free optimum taking the problems none of whose rows binds."""
    from wbc.qp import WbcConfig

    robot = load_robot(name, root)
    qp = WholeBodyQP(robot, WbcConfig(free_optimum=free))
    rng = np.random.default_rng(12)
    agreed_solved = 0
    for _ in range(20):
        q, v, ref = random_instance(robot, rng)
        sol = qp.step(q, v, ref)
        if sol.ok:
            x_px = qp.z_solved
        else:
            # ProxSuite gave up: the active-set solver must find no feasible point either
            with pytest.raises(ValueError, match="inconsistent"):
                solve_with_quadprog(qp)
            continue
        x_qg = solve_with_quadprog(qp)
        H, g = qp.problem[:2]
        obj = lambda x, H=H, g=g: 0.5 * x @ H @ x + g @ x  # noqa: E731
        # ProxSuite stops at eps_abs on unit-length rows; an active-set solution is exact
        assert abs(obj(x_px) - obj(x_qg)) <= 1e-4 * (1 + abs(obj(x_qg)))
        assert np.allclose(x_px, x_qg, rtol=1e-3, atol=1e-3 * (1 + np.abs(x_qg).max())), np.abs(x_px - x_qg).max()
        agreed_solved += 1
    assert agreed_solved >= 14


@pytest.mark.parametrize("soft", [False, True], ids=["hard", "soft-contacts"])
@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_generated_assembly_equals_the_numpy_assembly(load_robot, name, root, soft):
    """The generated assembly (each task's and constraint's ``symbolic`` form) and the readable numpy
    one (Pinocchio terms, each part's numpy twin) give the same scaled problem over [a, f, u], entry
    by entry. The generated function runs in CasADi's virtual machine: these configurations run
    nowhere else, and the compiled code of the same function is checked against the virtual machine
    in ``test_the_assembly_in_casadis_virtual_machine_equals_the_compiled_one``."""
    from wbc.qp import WbcConfig

    robot = load_robot(name, root)
    fast = WholeBodyQP(robot, WbcConfig(soft_contacts=soft, eliminate_actuators=False, backend="casadi-vm"))
    assert fast._assembly is not None, "every task and constraint has a symbolic form"
    slow = ReferenceQP(fast)
    rng = np.random.default_rng(13)
    for _ in range(10):
        q, v, ref = random_instance(robot, rng)
        if rng.random() < 0.5:
            ref.joint_positions = None  # posture task off
        elif rng.random() < 0.5:
            ref.joint_weight_scale = rng.uniform(0.0, 1.0, size=robot.nv - robot.state_map.n_root_v)
        ref.trunk_weight_scale = float(rng.uniform(0.0, 1.0))
        ref.trunk_rotation = pin.rpy.rpyToMatrix(*rng.normal(scale=0.3, size=3))
        ref.trunk_heading_rad = float(rng.uniform(-np.pi, np.pi))  # the trunk task's rows turned
        ref.trunk_velocity = rng.normal(size=6)
        fast.update(q, v, ref)
        slow.update(q, v, ref)
        reference = slow.problem
        for key, a, b in zip("H g A b C l u".split(), reference, fast.problem, strict=True):
            assert a.shape == b.shape, key
            assert np.abs(a - b).max(initial=0.0) <= 1e-11 * (1.0 + np.abs(a[np.abs(a) < 1e19]).max(initial=0.0)), key


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_eliminating_the_actuators_and_the_contacts_keeps_the_optimum(load_robot, name, root):
    """The QP over [a, f, u], the one over [a, f_free] (u from the joint rows of the dynamics) and,
    where every leg has as many joints as its foot has force directions, the one over y (a stance
    leg's forces, a swing leg's joint accelerations; the legs' and the root's accelerations from the
    contact rows and the root's dynamics, no equality left) have the same solution; the reduced
    ones satisfy the eliminated rows to round-off."""
    from wbc.qp import WbcConfig

    robot = load_robot(name, root)
    tight = dict(eps_abs=1e-10, max_iter=1000)
    reduced = WholeBodyQP(robot, WbcConfig(**tight))
    actuators = WholeBodyQP(robot, WbcConfig(eliminate_contacts=False, **tight), terms=reduced.terms)
    # the full QP runs nowhere else: its generated assembly runs in CasADi's virtual machine
    full = WholeBodyQP(robot, WbcConfig(eliminate_actuators=False, backend="casadi-vm", **tight))
    assert reduced.elimination is not None and full.elimination is None
    legs = reduced.elimination.legs is not None
    # legs without abduction on a free root: two joints for three force directions
    assert legs == (name == "solo12" or root == "planar")
    sizes = [qp.problem[0].shape[0] for qp in (reduced, actuators, full)]
    assert sizes[0] < sizes[1] < sizes[2] if legs else sizes[0] == sizes[1] < sizes[2]
    if legs:
        assert reduced.problem[2].shape[0] == 0, "no equality left"
    rng = np.random.default_rng(14)
    compared = 0
    for _ in range(20):
        q, v, ref = random_instance(robot, rng)
        a, b, c = reduced.step(q, v, ref), actuators.step(q, v, ref), full.step(q, v, ref)
        if not (a.ok and b.ok and c.ok):
            continue
        compared += 1
        scale = 1.0 + np.abs(full.x_scaled).max()
        assert np.abs(reduced.x_scaled - full.x_scaled).max() < 1e-5 * scale
        assert np.abs(actuators.x_scaled - full.x_scaled).max() < 1e-5 * scale
        t = reduced.terms
        tau = t.M @ a.a + t.h - sum(t.J_feet[i].T @ a.f[i] for i in range(4))
        residual = tau - t.B @ a.u
        assert np.abs(residual).max() < 1e-9 * (1.0 + np.abs(tau).max()), "dynamics residual"
        for i in range(4):  # the contact rows: stance feet do not accelerate, swing feet do not push
            if ref.contact[i]:
                acc = t.J_feet[i] @ a.a + t.dJv_feet[i] + reduced.config.stance_drift_kd * t.v_feet[i]
                moving = ~reduced.setup.fixed_directions[i]
                assert np.abs(acc[moving]).max() < 1e-8 * (1.0 + np.abs(a.a).max())
            else:
                assert np.abs(a.f[i]).max() < 1e-9 * reduced.f_scale
    assert compared >= 14


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_structural_zeros_of_the_terms_are_zero_everywhere(load_robot, name, root):
    """The entries of the tick terms the generated assembly treats as structurally zero (found at
    three random states) are zero in the readable Pinocchio terms at other random states (to
    Pinocchio's round-off: it computes some of them, the generated code knows they vanish)."""
    from reference_terms import TickTerms

    from wbc.symbolic import structural_zeros

    robot = load_robot(name, root)
    qp = WholeBodyQP(robot)
    zeros = structural_zeros(qp.terms)
    assert "M" in zeros and "J_feet" in zeros, "a tree's mass matrix and the feet's Jacobians have structural zeros"
    terms = TickTerms(robot)
    rng = np.random.default_rng(18)
    for _ in range(5):
        q = pin.integrate(robot.model, robot.q_standing, rng.normal(scale=0.5, size=robot.nv))
        terms.update(q, rng.normal(size=robot.nv))
        for key, mask in zeros.items():
            value = np.asarray(terms.B.T if key == "stroke_jacobian" else getattr(terms, key)).reshape(mask.shape)
            assert np.abs(value[mask]).max() <= 1e-12 * (1.0 + np.abs(value).max()), key


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_generated_and_reference_qp_are_one_problem_with_one_solution(load_robot, name, root):
    """The controller's QP as it runs (generated, the actuators eliminated where every joint has
    one) and the reference's numpy QP of the same parts: the same variables and rows entry by entry,
    with and without a posture target, and, each solved from a cold start, the same solution."""
    from wbc.qp import WbcConfig

    robot = load_robot(name, root)
    qp = WholeBodyQP(robot, WbcConfig(eps_abs=1e-10, max_iter=1000))
    slow = ReferenceQP(qp)
    assert (qp.elimination is not None) == (robot.nv - robot.state_map.n_root_v == robot.nu)
    rng = np.random.default_rng(15)
    compared = 0
    for k in range(12):
        q, v, ref = random_instance(robot, rng)
        if k % 2:
            ref.joint_positions = None  # posture task off
        qp.update(q, v, ref)
        slow.update(q, v, ref)
        for key, a, b in zip("H g A b C l u".split(), slow.problem, qp.problem, strict=True):
            assert a.shape == b.shape, key
            assert np.abs(a - b).max(initial=0.0) <= 1e-10 * (1.0 + np.abs(a[np.abs(a) < 1e19]).max(initial=0.0)), key
        sol = qp.solve(warm_start=False)
        ok, x_ref = slow.solve()
        if not (ok and sol.ok):
            continue
        compared += 1
        assert np.abs(qp.x_scaled - x_ref).max() < 1e-6 * (1.0 + np.abs(x_ref).max())
    assert compared >= 8


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_the_assembly_in_casadis_virtual_machine_equals_the_compiled_one(load_robot, name, root):
    """``backend="casadi-vm"`` runs the same generated terms and assembly without compiling them
    (the tests that check the generated assembly against its readable reference run it so)."""
    from wbc.qp import WbcConfig

    robot = load_robot(name, root)
    vm, compiled = WholeBodyQP(robot, WbcConfig(backend="casadi-vm")), WholeBodyQP(robot)
    assert vm._assembly.function.class_name() == "SXFunction"
    assert compiled._assembly.function.class_name() != "SXFunction"
    rng = np.random.default_rng(16)
    for _ in range(3):
        q, v, ref = random_instance(robot, rng)
        vm.update(q, v, ref)
        compiled.update(q, v, ref)
        for key, a, b in zip("H g A b C l u".split(), vm.problem, compiled.problem, strict=True):
            assert np.abs(a - b).max(initial=0.0) <= 1e-12 * (1.0 + np.abs(a[np.abs(a) < 1e19]).max(initial=0.0)), key


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_every_task_and_constraint_equals_its_numpy_twin(load_robot, name, root):
    """Part by part (each one's ``symbolic`` rows evaluated at a tick against its readable numpy
    twin), including a posture task whose stance legs weigh less than its swing legs."""
    from reference_terms import TickTerms
    from reference_wbc import twin

    from wbc.qp import WbcConfig, build_parts
    from wbc.tasks import PostureTask

    robot = load_robot(name, root)
    hard, soft = build_parts(robot), build_parts(robot, WbcConfig(soft_contacts=True))
    nrv = robot.state_map.n_root_v
    posture = PostureTask(hard.setup.layout, nrv, weight=0.1, stance_weight=0.02, foot_joints=robot.foot_joint_mask())
    parts = [*hard.tasks, *soft.tasks, posture, *hard.equalities, *hard.inequalities, *soft.inequalities]
    terms = TickTerms(robot)
    rng = np.random.default_rng(17)
    for _ in range(2):
        q, v, ref = random_instance(robot, rng)
        ref.joint_weight_scale = rng.uniform(0.0, 1.0, size=robot.nv - nrv)
        ref.trunk_heading_rad = float(rng.uniform(-np.pi, np.pi))
        terms.update(q, v)
        for part in parts:
            numpy_twin = twin(part)
            numpy_twin.update(terms, ref)
            rows = part.evaluate(terms, ref)
            if hasattr(numpy_twin, "diagonal"):  # a task: (A or identity, b, w)
                expected = [None if numpy_twin.diagonal else numpy_twin.A, numpy_twin.b, numpy_twin.w]
            elif hasattr(numpy_twin, "C"):
                expected = [numpy_twin.C, numpy_twin.l, numpy_twin.u]
            else:
                expected = [numpy_twin.A, numpy_twin.b]
            for key, a, b in zip(type(rows)._fields, expected, rows, strict=True):
                if a is None:
                    assert b is None, (type(part).__name__, key)
                    continue
                assert np.abs(a - b).max(initial=0.0) <= 1e-10 * (1.0 + np.abs(a[np.abs(a) < 1e19]).max(initial=0.0)), (
                    type(part).__name__,
                    key,
                )


def test_a_failed_solve_is_repeated_cold_only_after_a_warm_update(load_robot):
    """A truly infeasible instance (every joint at 30 rad/s: the stance feet's drift correction needs
    more than the cylinders give; quadprog finds no feasible point either): a fresh solver's failure
    is not solved again (the same problem from the same start would repeat it), a failed warm update
    of the persistent solver is re-solved cold once; each solve stops at the outer-iteration cap."""
    from wbc.qp import WbcConfig

    robot = load_robot("pantograph", "planar")
    qp = WholeBodyQP(robot, WbcConfig(free_optimum=False))  # every problem to ProxSuite
    q, v, ref = random_instance(robot, np.random.default_rng(12))
    fast = 30.0 * np.where(np.arange(robot.nv) % 2, 1.0, -1.0)
    assert qp.step(q, v, ref).ok  # the persistent solver, from a feasible problem
    r0 = qp.retries
    assert not qp.step(q, fast, ref).ok and qp.retries == r0 + 1  # a failed warm update: one cold re-solve
    with pytest.raises(ValueError, match="inconsistent"):
        solve_with_quadprog(qp)
    assert qp._info.iter_ext == qp.config.max_iter
    assert not qp.step(q, fast, ref).ok and qp.retries == r0 + 1  # after a failure the solver is fresh: one solve
    assert qp.step(q, v, ref).ok
