"""The periodic gait OCP with real IPOPT: solutions pass an independent Pinocchio check.

Default suite: the planar pantograph bound at 3 m/s (template and naive starts, the CLI, an
unreachable speed) and the solo12 planar bound. ``-m slow``: bound and gallop at 1, 3, 5 m/s, free
root bound at 3 m/s.
"""

import numpy as np
import pytest

from ocp import OcpError, gaitfile, warmstart
from ocp.gait import build_problem, generate
from ocp.problem import SolveError, SolverSettings, solve


@pytest.fixture(scope="module")
def bound3(solved_gait):
    return solved_gait("pantograph", "planar", "bound", 3.0, "impulse")


def test_bound_3_passes_independent_check(bound3, load_robot):
    robot = load_robot("pantograph", "planar")
    res = gaitfile.check(bound3.gait, robot)
    assert bound3.solution.status == "Solve_Succeeded"
    assert res["dynamics_rel"] <= 1e-6
    assert res["max_generalised_force"] > 0.5 * robot.mass_kg * 9.81  # the stance legs carry the body
    assert gaitfile.failures(res) == {}
    assert abs((bound3.gait.q[-1, 0] - bound3.gait.q[0, 0]) / bound3.gait.period_s - 3.0) < 1e-9


def test_bound_3_is_a_bound(bound3):
    """Front feet together, then hind feet together, two flight phases; forces carry the weight."""
    gait = bound3.gait
    c = gait.contact
    assert (c[:, 0] == c[:, 1]).all() and (c[:, 2] == c[:, 3]).all()
    assert not (c[:, 0] & c[:, 2]).any()  # never front and hind together
    flight = ~c.any(axis=1)
    assert flight.sum() >= 2
    mean_fz = gait.f[:, :, 2].sum(axis=1).mean()
    weight = bound3.problem.mass_kg * bound3.problem.gravity
    # mean vertical reaction equals the weight over a periodic stride (momentum balance)
    assert mean_fz == pytest.approx(weight, rel=1e-3)


def test_checker_is_independent_and_catches_errors(bound3, load_robot):
    robot = load_robot("pantograph", "planar")
    g = bound3.gait
    k = int(np.argmax(g.contact[:, 0]))
    u = g.u.copy()
    u[k, 0] += 50.0
    bad = gaitfile.Gait(g.meta, g.t, g.q, g.v, g.a, u, g.f, g.contact)
    assert gaitfile.check(bad, robot)["dynamics_rel"] > 1e-3
    f = g.f.copy()
    f[k, 0, 0] = 2.0 * robot.friction * f[k, 0, 2]
    assert gaitfile.check(gaitfile.Gait(g.meta, g.t, g.q, g.v, g.a, g.u, f, g.contact), robot)["friction"] > 0
    q = g.q.copy()
    q[-1, 2] += 0.01
    assert gaitfile.check(gaitfile.Gait(g.meta, g.t, q, g.v, g.a, g.u, g.f, g.contact), robot)["periodic_q"] > 1e-3
    assert gaitfile.check(g, robot)["ground_penetration"] <= 1e-6  # every foot on or above the ground
    q = g.q.copy()
    q[:, 1] -= 0.05  # the whole stride 5 cm lower: the stance feet 5 cm into the ground
    sunk = gaitfile.check(gaitfile.Gait(g.meta, g.t, q, g.v, g.a, g.u, g.f, g.contact), robot)
    assert sunk["ground_penetration"] == pytest.approx(0.05, abs=1e-9)


def test_problem_is_inspectable_before_solving(load_robot):
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse")
    counts = problem.counts()
    assert counts["variables"] == problem.nw and counts["g_dynamics"] == problem.N * robot.nv
    assert counts["stance_intervals"] == int(problem.contact.sum())
    x0 = warmstart.template_guess(problem)
    res = problem.residuals(x0)
    assert res["integrator_q"] < 1e-12 and res["periodic_q"] < 1e-12  # the guess integrates exactly
    assert res["dynamics"] > 1e-3  # but is not dynamically consistent
    arrays = problem.unpack(x0)
    np.testing.assert_allclose(problem.pack(**arrays), x0)


