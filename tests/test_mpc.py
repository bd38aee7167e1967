"""The centroidal MPC (wbc/mpc): its model against integration, finite differences and conservation
laws, its solutions against statics and momentum in closed form, its back ends against each other,
its actuator rows against the robot's own actuation matrix and Jacobians."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.mpc import ContactPlan, ForceLimits, LegForceMap, MpcWeights, RigidBodyModel, build_horizon, make_solver
from wbc.mpc.horizon import constant_velocity_reference

ROOTS = ("free", "planar")


@pytest.fixture(scope="module")
def models(load_robot):
    cache = {}

    def _get(name, root):
        if (name, root) not in cache:
            robot = load_robot(name, root)
            cache[(name, root)] = (robot, RigidBodyModel.from_robot(robot, backend="casadi-vm"))
        return cache[(name, root)]

    return _get


def standing(robot, model):
    q, v = robot.q_standing, np.zeros(robot.nv)
    return model.state_from_robot(robot, q, v), model.contact_points(robot, q)


def rk4(f, x, dt, steps):
    h = dt / steps
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def random_point(model, rng, scale=1.0):
    """A state away from level (0.3 rad tilts, turning), forces of a few body weights, feet under the hips."""
    x = rng.normal(size=model.nx) * scale
    x[model.attitude] *= 0.3
    f = rng.normal(size=model.n_feet * model.nc) * model.weight_n
    r = np.array([[0.35, 0.2, -0.55], [0.35, -0.2, -0.55], [-0.35, 0.2, -0.55], [-0.35, -0.2, -0.55]])
    return x, f, r + 0.05 * rng.normal(size=r.shape)


# -- the robot as one rigid body --
@pytest.mark.parametrize("name", ["pantograph", "solo12"])
def test_composite_inertia_matches_pinocchio_and_mujoco(load_robot, name):
    import mujoco
    import pinocchio as pin

    from robots.inertia import composite_inertia

    robot = load_robot(name, "free")
    body = composite_inertia(robot)
    data = robot.model.createData()
    pin.ccrba(robot.model, data, robot.q_standing, np.zeros(robot.nv))
    assert body.mass_kg == pytest.approx(robot.mass_kg, rel=1e-12)
    np.testing.assert_allclose(body.com_in_world_m, data.com[0], atol=1e-12)
    np.testing.assert_allclose(body.inertia_in_world_kg_m2, data.Ig.inertia, atol=1e-10)
    # MuJoCo: every body's inertia moved to the whole robot's CoM (parallel axes), summed
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], _ = robot.to_mujoco(robot.q_standing, np.zeros(robot.nv))
    mujoco.mj_forward(m, d)
    total = np.zeros((3, 3))
    for b in range(1, m.nbody):
        R = d.ximat[b].reshape(3, 3)
        rel = d.xipos[b] - body.com_in_world_m
        total += R @ np.diag(m.body_inertia[b]) @ R.T + m.body_mass[b] * (rel @ rel * np.eye(3) - np.outer(rel, rel))
    np.testing.assert_allclose(total, body.inertia_in_world_kg_m2, atol=1e-6 * np.abs(total).max())
    # the trunk is level at the standing pose: trunk axes are world axes
    np.testing.assert_allclose(body.inertia_in_trunk_kg_m2, body.inertia_in_world_kg_m2, atol=1e-12)


# -- the model --
@pytest.mark.parametrize("root", ROOTS)
def test_linearisation_matches_finite_differences(models, root):
    robot, model = models("pantograph", root)
    rng = np.random.default_rng(3)
    x, f, r = random_point(model, rng)
    lin = model.linearise(x[None], f[None], r[None])
    A, B, c = lin.A[0], lin.B[0], lin.c[0]
    eps = 1e-6
    A_fd = np.column_stack(
        [(model.dynamics(x + eps * e, f, r) - model.dynamics(x - eps * e, f, r)) / (2 * eps) for e in np.eye(model.nx)]
    )
    df = 10.0  # N: the dynamics are linear in the forces
    B_fd = np.column_stack(
        [(model.dynamics(x, f + df * e, r) - model.dynamics(x, f - df * e, r)) / (2 * df) for e in np.eye(f.size)]
    )
    np.testing.assert_allclose(A, A_fd, atol=1e-6 * max(1.0, np.abs(A).max()))
    np.testing.assert_allclose(B, B_fd, atol=1e-9)
    np.testing.assert_allclose(A @ x + B @ f + c, model.dynamics(x, f, r), atol=1e-9)


@pytest.mark.parametrize("root", ROOTS)
def test_discrete_dynamics_match_a_fine_integration(models, root):
    """The zero-order hold is the exact step of the linearised model, and the nonlinear model's step
    from the linearisation point differs from it by the third order of the step (on rails not at
    all: pitch alone with the contact points given is a linear system)."""
    robot, model = models("pantograph", root)
    rng = np.random.default_rng(5)
    x, f, r = random_point(model, rng)
    dt = 0.025
    lin = model.linearise(x[None], f[None], r[None])
    d = model.discretise(lin, dt)
    A, B, c = lin.A[0], lin.B[0], lin.c[0]
    dx = 0.1 * rng.normal(size=model.nx)
    df = 0.1 * model.weight_n * rng.normal(size=f.size)
    exact = rk4(lambda y: A @ y + B @ (f + df) + c, x + dx, dt, 2000)
    np.testing.assert_allclose(d.A[0] @ (x + dx) + d.B[0] @ (f + df) + d.c[0], exact, atol=1e-10)
    # from the linearisation point the two agree up to the second derivative (A x' = the nonlinear
    # model's), so they part by the third order of the step
    errors = []
    for h in (dt, dt / 2):
        step = model.discretise(lin, h)
        nonlinear = rk4(lambda y: model.dynamics(y, f, r), x, h, 400)
        errors.append(np.abs(step.A[0] @ x + step.B[0] @ f + step.c[0] - nonlinear).max())
    if model.axes.rotation == (1,):
        assert max(errors) < 1e-10
    else:
        assert errors[0] > 1e-6 and errors[1] == pytest.approx(errors[0] / 8, rel=0.15)


@pytest.mark.parametrize("name, root", [("pantograph", "free"), ("pantograph", "planar"), ("solo12", "free")])
def test_generated_zero_order_hold_matches_the_readable_one(models, name, root):
    """The plan's one generated call (linearisation and zero-order hold at fixed squarings) equals
    ``discretise(linearise(...))`` to rounding at random states over a horizon, compiled and in the
    virtual machine; in 3-D a point beyond the series' range (a 60 rad/s spin) takes the readable
    path (on rails ``A`` does not depend on the state)."""
    robot, vm = models(name, root)
    compiled = RigidBodyModel.from_robot(robot)
    rng = np.random.default_rng(11)
    pts = [random_point(vm, rng) for _ in range(6)]
    x, f, r = (np.array([p[i] for p in pts]) for i in range(3))
    dt = 0.02
    ref = vm.discretise(vm.linearise(x, f, r), dt)
    for model in (compiled, vm):
        got = model.linearise_discrete(x, f, r, dt)
        for a, b in ((got.A, ref.A), (got.B, ref.B), (got.c, ref.c)):
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max()
    if vm.n_rotation < 3:
        return
    fast = x.copy()
    fast[:, vm.angular_velocity] = 60.0
    lin = vm.linearise(fast, f, r)
    from wbc.mpc.model import ZOH_MAX_NORM

    assert np.max(np.abs(lin.A).sum(axis=2)) * dt > ZOH_MAX_NORM
    got, ref = compiled.linearise_discrete(fast, f, r, dt), vm.discretise(lin, dt)
    np.testing.assert_allclose(got.A, ref.A, rtol=1e-12, atol=1e-12 * np.abs(ref.A).max())


def test_torque_free_rotation_conserves_angular_momentum_and_energy(models):
    """In flight the body turns about its CoM with constant world angular momentum I_w omega and
    rotational energy (checks the Euler-angle rates, the rotated inertia and the gyroscopic term)."""
    from wbc.mpc.model import rotation_zyx

    robot, model = models("pantograph", "free")
    x = np.zeros(model.nx)
    x[model.attitude] = [0.2, -0.3, 0.5]
    x[model.angular_velocity] = [1.5, -2.0, 3.0]
    f = np.zeros(model.n_feet * model.nc)
    r = np.zeros((model.n_feet, 3))

    def momentum(y):
        R = rotation_zyx(y[model.attitude])
        Iw = R @ model.inertia_kg_m2 @ R.T
        w = y[model.angular_velocity]
        return Iw @ w, 0.5 * w @ Iw @ w

    L0, E0 = momentum(x)
    y = rk4(lambda z: model.dynamics(z, f, r), x, 0.5, 5000)
    L1, E1 = momentum(y)
    assert np.abs(y[model.attitude] - x[model.attitude]).max() > 0.3  # it did turn
    np.testing.assert_allclose(L1, L0, atol=1e-8 * np.abs(L0).max())
    assert E1 == pytest.approx(E0, rel=1e-8)


# -- solutions in closed form --
def test_standing_forces_are_the_statics_of_the_feet(models):
    """Four feet down, the CoM at rest at its reference: the forces carry m g with no moment about the
    CoM, and the feet share it as statics predicts (feet shifted forward: the hind pair carries more)."""
    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    points = points + np.array([0.05, 0.0, 0.0])
    N = 12
    plan = ContactPlan(0.02, np.ones((N, 4), dtype=bool), np.broadcast_to(points, (N, 4, 3)))
    sol = make_solver("proxsuite").solve(build_horizon(model, plan, x0, np.tile(x0, (N + 1, 1))))
    assert sol.ok
    f = sol.first_forces_n
    mg = model.weight_n
    np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, mg], atol=0.005 * mg)
    # the moment left is the price of the force regularisation over a short horizon: a tenth of the
    # nominal forces' (mg / 4 each), under 1 % of the weight at the hips' lever
    moment = np.cross(points, f).sum(axis=0)
    nominal = np.cross(points, np.tile([0.0, 0.0, mg / 4], (4, 1))).sum(axis=0)
    assert np.abs(moment).max() < 0.1 * np.abs(nominal).max()
    np.testing.assert_allclose(moment, 0.0, atol=0.01 * mg * 0.35)
    x_front, x_hind = points[0, 0], points[2, 0]
    front = mg * -x_hind / (x_front - x_hind) / 2  # each of the front pair
    np.testing.assert_allclose(f[:, 2], [front, front, mg / 2 - front, mg / 2 - front], atol=0.005 * mg)


@pytest.mark.parametrize("name", ["pantograph", "solo12"])
def test_forward_acceleration_takes_m_a(models, name):
    """Asked to accelerate forward at 0.1 g from rest, the feet push back with sum f_x = m a."""
    robot, model = models(name, "free")
    x0, points = standing(robot, model)
    N, dt, a = 12, 0.02, 0.981
    t = np.arange(N + 1) * dt
    p, e, v, w = model.unpack(np.tile(x0, (N + 1, 1)))
    p[:, 0] += 0.5 * a * t**2
    v[:, 0] = a * t
    plan = ContactPlan(dt, np.ones((N, 4), dtype=bool), np.broadcast_to(points, (N, 4, 3)))
    sol = make_solver("proxsuite").solve(build_horizon(model, plan, x0, model.state(p, e, v, w)))
    assert sol.ok
    total = sol.first_forces_n.sum(axis=0)
    assert total[0] == pytest.approx(model.mass_kg * a, rel=0.03)
    assert total[2] == pytest.approx(model.weight_n, rel=0.01)
    acc = sol.first_accelerations()
    assert acc[0] == pytest.approx(a, rel=0.03)


def test_bound_plans_the_weight_impulse_over_a_stride(models):
    """Over one stride of a bound (from the apex of a flight to the next), the planned vertical
    impulse is m g T, and friction and normal bounds hold at the solution."""
    from ocp.gaits import get

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N = 0.28, 14
    dt = T / N
    plan = ContactPlan.from_schedule(get("bound").schedule, 0.925, T, dt, N, points)
    x0[model.velocity][0] = 1.0
    ref = constant_velocity_reference(model, x0, N, dt, np.array([1.0, 0.0, 0.0]), x0[model.position][-1])
    limits = ForceLimits()
    problem = build_horizon(model, plan, x0, ref, limits=limits)
    sol = make_solver("proxsuite").solve(problem)
    assert sol.ok
    forces = sol.forces_n
    impulse = forces[:, :, 2].sum() * dt
    assert impulse == pytest.approx(model.weight_n * T, rel=0.03)
    assert np.all(forces[~plan.stance] == 0.0)
    mu = limits.pyramid(model)
    tol = 1e-3 * model.weight_n
    stance = forces[plan.stance]
    assert np.all(np.abs(stance[:, :2]) <= mu * stance[:, 2:] + tol)
    assert np.all(stance[:, 2] >= limits.normal_min_n - tol)
    assert np.all(stance[:, 2] <= limits.normal_max_fraction_of_weight * model.weight_n + tol)


def test_friction_binds_when_asked_for_more_than_it_gives(models):
    """Asked for 2 g forward, the feet can give mu f_z at most: the pyramid binds and holds."""
    robot, model = models("pantograph", "planar")
    x0, points = standing(robot, model)
    N, dt, a = 10, 0.02, 2 * 9.81
    t = np.arange(N + 1) * dt
    p, e, v, w = model.unpack(np.tile(x0, (N + 1, 1)))
    p[:, 0] += 0.5 * a * t**2
    v[:, 0] = a * t
    plan = ContactPlan(dt, np.ones((N, 4), dtype=bool), np.broadcast_to(points, (N, 4, 3)))
    limits = ForceLimits(friction=0.4, inscribe_pyramid=False)
    problem = build_horizon(model, plan, x0, model.state(p, e, v, w), limits=limits)
    sol = make_solver("proxsuite").solve(problem)
    assert sol.ok
    f = sol.forces_n[plan.stance]
    assert problem.violation(sol.u) < 1e-3 * model.weight_n
    loaded = f[:, 2] > 0.05 * model.weight_n
    assert np.max(f[loaded, 0] / f[loaded, 2]) == pytest.approx(0.4, abs=1e-3)


def test_planar_root_is_the_free_model_in_the_sagittal_plane(models):
    """A left-right symmetric problem has the same sagittal solution on rails as without them."""
    from ocp.gaits import get

    out = {}
    for root in ROOTS:
        robot, model = models("pantograph", root)
        x0, points = standing(robot, model)
        T, N = 0.28, 14
        plan = ContactPlan.from_schedule(get("bound").schedule, 0.925, T, T / N, N, points)
        ref = constant_velocity_reference(model, x0, N, T / N, np.array([2.0, 0.0, 0.0]), x0[model.position][-1])
        out[root] = make_solver("proxsuite").solve(build_horizon(model, plan, x0, ref)).forces_n
    np.testing.assert_allclose(out["free"][..., 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(out["planar"], out["free"], atol=1e-3)


# -- back ends --
@pytest.mark.parametrize("backend", ["hpipm", "daqp"])
def test_back_ends_agree(models, backend):
    from ocp.gaits import get

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N = 0.28, 14
    plan = ContactPlan.from_schedule(get("bound").schedule, 0.0, T, T / N, N, points)
    ref = constant_velocity_reference(model, x0, N, T / N, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    legs = LegForceMap.at_state(robot, robot.q_standing)
    problem = build_horizon(model, plan, x0, ref, legs=legs)
    a = make_solver("proxsuite").solve(problem)
    b = make_solver(backend).solve(problem)
    assert a.ok and b.ok
    assert problem.violation(b.u) < 1e-3 * model.weight_n
    np.testing.assert_allclose(a.u, b.u, atol=2e-3 * model.weight_n)
    assert problem.cost(a.u) == pytest.approx(problem.cost(b.u), rel=1e-5)


def test_warm_start_from_the_shifted_plan(models):
    """The next problem (one step later) warm-started from the last plan takes fewer iterations and
    has the same solution as a cold solve (without the plan-to-plan term, which only a warm solve has)."""
    from ocp.gaits import get
    from wbc.mpc.solver import ProxSuiteDense

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N = 0.28, 14
    dt = T / N
    sched = get("bound").schedule
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    solver = ProxSuiteDense()
    w = MpcWeights(force_rate=0.0)
    first = solver.solve(
        build_horizon(model, ContactPlan.from_schedule(sched, 0.0, T, dt, N, points), x0, ref, weights=w)
    )
    x1 = first.states[1]
    ref1 = constant_velocity_reference(model, x1, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    problem = build_horizon(model, ContactPlan.from_schedule(sched, dt / T, T, dt, N, points), x1, ref1, weights=w)
    warm = solver.solve(problem, first, shift=1)
    cold = ProxSuiteDense().solve(problem)
    assert warm.ok and cold.ok
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.u, cold.u, atol=2e-3 * model.weight_n)


def test_kept_workspaces_plan_as_new_ones(models):
    """ProxSuite's workspaces kept per problem size give the plans a new workspace at every change
    of size gives (one kept), to rounding, along a stride whose stance blocks change in number; with
    the stale equilibration of a kept workspace instead, they would differ by the solver's tolerance."""
    from ocp.gaits import get
    from wbc.mpc.solver import ProxSuiteDense

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N, dt = 0.27, 14, 0.02  # the horizon a little longer than the stride
    sched = get("bound").schedule
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    kept, one = ProxSuiteDense(), ProxSuiteDense()
    one.WORKSPACES = 1
    a = b = None
    sizes = []
    for k in range(N):
        problem = build_horizon(model, ContactPlan.from_schedule(sched, k * dt / T, T, dt, N, points), x0, ref)
        sizes.append(problem.n_forces)
        a, b = kept.solve(problem, a), one.solve(problem, b)
        assert a.ok and b.ok
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-7 * model.weight_n)
    assert len(set(sizes)) > 1 and len(kept._qps) == len(set(sizes)) and len(one._qps) == 1


