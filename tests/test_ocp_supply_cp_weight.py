"""The constant-pressure supply beside another costed power (``CostWeights.constant_pressure_supply``,
``--supply-cp-weight``): a weighted sum of the work and the supply a hydraulic pump delivers.

Cheap: a smooth 3 m/s bound on 16 nodes (a few IPOPT iterations); the builder's term (CasADi, smoothed)
against the supply recomputed with Pinocchio on the actuators' travel (``ocp.energy.stride_energy``), the
energy objective's cost with and without the weight (the term adds to it, nothing else moves), the cost's
gradient against central differences; bad values and objectives are one-line errors.
"""

import numpy as np
import pytest
from cost_checks import assert_cost_gradient_is_central_differences

from ocp import OcpError, warmstart
from ocp.energy import stride_energy
from ocp.gait import build_problem, generate
from ocp.problem import PeriodicGaitProblem, ProblemOptions
from ocp.problem.builder import POWER_SMOOTHING
from ocp.problem.objectives import CostWeights, check_supply_cp_weight

NODES = 16
WEIGHT = 0.05


@pytest.fixture(scope="module")
def bound(load_robot):
    robot = load_robot("pantograph", "planar")
    return robot, generate(robot, "bound", 3.0, reference="impulse", nodes=NODES).gait


def _problem(robot, weight=None, objective="energy"):
    return build_problem(
        robot, "bound", 3.0, reference="impulse", nodes=NODES, objective=objective, supply_cp_weight=weight
    )


def test_supply_cp_weight_costs_the_constant_pressure_supply_per_distance(bound):
    """At the smooth bound's point the term is WEIGHT times the constant-pressure supply per stride (stall
    force of the side the command pushes times each rod's travel, Pinocchio) over m g and the stride, within
    the smoothing (|.| within eps per actuator and node, the side's switch over 71 N); the energy objective's
    cost moves by exactly the term; the gradient matches central differences."""
    robot, gait = bound
    plain, weighted = _problem(robot), _problem(robot, WEIGHT)
    assert "supply_constant_pressure" in weighted.cost_terms
    assert "supply_constant_pressure" not in plain.cost_terms
    x = weighted.pack(gait.q, gait.v, gait.u, gait.f)
    mg = weighted.mass_kg * weighted.gravity
    term = weighted.cost_breakdown(x)["supply_constant_pressure"]
    per_stride = term * mg * weighted.stride_length_m / WEIGHT
    supply = stride_energy(gait, robot)["supply_cp_j"]
    assert supply > 1000.0  # J per stride: the rods travel
    eps = POWER_SMOOTHING * mg * np.sqrt(weighted.gravity * weighted.leg_length)
    slack = NODES * robot.actuation.nu * eps * weighted.dt
    assert per_stride == pytest.approx(supply, rel=0.01, abs=slack)
    assert weighted.objective(x) - plain.objective(x) == pytest.approx(term, rel=1e-9)
    rng = np.random.default_rng(5)
    x = warmstart.template_guess(weighted) + 0.01 * rng.normal(size=weighted.nw)
    assert_cost_gradient_is_central_differences(weighted, x, rng, directions=3)


def test_supply_cp_weight_needs_another_power_and_a_weight_at_least_0(bound):
    robot, _ = bound
    reference = _problem(robot).reference
    for objective in ("smooth", "supply-cp"):
        options = ProblemOptions(nodes=NODES, objective=objective, weights=CostWeights(constant_pressure_supply=WEIGHT))
        with pytest.raises(OcpError, match=f"supply-cp weight needs .* objective '{objective}'; valid: energy"):
            PeriodicGaitProblem(robot, reference, options)
    for bad in (-1.0, float("nan"), "x", True):
        with pytest.raises(OcpError, match="supply-cp weight"):
            check_supply_cp_weight(bad)


def test_bad_supply_cp_weight_is_one_line_exit_2(tmp_path, capsys):
    from cursorial.cli import main

    out = tmp_path / "g.npz"
    args = ["gait", "bound", "--speed", "3", "--objective", "energy", "--supply-cp-weight", "-1", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "supply-cp weight" in err and "-1" in err
    assert not out.exists()