def test_template_guess_is_kinematically_exact_and_strictly_inside(load_robot):
    """The template guess meets the integrator, stance and periodicity constraints and the variable
    bounds exactly (nothing to clip), leaves no residual in the joint rows of the dynamics (the
    commands absorb it), and is strictly inside the friction pyramid and the force-velocity envelope
    (checked with Pinocchio's envelope of the robot, not the OCP's smoothed one)."""
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse")
    x0 = warmstart.template_guess(problem)
    np.testing.assert_array_equal(np.clip(x0, problem.lbw, problem.ubw), x0)
    res = problem.residuals(x0)
    for block in ("integrator_q", "foot_height", "stance_fixed", "periodic_q", "periodic_v"):
        assert res[block] < 1e-9, block
    arrays = problem.unpack(x0)
    q, v, a, u, f = (arrays[k] for k in ("q", "v", "a", "u", "f"))
    mg = problem.mass_kg * problem.gravity
    n_root = robot.state_map.n_root_v
    for k in range(problem.N):
        r = np.asarray(problem.dynamics_residual(q[k], v[k], a[k], u[k], f[k].ravel())).ravel()
        assert np.abs(r[n_root:]).max() < 1e-6 * mg, k  # the root rows keep the template's misfit
        lo, hi = robot.force_bounds(q[k], v[k])
        assert (u[k] > lo).all() and (u[k] < hi).all(), k
        stance = problem.contact[k]
        fz, fx = f[k, stance, 2], f[k, stance, 0]
        assert (np.abs(fx) < robot.friction * fz).all(), k
        assert not f[k, ~stance].any()  # swing feet carry nothing


def test_template_guess_keeps_the_reference_load_split_in_two_foot_stances(load_robot):
    """Where two feet of the gallop share a stance, the dynamics residual hardly depends on how they
    split the load: the per-node command QP must keep each foot near the template's own share, not pile the load on
    one foot (it put 0.02 m g on one hind foot and 2.2 m g on the other against 1.3 and 0.9 when the
    pull to the reference was 1e-4 of the residual), and the joint rows stay exact."""
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "gallop", 3.0, reference="impulse")
    arrays = problem.unpack(warmstart.template_guess(problem))
    mg = problem.mass_kg * problem.gravity
    shared = problem.contact.sum(axis=1) == 2
    assert shared.sum() >= 8
    for k in np.flatnonzero(shared):
        feet = problem.contact[k]
        deviation = np.abs(arrays["f"][k, feet, 2] - problem.ref_force[k, feet, 2]) / mg
        assert deviation.max() < 0.2, (k, deviation)
        r = np.asarray(
            problem.dynamics_residual(
                arrays["q"][k], arrays["v"][k], arrays["a"][k], arrays["u"][k], arrays["f"][k].ravel()
            )
        ).ravel()
        assert np.abs(r[robot.state_map.n_root_v :]).max() < 1e-6 * mg, k


def test_min_acceleration_swings_lower_the_joint_acceleration_above_the_clearance(load_robot):
    """The re-planned swing legs: grounded nodes and the node before touch-down as given, the joints'
    squared second differences (the OCP's joint-acceleration term times dt^2) below the foot-space
    arcs', every swing foot above the OCP's clearance bound, the joints periodic and within limits."""
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse")
    arcs = warmstart._arc_configurations(problem)
    planned = warmstart.min_acceleration_swings(problem, arcs)
    n, nrq = problem.N, problem.n_root_q
    second = warmstart._cyclic_second_difference(n)

    def cost(q):
        return float(np.sum((second @ q[:n, nrq:]) ** 2))

    assert cost(planned) < 0.8 * cost(arcs)
    np.testing.assert_array_equal(planned[:, :nrq], arcs[:, :nrq])  # the root is untouched
    np.testing.assert_array_equal(planned[n, nrq:], planned[0, nrq:])
    lo, hi = robot.model.lowerPositionLimit[nrq:], robot.model.upperPositionLimit[nrq:]
    assert (planned[:, nrq:] >= lo - 1e-9).all() and (planned[:, nrq:] <= hi + 1e-9).all()
    height_lo = warmstart._node_lower_bounds(problem, "foot_height")
    col = problem.contact
    touchdown_before = np.roll(col & ~np.roll(col, 1, axis=0), -1, axis=0)
    held = col | np.roll(col, 1, axis=0) | touchdown_before
    for k in range(n):
        z = np.asarray(problem.feet_positions(planned[k]))[2] - problem.foot_radius
        for i in range(problem.nf):
            if held[k, i]:
                np.testing.assert_array_equal(
                    planned[k, nrq:][robot.foot_joint_mask()[i]], arcs[k, nrq:][robot.foot_joint_mask()[i]]
                )
            elif np.isfinite(height_lo[k, i]):
                assert z[i] >= height_lo[k, i] - 1e-6, (k, i)