def test_exact_plan_is_proxsuites_optimum(models):
    """Along a stride of a 3 m/s bound (rows binding: tens of pyramid and normal-force rows), the exact
    method's plans (free optimum or dual active set) are ProxSuite's at a tight tolerance, feasible;
    the condensed Hessian's smallest eigenvalue is the force weight's 2 r s^2 (the optimum unique),
    with one such direction per step of two stance feet (forces the single body does not see)."""
    from ocp.gaits import get
    from wbc.mpc.condensed import condense
    from wbc.mpc.solver import ExactDense, ProxSuiteDense, _two_sided_rows

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N, dt = 0.27, 14, 0.02
    legs = LegForceMap.at_state(robot, robot.q_standing)
    sched = get("bound").schedule
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    exact, prox = ProxSuiteDense(active_set=True), ProxSuiteDense(eps_abs=1e-10)
    binding = 0
    for k in range(0, N, 2):
        problem = build_horizon(
            model, ContactPlan.from_schedule(sched, k * dt / T, T, dt, N, points), x0, ref, legs=legs
        )
        cq = condense(problem)
        eig = np.linalg.eigvalsh(cq.H)
        assert eig[0] == pytest.approx(2.0 * problem.r * model.weight_n**2, rel=1e-9)
        pairs = int(np.sum(problem.plan.stance.sum(axis=1) == 2))
        assert np.sum(eig < eig[0] * (1 + 1e-9)) == pairs
        C, lower, upper = _two_sided_rows(cq)
        u = ExactDense().solve(cq)  # copied in
        assert u is not None
        np.testing.assert_array_equal(u, ExactDense().solve(condense(problem, fresh=False)))  # in the buffers
        a, b = exact.solve(problem), prox.solve(problem)
        assert a.ok and b.ok and a.iterations == 0
        np.testing.assert_array_equal(a.u, u * cq.scale)
        assert problem.violation(a.u) < 1e-9 * model.weight_n
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-8 * model.weight_n)
        binding += int(np.sum(np.abs(C @ u - upper) < 1e-9) + np.sum(np.abs(C @ u - lower) < 1e-9))
    assert binding > 10 and exact.exact_solves == len(range(0, N, 2)) and exact.proxsuite_solves == 0


