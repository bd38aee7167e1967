"""The energy objective and the free period of the gait OCP.

Cheap: the energy cost's gradient against central differences, the assembled derivatives of the
energy problem with a free period against CasADi's AD of the whole NLP, the positive-work integral
of :func:`ocp.energy.stride_energy` against its closed form on constructed trajectories, the cost
breakdown of a default gait, bad period bounds, the chord behind a node against the previous
interval's and the node impulses' energy balance, the ``chords`` cost against its numpy reading.
``-m slow``: the least-energy bound at 3 m/s and its grid convergence (40 and 80 nodes), a free-period
solve that passes the independent check.
"""

import casadi as ca
import numpy as np
import pytest
from cost_checks import assert_cost_gradient_is_central_differences

from ocp import OcpError, gaitfile, warmstart
from ocp.energy import actuator_travel, actuator_travel_behind, stride_energy
from ocp.gait import build_problem, generate, parse_period_bounds
from ocp.problem import PeriodicGaitProblem, ProblemOptions


def _energy_problem(robot, period="fixed"):
    return build_problem(robot, "bound", 3.0, reference="impulse", nodes=10, objective="energy", period=period)


@pytest.mark.parametrize("robot_name", ["pantograph", "solo12"])
def test_energy_cost_gradient_matches_finite_differences(load_robot, robot_name):
    """The gradient IPOPT gets (CasADi's AD of the cost) equals central differences of the cost along
    random directions, on cylinders and on joint motors, at a point with moving, loaded actuators."""
    robot = load_robot(robot_name, "planar")
    problem = _energy_problem(robot, period="free")
    assert "positive_work" in problem.cost_terms
    rng = np.random.default_rng(1)
    x = warmstart.template_guess(problem) + 0.01 * rng.normal(size=problem.nw)
    grad = assert_cost_gradient_is_central_differences(problem, x, rng, directions=6)
    assert np.abs(grad).max() > 0


def test_energy_free_period_assembled_derivatives_equal_casadi_autodiff(load_robot):
    """With dt a decision variable shared by every node, the node-assembled Jacobian and Hessian still
    equal CasADi's AD of the whole NLP (the dt column collects every node's entries)."""
    robot = load_robot("pantograph", "planar")
    problem = _energy_problem(robot, period="free")
    rng = np.random.default_rng(0)
    x = warmstart.template_guess(problem) + 0.01 * rng.normal(size=problem.nw)
    lam_g = rng.normal(size=problem.g.shape[0])
    jac_g, hess_lag = problem.derivative_functions()
    _, jac = jac_g(x, problem.parameters)
    hess = hess_lag(x, problem.parameters, 0.7, lam_g)
    w, p = problem.w, problem.p
    ref_jac = ca.Function("J", [w, p], [ca.jacobian(problem.g, w)])(x, problem.parameters)
    lagrangian = 0.7 * problem.cost + ca.dot(ca.DM(lam_g), problem.g)
    ref_hess = ca.Function("H", [w, p], [ca.hessian(lagrangian, w)[0]])(x, problem.parameters)
    np.testing.assert_allclose(np.array(ca.densify(jac)), np.array(ca.densify(ref_jac)), atol=1e-9, rtol=1e-9)
    np.testing.assert_allclose(
        np.array(ca.densify(hess)), np.triu(np.array(ca.densify(ref_hess))), atol=1e-8, rtol=1e-8
    )
    dt_col = problem.blocks["dt"].start
    assert np.abs(np.array(ca.densify(jac))[:, dt_col]).max() > 0  # the integrators and periodicity see dt


def _constructed_gait(q, v, u, period, stride=1.0):
    n = len(u)
    meta = {"period_s": period, "stride_length_m": stride}
    zeros = np.zeros
    t = np.arange(n + 1) * period / n
    return gaitfile.Gait(meta, t, q, v, zeros((n, v.shape[1])), u, zeros((n, 4, 3)), zeros((n, 4), bool))


