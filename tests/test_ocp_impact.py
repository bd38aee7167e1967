"""The ground's dissipation at the touch-downs (``CostWeights.ground_dissipation``, ``--impact-weight``).

Cheap: a smooth 3 m/s bound on 16 nodes whose feet land moving down (``touchdown_descent_m_s``, a few
IPOPT iterations) and the soft-touch-down one; the dissipation recomputed with Pinocchio against its
closed form at the touch-down nodes (load times descent speed times half a node), against the node
impulses' net work over the stride (the model's one loss: the energy balance), and against the
builder's cost term (CasADi); the term's gradient against central differences; bad values are
one-line errors.
"""

import numpy as np
import pinocchio as pin
import pytest
from cost_checks import assert_cost_gradient_is_central_differences

from ocp import OcpError, warmstart
from ocp.energy import ground_dissipation_j, stride_energy
from ocp.gait import build_problem, generate
from ocp.problem import PeriodicGaitProblem, ProblemOptions
from ocp.problem.builder import POWER_SMOOTHING
from ocp.problem.objectives import CostWeights, check_impact_weight

NODES = 16
DESCENT = (0.8, 1.5)


@pytest.fixture(scope="module")
def landings(load_robot):
    """(robot, the soft-touch-down bound, the bound landing at 0.8-1.5 m/s), 16 nodes."""
    robot = load_robot("pantograph", "planar")
    soft = generate(robot, "bound", 3.0, reference="impulse", nodes=NODES).gait
    hard = generate(robot, "bound", 3.0, reference="impulse", nodes=NODES, touchdown_descent_m_s=DESCENT).gait
    return robot, soft, hard


def _touchdown_closed_form(robot, gait) -> float:
    """Sum over touch-down nodes of f_z w dt / 2, w the foot's downward speed over the interval behind the
    node (its height at ``integrate(q_k, -dt v_k)`` minus at ``q_k``, over dt: semi-implicit Euler's)."""
    model, data = robot.model, robot.model.createData()
    fids = [model.getFrameId(f, pin.FrameType.BODY) for f in robot.feet]
    c = gait.contact.astype(bool)
    first = c & ~np.roll(c, 1, axis=0)
    total = 0.0
    for k, i in zip(*np.nonzero(first), strict=True):
        heights = []
        for q in (pin.integrate(model, gait.q[k], -gait.dt * gait.v[k]), gait.q[k]):
            pin.framesForwardKinematics(model, data, q)
            heights.append(data.oMf[fids[i]].translation[2])
        w = (heights[0] - heights[1]) / gait.dt
        assert w >= DESCENT[0] - 0.2  # coming down, about as fast as the bound says
        total += gait.f[k, i, 2] * w * gait.dt / 2.0
    return total


def test_ground_dissipation_is_the_touchdowns_loss_and_the_actuators_net_work(landings):
    """Landing at 0.8-1.5 m/s, the ground takes f_z w dt / 2 per touch-down (the landing foot's load over
    half a node at its descent speed; this closed form over the touch-down nodes alone within 2 %), and
    over the periodic stride the node impulses' net work makes that up (the energy balance within 10 % on
    16 nodes; 3 % on session 8's 40- and 80-node gaits, docs/gaits.md); the soft touch-down loses
    under a tenth of that."""
    robot, soft, hard = landings
    lost = ground_dissipation_j(hard, robot)
    assert lost > 5.0  # J per stride: the impacts cost something
    assert lost == pytest.approx(_touchdown_closed_form(robot, hard), rel=0.02)
    assert stride_energy(hard, robot)["net_work_chords_j"] == pytest.approx(lost, rel=0.1)
    assert ground_dissipation_j(soft, robot) < 0.1 * lost
    assert hard.meta["energy"]["ground_dissipation_j"] == pytest.approx(lost, rel=1e-9)


def test_impact_weight_costs_the_ground_dissipation_per_distance(landings):
    """The builder's ``ground_dissipation`` term (CasADi, smoothed) at the landing bound's point is the
    Pinocchio dissipation per stride over m g and the stride length (within the smoothing's eps/2 per
    foot and node), its gradient matches central differences, and it needs an energy objective and a
    weight >= 0 (one-line errors otherwise)."""
    robot, _, hard = landings
    problem = build_problem(
        robot,
        "bound",
        3.0,
        reference="impulse",
        nodes=NODES,
        objective="energy",
        touchdown_descent_m_s=DESCENT,
        impact_weight=1.0,
    )
    assert "ground_dissipation" in problem.cost_terms
    x = problem.pack(hard.q, hard.v, hard.u, hard.f)
    mg = problem.mass_kg * problem.gravity
    per_stride = problem.cost_breakdown(x)["ground_dissipation"] * mg * problem.stride_length_m
    lost = ground_dissipation_j(hard, robot)
    eps = POWER_SMOOTHING * mg * np.sqrt(problem.gravity * problem.leg_length)
    assert lost <= per_stride <= lost + len(robot.feet) * NODES * eps / 2.0 * problem.dt + 1e-9
    rng = np.random.default_rng(3)
    x = warmstart.template_guess(problem) + 0.01 * rng.normal(size=problem.nw)
    assert_cost_gradient_is_central_differences(problem, x, rng, directions=4)
    smooth = ProblemOptions(nodes=NODES, weights=CostWeights(ground_dissipation=1.0))
    with pytest.raises(OcpError, match="impact weight needs an energy objective"):
        PeriodicGaitProblem(robot, problem.reference, smooth)
    for bad in (-1.0, float("nan"), "x", True):
        with pytest.raises(OcpError, match="impact weight"):
            check_impact_weight(bad)


def test_bad_impact_weight_is_one_line_exit_2(tmp_path, capsys):
    from cursorial.cli import main

    out = tmp_path / "g.npz"
    assert (
        main(["gait", "bound", "--speed", "3", "--objective", "energy", "--impact-weight", "-1", "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "impact weight" in err and "-1" in err
    assert not out.exists()