def test_force_rate_pulls_the_plan_to_the_last_one(models):
    """The plan-to-plan term r_rate |u - u_last|^2: with the problem's own optimum as the last plan its
    gradient vanishes and the plan stays that optimum; with another plan as the last one, the plan
    moves towards it (closer than the optimum without the term) at a higher cost of the problem
    itself; ProxSuite and the exact method plan the same with it."""
    from ocp.gaits import get
    from wbc.mpc.solver import ProxSuiteDense

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N, dt = 0.27, 14, 0.02
    sched = get("bound").schedule
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    legs = LegForceMap.at_state(robot, robot.q_standing)
    w = MpcWeights(force_rate=0.1)
    problem = build_horizon(
        model, ContactPlan.from_schedule(sched, 0.0, T, dt, N, points), x0, ref, weights=w, legs=legs
    )
    assert problem.r_rate == pytest.approx(0.1 / model.weight_n**2)
    assert build_horizon(model, problem.plan, x0, ref).r_rate == 0.0  # off by default
    exact, prox = ProxSuiteDense(active_set=True), ProxSuiteDense(eps_abs=1e-10)
    optimum = exact.solve(problem)  # no last plan: no term
    again = exact.solve(problem, optimum, shift=0)
    np.testing.assert_allclose(again.u, optimum.u, rtol=0, atol=1e-8 * model.weight_n)
    plan = ContactPlan.from_schedule(sched, 0.0, T, dt, N, points)
    slower = constant_velocity_reference(model, x0, N, dt, np.array([2.0, 0.0, 0.0]), x0[model.position][-1])
    other = exact.solve(build_horizon(model, plan, x0, slower, weights=w, legs=legs))  # the same contact pattern
    a, b = exact.solve(problem, other, shift=0), prox.solve(problem, other, shift=0)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-8 * model.weight_n)
    assert np.linalg.norm(a.u - other.u) < np.linalg.norm(optimum.u - other.u)
    assert problem.cost(a.u) > problem.cost(optimum.u)