def test_positive_work_of_a_constant_torque_on_an_oscillating_joint(load_robot):
    """solo12's knee swings q = q0 + A sin(2 pi t / T) under a constant torque tau: over a period the
    positive work is tau x 2A (the joint travels 2A in the torque's direction), the net work 0 and the
    absolute work 4 tau A; both rate readings converge to it."""
    robot = load_robot("solo12", "planar")
    n, period, amp, tau = 400, 0.5, 0.3, 1.7
    t = np.arange(n + 1) * period / n
    w = 2 * np.pi / period
    q = np.tile(robot.q_standing, (n + 1, 1))
    v = np.zeros((n + 1, robot.nv))
    act = robot.actuation
    j = int(act.v_index[2])  # the first leg's knee
    iq = j + (robot.nq - robot.nv)
    q[:, iq] += amp * np.sin(w * t)
    v[:, j] = amp * w * np.cos(w * t)
    u = np.zeros((n, robot.nu))
    u[:, 2] = tau
    e = stride_energy(_constructed_gait(q, v, u, period, stride=2.0), robot)
    assert e["positive_work_j"] == pytest.approx(2 * tau * amp, rel=1e-4)
    assert e["positive_work_vk_j"] == pytest.approx(2 * tau * amp, rel=1e-4)
    assert e["positive_work_mid_j"] == pytest.approx(2 * tau * amp, rel=1e-4)
    assert e["absolute_work_j"] == pytest.approx(4 * tau * amp, rel=1e-4)
    assert abs(e["net_work_j"]) < 1e-3 * tau * amp
    weight = robot.mass_kg * np.linalg.norm(robot.model.gravity.linear)
    assert e["cost_of_transport"] == pytest.approx(e["positive_work_j"] / (weight * 2.0))
    # the torque against the motion (negative power) is not work the motor does
    assert stride_energy(_constructed_gait(q, v, -u, period), robot)["positive_work_j"] == pytest.approx(
        2 * tau * amp, rel=1e-4
    )
    u_half = np.where((np.cos(w * t[:-1]) > 0)[:, None], u, 0.0)  # torque only while the joint extends
    assert stride_energy(_constructed_gait(q, v, u_half, period), robot)["net_work_j"] == pytest.approx(
        2 * tau * amp, rel=2e-2
    )


def test_positive_work_of_a_cylinder_is_force_times_rod_travel(load_robot):
    """The pantograph: one joint oscillates once per stride, every cylinder pushes with a constant
    force F_i: its positive work per stride is F_i times its rod's total extension over the stride (the
    sum of the strokes' increases, Pinocchio's strokes on a fine grid), whatever the linkage between
    joint and rod."""
    import pinocchio as pin

    robot = load_robot("pantograph", "planar")
    n, period, amp = 2000, 0.4, 0.15
    t = np.arange(n + 1) * period / n
    w = 2 * np.pi / period
    q = np.tile(robot.q_standing, (n + 1, 1))
    v = np.zeros((n + 1, robot.nv))
    nr_q, nr_v = robot.state_map.n_root_q, robot.state_map.n_root_v
    q[:, nr_q] += amp * np.sin(w * t)  # the first leg joint
    v[:, nr_v] = amp * w * np.cos(w * t)
    force = np.linspace(1000.0, 3000.0, robot.nu)
    u = np.tile(force, (n, 1))
    data = robot.model.createData()
    strokes = []
    for qk in q:
        pin.framesForwardKinematics(robot.model, data, qk)
        strokes.append(robot.actuation.strokes(data))
    strokes = np.array(strokes)
    travel = np.maximum(np.diff(strokes, axis=0), 0.0).sum(axis=0)
    assert travel.max() > 0.01  # some rods move
    e = stride_energy(_constructed_gait(q, v, u, period), robot)
    assert e["positive_work_j"] == pytest.approx(float(force @ travel), rel=2e-3)
    assert abs(e["net_work_j"]) < 2e-3 * float(force @ travel)