def test_node_commands_fall_back_when_no_command_meets_the_limits(load_robot):
    """A node whose rods move far faster than the envelope allows has no admissible command: the
    guess falls back to clipped least squares (finite, within the force bounds), it does not fail."""
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse")
    limits = warmstart._CommandLimits(problem)
    q, v = robot.q_standing, np.zeros(problem.nv)
    v[robot.state_map.n_root_v :] = 200.0  # rad/s at every joint: rod speeds far beyond the limit
    stance = problem.contact[0]
    f_ref = np.zeros((problem.nf, 3))
    u, f = warmstart._node_commands(
        problem, limits, robot.model.createData(), q, v, np.zeros(problem.nv), f_ref, stance, 0.02
    )
    assert np.isfinite(u).all() and np.isfinite(f).all()
    assert (u >= limits.lower_u).all() and (u <= limits.upper_u).all()
    assert (f[:, 2] >= 0.0).all()


def test_template_start_needs_fewer_iterations_than_naive(bound3, load_robot):
    robot = load_robot("pantograph", "planar")
    naive = generate(robot, "bound", 3.0, reference="impulse", start="naive")
    assert bound3.solution.iterations < naive.solution.iterations
    # both reach the same optimum
    assert naive.solution.objective == pytest.approx(bound3.solution.objective, rel=1e-6)
    np.testing.assert_allclose(naive.gait.q, bound3.gait.q, atol=1e-4)  # the same stride, not another minimum


def test_neighbour_primal_dual_warm_start(bound3, load_robot):
    from ocp.gait import multipliers_of

    robot = load_robot("pantograph", "planar")
    near = generate(
        robot, "bound", 3.25, reference="impulse", neighbour=bound3.gait, multipliers=multipliers_of(bound3.solution)
    )
    assert near.solution.start == "neighbour+multipliers"
    assert near.solution.iterations < bound3.solution.iterations
    primal = generate(robot, "bound", 3.25, reference="impulse", neighbour=bound3.gait)
    assert primal.solution.start == "neighbour"
    assert near.solution.iterations < primal.solution.iterations  # the multipliers are worth carrying
    assert near.solution.objective == pytest.approx(primal.solution.objective, rel=1e-6)
    assert gaitfile.failures(gaitfile.check(near.gait, robot)) == {}