def test_where_the_exact_method_fails_proxsuite_plans_as_alone(models):
    """A plan the exact method cannot solve goes to ProxSuite, which then reads the condensing's
    buffers (not copies) and its warm start from the plan before: along a stride, with every exact
    solve failing, the plans are ProxSuite's alone, warm-started the same way, to rounding."""
    from ocp.gaits import get
    from wbc.mpc.solver import ExactDense, ProxSuiteDense

    class Fails(ExactDense):
        def solve(self, cq):
            return None

    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    T, N, dt = 0.27, 14, 0.02
    sched = get("bound").schedule
    ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x0[model.position][-1])
    fallback, alone = ProxSuiteDense(active_set=True), ProxSuiteDense()
    fallback.exact = Fails()
    a = b = None
    for k in range(N):
        problem = build_horizon(model, ContactPlan.from_schedule(sched, k * dt / T, T, dt, N, points), x0, ref)
        a, b = fallback.solve(problem, a), alone.solve(problem, b)
        assert a.ok and b.ok and a.iterations >= 1
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9 * model.weight_n)
    assert fallback.proxsuite_solves == N and fallback.exact_solves == 0


# -- actuators --
@pytest.mark.parametrize(("name", "root"), [("pantograph", "free"), ("solo12", "free"), ("pantograph", "planar")])
def test_actuator_rows_are_the_robots_efforts(load_robot, name, root):
    """A foot force at its actuator's bound needs exactly that effort: u from the leg's joint rows
    B_leg u = h - J^T f with the robot's own actuation matrix and foot Jacobian."""
    import pinocchio as pin

    robot = load_robot(name, root)
    rng = np.random.default_rng(2)
    q = robot.q_standing.copy()
    nr = robot.state_map.n_root_q
    q[nr:] += 0.1 * rng.normal(size=robot.nq - nr)
    v = 0.5 * rng.normal(size=robot.nv)
    legs = LegForceMap.at_state(robot, q, v)
    model, data = robot.model, robot.model.createData()
    h = pin.nonLinearEffects(model, data, q, v)
    robot.update_kinematics(q, data)
    B = robot.actuation_matrix(q, data)
    mask = robot.foot_joint_mask()
    nrv = robot.state_map.n_root_v
    for i, foot in enumerate(robot.feet):
        joints = nrv + np.flatnonzero(mask[i])
        J = pin.getFrameJacobian(model, data, model.getFrameId(foot), pin.LOCAL_WORLD_ALIGNED)[:3, joints]
        M, off, acts = legs.matrix[i], legs.offset[i], legs.actuators[i]
        # the force (least norm) that puts actuator 0 of the leg at its upper bound, the others at mid-range
        target = 0.5 * (legs.lower[i] + legs.upper[i])
        target[0] = legs.upper[i][0]
        f = np.linalg.lstsq(M, target - off, rcond=None)[0]
        u = np.linalg.lstsq(B[np.ix_(joints, acts)], h[joints] - J.T @ f, rcond=None)[0]
        np.testing.assert_allclose(u, target, atol=1e-6 * np.abs(target).max())
        assert u[0] == pytest.approx(robot.force_bounds(q, v)[1][acts[0]], rel=1e-9)