def test_default_gait_meta_holds_its_cost_breakdown_and_energy(solved_gait, load_robot):
    """The default (smooth) objective's gait: its meta's terms sum to IPOPT's objective, the period is
    the template's, and the energy numbers are the stride's own (recomputed here)."""
    result = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    meta = result.gait.meta
    assert meta["cost"]["objective"] == "smooth" and meta["period"]["mode"] == "fixed"
    assert sum(meta["cost"]["terms"].values()) == pytest.approx(result.solution.objective, rel=1e-9)
    assert meta["cost"]["terms"]["joint_acceleration"] > 0.5 * result.solution.objective  # the regulariser rules
    assert meta["period_s"] == pytest.approx(result.problem.reference.period_s, rel=1e-12)
    robot = load_robot("pantograph", "planar")
    assert meta["energy"] == stride_energy(result.gait, robot)


def test_the_chord_behind_a_node_is_the_previous_intervals(solved_gait, load_robot):
    """On a solved periodic stride (semi-implicit Euler), the travel read behind node k from
    ``integrate(q_k, -dt v_k)`` is interval k-1's chord (at node 0: the last interval's, the stride
    being periodic); and the node impulses' net work (the mean of the two chords' readings) closes the
    energy balance of a stride without losses, where the one-sided reading ahead nets a first-order
    surplus of the grid."""
    result = solved_gait("pantograph", "planar", "bound", 3.0, "impulse")
    robot, g = load_robot("pantograph", "planar"), result.gait
    n, dt = g.n_nodes, g.dt
    ahead = actuator_travel(robot, g.q[: n + 1], g.v[1 : n + 1], dt)
    behind = actuator_travel_behind(robot, g.q[:n], g.v[:n], dt)
    assert np.abs(ahead).max() > 1e-3  # the rods move
    np.testing.assert_allclose(behind, np.roll(ahead, 1, axis=0), rtol=0, atol=1e-9)
    e = g.meta["energy"]
    assert e["positive_work_chords_j"] == pytest.approx(
        0.5 * (e["positive_work_chord_j"] + e["positive_work_back_chord_j"]), rel=1e-12
    )
    assert abs(e["net_work_chords_j"]) < 0.01 * e["positive_work_chords_j"]
    assert e["net_work_j"] > 0.1 * e["positive_work_chords_j"]


def test_energy_cost_is_the_mean_of_the_two_chords(load_robot):
    """The ``energy`` objective's costed power (CasADi, one node's SX) equals the numpy reading of
    :mod:`ocp.energy` at a point off the solution: per node and cylinder the smoothed positive power
    of ``u_k`` on the chord ahead and on the chord behind, averaged, over ``m g v``; and the reading
    needs the semi-implicit Euler integrator (another is refused by name)."""
    from ocp.problem.actuation import smooth_positive
    from ocp.problem.builder import POWER_SMOOTHING

    robot = load_robot("pantograph", "planar")
    problem = _energy_problem(robot)
    assert problem.objective_spec.reading == "chords"
    x = warmstart.template_guess(problem)
    arr = problem.unpack(x)
    n, dt = problem.N, problem.dt
    ahead = actuator_travel(robot, arr["q"], arr["v"][1:], dt) / dt
    behind = actuator_travel_behind(robot, arr["q"][:n], arr["v"][:n], dt) / dt
    assert np.abs(ahead - behind).max() > 1e-3  # the readings differ at this point
    mg = problem.mass_kg * problem.gravity
    eps = POWER_SMOOTHING * mg * np.sqrt(problem.gravity * problem.leg_length)
    pos = np.vectorize(lambda p: float(smooth_positive(ca.DM(p), eps)))
    power = 0.5 * (pos(arr["u"] * ahead) + pos(arr["u"] * behind)).sum(axis=1)
    expected = power.mean() / (mg * problem.speed_m_s)
    assert problem.cost_breakdown(x)["positive_work"] == pytest.approx(expected, rel=1e-9)
    options = ProblemOptions(nodes=10, objective="energy", integrator="trapezoidal")
    with pytest.raises(OcpError, match="needs the semi-implicit Euler integrator"):
        PeriodicGaitProblem(robot, problem.reference, options)