def test_cli_writes_a_valid_gait_file(tmp_path, load_robot, capsys):
    from cursorial.cli import main

    out = tmp_path / "bound3.npz"
    assert main(["gait", "bound", "--speed", "3", "--reference", "impulse", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Solve_Succeeded" in text and "wrote" in text
    robot = load_robot("pantograph", "planar")
    gait = gaitfile.load(out, robot)
    assert gait.meta["solver"]["status"] == "Solve_Succeeded" and gait.meta["integrator"] == "semi_implicit_euler"
    assert gaitfile.failures(gaitfile.check(gait, robot)) == {}


def test_unreachable_speed_reports_infeasibility_and_writes_nothing(tmp_path, capsys):
    """12 m/s needs rod speeds of 4 m/s in stance (limit 2 m/s): IPOPT's verdict is printed plainly,
    exit code 2, and no file appears. The template start's warm-start options never conclude there;
    after their iteration budget the solve falls back to IPOPT's defaults, which detect the
    infeasibility."""
    from cursorial.cli import main

    out = tmp_path / "fast.npz"
    assert main(["gait", "bound", "--speed", "12", "--reference", "impulse", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no gait written" in err
    statuses = ("Infeasible_Problem_Detected", "Restoration_Failed", "Maximum_Iterations_Exceeded")
    assert any(f"status {s}" in err for s in statuses)
    assert "status Infeasible_Problem_Detected" in err and "with IPOPT's defaults" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_solve_error_is_an_ocp_error_with_status(load_robot):
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse")
    with pytest.raises(SolveError) as info:
        solve(problem, warmstart.naive_guess(problem), SolverSettings(max_iter=2), start="naive")
    assert info.value.status == "Maximum_Iterations_Exceeded" and isinstance(info.value, OcpError)


def test_solo12_planar_bound_joint_torques(load_robot):
    """The same builder drives a torque-controlled robot (solo12): no robot-specific code path."""
    robot = load_robot("solo12", "planar")
    result = generate(robot, "bound", 1.0, reference="impulse")
    res = gaitfile.check(result.gait, robot)
    assert gaitfile.failures(res) == {}
    assert np.abs(result.gait.u).max() <= robot.limits.force_max[0] + 1e-6


def test_solo12_solve_is_insensitive_to_rounding_of_the_guess(load_robot):
    """Guesses 1e-10 apart (the size of the differences between two template guesses built in one
    process) take the same number of iterations, within one: the scaled NLP is well conditioned. With
    the joint accelerations as variables scaled by g instead of g / l0, solo12's 1.5 m/s bound took 10 to 98."""
    robot = load_robot("solo12", "planar")
    problem = build_problem(robot, "bound", 1.5, reference="impulse")
    x0 = warmstart.template_guess(problem)
    rng = np.random.default_rng(0)
    counts, objectives = [], []
    for k in range(4):
        x = x0 + (1e-10 * rng.normal(size=x0.size) if k else 0.0)
        solution = solve(problem, x, SolverSettings.for_start("template"), start="template")
        counts.append(solution.iterations)
        objectives.append(solution.objective)
    assert max(counts) - min(counts) <= 1, counts
    np.testing.assert_allclose(objectives, objectives[0], rtol=1e-8)


def test_unknown_gait_names_the_choices(load_robot):
    with pytest.raises(OcpError, match="valid choices: bound, gallop"):
        build_problem(load_robot("pantograph", "planar"), "canter", 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("gait", ["bound", "gallop"])
@pytest.mark.parametrize("speed", [1.0, 3.0, 5.0])
def test_planar_pantograph_speeds(load_robot, solved_gait, gait, speed):
    robot = load_robot("pantograph", "planar")
    result = solved_gait("pantograph", "planar", gait, speed, "impulse")
    assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}


@pytest.mark.slow
def test_free_root_bound_3(load_robot):
    robot = load_robot("pantograph", "free")
    result = generate(robot, "bound", 3.0, reference="impulse")
    res = gaitfile.check(result.gait, robot)
    assert gaitfile.failures(res) == {}
    assert np.abs(result.gait.q[:, 1]).max() < 1e-3  # no lateral drift


@pytest.mark.parametrize("robot_name, root", [("pantograph", "planar"), ("pantograph", "free")])
def test_assembled_derivatives_equal_casadi_autodiff(load_robot, robot_name, root):
    """The node-assembled Jacobian and Hessian equal CasADi's AD of the whole NLP at a random point."""
    import casadi as ca

    robot = load_robot(robot_name, root)
    problem = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    rng = np.random.default_rng(0)
    x = warmstart.template_guess(problem) + 0.01 * rng.normal(size=problem.nw)
    lam_g = rng.normal(size=problem.g.shape[0])
    lam_f = 0.7
    jac_g, hess_lag = problem.derivative_functions()
    g, jac = jac_g(x, problem.parameters)
    hess = hess_lag(x, problem.parameters, lam_f, lam_g)
    w, p = problem.w, problem.p
    ref_jac = ca.Function("J", [w, p], [ca.jacobian(problem.g, w)])(x, problem.parameters)
    lagrangian = lam_f * problem.cost + ca.dot(ca.DM(lam_g), problem.g)
    ref_hess = ca.Function("H", [w, p], [ca.hessian(lagrangian, w)[0]])(x, problem.parameters)
    np.testing.assert_allclose(np.array(g).ravel(), np.array(problem._g_fun(x, problem.parameters)).ravel())
    np.testing.assert_allclose(np.array(ca.densify(jac)), np.array(ca.densify(ref_jac)), atol=1e-9, rtol=1e-9)
    np.testing.assert_allclose(
        np.array(ca.densify(hess)), np.triu(np.array(ca.densify(ref_hess))), atol=1e-8, rtol=1e-8
    )


def test_bench_ocp_starts_reach_one_optimum():
    """``cursorial bench ocp --quick``: every case solves, both starts of the bound reach the same
    optimum, the solved stride passes the independent check, and the reported ratio is the counts'."""
    from ocp import bench

    out = bench.run(quick=True)
    for case in ("bound_3_template", "bound_3_naive", "gallop_3_template"):
        assert out[case]["status"] == "Solve_Succeeded", case
    assert out["template_naive_objective_rel_diff"] < 1e-6
    assert gaitfile.failures(out["bound_3_check"]) == {}
    ratio = out["bound_3_template"]["iterations"] / out["bound_3_naive"]["iterations"]
    assert out["template_over_naive_iterations"] == pytest.approx(ratio, abs=1e-3)
    assert out["bound_3.25_from_3_primal_dual"]["status"] == "Solve_Succeeded"


def test_active_rows_reach_the_optimum_of_every_row(bound3, load_robot):
    """IPOPT on the rows with a finite bound only (the warm starts' default) and on every row: one optimum,
    the left-out rows hold at it (they bound nothing) and carry no multiplier."""
    from ocp.problem.solve import active_rows

    problem = bound3.solution.problem
    rows = active_rows(problem)
    assert 0 < rows.size < problem.g.shape[0]  # touch-down velocity and swing friction rows bound nothing
    x0 = warmstart.template_guess(problem)
    every = solve(problem, x0, SolverSettings.for_start("template", rows="all"), start="template")
    active = bound3.solution
    assert active.objective == pytest.approx(every.objective, rel=1e-6)
    np.testing.assert_allclose(active.x, every.x, atol=1e-5)
    left_out = np.setdiff1d(np.arange(problem.g.shape[0]), rows)
    assert np.all(active.lam_g[left_out] == 0.0)
    np.testing.assert_allclose(active.lam_g[rows], every.lam_g[rows], rtol=1e-3, atol=1e-6)
    assert max(problem.residuals(active.x).values()) < 1e-6
    with pytest.raises(OcpError, match="all"):
        solve(problem, x0, SolverSettings(rows="some"), start="template")


@pytest.mark.slow
def test_compiled_derivatives_give_the_virtual_machines_solve(load_robot, tmp_path, monkeypatch):
    """The NLP's derivatives compiled to C (``SolverSettings(compiled="always")``, ~30 s to compile): the
    same IPOPT run, iterate for iterate (the same bits), and a second problem loads the cached library;
    the default (``"auto"``) solves in the virtual machine until the library is in the cache, then with it."""
    from ocp.problem import compiled_nlp

    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    x0 = warmstart.template_guess(problem)
    vm = solve(problem, x0, SolverSettings.for_start("template"), start="template")
    assert vm.derivatives == "virtual machine"  # auto, nothing in the cache
    compiled = solve(problem, x0, SolverSettings.for_start("template", compiled="always"), start="template")
    assert compiled.derivatives == "compiled"
    assert list((tmp_path / "ocp_nlp").glob("*.so"))
    assert compiled.iterations == vm.iterations
    np.testing.assert_array_equal(compiled.x, vm.x)
    import importlib

    solve_module = importlib.import_module("ocp.problem.solve")  # the module (``ocp.problem.solve`` is the function)
    compiled_nlp._LOADED.clear()  # as in a new process: the library is on disk
    solve_module._SOLVERS.clear()
    again = solve(problem, x0, SolverSettings.for_start("template", compiled=True), start="template")
    assert again.build_s < 10.0  # loaded (compiling took ~30 s)
    np.testing.assert_array_equal(again.x, vm.x)
    compiled_nlp._LOADED.clear()
    solve_module._SOLVERS.clear()
    default = solve(problem, x0, SolverSettings.for_start("template"), start="template")
    assert default.derivatives == "compiled"  # auto: the library is in the cache
    np.testing.assert_array_equal(default.x, vm.x)
    never = solve(problem, x0, SolverSettings.for_start("template", compiled="never"), start="template")
    assert never.derivatives == "virtual machine"
    np.testing.assert_array_equal(never.x, vm.x)


def test_compiled_setting_is_checked():
    """``SolverSettings.compiled`` takes auto, always, never (or True / False); anything else is one error
    naming the choices."""
    from ocp.problem.solve import compiled_mode

    assert [compiled_mode(SolverSettings(compiled=c)) for c in ("auto", True, False)] == ["auto", "always", "never"]
    with pytest.raises(OcpError, match="auto, always, never"):
        compiled_mode(SolverSettings(compiled="sometimes"))


def test_stage_ordered_nlp_is_the_same_problem(load_robot):
    """:class:`ocp.problem.staged.StagedNLP` (FATROP's form, measured and not adopted): at IPOPT's optimum
    of the problem its rows hold and its cost is the problem's; the point maps back exactly; FATROP
    accepts its declared stage structure; a point off the dynamics violates its gap rows."""
    import casadi as ca

    from ocp.problem.staged import StagedNLP, unsupported

    robot = load_robot("pantograph", "free")
    problem = build_problem(robot, "bound", 3.0, reference="impulse", nodes=10)
    solution = solve(problem, warmstart.template_guess(problem), start="template")
    assert unsupported(problem) is None
    staged = StagedNLP(problem)
    z = staged.from_w(solution.x)
    np.testing.assert_array_equal(staged.to_w(z), solution.x)
    values = ca.Function("gf", [staged.z, staged.nlp["p"]], [staged.nlp["g"], staged.nlp["f"]])
    g, f = values(z, problem.parameters)
    g = np.array(g).ravel()
    assert np.max(np.maximum(staged.lbg - g, 0) + np.maximum(g - staged.ubg, 0)) < 1e-7
    assert float(f) == pytest.approx(solution.objective, rel=1e-9)
    assert staged.nx[1] == problem.nq + 2 * problem.nv + problem.nq - 1  # q, v and the copies of q_0 (no w), v_0
    assert sum(staged.nx) + sum(staged.nu) == staged.nz and len(staged.ng) == problem.N + 1
    assert np.all(staged.lbz <= z + 1e-12) and np.all(z <= staged.ubz + 1e-12)
    off = z.copy()
    off[staged.nx[0] + staged.nu[0] + problem.nq] += 0.1  # v_1 off the integrator
    g_off = np.array(values(off, problem.parameters)[0]).ravel()
    assert g_off[problem.nq] - g[problem.nq] == pytest.approx(0.1, rel=1e-9)  # stage 0's gap row of v_1
    np.testing.assert_array_equal(g_off[: problem.nq], g[: problem.nq])  # q_1's does not read v_1
    ca.nlpsol("staged", "fatrop", staged.nlp, {**staged.fatrop_options(), "print_time": False})


def test_accelerations_eliminated_reach_the_optimum_with_accelerations_as_variables(load_robot):
    """The problem has no acceleration variables (its nodes read ``a_k = (v_k+1 - v_k) / dt``); the
    stage-ordered NLP has them, with ``v_k+1 = v_k + dt a_k`` as rows. IPOPT on both (tolerance 1e-10)
    reaches one optimum: the same objective and stride to 1e-6 relative, with nv x N fewer variables
    and rows here."""
    import casadi as ca

    from ocp.problem.staged import StagedNLP

    robot = load_robot("pantograph", "planar")
    problem = build_problem(robot, "bound", 3.0, reference="impulse", nodes=12)
    x0 = warmstart.template_guess(problem)
    settings = SolverSettings(tol=1e-10, constr_viol_tol=1e-10)
    eliminated = solve(problem, x0, settings, start="template")
    staged = StagedNLP(problem)
    assert staged.nz - staged.N * (staged.nc + robot.nv) == np.count_nonzero(problem.lbw < problem.ubw)
    nlp = ca.nlpsol("with_a", "ipopt", staged.nlp, {"ipopt": settings.ipopt_options(), "print_time": False})
    res = nlp(
        x0=staged.from_w(x0), p=problem.parameters, lbx=staged.lbz, ubx=staged.ubz, lbg=staged.lbg, ubg=staged.ubg
    )
    assert nlp.stats()["return_status"] == "Solve_Succeeded"
    assert float(res["f"]) == pytest.approx(eliminated.objective, rel=1e-6)
    mine, theirs = eliminated.arrays(), problem.unpack(staged.to_w(np.array(res["x"]).ravel()))
    z = np.array(res["x"]).ravel()
    a_staged = np.concatenate([z[o : o + robot.nv] for o in staged._a_offsets]).reshape(-1, robot.nv)
    theirs_a = a_staged * staged.a_scale  # the variables themselves, not the velocities' differences
    for name in ("q", "v", "u", "f"):
        size = np.abs(theirs[name]).max()
        np.testing.assert_allclose(mine[name], theirs[name], rtol=0, atol=1e-6 * size, err_msg=name)
    np.testing.assert_allclose(mine["a"], theirs_a, rtol=0, atol=1e-6 * np.abs(theirs_a).max())


def test_joint_speed_limits_as_velocity_bounds_reach_the_optimum_of_the_rows(load_robot):
    """A joint motor's speed limit ``|B^T v_k| <= v_max`` (k < N) is a bound on the velocity variables,
    not a row (no slack and KKT row per joint and node): ``lbw``/``ubw`` hold ``-+v_max`` on exactly
    those components. Tightened until it binds, the bound form and the row form (the limits as rows
    ``B^T v_k / v_max`` in [-1, 1]) reach one optimum under IPOPT (tolerance 1e-10)."""
    import casadi as ca

    robot = load_robot("solo12", "planar")
    problem = build_problem(robot, "bound", 1.0, reference="impulse")
    assert "actuator_joint_speed" not in {name for name, _, _ in problem.constraint_blocks}
    vmax = np.asarray(robot.actuation.limits.velocity_max, dtype=float)
    joints = np.asarray(robot.actuation.v_index, dtype=int)
    n, nv, v0 = problem.N, problem.nv, problem.blocks["v"].start
    limited = np.concatenate([v0 + k * nv + joints for k in range(n)])
    np.testing.assert_array_equal(problem.ubw[limited] * problem.scale[limited], np.tile(vmax, n))
    np.testing.assert_array_equal(problem.lbw[limited] * problem.scale[limited], -np.tile(vmax, n))
    model_limit = np.asarray(robot.model.velocityLimit)[joints]
    last = v0 + n * nv + joints  # node N keeps the model's limits (periodic: v_N = v_0)
    np.testing.assert_array_equal(problem.ubw[last] * problem.scale[last], model_limit)

    x0 = warmstart.template_guess(problem)
    opts = {"ipopt": SolverSettings(tol=1e-10, constr_viol_tol=1e-10).ipopt_options(), "print_time": False}
    loose = solve(problem, x0, SolverSettings.for_start("template"), start="template")
    limit = 0.8 * np.abs(loose.arrays()["v"][:n, joints]).max(axis=0)  # binds on every joint
    v = ca.reshape(problem.w[problem.blocks["v"].start : problem.blocks["v"].start + n * nv], nv, n)
    rows = ca.reshape(ca.mtimes(ca.DM(np.diag(1.0 / limit)), v[joints.tolist(), :]), -1, 1)
    forms = {}
    for form in ("bounds", "rows"):
        lbw, ubw = problem.lbw.copy(), problem.ubw.copy()
        g, lbg, ubg = problem.g, problem.lbg, problem.ubg
        if form == "bounds":
            lbw[limited], ubw[limited] = -np.tile(limit, n), np.tile(limit, n)
        else:
            lbw[limited], ubw[limited] = -np.inf, np.inf
            g = ca.vertcat(g, rows)
            lbg, ubg = np.r_[lbg, -np.ones(rows.shape[0])], np.r_[ubg, np.ones(rows.shape[0])]
        nlp = ca.nlpsol(form, "ipopt", {"x": problem.w, "p": problem.p, "f": problem.cost, "g": g}, opts)
        res = nlp(x0=np.clip(x0, lbw, ubw), p=problem.parameters, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        assert nlp.stats()["return_status"] == "Solve_Succeeded", form
        forms[form] = (float(res["f"]), np.array(res["x"]).ravel())
    assert forms["bounds"][0] == pytest.approx(forms["rows"][0], rel=1e-6)
    assert forms["bounds"][0] > loose.objective * (1 + 1e-6)  # the tightened limit binds
    np.testing.assert_allclose(forms["bounds"][1], forms["rows"][1], rtol=0, atol=1e-5)