def test_actuator_rows_bind_in_the_plan(models):
    """With the actuators' bounds made small, the plan keeps every stance foot's efforts within them."""
    robot, model = models("pantograph", "free")
    x0, points = standing(robot, model)
    lo, hi = robot.force_bounds(robot.q_standing, np.zeros(robot.nv))
    # a twentieth of the cylinders' stall forces: less than the weight's share of each vertical unit
    legs = LegForceMap.at_state(robot, robot.q_standing, bounds=(0.05 * lo, 0.05 * hi))
    N = 10
    plan = ContactPlan(0.02, np.ones((N, 4), dtype=bool), np.broadcast_to(points, (N, 4, 3)))
    problem = build_horizon(model, plan, x0, np.tile(x0, (N + 1, 1)), legs=legs)
    sol = make_solver("proxsuite").solve(problem)
    assert sol.ok
    f = sol.first_forces_n
    efforts = np.einsum("fak,fk->fa", legs.matrix, f) + legs.offset
    tol = 1e-3 * np.abs(hi).max()
    assert np.all(efforts <= legs.upper + tol) and np.all(efforts >= legs.lower - tol)
    assert np.any(np.isclose(efforts, legs.upper, atol=tol) | np.isclose(efforts, legs.lower, atol=tol))


# -- weights and inputs --
def test_weights_scale_with_the_robot_only(models):
    """One dimensionless set: Q and R in SI follow mass, inertia and leg length (Froude units)."""
    w = MpcWeights()
    (_, pa), (_, so) = models("pantograph", "free"), models("solo12", "free")
    for model in (pa, so):
        q, r = w.scaled(model)
        m, l, g = model.mass_kg, model.leg_length_m, model.gravity_m_s2
        assert r == pytest.approx(w.force / (m * g) ** 2)
        assert q[model.position][2] == pytest.approx(w.position[2] / l**2)
        assert q[model.velocity][0] == pytest.approx(w.velocity[0] / (g * l))
        assert q[model.attitude][1] == pytest.approx(w.attitude[1] * (model.inertia_kg_m2[1, 1] / (m * l * l)) ** 2)


def test_the_qp_under_the_mpc_swings_the_feet_in_froude_units_of_the_leg(load_robot):
    """Under the MPC the swing feet's PD keeps one natural frequency in units of sqrt(g / l) and one
    damping ratio on every robot: the pantograph's (the 0.6 m leg the gains were tuned on) unchanged,
    solo12's 0.23 m leg about 2.6 times as stiff; the swing task uses them, and the MPC sets the
    plan's force weight."""
    import math

    from wbc.qp import WbcConfig, qp_setup
    from wbc.sources.predictive import MpcSettings
    from wbc.tasks.swing_foot import SwingFootTask

    settings, base = MpcSettings(), WbcConfig()
    g = 9.81
    froude = {}
    for name in ("pantograph", "solo12"):
        robot = load_robot(name, "free")
        cfg = settings.qp_config(base)
        assert cfg.force_weight == settings.qp_force_weight
        kp, kd = cfg.swing_gains(robot)
        omega = math.sqrt(kp)
        froude[name] = (omega * math.sqrt(robot.leg_rest_length_m / g), kd / (2.0 * omega))
    mpc = settings.qp_config(base)
    pantograph = mpc.swing_gains(load_robot("pantograph", "free"))
    assert pantograph == (base.swing_kp, base.swing_kd)
    assert froude["solo12"] == pytest.approx(froude["pantograph"], rel=1e-12)
    solo12_robot = load_robot("solo12", "free")
    solo12 = mpc.swing_gains(solo12_robot)
    assert solo12[0] / base.swing_kp == pytest.approx(0.6 / solo12_robot.leg_rest_length_m)
    task = SwingFootTask.from_setup(qp_setup(solo12_robot, mpc))
    assert (task.kp, task.kd) == solo12
    # the QP alone keeps the SI gains on every robot
    assert base.swing_gains(solo12_robot) == (base.swing_kp, base.swing_kd)


def test_mpc_swing_weight_scales_with_the_legs_mass(models):
    """Under the MPC the swing task's weight grows with a leg's share of the robot's mass (the force a
    swing foot's acceleration takes from the trunk); the pantograph's, whose legs it was tuned on,
    and the QP alone's stay the configured weight."""
    from dataclasses import replace

    import pinocchio as pin

    from wbc.qp import WbcConfig, qp_setup
    from wbc.sources.predictive import MpcSettings
    from wbc.tasks.swing_foot import SwingFootTask

    base = WbcConfig()
    mpc = MpcSettings().qp_config(base)
    pantograph, _ = models("pantograph", "free")
    solo12, _ = models("solo12", "free")
    for robot in (pantograph, solo12):
        # a leg's share: the total mass less the trunk's (the free root joint's body), over the feet
        legs = pin.computeTotalMass(robot.model) - robot.model.inertias[1].mass
        assert robot.leg_mass_fraction == pytest.approx(legs / len(robot.feet) / robot.mass_kg, rel=1e-12)
    assert pantograph.leg_mass_fraction == pytest.approx(1.5 / 75.0, rel=1e-12)
    assert 0.12 < solo12.leg_mass_fraction < 0.15
    assert mpc.swing_task_weight(pantograph) == base.swing_weight
    ratio = solo12.leg_mass_fraction / MpcSettings().swing_reference_leg_mass_fraction
    assert mpc.swing_task_weight(solo12) == pytest.approx(base.swing_weight * ratio, rel=1e-12)
    assert SwingFootTask.from_setup(qp_setup(solo12, mpc)).weight == mpc.swing_task_weight(solo12)
    # the QP alone keeps its weight on every robot; lighter legs than the reference keep it too
    assert base.swing_task_weight(solo12) == base.swing_weight
    light = replace(mpc, swing_reference_leg_mass_fraction=1.0)
    assert light.swing_task_weight(solo12) == base.swing_weight