def test_bad_period_bounds_are_one_line_errors(tmp_path, capsys):
    from cursorial.cli import main

    for text in ("2:1", "1:1", "0:2", "a:b", "1"):
        with pytest.raises(OcpError, match="period bounds"):
            parse_period_bounds(text)
    with pytest.raises(OcpError, match="period bounds"):
        ProblemOptions(period="free", period_bounds=(1.5, 1.0))
    with pytest.raises(OcpError, match="valid choices: smooth, energy"):
        ProblemOptions(objective="fastest")
    out = tmp_path / "g.npz"
    args = ["gait", "bound", "--speed", "3", "--period", "free", "--period-bounds", "2:1", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'2:1'" in err and "LOWER < UPPER" in err
    assert not out.exists()


@pytest.mark.slow
def test_free_period_gait_passes_the_independent_check(load_robot):
    """The smooth objective with a free period at 3 m/s: the OCP picks another period than the
    template's, within its bounds, and the gait (written at that period) passes the independent check."""
    robot = load_robot("pantograph", "planar")
    result = generate(robot, "bound", 3.0, reference="impulse", period="free", period_bounds=(0.7, 1.5))
    gait = result.gait
    ref = result.problem.reference.period_s
    assert abs(gait.period_s / ref - 1.0) > 0.02
    assert 0.7 * ref - 1e-9 <= gait.period_s <= 1.5 * ref + 1e-9
    assert gait.stride_length_m == pytest.approx(3.0 * gait.period_s, rel=1e-9)
    assert gaitfile.failures(gaitfile.check(gait, robot)) == {}
    assert gait.meta["period"]["mode"] == "free"


@pytest.mark.slow
def test_least_energy_bound_does_less_positive_work_and_converges_with_the_grid(load_robot):
    """The energy objective's 3 m/s bound: at least 35 % less positive actuator work per stride than
    the default objective's (195.6 J linearised at v_k+1, 172.7 J on the mean of the chords), the
    regulariser at most a tenth of the optimum, the node impulses' net work near 0, the check passes;
    refined onto 80 nodes from it, it solves and the node impulses' work moves by little (measured
    23.7 -> 22.5 J, 5.4 %: about the smooth gait's own 4.2 % between those grids, docs/gaits.md)."""
    robot = load_robot("pantograph", "planar")
    coarse = generate(robot, "bound", 3.0, objective="energy")
    fine = generate(robot, "bound", 3.0, objective="energy", nodes=80, neighbour=coarse.gait)
    # the regulariser's share: measured 9.0-9.4 % at 40 nodes and 9.9-10.0 % at 80 (IPOPT's path varies)
    for result, share in ((coarse, 0.1), (fine, 0.105)):
        meta = result.gait.meta
        e, cost = meta["energy"], meta["cost"]
        assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}
        assert e["positive_work_j"] < 0.65 * 195.6 and e["positive_work_chords_j"] < 0.65 * 172.7
        assert cost["terms"]["joint_acceleration"] + cost["terms"]["effort"] <= share * cost["total"]
        assert abs(e["net_work_chords_j"]) < 0.15 * e["positive_work_chords_j"]
    w40, w80 = (r.gait.meta["energy"]["positive_work_chords_j"] for r in (coarse, fine))
    assert abs(w40 - w80) < 0.06 * w80


def test_free_period_solves_at_two_speeds_in_one_process(load_robot):
    """The built solver is shared by problems of one structure; a free period's interval is scaled by
    the speed's own reference dt, a constant of the built NLP. A second speed solved in the same
    process (a library's chain) must get a solver of its own scale: its gait then passes the
    independent check (with the first speed's solver its period was off by the scales' ratio and the
    integrator residual was 0.014)."""
    robot = load_robot("pantograph", "planar")
    for speed in (4.0, 3.0):
        result = generate(robot, "bound", speed, reference="template", period="free")
        assert gaitfile.failures(gaitfile.check(result.gait, robot)) == {}, speed
        assert result.gait.stride_length_m == pytest.approx(speed * result.gait.period_s)