def test_bad_input_is_one_line_naming_it(models):
    from wbc import WbcError

    robot, model = models("pantograph", "free")
    with pytest.raises(WbcError, match="valid choices: proxsuite, hpipm"):
        make_solver("nope")
    with pytest.raises(WbcError, match=r"contact_points_m must have shape \(3, 4, 3\)"):
        ContactPlan(0.02, np.ones((3, 4), dtype=bool), np.zeros((3, 4, 2)))
    with pytest.raises(WbcError, match="dt_s must be a positive number"):
        ContactPlan(0.0, np.ones((3, 4), dtype=bool), np.zeros((3, 4, 3)))
    with pytest.raises(WbcError, match="valid choices: compiled, casadi-vm"):
        RigidBodyModel.from_robot(robot, backend="fast")


def test_compiled_linearisation_matches_the_virtual_machine(models):
    robot, vm = models("solo12", "free")
    compiled = RigidBodyModel.from_robot(robot)
    rng = np.random.default_rng(7)
    pts = [random_point(vm, rng) for _ in range(3)]
    x, f, r = (np.array([p[i] for p in pts]) for i in range(3))
    a, b = compiled.linearise(x, f, r), vm.linearise(x, f, r)
    np.testing.assert_allclose(a.A, b.A, atol=1e-9)
    np.testing.assert_allclose(a.B, b.B, atol=1e-12)
    np.testing.assert_allclose(a.c, b.c, atol=1e-9)


@pytest.mark.parametrize("name, root", [("pantograph", "free"), ("pantograph", "planar"), ("solo12", "free")])
def test_leg_map_and_state_from_the_controllers_terms_equal_pinocchios(load_robot, name, root):
    """The MPC reads the 1 kHz tick's terms instead of calling Pinocchio again: the same leg maps
    and measured state at random states."""
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.mpc import LegForceMap, RigidBodyModel

    robot = load_robot(name, root)
    terms = CompiledTickTerms(robot, compiled=False)
    model = RigidBodyModel.from_robot(robot, backend="casadi-vm")
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = robot.q_standing.copy()
        nr = robot.state_map.n_root_q
        q[nr:] += rng.normal(scale=0.05, size=robot.nq - nr)
        v = rng.normal(scale=0.5, size=robot.nv)
        terms.update(q, v)
        a, b = LegForceMap.from_terms(terms), LegForceMap.at_state(robot, q, v)
        for key in ("matrix", "offset", "lower", "upper"):
            assert np.allclose(getattr(a, key), getattr(b, key), rtol=1e-9, atol=1e-8), key
        assert np.array_equal(a.actuators, b.actuators)
        assert np.allclose(model.state_from_terms(terms), model.state_from_robot(robot, q, v), atol=1e-10)


# -- the plan's fast paths against their readable references --
@pytest.mark.parametrize(("name", "root"), [("pantograph", "free"), ("solo12", "free"), ("pantograph", "planar")])
def test_compiled_condensing_plans_the_numpy_products_forces(models, name, root):
    """The condensing's backward recursion (condense.c) gives the dense products' Hessian and
    gradient, and the same scaled rows, to rounding, and ProxSuite the same forces (to 1e-8 N) along a stride of
    bound plans from perturbed states, each solver warm-started from its own last plan."""
    from ocp.gaits import get
    from wbc.mpc.condensed import condense, library
    from wbc.mpc.solver import ProxSuiteDense

    if library() is None:
        pytest.skip("no C compiler: the numpy products are the only path")
    robot, model = models(name, root)
    x_stand, points = standing(robot, model)
    legs = LegForceMap.at_state(robot, robot.q_standing)
    T, N, dt = 0.28, 14, 0.02
    sched = get("bound").schedule
    rng = np.random.default_rng(3)
    fast, slow = ProxSuiteDense(), ProxSuiteDense(compiled=False)
    a = b = None
    for k in range(8):
        x0 = x_stand + 0.02 * rng.normal(size=model.nx)
        ref = constant_velocity_reference(model, x0, N, dt, np.array([3.0, 0.0, 0.0]), x_stand[model.position][-1])
        plan = ContactPlan.from_schedule(sched, k * dt / T, T, dt, N, points)
        problem = build_horizon(model, plan, x0, ref, legs=legs)
        p, q = condense(problem), condense(problem, compiled=False)
        for key in ("H", "g", "C_normal", "lower", "upper"):
            x, y = getattr(p, key), getattr(q, key)
            assert np.array_equal(np.isfinite(x), np.isfinite(y)), key
            finite = np.isfinite(y)
            assert np.max(np.abs(x[finite] - y[finite])) <= 1e-12 * np.max(np.abs(y[finite])), key
        a, b = fast.solve(problem, a), slow.solve(problem, b)
        assert a.ok and b.ok
        np.testing.assert_allclose(a.forces_n, b.forces_n, rtol=0, atol=1e-8)
        # the pattern again from another state, in the buffers themselves: condense.c leaves the
        # entries of G and C that are zero for the pattern as they were made (zeros)
        other = build_horizon(model, plan, x0 + 0.05 * rng.normal(size=model.nx), ref, legs=legs)
        # condense.c read the generated zero-order hold's buffer while it held the problem's dynamics
        # (``p``); now that it holds another's, they are copied in: the same numbers
        held = other.dynamics.source
        assert held is not None and held.holds(other.dynamics) and not held.holds(problem.dynamics)
        again = condense(problem)
        for key in ("H", "g", "C_normal", "lower", "upper"):
            assert np.array_equal(getattr(again, key), getattr(p, key)), key
        r, q = condense(other, fresh=False), condense(other, compiled=False)
        assert r.work is not None
        for x, y in ((r.work.G, q.G), (r.C_normal, q.C_normal), (r.H, q.H)):
            assert np.array_equal(x == 0.0, y == 0.0)
            assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y))


def _horizons_and_plans_agree_along_the_gait(sources, table, terms, lift_m: float = 0.0) -> list:
    """Two source chains along every third node of ``table``'s gait (the trunk lifted by ``lift_m``):
    their horizons agree to rounding, and their MPCs then plan the same forces (to 1e-8 N) from them,
    each warm-started from its own plans. Returns each node's pair of horizons."""
    robot, gait, steps = sources[0].robot, table.gait, sources[0].n_steps
    pairs = []
    for n in range(0, 3 * gait.n_nodes, 3):
        k = n % gait.n_nodes
        q, v = gait.q[k].copy(), gait.v[k].copy()
        q[robot.root_kind.height_index] += lift_m
        terms.update(q, v)
        t = 0.001 * n
        contact = table.contact[k].copy()
        refs = [src.inner.reference(t, q, v, terms, contact) for src in sources]
        hz = [
            src.inner.horizon(t, terms, ref, 0.02, steps, src.com_offset_m)
            for src, ref in zip(sources, refs, strict=True)
        ]
        for name, x, y in zip(hz[0]._fields, *hz, strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12, err_msg=name)
        # the nominal forces beyond this tick's are the gait's held per node interval on the plan's
        # stance (:meth:`GaitTable.held_forces`), turned with the heading (the same lengths)
        mode = sources[0].inner
        mode = getattr(mode, "inner", mode)
        lo, hi, w = mode._pick(mode.speed_setpoint(t))
        mids = mode.phase + (np.arange(steps) + 0.5) * 0.02 / mode.period_s(t)
        held = mode._held_forces(lo, hi, w, mids, hz[0].stance) * hz[0].stance[:, :, None]
        lengths = np.linalg.norm(hz[0].forces_n, axis=2)
        np.testing.assert_allclose(lengths[1:], np.linalg.norm(held, axis=2)[1:], rtol=1e-12, atol=1e-9)
        for src, ref in zip(sources, refs, strict=True):
            src._plan(t, q, v, terms, ref)
        a, b = (src.solution for src in sources)
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_allclose(a.forces_n, b.forces_n, rtol=0, atol=1e-8)
        pairs.append(hz)
    return pairs


@pytest.mark.parametrize("root", ROOTS)
def test_generated_gait_horizon_plans_the_readable_ones_forces(load_robot, gait_file, root):
    """Gait mode's horizon in one generated call is the readable one to rounding (the free root
    turning and side-stepping, so that the heading's rotations are not the identity), and the MPC
    plans the same forces from it (to 1e-8 N), along the gait's nodes with the controller's own
    terms: one gait mode and MPC per path, each warm-started from its own plans."""
    from ocp import gaitfile
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.sources.gait import GaitMode, GaitTable
    from wbc.sources.heading import Steering
    from wbc.sources.predictive import PredictiveSource

    robot = load_robot("pantograph", root)
    table = GaitTable(robot, gaitfile.load(gait_file("pantograph", root, "bound", 3.0), robot))
    steering = Steering(0.5, 0.2, 0.01, 0.06) if root == "free" else None  # ramped over 0.06 s, as sim's
    sources = [PredictiveSource(robot, GaitMode(robot, [table], steering=steering)) for _ in range(2)]
    readable = sources[1].inner
    readable.horizon = readable.horizon_readable  # the readable path in the second one
    terms = CompiledTickTerms(robot, compiled=False)
    _horizons_and_plans_agree_along_the_gait(sources, table, terms)
    assert sources[0].stats.plans > 10 and sources[0].stats.failures == 0


@pytest.mark.parametrize(("root", "blended"), [("free", False), ("planar", False), ("free", True)])
def test_generated_contact_plan_on_the_ground_plans_the_readable_ones_forces(load_robot, gait_file, root, blended):
    """Gait mode's whole contact plan on a sloped ground estimate in one generated call
    (:meth:`GaitMode.horizon_on_ground`: the gait's samples, the stance along the clock, the steered
    footholds, the nominal forces, the ground wrapper's heights, rates, pitch and stances to come) is
    the readable chain's (:meth:`GroundRelative.horizon_readable` over :meth:`GaitMode.horizon_readable`)
    to rounding, stance exactly, and the MPC plans the same forces from it (to 1e-8 N), along the
    gait's nodes: one source chain and MPC per path, each warm-started from its own plans. ``blended``:
    two tables blended by the speed set-point (the second the gait slower in its period, its nodes'
    values scaled: another table), as a gait library's."""
    import copy

    from ocp import gaitfile
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.ground import GroundPlane
    from wbc.sources.gait import GaitMode, GaitTable
    from wbc.sources.ground_relative import GroundRelative
    from wbc.sources.heading import Steering
    from wbc.sources.predictive import PredictiveSource

    robot = load_robot("pantograph", root)
    table = GaitTable(robot, gaitfile.load(gait_file("pantograph", root, "bound", 3.0), robot))
    # a step command, or one ramped over 0.06 s (as ``sim``'s, over 2 s)
    steering = Steering(0.5, 0.2, 0.01, 0.06 if blended else 0.0) if root == "free" else None
    plane = GroundPlane(0.012, 0.06, -0.04 if root == "free" else 0.0)
    tables, setpoint = [table], None
    if blended:
        other = copy.copy(table)
        other.speed_m_s, other.period_s = table.speed_m_s + 0.5, table.period_s * 1.05
        other._packed = table._packed * 1.02
        tables, setpoint = [table, other], lambda t: table.speed_m_s + 0.2  # 0.4 of the way
    sources = []
    for _ in range(2):
        ground = GroundRelative(robot, GaitMode(robot, tables, speed_setpoint=setpoint, steering=steering))
        ground.estimate.plane = ground.estimate._fit = plane  # held: the estimate follows its fit
        sources.append(PredictiveSource(robot, ground))
    readable = sources[1].inner
    readable.horizon = readable.horizon_readable  # the readable chain in the second one
    readable.inner.horizon = readable.inner.horizon_readable
    terms = CompiledTickTerms(robot, compiled=False)
    pairs = _horizons_and_plans_agree_along_the_gait(sources, table, terms, lift_m=0.01)
    for hz in pairs:
        assert np.array_equal(hz[0].stance, hz[1].stance)
    swings = sum(int((~hz[0].stance).any()) for hz in pairs)
    assert swings > 10 and sources[0].stats.plans > 10 and sources[0].stats.failures == 0


@pytest.mark.parametrize(
    ("root", "gait", "blended"), [("free", "bound", False), ("planar", "gallop", False), ("planar", "gallop", True)]
)
def test_compiled_gait_rows_are_the_numpy_rows(load_robot, gait_file, root, gait, blended):
    """The on-ground contact plan's input rows from ``gait_rows.c`` (:meth:`GeneratedPlan.set_rows`:
    the gait tables' columns interpolated at the steps' ends and midpoints and blended, the midpoints'
    forces held per node interval on the stance along the clock) are the numpy path's
    (:meth:`GeneratedPlan.set_rows_readable`) bit for bit: at phases all over the stride, off the node
    grid and on it, with every measured contact, on the gallop's schedule (whose edges fall between
    nodes, so that steps take a neighbour's interval) and with two tables blended."""
    import copy

    from ocp import gaitfile
    from wbc.sources.gait import GaitTable
    from wbc.sources.gait_horizon import generated_plan, rows_library
    from wbc.sources.lookahead import stance_along

    if rows_library() is None:
        pytest.skip("no C compiler: the numpy rows are the only path")
    robot = load_robot("pantograph", root)
    lo = GaitTable(robot, gaitfile.load(gait_file("pantograph", root, gait, 3.0), robot))
    hi, w = lo, 0.0
    if blended:
        hi = copy.copy(lo)
        hi._packed = lo._packed * 1.02
        w = 0.4
    steps, nf, dt = 15, len(robot.feet), 0.02
    fn = generated_plan(steps, nf)
    fn.params[:] = 0.0
    fn.params[1] = dt
    sched = lo.schedule
    fn.feet[0], fn.feet[1] = sched.touchdown, sched.duty
    rng = np.random.default_rng(5)
    phases = np.concatenate([rng.uniform(-0.5, 2.5, 40), np.arange(lo.N) / lo.N, [0.0, 1.0 - 1e-17]])
    moved = 0
    for phase in phases:
        T = lo.period_s * rng.uniform(0.9, 1.1)
        fn.plan[:2] = phase, T
        fn.feet[2] = rng.integers(0, 2, nf)
        fn.rows[:] = np.nan
        fn.set_rows_readable(lo, hi, w)
        want = fn.rows.copy()
        fn.rows[:] = np.nan
        fn.set_rows(lo, hi, w)
        assert np.array_equal(fn.rows, want), phase
        mids = phase + (np.arange(steps) + 0.5) * (dt / T)
        stance = stance_along(sched.touchdown, sched.duty, phase, T, dt, steps, fn.feet[2] > 0.5)
        moved += int((lo.step_nodes(mids, stance) != np.minimum(((mids % 1.0) * lo.N).astype(int), lo.N - 1)).sum())
    assert moved > 0  # some steps took a neighbour's interval (the neighbour rule ran)


def test_nominal_forces_are_one_node_intervals_with_the_plans_stance(load_robot, gait_file):
    """The MPC's nominal forces over a step of the gallop (each foot landing alone) are the gait's forces
    of one node interval -- the one holding the step's midpoint, or its neighbour where a schedule edge
    falls between the midpoint and the interval's own (the contact table's) -- whose contact row is the
    plan's stance of the step: no foot in swing has a force, and the lone foot of a pair has its lone
    force until the plan puts its partner down. The midpoints' interpolation between nodes that this
    replaces breaks both across the gallop's touch-downs. And the held forces carry the gait's impulse
    over the stride: their mean over fine steps is the gait's mean force per node interval, but for
    the steps moved to a neighbour."""
    from ocp import gaitfile
    from wbc.sources.gait import GaitTable

    robot = load_robot("pantograph", "planar")
    table = GaitTable(robot, gaitfile.load(gait_file("pantograph", "planar", "gallop", 3.0), robot))
    sched, N = table.schedule, table.N
    mids = (np.arange(20 * N) + 0.5) / (20 * N) + 0.013  # 20 steps a node interval, off the grid
    stance = ((mids[:, None] - np.asarray(sched.touchdown)) % 1.0) < np.asarray(sched.duty)
    nodes = table.step_nodes(mids, stance)
    held = table.held_forces(mids, stance)
    holding = np.floor((mids % 1.0) * N).astype(int)
    assert ((nodes - holding + 1) % N <= 2).all()  # the interval holding the midpoint or a neighbour
    moved = nodes != holding
    assert moved.any() and moved.mean() < 0.1  # the schedule's edges off the node grid: a few steps
    np.testing.assert_array_equal(table.contact[nodes], stance)
    np.testing.assert_array_equal(held, table.forces[nodes])
    in_stance = np.abs(held[:, :, 2]) > 0.0
    np.testing.assert_array_equal(in_stance, stance)
    # the midpoints' interpolation: forces on feet the plan has in swing, and values of no interval
    interpolated = table.sample_many(mids)["forces"]
    swing_force = np.abs(interpolated[:, :, 2]) * ~stance
    assert swing_force.max() > 0.05 * np.abs(table.forces[:, :, 2]).max()
    of_no_interval = [not np.isclose(table.forces[:N], f).all(axis=(1, 2)).any() for f in interpolated]
    assert np.mean(of_no_interval) > 0.5
    # the stride's impulse is the gait's but for the steps moved to a neighbour (the schedule's edges)
    bound = moved.mean() * np.abs(table.forces).max(axis=0)
    assert (np.abs(held.mean(axis=0) - table.forces[:N].mean(axis=0)) <= bound).all()


@pytest.mark.parametrize("name, root", [("pantograph", "free"), ("pantograph", "planar"), ("solo12", "free")])
def test_compiled_leg_maps_are_the_numpy_solves(load_robot, name, root):
    """``actuators.c``'s leg maps (Gaussian elimination with partial pivoting) are the batched
    ``np.linalg.solve`` of :meth:`LegForceMap.from_terms_readable` to rounding at random states, and
    each foot's map turns its force into the efforts that hold it: ``B_i u = -J_i^T f + h_i``."""
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.mpc.actuators import _leg_structure, _library

    if _library() is None:
        pytest.skip("no C compiler: the numpy solves are the only path")
    robot = load_robot(name, root)
    terms = CompiledTickTerms(robot, compiled=False)
    joints, acts = _leg_structure(robot)
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = robot.q_standing.copy()
        nr = robot.state_map.n_root_q
        q[nr:] += rng.normal(scale=0.1, size=robot.nq - nr)
        terms.update(q, rng.normal(scale=0.5, size=robot.nv))
        a, b = LegForceMap.from_terms(terms), LegForceMap.from_terms_readable(terms)
        for key in ("matrix", "offset", "lower", "upper"):
            x, y = getattr(a, key), getattr(b, key)
            assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(y))), key
        f = rng.normal(scale=100.0, size=3)
        for i in range(len(robot.feet)):
            u = a.matrix[i] @ f + a.offset[i]
            Bi = terms.B[np.ix_(joints[i], acts[i])]
            held = -terms.J_feet[i][:, joints[i]].T @ f + terms.h[joints[i]]
            np.testing.assert_allclose(Bi @ u, held, rtol=1e-10, atol=1e-8 * np.max(np.abs(held)))
